"""Extended sources in the physical float64 reference (docs/model.md §3, §4.2), against closed forms
written here (never calling the code under test for the expectation), and the physical render
(Mitsuba ``direct`` with our plugins) against both.

Set-up: a grey diffuse floor z = 0 (kd 0.5) seen straight down by an orthographic camera over
[-2, 2]^2 at 16 x 16 pixels, so every pixel centre p = (x, y, 0) with N = +Z is known exactly.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.reference import reference_image, shade_points
from scenecompiler.reference.coverage import extended_sources, left_out
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)
from helpers.area_scenes import KD, HEAD, _glossy_floor, _xy, _scene, _lambert_rect, RECT  # noqa: E402,F401


def _rect_expected(L):
    x, y = _xy()
    img = KD / math.pi * L * _lambert_rect(x, y, [(-1, -0.5, 1), (1, -0.5, 1), (1, 0.5, 1), (-1, 0.5, 1)])
    seen = (np.abs(x) < 1) & (np.abs(y) < 0.5)      # the camera sees the light's black back there
    return np.where(seen, 0.0, img), seen


@pytest.mark.parametrize("normalize", [False, True])
def test_rect_light_lambert(tmp_path, normalize):
    sc = _scene(tmp_path, RECT.replace("{extra}", "bool inputs:normalize = 1" if normalize else ""))
    L = 3.0 / 2.0 if normalize else 3.0                  # normalize: divided by the area 2 x 1 m^2
    exp, _ = _rect_expected(L)
    ref, err = reference_image(sc, with_error=True)
    np.testing.assert_allclose(ref[..., 0], exp, rtol=1e-9, atol=1e-12)  # exact: closed form, no occluder
    assert abs(ref.mean() - exp.mean()) <= 2e-3 * exp.mean()
    assert err.max() == 0.0                          # the closed form is exact where nothing occludes


def test_rect_light_scaled_transform_normalize_uses_world_area(tmp_path):
    light = '''def RectLight "L" { float inputs:width = 1
    float inputs:height = 1
    float inputs:intensity = 3
    bool inputs:normalize = 1
    double3 xformOp:translate = (0, 0, 1)
    float3 xformOp:scale = (2, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"] }'''
    ref = reference_image(_scene(tmp_path, light))
    exp, _ = _rect_expected(3.0 / 2.0)               # world size 2 x 1: L = 3 / 2
    np.testing.assert_allclose(ref[..., 0], exp, rtol=1e-9, atol=1e-12)


def test_disk_light_form_factor(tmp_path):
    light = '''def DiskLight "L" { float inputs:radius = 0.7
    float inputs:intensity = 2
    double3 xformOp:translate = (0, 0, 1)
    uniform token[] xformOpOrder = ["xformOp:translate"] }'''
    ref, err = reference_image(_scene(tmp_path, light), with_error=True)
    x, y = _xy()
    rho2, h2, a2 = x * x + y * y, 1.0, 0.49
    # differential area parallel to a disk (radius a, height h, offset rho): F = 1/2 (1 - (h^2 + rho^2 - a^2) /
    # sqrt((h^2 + rho^2 + a^2)^2 - 4 a^2 rho^2)); E = pi L F
    F = 0.5 * (1.0 - (h2 + rho2 - a2) / np.sqrt((h2 + rho2 + a2) ** 2 - 4.0 * a2 * rho2))
    exp = np.where(rho2 < a2, 0.0, KD * 2.0 * F)      # inside the disk's outline the camera sees its black back
    np.testing.assert_allclose(ref[..., 0], exp, rtol=2e-3, atol=1e-6)
    assert abs(ref.mean() - exp.mean()) <= 2e-3 * exp.mean()
    assert np.all(err[..., 0] <= np.abs(ref[..., 0] - exp) + 1e-6)  # the estimate is not below the truth's scale


def test_sphere_light_and_its_visible_surface(tmp_path):
    light = '''def SphereLight "L" { float inputs:radius = 0.5
    float inputs:intensity = 4
    double3 xformOp:translate = (0, 0, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"] }'''
    ref = reference_image(_scene(tmp_path, light))
    x, y = _xy()
    d2 = x * x + y * y + 4.0
    # sphere wholly above every horizon here: E = pi L sin^2(alpha) cos(beta), sin^2 = r^2/d^2, cos = 2/d
    exp = KD / math.pi * 4.0 * math.pi * (0.25 / d2) * (2.0 / np.sqrt(d2))
    seen = x * x + y * y < 0.25                      # the camera sees the emitting sphere: L
    exp = np.where(seen, 4.0, exp)
    np.testing.assert_allclose(ref[..., 0], exp, rtol=1e-9)


@pytest.mark.slow
def test_sphere_light_across_the_horizon(tmp_path):
    """A sphere light cut by the horizon (Snyder's partial case), against direct numeric integration."""
    light = '''def SphereLight "L" { float inputs:radius = 0.5
    float inputs:intensity = 1
    double3 xformOp:translate = (1.8, 0, 0.2)
    uniform token[] xformOpOrder = ["xformOp:translate"] }'''
    sc = _scene(tmp_path, light)
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = shade_points(sc, p, np.array([[0.0, 0.0, 1.0]] * 2), np.array([0, 0]), mode="physical")[:, 0]
    # independent: midpoint rule over the sphere's surface, 2000 x 2000 cells, cos_l > 0 and cos_p > 0
    m = 2000
    th = (np.arange(m) + 0.5) * math.pi / m
    ph = (np.arange(m) + 0.5) * 2 * math.pi / m
    T, Ph = np.meshgrid(th, ph, indexing="ij")
    nrm = np.stack([np.sin(T) * np.cos(Ph), np.sin(T) * np.sin(Ph), np.cos(T)], axis=-1)
    Y = np.array([1.8, 0, 0.2]) + 0.5 * nrm
    dA = 0.25 * np.sin(T) * (math.pi / m) * (2 * math.pi / m)
    for k in range(2):
        v = Y - p[k]
        d = np.linalg.norm(v, axis=-1)
        w = v / d[..., None]
        cl = -np.sum(w * nrm, axis=-1)
        cp = w[..., 2]
        E = np.sum(np.where((cl > 0) & (cp > 0), cl * cp / d ** 2 * dA, 0.0))
        assert out[k] == pytest.approx(KD / math.pi * E, rel=1e-4)


@pytest.mark.parametrize("normalize", [False, True])
def test_distant_light_cone(tmp_path, normalize):
    """angle 20 deg tilted 30 deg from the normal (wholly above the horizon): E_surface = E cos(30)."""
    light = f'''def DistantLight "L" {{ float inputs:angle = 20
    float inputs:intensity = 2
    bool inputs:normalize = {1 if normalize else 0}
    float xformOp:rotateX = 30
    uniform token[] xformOpOrder = ["xformOp:rotateX"] }}'''
    sc = _scene(tmp_path, light)
    ref = reference_image(sc)
    E = 2.0 if normalize else 2.0 * math.pi * math.sin(math.radians(10.0)) ** 2
    np.testing.assert_allclose(ref[..., 0], KD / math.pi * E * math.cos(math.radians(30.0)), rtol=1e-12)
    assert sc.lights[0].angle == 20.0


def test_constant_dome(tmp_path):
    ref = reference_image(_scene(tmp_path, 'def DomeLight "L" { float inputs:intensity = 0.8 }'))
    np.testing.assert_allclose(ref[..., 0], KD * 0.8, rtol=1e-12)   # kd/pi * L * pi on an unoccluded floor


def test_rect_light_with_a_phong_lobe(tmp_path):
    """ks 0.4, n 20 on the floor seen head-on: against a 1200 x 1200 midpoint sum over the light written here."""
    light = RECT.replace("{extra}", "")
    src = _glossy_floor(0.5, 0.4, 20)
    sc = read_stage(write(tmp_path, src + light, up="Z"))
    pts = np.array([[0.3, 0.2, 0.0], [1.5, -0.8, 0.0], [-1.9, 1.9, 0.0]])
    out = shade_points(sc, pts, np.array([[0, 0, 1.0]] * 3), np.zeros(3, int), mode="physical")
    m = 1200
    s = (np.arange(m) + 0.5) / m
    X, Yy = np.meshgrid(-1 + 2 * s, -0.5 + s, indexing="ij")
    dA = (2.0 / m) * (1.0 / m)
    wo = np.array([0.0, 0.0, 1.0])                   # orthographic: -forward
    for k, p in enumerate(pts):
        v = np.stack([X - p[0], Yy - p[1], np.ones_like(X)], axis=-1)
        d = np.linalg.norm(v, axis=-1)
        w = v / d[..., None]
        cp = w[..., 2]                               # N = +Z, and cos at the light (normal -Z) is the same
        r_dot_wo = 2 * cp * 1.0 - w @ wo             # R(w).wo with N = wo = +Z
        f = KD / math.pi + 0.4 * 22 / (2 * math.pi) * np.clip(r_dot_wo, 0, 1) ** 20
        Lo = 3.0 * np.sum(f * cp * cp / d ** 2) * dA
        assert out[k, 0] == pytest.approx(Lo, rel=1e-4)


def test_occluder_casts_a_penumbra_and_the_error_estimate_bounds_it(tmp_path):
    """A sphere between the rect light and the floor: shadow rays from the quadrature nodes.  The
    estimate |I_2n - I_n| is of the right size against a much finer reference (order 32): not a bound
    per pixel (Gauss-Legendre converges irregularly across a shadow edge) but over the image."""
    light = RECT.replace("{extra}", "") + '\ndef Sphere "Ball" { double radius = 0.25\n' \
        ' double3 xformOp:translate = (0.8, 0.8, 0.5)\n uniform token[] xformOpOrder = ["xformOp:translate"] }'
    sc = _scene(tmp_path, light)
    ref8, err8 = reference_image(sc, with_error=True, order=8)
    fine = reference_image(sc, order=32)
    exp, seen = _rect_expected(3.0)
    shadowed = (ref8[..., 0] < exp - 1e-9) & ~seen
    assert shadowed.sum() >= 3                       # the ball darkens some floor pixels
    true = np.abs(fine - ref8)
    assert true.max() <= err8.max() and true.mean() <= err8.mean()
    assert true.max() < 1e-2 * ref8.max()                      # the penumbra itself is resolved
    assert err8[..., 0][~shadowed & ~seen].max() <= 1e-12   # unshadowed: closed form, no error


def test_coverage_names_what_is_left_out(tmp_path):
    body = '''
def SphereLight "Ies" (prepend apiSchemas = ["ShapingAPI"]) { bool treatAsPoint = 1
    asset inputs:shaping:ies:file = @profile.ies@ }
def RectLight "Shaped" (prepend apiSchemas = ["ShapingAPI"]) { float inputs:shaping:cone:angle = 30 }
def SphereLight "Tinted" (prepend apiSchemas = ["ShapingAPI"]) { bool treatAsPoint = 1
    float inputs:shaping:focus = 3
    color3f inputs:shaping:focusTint = (1, 0, 0) }
def DomeLight "Sky" { asset inputs:texture:file = @sky.exr@ }
def DistantLight "Sun" { float inputs:angle = 1 }
def RectLight "Plain" {}
'''
    with pytest.warns(UserWarning):
        sc = read_stage(write(tmp_path, HEAD + body, up="Z"))
    items = left_out(sc, "physical")
    text = "\n".join(items)
    assert "</Ies>" in text and "shaping:ies:file" in text
    assert "</Sky>" in text and "texture" in text
    assert "</Sun>" not in text and "</Plain>" not in text and "</Shaped>" not in text  # modelled
    assert "</Tinted>" not in text                    # focusTint is modelled (docs/model.md §2)
    assert len(items) == 2
    assert len(left_out(sc, "classic")) == 2
    assert any("</Sun>" in s for s in extended_sources(sc, "physical"))
    plain = _scene(tmp_path, RECT.replace("{extra}", ""), name="plain.usda")
    assert left_out(plain, "physical") == [] and left_out(plain, "classic") == []


def test_lights_the_compiler_leaves_out_are_left_out_of_the_validation(tmp_path):
    """A volume light and a light type the compiler does not model emit light that neither the render
    nor the reference has: each is named by coverage.left_out in both modes, so a validation is
    INCOMPLETE (docs/model.md §5), not PASS.  A PortalLight emits nothing: not named.  A mesh light is
    an emissive surface (tests/reference/test_reference_emissive.py): not named either."""
    body = '''
def SphereLight "Bulb" { bool treatAsPoint = 1
    double3 xformOp:translate = (0, 0, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Mesh "Glow" (prepend apiSchemas = ["MeshLightAPI"]) { float inputs:intensity = 5
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(-1, -1, 1), (1, -1, 1), (0, 1, 1)] }
def Mesh "Dark" (prepend apiSchemas = ["MeshLightAPI"]) { float inputs:intensity = 0
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(2, -1, 1), (4, -1, 1), (3, 1, 1)] }
def Volume "Fog" (prepend apiSchemas = ["VolumeLightAPI"]) { }
def PluginLight "Custom" { }
def PortalLight "Window" { }
'''
    with pytest.warns(UserWarning):
        sc = read_stage(write(tmp_path, HEAD + body, up="Z"))
    for mode in ("classic", "physical"):
        text = "\n".join(left_out(sc, mode))
        for name in ("</Fog>", "</Custom>"):
            assert name in text, (mode, text)
        assert "</Glow>" not in text and "</Dark>" not in text and "</Window>" not in text and "</Bulb>" not in text
        assert len(left_out(sc, mode)) == 2
    emitting = {ig.prim_path for ig in sc.ignored if ig.emits}
    assert emitting == {"/Fog", "/Custom"}
    glow = {s.prim_path: s for s in sc.shapes}["/Glow"]
    assert glow.material.emission == (5.0, 5.0, 5.0)


def test_occluded_bbox_cull_gives_the_exact_answer():
    """The caster's bounding-box cull before Moller-Trumbore (shadow rays) changes no answer: occluded()
    agrees with intersect() on random segments, rays grazing a flat mesh included."""
    from scenecompiler.model import TriangleMesh
    from scenecompiler.reference import intersect, occluded
    rng = np.random.default_rng(7)
    flat = TriangleMesh("/F", [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [(0, 1, 2), (0, 2, 3)])
    tilted = TriangleMesh("/T", rng.normal(size=(9, 3)), [(0, 1, 2), (3, 4, 5), (6, 7, 8)])
    o = rng.normal(size=(4000, 3)) * 1.5
    o[:1000, 2] = rng.choice([1e-9, -1e-9, 0.0, 1e-5], 1000)       # on or just off the flat mesh
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    tmax = np.where(rng.random(4000) < 0.3, np.inf, rng.random(4000) * 3)
    for mesh in (flat, tilted):
        exact = np.isfinite(intersect([mesh], o, d, t_min=1e-7, t_max=tmax).t)
        np.testing.assert_array_equal(occluded([mesh], o, d, t_min=1e-7, t_max=tmax), exact)
        assert 0 < exact.sum() < exact.size


def test_physical_validation_scene_leaves_extended_sources_out_and_names_them(tmp_path):
    """The deterministic per-light validation compares delta lights only; the extended sources are named
    in its notes, what the reference does not model at all by coverage.left_out (INCOMPLETE)."""
    from scenecompiler.reference.coverage import left_out
    from scenecompiler.validation.scene import physical_validation_scene
    body = RECT.replace("{extra}", "") + '''
def DomeLight "Sky" { float inputs:intensity = 0.5 }
def DistantLight "Sun" { float inputs:angle = 2 }
def DistantLight "Ideal" { float inputs:angle = 0 }
def SphereLight "Ies" (prepend apiSchemas = ["ShapingAPI"]) { bool treatAsPoint = 1
    asset inputs:shaping:ies:file = @profile.ies@ }'''
    with pytest.warns(UserWarning):
        sc = _scene(tmp_path, body)
    kept, notes = physical_validation_scene(sc)
    assert sorted(l.prim_path for l in kept.lights) == ["/Ideal", "/Ies"]
    assert kept.light_model.ambient == (0.0, 0.0, 0.0) and kept.light_model.environment is None
    text = "\n".join(notes)
    for name in ("</L>", "</Sun>", "DomeLight"):
        assert name in text
    assert "</Ies>" not in text and "</Ies>" in "\n".join(left_out(sc, "physical"))


def test_rect_light_across_the_horizon_lambert_clipping(tmp_path):
    """Lambert's formula with the polygon clipped at the horizon: tilted normals for which the rect light
    straddles the horizon plane, against a 1500 x 1500 midpoint sum with max(0, N.w) written here."""
    sc = _scene(tmp_path, RECT.replace("{extra}", ""))
    pts = np.array([[0.2, 0.1, 0.0], [1.5, 0.3, 0.0], [-0.4, -0.9, 0.0]])
    nrm = np.array([[0.9, 0.0, 0.44], [-0.2, 0.95, 0.24], [0.6, 0.6, -0.53]])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    out = shade_points(sc, pts, nrm, np.zeros(3, int), mode="physical")
    m = 1500
    s = (np.arange(m) + 0.5) / m
    X, Yy = np.meshgrid(-1 + 2 * s, -0.5 + s, indexing="ij")
    dA = (2.0 / m) * (1.0 / m)
    for k, (p, n) in enumerate(zip(pts, nrm)):
        v = np.stack([X - p[0], Yy - p[1], np.ones_like(X)], axis=-1)
        d = np.linalg.norm(v, axis=-1)
        w = v / d[..., None]
        cp = np.maximum(w @ n, 0.0)
        E = np.sum(cp * w[..., 2] / d ** 2) * dA           # cos at the light (normal -Z) = w.z
        assert 0.0 < E or k == 2
        # the ortho camera's wo = +Z: points whose normal faces away from it see no light (one-sided)
        expect = KD / math.pi * 3.0 * E if n[2] > 0 else 0.0
        assert out[k, 0] == pytest.approx(expect, rel=2e-5, abs=1e-12)


def _grazing_lobe_scene(tmp_path, lobe: str, n: float):
    """The floor (made 200 m wide) turned 80 degrees about X under a dome of radiance 1, seen
    straight down: wo = +Z at 80 degrees from N everywhere; kd 0, ks 0.5."""
    src = HEAD.replace("(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)",
                       "(-100, -100, 0), (100, -100, 0), (100, 100, 0), (-100, 100, 0)")
    src = src.replace('color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] }',
                      'rel material:binding = </M>\n float xformOp:rotateX = 80\n'
                      ' uniform token[] xformOpOrder = ["xformOp:rotateX"] }\n'
                      'def Material "M" { token outputs:surface.connect = </M/P.outputs:surface>\n'
                      ' def Shader "P" { uniform token info:id = "PhongSurface"\n'
                      ' color3f inputs:diffuseColor = (0, 0, 0)\n color3f inputs:specularColor = (0.5, 0.5, 0.5)\n'
                      f' float inputs:shininess = {n}\n token inputs:lobe = "{lobe}"\n token outputs:surface }} }}')
    return read_stage(write(tmp_path, src + 'def DomeLight "L" { float inputs:intensity = 1 }', up="Z"))


@pytest.mark.parametrize("lobe,n", [("blinn", 500.0), ("blinn", 165.0), ("phong", 165.0)])
@pytest.mark.slow
def test_dome_specular_of_a_narrow_lobe_at_a_grazing_view(tmp_path, lobe, n):
    """A narrow lobe seen at 80 degrees from N lies near N's horizon, between the nodes of the
    hemisphere rule about N: at n = 500 (Blinn) its orders 8 and 16 both found ~1e-5 of 0.017, and
    their difference, the error estimate, said nothing (the Monte Carlo check then failed at z ~ 1000).
    Expected: ks c_n integral lobe(w) max(0, N.w) dw by a 1500 x 3000 midpoint sum over directions w
    within 0.8 rad of the lobe's peak (the lobe is < 1e-17 beyond), written from docs/model.md §3."""
    sc = _grazing_lobe_scene(tmp_path, lobe, n)
    ref, err = reference_image(sc, mode="physical", with_error=True)
    a = math.radians(80.0)
    N = np.array([0.0, -math.sin(a), math.cos(a)])  # +Z turned 80 degrees about X
    wo = np.array([0.0, 0.0, 1.0])
    R = 2.0 * N.dot(wo) * N - wo                      # the lobe's peak (Phong; Blinn's is near it)
    ez = R / np.linalg.norm(R)
    ex = np.cross(ez, [1.0, 0.0, 0.0]) if abs(ez[0]) < 0.9 else np.cross(ez, [0.0, 1.0, 0.0])
    ex /= np.linalg.norm(ex)
    ey = np.cross(ez, ex)
    m, tmax = 1500, 0.8
    th = (np.arange(m) + 0.5) * tmax / m
    ph = (np.arange(2 * m) + 0.5) * math.pi / m
    T, F = np.meshgrid(th, ph, indexing="ij")
    w = (np.sin(T)[..., None] * (np.cos(F)[..., None] * ex + np.sin(F)[..., None] * ey) + np.cos(T)[..., None] * ez)
    cos_n = np.maximum(w @ N, 0.0)
    if lobe == "blinn":
        h = w + wo
        v = np.maximum((h @ N) / np.linalg.norm(h, axis=-1), 0.0) ** n
        c = (n + 2.0) * (n + 4.0) / (8.0 * math.pi * (2.0 ** (-n / 2.0) + n))
    else:
        v = np.clip(w @ R, 0.0, 1.0) ** n
        c = (n + 2.0) / (2.0 * math.pi)
    expected = 0.5 * c * np.sum(v * cos_n * np.sin(T)) * (tmax / m) * (math.pi / m)
    floor = ref[4:12, :, 0]                            # every pixel of these rows sees the floor
    np.testing.assert_allclose(floor, expected, rtol=2e-3)
    assert float(np.max(err[4:12, :, 0])) < 2e-3 * expected    # and the error estimate says so


@pytest.mark.parametrize("lobe", ["phong", "blinn"])
def test_highlight_of_a_narrow_lobe_on_a_large_rect_light(tmp_path, lobe):
    """n = 30000 under a 4 x 4 m RectLight 2 m above the floor, seen straight down (wo = N = +Z):
    the lobe (< 1e-16 beyond 0.05 rad) lies wholly inside the light, between the nodes of the rule
    over the light's area; with those alone the orders 8 and 16 gave an image mean of 0.120 against
    0.104 (order 128), and the Monte Carlo check failed a correct render by -13%.
    Expected, written from docs/model.md §3 (kd 0, ks 0.5, L 3): Phong, ks c_n integral cos^n cos dw
    = ks L exactly; Blinn, ks c_n L integral cos^n(theta/2) cos(theta) dw by a 2000 x 64 midpoint sum
    over theta < 0.05 rad."""
    n = 30000.0
    src = _glossy_floor(0, 0.5, n, lobe)
    light = ('def RectLight "L" { float inputs:width = 4\n float inputs:height = 4\n float inputs:intensity = 3\n'
             ' double3 xformOp:translate = (0, 0, 2)\n uniform token[] xformOpOrder = ["xformOp:translate"] }')
    sc = read_stage(write(tmp_path, src + light, up="Z"))
    pts = np.array([[0.0, 0.0, 0.0], [1.3, -0.7, 0.0], [-1.85, 1.85, 0.0]])   # >= 0.15 m inside the edges
    out = shade_points(sc, pts, np.array([[0, 0, 1.0]] * 3), np.zeros(3, int), mode="physical")
    if lobe == "phong":
        expected = 0.5 * 3.0
    else:
        m, tmax = 2000, 0.05
        th = (np.arange(m) + 0.5) * tmax / m
        c = (n + 2.0) * (n + 4.0) / (8.0 * math.pi * (2.0 ** (-n / 2.0) + n))
        integral = 2.0 * math.pi * np.sum(np.cos(th / 2.0) ** n * np.cos(th) * np.sin(th)) * (tmax / m)
        expected = 0.5 * c * 3.0 * integral
    np.testing.assert_allclose(out[:, 0], expected, rtol=1e-4)


@pytest.mark.parametrize("lobe", ["phong", "blinn"])
def test_highlight_of_a_small_source_in_a_wide_lobe(tmp_path, lobe):
    """A DistantLight of 0.53 degrees, 20 degrees from the vertical, on a floor of n = 50 seen straight
    down: the source is far narrower than the lobe, so the lobe's own nodes miss it at both orders
    (their estimate 0 next to the cone's): the cone's rule must be the one kept (a generalisation that
    kept the lobe's gave 0 and failed Mitsuba's render of a fuzzed scene by +10%).  Expected, from
    docs/model.md §3 and §4.2 (kd 0, ks 0.5, intensity 2, normalize off: the radiance L = 2):
    ks c_n L integral lobe(w) (N.w) dw over the cone by a 400 x 400 midpoint sum."""
    n = 50.0
    src = _glossy_floor(0, 0.5, n, lobe)
    light = ('def DistantLight "Sun" { float inputs:angle = 0.53\n float inputs:intensity = 2\n'
             ' float xformOp:rotateY = 20\n uniform token[] xformOpOrder = ["xformOp:rotateY"] }')
    sc = read_stage(write(tmp_path, src + light, up="Z"))
    out = shade_points(sc, np.array([[0.3, -0.2, 0.0]]), np.array([[0, 0, 1.0]]), np.zeros(1, int), mode="physical")
    a, tc = math.radians(20.0), math.radians(0.265)
    toward = np.array([math.sin(a), 0.0, math.cos(a)])         # -(the light's -Z turned 20 degrees about Y)
    ex = np.array([math.cos(a), 0.0, -math.sin(a)])
    ey = np.cross(toward, ex)
    m = 400
    t = (np.arange(m) + 0.5) * tc / m
    f = (np.arange(m) + 0.5) * 2.0 * math.pi / m
    T, F = np.meshgrid(t, f, indexing="ij")
    w = (np.cos(T)[..., None] * toward + np.sin(T)[..., None] * (np.cos(F)[..., None] * ex + np.sin(F)[..., None] * ey))
    dw = np.sin(T) * (tc / m) * (2.0 * math.pi / m)
    wo = np.array([0.0, 0.0, 1.0])
    cos_n = w[..., 2]
    if lobe == "phong":
        v, c = np.clip(2.0 * cos_n - w @ wo, 0.0, 1.0) ** n, (n + 2.0) / (2.0 * math.pi)
    else:
        h = w + wo
        v = ((h @ wo) / np.linalg.norm(h, axis=-1)) ** n
        c = (n + 2.0) * (n + 4.0) / (8.0 * math.pi * (2.0 ** (-n / 2.0) + n))
    L = 2.0
    expected = 0.5 * c * L * np.sum(v * cos_n * dw)
    assert out[0, 0] == pytest.approx(expected, rel=1e-5)
