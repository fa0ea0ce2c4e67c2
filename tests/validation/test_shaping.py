"""UsdLux ShapingAPI on every light kind (docs/model.md §2): the factor of the emission direction about
the light's -Z axis, spot = F (1 - smoothstep(theta; (1 - s) theta_c, theta_c)), F = T + (1 - T)|c|^focus.

Expectations are written here, independently of the code under test: brute-force sums over the light's
surface (shaped sphere, cylinder and rect lights, the surface the camera sees included) and the closed
form of a point spot's factor per channel; the physical Monte Carlo validation passes on shaped sphere
and cylinder lights and fails when the compiled Mitsuba scene alone has another focus.

Set-up of the quadrature tests: tests/reference/test_reference_area.py's orthographic camera straight down on a
grey floor z = 0 (16 x 16 pixel centres known exactly).
"""
from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.validation import montecarlo
from scenecompiler.mitsuba.build import BuildOptions
from scenecompiler.mitsuba.render import render_scene
from scenecompiler.reference import reference_image
from scenecompiler.usd import read_stage
from scenecompiler.validation.scene import ValidateOptions, validate_scene

from helpers.area_scenes import HEAD, KD, _xy# noqa: E402
from helpers.usd_text import write  # noqa: E402
from helpers.paths import ROOT  # noqa: E402



def _spot(c, cone, soft, focus, tint=(0.0, 0.0, 0.0)):
    """(K, 3) the ShapingAPI factor of docs/model.md §2, from its statement (hdEmbree's evaluation)."""
    c = np.clip(np.asarray(c, float), -1.0, 1.0)
    theta, tc = np.arccos(c), math.radians(cone)
    a = tc * (1.0 - soft)
    if tc - a > 0:
        t = np.clip((theta - a) / (tc - a), 0.0, 1.0)
        ramp = 1.0 - t * t * (3.0 - 2.0 * t)
    else:
        ramp = np.where(theta <= tc + 1e-12, 1.0, 0.0)
    g = np.abs(c) ** focus if focus else np.ones_like(c)
    T = np.asarray(tint, float)
    F = T + (1.0 - T) * g[..., None] if focus else np.ones(c.shape + (3,))
    return F * ramp[..., None]


