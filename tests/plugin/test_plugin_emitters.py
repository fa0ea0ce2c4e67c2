"""phong_point / phong_spot / phong_directional as physical Mitsuba emitters.

Expectations are Mitsuba's own C++ ``point``, ``spot`` and ``directional``
emitters rendered with the same seed (``direct``, ``path`` and, for
``sample_ray``, ``ptracer``), or float64 closed forms at hit points given by
Mitsuba's built-in ``aov`` integrator.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

import phong_plugin  # noqa: E402
from phong_plugin import emitters as E  # noqa: E402

VARIANTS = ["scalar_rgb", "llvm_ad_rgb"]


def use(variant: str) -> None:
    if variant not in mi.variants():
        pytest.skip(f"variant {variant} not available")
    mi.set_variant(variant)
    phong_plugin.register()


def T():
    return mi.ScalarTransform4f()


def scene_dict(light: dict, res: int, spp: int = 4, sampler: str = "independent") -> dict:
    return {
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 45, "to_world": T().look_at([0, 1, 4], [0, 0.3, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": sampler, "sample_count": spp}},
        "ball": {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5,
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.4, 0.2]}}},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(3),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.6, 0.2]}}},
        "light": light,
    }


def render(scene, integrator: str, seed: int = 3, **kw) -> np.ndarray:
    sc = mi.load_dict(scene) if isinstance(scene, dict) else scene
    return np.array(mi.render(sc, integrator=mi.load_dict({"type": integrator, **kw}), seed=seed), dtype=np.float64)


SPOT_TW = lambda: T().look_at([0.3, 3.0, 0.6], [0, 0, 0], [0, 0, 1])  # noqa: E731

PAIRS = {
    "point": (lambda: {"type": "point", "position": [1, 2, 1], "intensity": {"type": "rgb", "value": [3, 2, 1]}},
              lambda: {"type": "phong_point", "position": [1, 2, 1], "intensity": [3, 2, 1],
                       "attenuation": "gl", "ambient": 0.5}),  # classic-only parameters do not change physics
    # Mitsuba's spot with beam_width = cutoff_angle is a hard cone: our spot with exponent 0, softness 0.
    "spot": (lambda: {"type": "spot", "to_world": SPOT_TW(), "cutoff_angle": 25, "beam_width": 25,
                      "intensity": {"type": "rgb", "value": [5, 4, 3]}},
             lambda: {"type": "phong_spot", "to_world": SPOT_TW(), "cutoff_angle": 25, "intensity": [5, 4, 3]}),
    "directional": (lambda: {"type": "directional", "direction": [-1, -2, -1],
                             "irradiance": {"type": "rgb", "value": [1, 2, 0.5]}},
                    lambda: {"type": "phong_directional", "direction": [-1, -2, -1], "irradiance": [1, 2, 0.5]}),
}


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("kind", list(PAIRS))
@pytest.mark.parametrize("integrator", ["direct", "path"])
def test_equals_mitsuba_builtin(variant, kind, integrator):
    use(variant)
    res = 4 if variant.startswith("scalar") else 16
    builtin, ours = PAIRS[kind]
    a = render(scene_dict(builtin(), res), integrator)
    b = render(scene_dict(ours(), res), integrator)
    assert a.max() > 0.05
    assert np.abs(a - b).max() <= 1e-5 * max(1.0, a.max())


@pytest.mark.parametrize("kind", list(PAIRS))
def test_sample_ray_equals_builtin_under_ptracer(kind):
    # The light tracer starts every path with Emitter.sample_ray.
    use("llvm_ad_rgb")
    builtin, ours = PAIRS[kind]
    sa = mi.load_dict(scene_dict(builtin(), 16, spp=16))
    sb = mi.load_dict(scene_dict(ours(), 16, spp=16))
    E.attach_scene(sb)  # the trampoline does not forward set_scene
    a = render(sa, "ptracer", seed=1)
    b = render(sb, "ptracer", seed=1)
    assert a.mean() > 1e-3
    assert np.abs(a - b).max() <= 1e-4 * max(1.0, a.max())


def test_light_tracing_without_the_scene_bounds_warns_and_attach_scene_fixes_it():
    """Mitsuba hands the scene's bounds only to its C++ emitters: a directional light under ptracer
    before phong_plugin.attach_scene starts its light paths on a 1e5 m disc and the image is black.
    It now says so (a RuntimeWarning naming attach_scene), and the package-level attach_scene
    (directional and distant emitters) gives the built-in directional's image."""
    use("llvm_ad_rgb")
    builtin, ours = PAIRS["directional"]
    sa = mi.load_dict(scene_dict(builtin(), 16, spp=16))
    sb = mi.load_dict(scene_dict(ours(), 16, spp=16))
    a = render(sa, "ptracer", seed=1)
    with pytest.warns(RuntimeWarning, match="attach_scene"):
        dark = render(sb, "ptracer", seed=1)
    assert dark.mean() < 1e-3 * a.mean()
    phong_plugin.attach_scene(sb)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)   # attached: no warning
        b = render(sb, "ptracer", seed=1)
    assert np.abs(a - b).max() <= 1e-4 * max(1.0, a.max())