def _rot_x(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _surface(kind, m=240):
    """(points, outward normals, dA) on the light in its own frame, a midpoint grid."""
    u = (np.arange(m) + 0.5) / m
    if kind == "sphere":   # radius 0.3, uniform in z and phi
        Z, PH = np.meshgrid(2 * u - 1, 2 * math.pi * (np.arange(2 * m) + 0.5) / (2 * m), indexing="ij")
        R = np.sqrt(1 - Z * Z)
        n = np.stack([R * np.cos(PH), R * np.sin(PH), Z], -1).reshape(-1, 3)
        return 0.3 * n, n, np.full(n.shape[0], 4 * math.pi * 0.09 / n.shape[0])
    if kind == "cylinder":   # radius 0.2, length 1 along X, no caps
        X, PH = np.meshgrid(u - 0.5, 2 * math.pi * (np.arange(2 * m) + 0.5) / (2 * m), indexing="ij")
        n = np.stack([0 * X, np.cos(PH), np.sin(PH)], -1).reshape(-1, 3)
        p = n * 0.2
        p[:, 0] = X.ravel()
        return p, n, np.full(n.shape[0], 2 * math.pi * 0.2 * 1.0 / n.shape[0])
    U, V = np.meshgrid(u - 0.5, (u - 0.5) * 0.6, indexing="ij")     # rect 1 x 0.6, emits along -Z
    p = np.stack([U.ravel(), V.ravel(), 0 * U.ravel()], -1)
    return p, np.tile([0.0, 0.0, -1.0], (p.shape[0], 1)), np.full(p.shape[0], 0.6 / p.shape[0])


LIGHTS = {
    "sphere": 'def SphereLight "L" (prepend apiSchemas = ["ShapingAPI"]) { float inputs:radius = 0.3',
    "cylinder": 'def CylinderLight "L" (prepend apiSchemas = ["ShapingAPI"]) { float inputs:radius = 0.2\n'
                ' float inputs:length = 1',
    "rect": 'def RectLight "L" (prepend apiSchemas = ["ShapingAPI"]) { float inputs:width = 1\n'
            ' float inputs:height = 0.6',
}
CENTRE = np.array([0.0, 0.3, 1.2])


def _light(kind, cone, soft, focus, rot, tint=None):
    extra = f"\n color3f inputs:shaping:focusTint = ({tint[0]:g}, {tint[1]:g}, {tint[2]:g})" if tint is not None else ""
    return (LIGHTS[kind] + f'''
    float inputs:intensity = 2
    float inputs:shaping:cone:angle = {cone}
    float inputs:shaping:cone:softness = {soft}
    float inputs:shaping:focus = {focus}{extra}
    double3 xformOp:translate = ({CENTRE[0]:g}, {CENTRE[1]:g}, {CENTRE[2]:g})
    float xformOp:rotateX = {rot}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"] }}''')


def _brute_force(kind, cone, soft, focus, rot, tint=(0.0, 0.0, 0.0)):
    """(16, 16, 3) floor radiance kd/pi * sum L spot(-w) cos_l cos_p / d^2 dA over the light's surface
    (the convex light sees itself only where cos_l > 0), and (16, 16) the light's own radiance where a
    camera ray meets it (L * spot(+Z)), NaN elsewhere, with a mask of pixels clear of its outline."""
    x, y = _xy()
    P = np.stack([x, y, 0 * x], -1).reshape(-1, 3)
    R = _rot_x(rot)
    q, n, dA = _surface(kind)
    Q, NQ = q @ R.T + CENTRE, n @ R.T
    axis = R @ np.array([0.0, 0.0, -1.0])
    out = np.zeros((P.shape[0], 3))
    for i, p in enumerate(P):
        v = Q - p
        d = np.linalg.norm(v, axis=1)
        w = v / d[:, None]
        cl = np.maximum(-(w * NQ).sum(1), 0.0)
        cp = np.maximum(w[:, 2], 0.0)
        out[i] = KD / math.pi * 2.0 * ((cl * cp / d ** 2 * dA)[:, None] * _spot((-w) @ axis, cone, soft, focus, tint)).sum(0)
    seen_value = 2.0 * _spot(np.array([axis @ np.array([0.0, 0.0, 1.0])]), cone, soft, focus, tint)[0]
    return out.reshape(16, 16, 3), seen_value


def _seen_mask(kind, rot, margin=1e-6):
    """(pixel centres whose camera ray meets the light, pixel centres whose floor point it does not hide)
    for the orthographic view straight down (the reference samples the centres exactly); ``margin``
    keeps a render's pixel footprints (0.25 m wide) off the light's outline."""
    x, y = _xy()
    yy = np.abs(y - CENTRE[1])
    half_y = {"sphere": None, "cylinder": 0.2, "rect": 0.3 * abs(math.cos(math.radians(rot)))}[kind]
    if kind == "sphere":
        r = np.hypot(x, yy)
        return r < 0.3 - margin, r > 0.3 + margin
    ins = (np.abs(x) < 0.5 - margin) & (yy < half_y - margin)
    return ins, (np.abs(x) > 0.5 + margin) | (yy > half_y + margin)


@pytest.mark.parametrize("kind,cone,soft,focus,rot", [
    ("sphere", 150, 0.6, 1, 60),      # the camera sees it at theta = 120 degrees (c = -0.5), inside the cone
    ("cylinder", 120, 0.8, 2, 120),   # seen at theta = 60 degrees, on the ramp
    ("rect", 120, 0.9, 3, 110),       # the front in view at theta = 70 degrees; focus with a large softness
])
@pytest.mark.slow
def test_shaped_area_light_reference_matches_brute_force(tmp_path, kind, cone, soft, focus, rot):
    """The reference's floor and the light's surface in view agree with the brute-force sums of the shaped
    radiance over the light's surface (docs/model.md §2: about the light's -Z, not the surface normal)."""
    sc = read_stage(write(tmp_path, HEAD + _light(kind, cone, soft, focus, rot), up="Z"))
    ref, err = reference_image(sc, order=16, with_error=True)
    floor, seen_value = _brute_force(kind, cone, soft, focus, rot)
    inside, outside = _seen_mask(kind, rot)
    assert inside.sum() >= 1 and outside.sum() > 100
    assert float(seen_value.max()) > 0.01     # the view is lit but shaped: not L
    np.testing.assert_allclose(ref[inside], np.broadcast_to(seen_value, ref[inside].shape), rtol=1e-9)
    r, e = ref[outside], floor[outside]
    assert abs(r.mean() / e.mean() - 1.0) < 2e-3, (r.mean(), e.mean())
    assert np.abs(r - e).max() <= 2e-3 * e.max() + 1e-9


@pytest.mark.slow
def test_focus_tint_on_an_area_light_reference_and_render(tmp_path, variant):
    """focusTint per channel on a rect light with no cone (180): the reference against the brute-force
    sum, and the Monte Carlo render (phong_area) against the reference (image means within 2%)."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)
    tint = (0.6, 0.2, 0.0)
    sc = read_stage(write(tmp_path, HEAD + _light("rect", 180, 0.0, 6, 110, tint), up="Z"))
    ref = reference_image(sc, order=16)
    floor, seen_value = _brute_force("rect", 180, 0.0, 6, 110, tint)
    inside, outside = _seen_mask("rect", 110)
    np.testing.assert_allclose(ref[inside], np.broadcast_to(seen_value, ref[inside].shape), rtol=1e-9)
    for ch in range(3):
        assert abs(ref[outside][:, ch].mean() / floor[outside][:, ch].mean() - 1.0) < 2e-3
    assert ref[outside][:, 0].mean() > 1.5 * ref[outside][:, 2].mean()     # the tint shows
    img = render_scene(sc, BuildOptions(mode="physical", integrator="direct", spp=1024, seed=5, monte_carlo=True)).image
    _, clear = _seen_mask("rect", 110, margin=0.4)
    for ch in range(3):
        a, b = float(img[clear][:, ch].mean()), float(ref[clear][:, ch].mean())
        assert abs(a - b) <= 0.02 * b, (ch, a, b)


POINT = '''def SphereLight "L" (prepend apiSchemas = ["ShapingAPI"]) {{ float inputs:radius = 0
    float inputs:intensity = 0.4
    float inputs:shaping:cone:angle = {cone}
    float inputs:shaping:cone:softness = {soft}
    float inputs:shaping:focus = {focus}
    {tint}
    double3 xformOp:translate = (0.4, -0.2, 0.8)
    float xformOp:rotateX = {rot}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"] }}'''


@pytest.mark.parametrize("mode", ["classic", "physical"])
@pytest.mark.parametrize("cone,soft,focus,tint,rot", [
    (180, 0.0, 4, None, 0),                       # focus at 180: no cone, yet |c|^4 (not OpenGL's 1)
    (180, 0.0, 3, (0.5, 0.0, 0.25), 0),          # focusTint per channel
    (130, 0.4, 2, (0.0, 0.3, 1.0), 70),          # c < 0 lit inside a cone over 90 degrees: |c|^focus
    (180, 0.7, 1, None, 80),                      # cone 180 with softness: the ramp from 54 to 180 degrees
])
def test_point_spot_factor_closed_form(tmp_path, variant, mode, cone, soft, focus, tint, rot):
    """A point spot (treatAsPoint / radius 0) over the floor: render and reference divided by the same
    scene without ShapingAPI are the closed-form factor, per channel, at every lit pixel centre."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)
    head = HEAD.replace('token phong:mode = "physical"', f'token phong:mode = "{mode}"')
    t = f"color3f inputs:shaping:focusTint = {tint}" if tint is not None else ""
    shaped = read_stage(write(tmp_path, head + POINT.format(cone=cone, soft=soft, focus=focus, tint=t, rot=rot),
                              up="Z", name="a.usda"))
    assert shaped.lights[0].kind == "spot"
    plain = replace(shaped, lights=(replace(shaped.lights[0], kind="point", cutoff_angle=180.0, spot_exponent=0.0,
                                            softness=0.0, focus_tint=None),))
    x, y = _xy()
    P = np.stack([x, y, 0 * x], -1)
    axis = _rot_x(rot) @ np.array([0.0, 0.0, -1.0])
    w = P - np.array([0.4, -0.2, 0.8])
    c = (w / np.linalg.norm(w, axis=-1, keepdims=True)) @ axis
    expect = _spot(c, cone, soft, focus, tint or (0.0, 0.0, 0.0))
    opts = BuildOptions(mode=mode, spp=1)
    for a, b in ((reference_image(shaped), reference_image(plain)),
                 (render_scene(shaped, opts).image, render_scene(plain, opts).image)):
        a, b = np.asarray(a, float), np.asarray(b, float)
        lit = b > 1e-4
        assert lit.mean() > 0.3 and b.max() < 0.99    # not clamped
        np.testing.assert_allclose(a[lit] / b[lit], expect[lit], rtol=2e-4, atol=1e-6)
    if rot:
        assert (c[lit[..., 0]] < -0.05).any()     # the scene does light points behind the light's plane


def _scene_file(tmp_path, kind, cone, soft, focus):
    light = _light(kind, cone, soft, focus, 40)
    src = f'''#usda 1.0
(
    upAxis = "Z"
    metersPerUnit = 1
)
def Camera "Cam" {{ float focalLength = 30
    float horizontalAperture = 36
    float verticalAperture = 36
    double3 xformOp:translate = (0, -4.5, 2.4)
    float3 xformOp:rotateXYZ = (65, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"] }}
def Mesh "Floor" {{ int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)]
    color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] }}
{light}
def RenderSettings "Settings" {{ token phong:mode = "physical"
    int2 resolution = (48, 48) }}
'''
    from helpers.usd_text import compact
    p = tmp_path / f"{kind}.usda"
    p.write_text(compact(src))
    return str(p)


@pytest.mark.parametrize("kind,cone,soft,focus", [("sphere", 45, 0.5, 0), ("cylinder", 60, 0.0, 3)])
@pytest.mark.slow
def test_shaped_sphere_and_cylinder_lights_validate(tmp_path, variant, kind, cone, soft, focus):
    """Physical Monte Carlo validation of a shaped sized sphere and cylinder light (both in view): PASS."""
    r = validate_scene(_scene_file(tmp_path, kind, cone, soft, focus), ValidateOptions(mode="physical"))
    st = r.metrics["statistical"]
    assert r.status == "PASS", (st["reasons"], r.notes)
    assert all(abs(b) < 0.01 for b in st["bias_rel"])


def test_a_render_with_another_focus_fails(tmp_path, variant, monkeypatch):
    """The compiled Mitsuba scene alone gets focus 3 instead of 0 (the reference keeps the model's):
    the statistical check must say FAIL."""
    build = montecarlo.build_scene

    def refocused(scene, opts):
        built = build(scene, opts)
        for v in built.plugins.values():
            em = v.get("emitter") if isinstance(v, dict) else None
            if em is not None and em.get("type") == "phong_area":
                em["exponent"] = 3.0
        return built

    monkeypatch.setattr(montecarlo, "build_scene", refocused)
    r = validate_scene(_scene_file(tmp_path, "sphere", 45, 0.5, 0), ValidateOptions(mode="physical"))
    assert r.status == "FAIL" and r.metrics["statistical"]["status"] == "fail"


@pytest.mark.slow
def test_animated_focus_without_a_cone_changes_the_frames(tmp_path, variant):
    """A RectLight whose focus goes 0 -> 5 with no cone (180): frame 10 is darker off the axis than frame 1,
    in the reference (against the brute-force sums of both focus values) and in the Monte Carlo render
    (phong_area with exponent 5 at frame 10; image means within 2% of the reference)."""
    from scenecompiler.load import load_scene
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)
    light = _light("rect", 180, 0.0, 0, 110).replace("float inputs:shaping:focus = 0",
                                                     "float inputs:shaping:focus.timeSamples = { 1: 0, 10: 5 }")
    path = write(tmp_path, HEAD + light, up="Z")
    _, outside = _seen_mask("rect", 110)
    _, clear = _seen_mask("rect", 110, margin=0.4)
    means = {}
    for frame, focus in ((1.0, 0), (10.0, 5)):
        sc = load_scene(path, time=frame)
        assert sc.lights[0].spot_exponent == focus
        ref = reference_image(sc, order=16)
        floor, _ = _brute_force("rect", 180, 0.0, focus, 110)
        assert abs(ref[outside].mean() / floor[outside].mean() - 1.0) < 2e-3
        img = render_scene(sc, BuildOptions(mode="physical", integrator="direct", spp=256, seed=2, monte_carlo=True)).image
        assert abs(float(img[clear].mean()) / float(ref[clear].mean()) - 1.0) < 0.02
        means[frame] = float(ref[outside].mean())
    assert means[10.0] < 0.8 * means[1.0]