@pytest.mark.parametrize("plugin,name", [("phong_area", "two_sided"), ("phong_direct", "emission"),
                                         ("phong_direct", "terms"), ("phong_local", "shadows")])
def test_boolean_options_take_booleans_or_true_false_strings(plugin, name):
    """bool("false") is True: a string option read that way once turned two_sided = "false" on."""
    use("llvm_ad_rgb")
    kind = "emitter" if plugin == "phong_area" else "integrator"
    attr = name
    for text, value in (("false", False), ("True", True)):
        d = {"type": plugin, name: text}
        obj = mi.load_dict(d) if kind == "integrator" else None
        if obj is None:   # an area emitter needs its shape
            sh = mi.load_dict({"type": "rectangle", "emitter": d})
            obj = sh.emitter()
        assert bool(getattr(obj, attr)) is value
    for bad in ("maybe", 1):
        d = {"type": plugin, name: bad}
        with pytest.raises(Exception) as info:
            mi.load_dict(d if kind == "integrator" else {"type": "rectangle", "emitter": d})
        assert plugin in str(info.value) and name in str(info.value)


def test_phong_area_refuses_a_nan_or_infinite_exponent():
    use("llvm_ad_rgb")
    for bad in (float("nan"), float("inf")):
        with pytest.raises(Exception) as info:
            mi.load_dict({"type": "rectangle", "emitter": {"type": "phong_area", "exponent": bad}})
        assert "phong_area" in str(info.value) and "exponent" in str(info.value)


def aov_hits(scene: dict):
    """Positions and normals at pixel centres from Mitsuba's built-in aov integrator."""
    img = render(scene, "aov", aovs="p:position,n:sh_normal")
    return img[..., 0:3].reshape(-1, 3), img[..., 3:6].reshape(-1, 3)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("theta,alpha,soft", [(35, 0, 0.0), (35, 4, 0.0), (50, 1.5, 0.5), (180, 3, 0.0),
                                              (130, 2, 0.6), (180, 1, 0.5)])
def test_spot_profile_closed_form(variant, theta, alpha, soft):
    # direct + diffuse floor at 1 spp pixel centres: L_o = kd/pi * C * spot(-L.A) * (N.L) / d^2, exactly,
    # spot = |c|^alpha (1 - smoothstep(acos c; theta (1 - s), theta)) (docs/model.md §2: the focus
    # applies behind a cone over 90 degrees and at 180, where the ramp still dims the back).
    use(variant)
    res = 6 if variant.startswith("scalar") else 24
    pos, axis = np.array([0.2, 1.2, 0.1]), np.array([0.3, -1.0, 0.1])
    light = {"type": "phong_spot", "position": list(pos), "direction": list(axis), "cutoff_angle": theta,
             "exponent": alpha, "softness": soft, "intensity": [2.0, 1.5, 1.0]}
    scene = scene_dict(light, res, spp=1, sampler="stratified")
    scene["sensor"]["sampler"]["jitter"] = False
    del scene["ball"]
    img = render(scene, "direct").reshape(-1, 3)
    P, N = aov_hits(scene)
    hit = np.linalg.norm(N, axis=1) > 0
    assert hit.mean() >= 0.4 and np.allclose(P[hit, 1], 0, atol=1e-5)
    v = pos - P[hit]
    d = np.linalg.norm(v, axis=1)
    L = v / d[:, None]
    c = np.sum(-L * axis / np.linalg.norm(axis), 1)
    th = math.radians(theta)
    f = np.abs(c) ** alpha
    if soft > 0:
        a = th * (1 - soft)
        t = np.clip((np.arccos(np.clip(c, -1, 1)) - a) / (th - a), 0, 1)
        f = f * (1 - t * t * (3 - 2 * t))
    spot = f if theta >= 180 else np.where(c >= math.cos(th), f, 0.0)
    cos_s = np.maximum(L[:, 1], 0)
    exp = np.array([0.3, 0.6, 0.2]) / np.pi * np.array([2.0, 1.5, 1.0]) * (spot * cos_s / d ** 2)[:, None]
    robust = np.abs(c - math.cos(math.radians(min(theta, 179.9)))) > 1e-4
    if theta < 90:
        assert (spot[robust] == 0).any() and (spot[robust] > 0).any()
    err = np.abs(img[hit] - exp)[robust]
    assert err.max() <= 2e-6 * max(1.0, exp.max())


@pytest.mark.parametrize("variant", VARIANTS)
def test_directional_closed_form_and_shadow(variant):
    # Irradiance C on a surface facing the light: floor radiance kd/pi * C * cos, 0 in the ball's shadow.
    use(variant)
    res = 6 if variant.startswith("scalar") else 24
    dvec = np.array([0.5, -1.0, -0.3])
    scene = scene_dict({"type": "phong_directional", "direction": list(dvec), "irradiance": [1.0, 0.5, 0.25]},
                       res, spp=1, sampler="stratified")
    scene["sensor"]["sampler"]["jitter"] = False
    img = render(scene, "direct").reshape(-1, 3)
    P, N = aov_hits(scene)
    floor = (np.linalg.norm(N, axis=1) > 0) & (np.abs(P[:, 1]) < 1e-5)
    Ld = -dvec / np.linalg.norm(dvec)
    # analytic shadow test of the ball (centre (0, .5, 0), r .5) along L
    oc = P - [0, 0.5, 0]
    b = oc @ Ld
    disc = b * b - (np.sum(oc * oc, 1) - 0.25)
    shadow = (disc > 0) & (-b - np.sqrt(np.maximum(disc, 0)) > 0)
    robust = floor & (np.abs(disc) > 1e-3)
    exp = np.array([0.3, 0.6, 0.2]) / np.pi * np.array([1.0, 0.5, 0.25]) * Ld[1]
    exp = np.where(shadow[:, None], 0.0, exp)
    assert (robust & shadow).any() and (robust & ~shadow).any()
    assert np.abs(img[robust] - exp[robust]).max() <= 2e-6


@pytest.mark.parametrize("variant", VARIANTS)
def test_classic_attributes_and_flags(variant):
    use(variant)
    p = mi.load_dict({"type": "phong_point", "position": [1, 2, 3], "intensity": [0.5, 0.6, 0.7],
                      "attenuation": "smooth", "radius": 2.5})
    assert p.kind == "point" and p.position == (1.0, 2.0, 3.0)
    assert p.intensity == (0.5, 0.6, 0.7) and p.diffuse == p.intensity and p.specular == p.intensity
    assert p.ambient == (0.0, 0.0, 0.0) and p.attenuation == "smooth" and p.radius == 2.5
    assert p.gl_attenuation == (1.0, 0.0, 0.0)
    assert mi.has_flag(p.m_flags, mi.EmitterFlags.DeltaPosition)
    bb = p.bbox()
    assert np.allclose([bb.min[i] for i in range(3)], [1, 2, 3]) and np.allclose([bb.max[i] for i in range(3)], [1, 2, 3])

    s = mi.load_dict({"type": "phong_spot", "to_world": T().look_at([0, 1, 0], [0, 0, 0], [0, 0, 1]),
                      "cutoff_angle": 60, "exponent": 2, "softness": 1.5, "diffuse": 0.25, "specular": [0, 0.5, 1]})
    assert s.kind == "spot" and np.allclose(s.position, (0, 1, 0)) and np.allclose(s.direction, (0, -1, 0))
    assert s.cos_cutoff == 0.5 and s.exponent == 2.0 and s.softness == 1.0  # softness clamped to [0, 1]
    assert s.diffuse == (0.25, 0.25, 0.25) and s.specular == (0.0, 0.5, 1.0) and s.intensity == (1.0, 1.0, 1.0)

    d = mi.load_dict({"type": "phong_directional", "direction": [0, 0, -2], "intensity": 3.0, "ambient": 0.1})
    assert d.kind == "directional" and d.direction == (0.0, 0.0, -1.0) and d.intensity == (3.0, 3.0, 3.0)
    assert d.ambient == (0.1, 0.1, 0.1) and d.position is None
    assert mi.has_flag(d.m_flags, mi.EmitterFlags.DeltaDirection) and mi.has_flag(d.m_flags, mi.EmitterFlags.Infinite)
    assert not d.bbox().valid()


def test_direct_calls_of_every_method():
    # The methods Mitsuba's samplers and integrators may call, checked against their definitions.
    use("llvm_ad_rgb")
    p = mi.load_dict({"type": "phong_spot", "position": [0, 0, 2], "direction": [0, 0, -1], "cutoff_angle": 45,
                      "exponent": 2, "intensity": [4, 4, 4]})
    it = dr.zeros(mi.Interaction3f, 2)
    it.p = mi.Point3f([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    ds, w = p.sample_direction(it, mi.Point2f(0.5, 0.5), True)
    d_np = np.array([2.0, math.sqrt(5.0)])
    c = np.array([1.0, 2.0 / math.sqrt(5.0)])  # -L.A: both inside the 45 degree cone (cos 45 = .707)
    exp = 4 * c ** 2 / d_np ** 2
    assert np.allclose(np.array(w)[0], exp, rtol=1e-6)
    assert np.allclose(np.array(ds.dist), d_np, rtol=1e-6) and np.all(np.array(ds.pdf) == 1) and np.all(np.array(ds.delta))
    assert np.allclose(np.array(p.eval_direction(it, ds, True))[0], exp, rtol=1e-6)
    assert np.all(np.array(p.pdf_direction(it, ds, True)) == 0)
    assert np.all(np.array(p.eval(dr.zeros(mi.SurfaceInteraction3f, 2), True)) == 0)
    ps, wp = p.sample_position(mi.Float(0.0), mi.Point2f(0.3, 0.3), True)
    assert np.allclose(np.array(ps.p)[:, 0], [0, 0, 2]) and bool(ps.delta[0]) and float(wp[0]) == 1.0
    assert float(p.pdf_position(ps, True)[0]) == 1.0
    wav, ww = p.sample_wavelengths(dr.zeros(mi.SurfaceInteraction3f), mi.Float(0.5), True)
    assert np.allclose(np.array(ww)[:, 0], 4.0)
    assert np.allclose(np.array(p.pdf_wavelengths(mi.Spectrum(0.5), True)), 1.0)
    # sample_ray: every ray leaves inside the cone; E[weight] = the power C * int spot dw.
    n = 1 << 16
    k = dr.arange(mi.Float, n)
    s = mi.Point2f((k + 0.5) / n, (k * 0.61803398875) - dr.floor(k * 0.61803398875))
    ray, wr = p.sample_ray(mi.Float(0.0), mi.Float(0.5), s, mi.Point2f(0.5), True)
    dz = np.array(ray.d.z)
    assert np.all(-dz >= math.cos(math.radians(45)) - 1e-6) and np.allclose(np.array(ray.o)[:, :3].T, [0, 0, 2])
    power = 4 * 2 * math.pi * (1 - math.cos(math.radians(45)) ** 3) / 3   # int_cone cos^2 dw
    assert abs(np.array(wr)[0].mean() - power) < 1e-3 * power
    assert "PhongSpotEmitter" in p.to_string()
    params = mi.traverse(p)
    params["intensity"] = mi.Color3f(1.0, 2.0, 3.0)
    params.update()
    assert p.intensity == (1.0, 2.0, 3.0) and p.diffuse == p.intensity  # Cd follows C by default
    ds, w = p.sample_direction(it, mi.Point2f(0.5, 0.5), True)
    assert np.allclose(np.array(w)[:, 0], np.array([1.0, 2.0, 3.0]) * exp[0] / 4.0, rtol=1e-6)  # exp had C = 4


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("bad,msg", [
    ({"type": "phong_point", "attenuation": "cubic"}, "unknown attenuation"),
    ({"type": "phong_point", "radius": 0.0}, "'radius' must be > 0"),
    ({"type": "phong_spot", "cutoff_angle": 200.0}, "'cutoff_angle' must be in (0, 180]"),
    ({"type": "phong_spot", "exponent": -1.0}, "'exponent' must be"),
    ({"type": "phong_point", "position": [0, 0, 0], "to_world": None}, "either 'to_world' or 'position'"),
    ({"type": "phong_directional", "direction": [0, 0, 0]}, "non-zero"),
    ({"type": "phong_directional", "attenuation": "linear"}, "no attenuation"),
    ({"type": "phong_point", "intensity": "red"}, "'intensity' must be"),
])
@pytest.mark.slow
def test_bad_parameters_give_one_line_errors(variant, bad, msg):
    use(variant)
    bad = dict(bad)
    if "to_world" in bad:
        bad["to_world"] = T().translate([1, 0, 0])
    with pytest.raises(Exception) as info:
        mi.load_dict(bad)
    assert msg in str(info.value)


def test_an_empty_scene_gives_the_builtins_bounding_sphere():
    """A scene without shapes has an invalid box: Mitsuba's directional then starts its light paths on
    a sphere of radius RayEpsilon (2^-24 * 1500) about the origin. phong_directional and phong_distant do
    the same once attached (phong_distant kept its 1e5 m stand-in: a weight 1e25 times too large)."""
    use("llvm_ad_rgb")
    rng = np.random.default_rng(3)
    u = [mi.Point2f(*rng.random((2, 64))) for _ in range(2)]

    def rays(light: dict):
        scene = mi.load_dict({"type": "scene", "light": light})
        phong_plugin.attach_scene(scene)
        ray, w = scene.emitters()[0].sample_ray(0.0, 0.5, u[0], u[1])
        return np.array(ray.o), np.array(w)

    builtin, ours = PAIRS["directional"]
    (oa, wa), (ob, wb) = rays(builtin()), rays(ours())
    assert np.allclose(ob, oa, rtol=0.0, atol=1e-9) and np.allclose(wb, wa, rtol=1e-6, atol=0.0)
    eps = 2.0 ** -24 * 1500.0
    assert np.all(np.linalg.norm(oa, axis=0) <= 2.0 * eps)
    half = math.radians(10.0)
    o, w = rays({"type": "phong_distant", "direction": [0.0, 0.0, -1.0], "radiance": 1.0, "half_angle": 10.0})
    expect = 2.0 * math.pi * (1.0 - math.cos(half)) * math.pi * eps * eps     # L * Omega * pi r^2, L = 1
    assert np.allclose(w, expect, rtol=1e-5) and np.all(np.linalg.norm(o, axis=0) <= 2.0 * eps)
