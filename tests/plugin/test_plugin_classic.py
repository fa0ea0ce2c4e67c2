"""phong_local against independent float64 closed forms of docs/model.md §2.

Every expected value here is computed with numpy from docs/model.md (``np_model``
below), never with phong_plugin code.  Hit points come from orthographic
cameras (so the hit positions and normals are known analytically and are
checked against the AOVs before use) or, for the perspective image test, from
the AOVs after checking that they lie on the analytic surfaces.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

import phong_plugin  # noqa: E402
from helpers.classic_oracle import use, light_params, bsdf_dict, normalize, np_model, ortho_sensor, plane  # noqa: E402,F401

VARIANTS = ["scalar_rgb", "llvm_ad_rgb"]
TOL = 1e-5


# ---------------------------------------------------------------------------
# The independent float64 model (docs/model.md §1-2), written from the text
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Rendering helpers
# ---------------------------------------------------------------------------


def render(scene: dict, **integ):
    integ = {"type": "phong_local", "aovs": True, **integ}
    sc = mi.load_dict({"type": "scene", "integrator": integ, **scene})
    img = np.array(mi.render(sc), dtype=np.float64)
    h, w, c = img.shape
    assert c == 9, img.shape
    return img[..., :3].reshape(-1, 3), img[..., 3:6].reshape(-1, 3), img[..., 6:9].reshape(-1, 3)


def plane_case(variant, mat, lights, res=None, half=1.5, cam_z=2.0, **integ):
    """Render the plane z = 0 seen by an orthographic camera; check the AOVs analytically."""
    use(variant)
    res = res or (6 if variant.startswith("scalar") else 12)
    scene = {"sensor": ortho_sensor(res, half, cam_z), "plane": plane(mat)}
    for i, l in enumerate(lights):
        scene[f"light{i}"] = dict(l)
    rgb, P, N = render(scene, **integ)
    # Hits lie on the plane, on the pixel-centre grid, with normal +Z.
    centres = -half + (np.arange(res) + 0.5) * (2 * half / res)
    assert np.allclose(np.sort(np.unique(np.round(P[:, 0], 5))), np.round(centres, 5), atol=1e-5)
    assert np.allclose(P[:, 2], 0.0, atol=1e-6)
    assert np.allclose(N, [0, 0, 1], atol=1e-6)
    # Use the exact float64 pixel centres (snap the AOV x, y to the grid).
    snap = lambda x: centres[np.argmin(np.abs(x[:, None] - centres[None, :]), axis=1)]  # noqa: E731
    Pa = np.stack([snap(P[:, 0]), snap(P[:, 1]), np.zeros(len(P))], -1)
    assert np.allclose(Pa, P, atol=1e-5)
    Na = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    return rgb, Pa, Na, np.array([0.0, 0.0, cam_z])


def check(rgb, expected, mask=None, tol=TOL):
    err = np.abs(rgb - expected)
    if mask is not None:
        err = err[mask]
    assert err.max() <= tol, f"max error {err.max():.3g} > {tol}"


# ---------------------------------------------------------------------------
# Each term alone and together
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("variant", VARIANTS)
def test_emission_and_scene_ambient(variant):
    mat = {"kd": [0.2, 0.4, 0.6], "ka": [0.5, 0.25, 1.0], "e": [0.1, 0.05, 0.0]}
    A = [0.3, 0.2, 0.1]
    rgb, P, N, eye = plane_case(variant, mat, [], ambient={"type": "rgb", "value": A})
    exp = np.array([0.1 + 0.5 * 0.3, 0.05 + 0.25 * 0.2, 0.0 + 1.0 * 0.1])
    check(rgb, np.tile(exp, (len(P), 1)))
    check(rgb, np_model(P, N, mat, [], A=A, eye=eye))


@pytest.mark.parametrize("variant", VARIANTS)
def test_light_ambient_only(variant):
    # Ca_i is added with ka even where the light is below the horizon (behind the plane).
    mat = {"kd": [0.2, 0.4, 0.6], "ka": [0.5, 0.5, 0.5]}
    lights = [{"type": "phong_point", "position": [0.3, 0.1, -1.0], "ambient": [0.2, 0.4, 0.8]}]
    rgb, P, N, eye = plane_case(variant, mat, lights)
    check(rgb, np.tile([0.1, 0.2, 0.4], (len(P), 1)))


@pytest.mark.parametrize("variant", VARIANTS)
def test_diffuse_only(variant):
    mat = {"kd": [0.8, 0.5, 0.3]}
    lights = [{"type": "phong_point", "position": [0.4, -0.3, 1.2], "intensity": [0.9, 0.7, 1.0]}]
    rgb, P, N, eye = plane_case(variant, mat, lights)
    L = lights[0]["position"] - P
    expected = np.array(mat["kd"]) * np.array(lights[0]["intensity"]) * (L[:, 2] / np.linalg.norm(L, axis=1))[:, None]
    check(rgb, expected)
    check(rgb, np_model(P, N, mat, lights, eye=eye))


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("lobe", ["phong", "blinn"])
def test_specular_only(variant, lobe):
    mat = {"kd": 0.0, "ks": [0.9, 0.6, 0.3], "n": 7.5, "lobe": lobe}
    lights = [{"type": "phong_point", "position": [0.5, 0.2, 1.5]}]
    rgb, P, N, eye = plane_case(variant, mat, lights)
    # Closed form on the plane (N = +Z) written out directly.
    L = normalize(lights[0]["position"] - P)
    E = normalize(eye - P)
    if lobe == "phong":
        R = L * [-1, -1, 1]
        x = np.maximum(0, np.sum(R * E, 1))
    else:
        x = np.maximum(0, normalize(L + E)[:, 2])
    expected = np.array(mat["ks"]) * (x ** 7.5)[:, None]
    assert expected.max() > 0.3  # the highlight is in view
    check(rgb, expected)
    check(rgb, np_model(P, N, mat, lights, eye=eye))


@pytest.mark.parametrize("variant", VARIANTS)
def test_all_terms_several_lights(variant):
    mat = {"kd": [0.5, 0.3, 0.2], "ka": [0.2, 0.3, 0.4], "ks": [0.3, 0.3, 0.3], "n": 12, "e": [0.02, 0.0, 0.01]}
    lights = [
        {"type": "phong_point", "position": [0.5, 0.5, 1.0], "intensity": [0.4, 0.3, 0.2], "ambient": [0.1, 0.0, 0.1],
         "attenuation": "gl", "gl_attenuation": [1.0, 0.2, 0.1]},
        {"type": "phong_spot", "position": [-0.5, 0.0, 1.5], "direction": [0.2, 0.0, -1.0], "cutoff_angle": 35,
         "exponent": 3, "intensity": [0.3, 0.5, 0.2], "diffuse": [0.2, 0.2, 0.6], "specular": [0.5, 0.1, 0.1]},
        {"type": "phong_directional", "direction": [1.0, -1.0, -2.0], "irradiance": [0.2, 0.2, 0.25],
         "ambient": [0.05, 0.05, 0.05]},
    ]
    A = [0.1, 0.1, 0.1]
    rgb, P, N, eye = plane_case(variant, mat, lights, ambient={"type": "rgb", "value": A})
    exp = np_model(P, N, mat, lights, A=A, eye=eye)
    c = np.sum(-normalize(np.array(lights[1]["position"]) - P) * light_params(lights[1])["dir"], -1)
    robust = np.abs(c - math.cos(math.radians(35))) > 1e-4
    check(rgb, exp, robust)
    # Each light matters: dropping any one changes the expected image.
    for i in range(3):
        assert np.abs(np_model(P, N, mat, lights[:i] + lights[i + 1:], A=A, eye=eye) - exp).max() > 1e-2


# ---------------------------------------------------------------------------
# Attenuation (every mode, d < r, d = r, d > r, d = 0)
# ---------------------------------------------------------------------------

MODES = ["none", "linear", "quadratic", "smooth", "gaussian", "gl", "inverse_square"]


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.slow
def test_attenuation_modes_grid(variant, mode):
    # Light 0.4 above the plane, r = 1: the grid spans d from 0.4 to > 2 (d < r and d > r).
    mat = {"kd": [0.9, 0.6, 0.3], "ka": [0.5, 0.5, 0.5]}
    l = {"type": "phong_point", "position": [0.1, -0.2, 0.4], "intensity": [0.5, 0.6, 0.7],
         "ambient": [0.1, 0.2, 0.3], "attenuation": mode, "radius": 1.0, "gl_attenuation": [0.5, 0.3, 0.2]}
    rgb, P, N, eye = plane_case(variant, mat, [l], clamp=False)
    d = np.linalg.norm(np.array(l["position"]) - P, axis=1)
    assert d.min() < 1.0 < d.max()
    exp = np_model(P, N, mat, [l], eye=eye, clamp=False)
    check(rgb, exp, tol=TOL * max(1.0, exp.max()))  # inverse_square exceeds 1 (float32 relative error)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("mode,at_r,at_0", [
    # expected att(d = r) and att(d = 0) for r = 0.5, gl = (2, 1, 4); inverse_square at d = 0 uses
    # d_eff = 1e-12 (docs/model.md §7), and gl (0, 1, 0) at d = 0 (zero denominator) d_eff too
    ("none", 1.0, 1.0), ("linear", 0.0, 1.0), ("quadratic", 0.0, 1.0), ("smooth", 0.0, 1.0),
    ("gaussian", math.exp(-1.0), 1.0), ("gl", 1.0 / (2 + 0.5 + 1.0), 0.5), ("inverse_square", 4.0, 1e24),
    ("gl_kc0", 2.0, 1e12),
])
@pytest.mark.slow
def test_attenuation_at_r_and_at_zero(variant, mode, at_r, at_0):
    use(variant)
    mat = {"kd": [0.8, 0.8, 0.8], "ka": [0.5, 0.5, 0.5]}
    gl = [0.0, 1.0, 0.0] if mode == "gl_kc0" else [2.0, 1.0, 4.0]
    base = {"type": "phong_point", "intensity": [0.2, 0.2, 0.2], "ambient": [0.1, 0.2, 0.3],
            "attenuation": mode.replace("_kc0", ""), "radius": 0.5, "gl_attenuation": gl}
    # 1x1 orthographic image: the only hit is the origin (checked by the AOV).
    for pos, att in (([0.0, 0.0, 0.5], at_r), ([0.0, 0.0, 0.0], at_0)):
        rgb, P, N = render({"sensor": ortho_sensor(1), "plane": plane(mat),
                            "l": dict(base, position=pos)}, clamp=False)
        assert np.all(P == 0.0)
        # d = r: L = N; d = 0: L := N (the addendum's rule): diffuse + light ambient either way
        exp = att * (0.5 * np.array([0.1, 0.2, 0.3]) + 0.8 * 0.2)
        check(rgb, exp[None, :], tol=2e-6 * max(1.0, att))
        if pos[2] == 0:  # clamped: the same value clipped to [0, 1], never NaN
            rgb_c, _, _ = render({"sensor": ortho_sensor(1), "plane": plane(mat), "l": dict(base, position=pos)})
            check(rgb_c, np.clip(exp, 0.0, 1.0)[None, :])


# ---------------------------------------------------------------------------
# Spot lights: inside, outside, at the cutoff, exponent, softness
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("theta,alpha,soft", [(30, 0, 0.0), (40, 5, 0.0), (50, 2.5, 0.4), (80, 1, 1.0), (180, 4, 0.0)])
def test_spot_cone(variant, theta, alpha, soft):
    mat = {"kd": [0.7, 0.5, 0.9], "ka": [0.5, 0.5, 0.5]}
    h = min(1.0, 0.8 / math.tan(math.radians(min(theta, 89.0))))  # the cone edge crosses the view
    l = {"type": "phong_spot", "position": [0.2, 0.1, h], "direction": [-0.1, 0.0, -1.0], "cutoff_angle": theta,
         "exponent": alpha, "softness": soft, "ambient": [0.1, 0.1, 0.1]}
    rgb, P, N, eye = plane_case(variant, mat, [l])
    exp = np_model(P, N, mat, [l], eye=eye)
    c = np.sum(-normalize(np.array(l["position"]) - P) * light_params(l)["dir"], -1)
    robust = np.abs(c - math.cos(math.radians(theta))) > 1e-4
    check(rgb, exp, robust)
    if theta < 180:
        assert (c < math.cos(math.radians(theta)) - 1e-4).any() and (c > math.cos(math.radians(theta))).any()
        outside = c < math.cos(math.radians(theta))
        check(rgb[outside], np.zeros((outside.sum(), 3)))   # outside: nothing, not even Ca
    else:
        # theta = 180: no cone, but the focus applies (UsdLux; OpenGL's cutoff 180 would ignore it)
        assert np.abs(rgb - np_model(P, N, mat, [dict(l, type="phong_point")], eye=eye)).max() > 0.01


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("tilt,inside", [(0.0, True), (1e-3, False), (-1e-3, True)])
def test_spot_exactly_at_cutoff(variant, tilt, inside):
    # cutoff 90 degrees, L perpendicular to the axis: -L.A = 0 = cos(90) exactly -> inside (spot = 0^0 = 1).
    # Tilting the axis away from / towards the point moves it just outside / inside.
    use(variant)
    mat = {"kd": 0.5, "ka": [0.5, 0.5, 0.5]}
    l = {"type": "phong_spot", "position": [1.0, 0.0, 0.0], "direction": [math.sin(tilt), 0.0, math.cos(tilt)],
         "cutoff_angle": 90.0, "ambient": [0.2, 0.4, 0.6]}
    rgb, P, N = render({"sensor": ortho_sensor(1), "plane": plane(mat), "l": l})
    assert np.all(P == 0.0)
    exp = np.array([0.1, 0.2, 0.3]) if inside else np.zeros(3)
    check(rgb, exp[None], tol=1e-6)


# ---------------------------------------------------------------------------
# One- and two-sided, local and infinite viewer, lobes, clamping, background
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("two_sided", [False, True])
@pytest.mark.parametrize("light_z", [1.0, -1.0])
def test_one_and_two_sided_from_below(variant, two_sided, light_z):
    # The camera looks at the plane's back face (from z = -2).
    mat = {"kd": [0.6, 0.4, 0.2], "ka": [0.5, 0.5, 0.5], "ks": 0.4, "n": 5}
    lights = [{"type": "phong_point", "position": [0.3, 0.2, light_z], "ambient": [0.1, 0.1, 0.1]}]
    rgb, P, N, eye = plane_case(variant, mat, lights, cam_z=-2.0, two_sided=two_sided)
    exp = np_model(P, N, mat, lights, eye=eye, two_sided=two_sided)
    check(rgb, exp)
    lit = (light_z > 0) != two_sided
    assert (exp.max() > 0.1) == lit  # lit like a front face, or only the ambient part 0.05
    if not lit:
        check(rgb, np.full_like(rgb, 0.05))


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("lobe", ["phong", "blinn"])
def test_local_and_infinite_viewer(variant, lobe):
    mat = {"kd": 0.1, "ks": [0.8, 0.8, 0.8], "n": 4, "lobe": lobe}
    lights = [{"type": "phong_point", "position": [0.4, 0.3, 1.0]}]
    rgb_l, P, N, eye = plane_case(variant, mat, lights, local_viewer=True)
    rgb_i, _, _, _ = plane_case(variant, mat, lights, local_viewer=False)
    rgb_v, _, _, _ = plane_case(variant, mat, lights, local_viewer=False, view_direction=[0.3, 0.0, -1.0])
    check(rgb_l, np_model(P, N, mat, lights, eye=eye))
    # default infinite viewer: E = minus the camera's viewing direction (0, 0, -1)
    check(rgb_i, np_model(P, N, mat, lights, E_inf=np.array([0.0, 0.0, 1.0])))
    check(rgb_v, np_model(P, N, mat, lights, E_inf=-normalize(np.array([0.3, 0.0, -1.0]))))
    assert np.abs(rgb_l - rgb_i).max() > 1e-2 and np.abs(rgb_v - rgb_i).max() > 1e-2


@pytest.mark.parametrize("variant", VARIANTS)
def test_exponent_zero_and_both_lobes(variant):
    # n = 0: S = 1 wherever L.N > 0 (0^0 = 1, x^0 = 1); a Blinn sphere and a Phong plane in one scene.
    use(variant)
    res = 6 if variant.startswith("scalar") else 12
    m_plane = {"kd": 0.2, "ks": [0.5, 0.4, 0.3], "n": 0.0, "lobe": "phong"}
    m_ball = {"kd": 0.2, "ks": [0.3, 0.4, 0.5], "n": 9.0, "lobe": "blinn"}
    lights = [{"type": "phong_point", "position": [0.5, 0.8, 2.0], "intensity": [0.6, 0.6, 0.6]}]
    scene = {"sensor": ortho_sensor(res), "plane": plane(m_plane),
             "ball": {"type": "sphere", "center": [0, 0, 0], "radius": 0.8, "bsdf": bsdf_dict(m_ball)}, "l": lights[0]}
    rgb, P, N = render(scene)
    on_ball = np.abs(np.linalg.norm(P, axis=1) - 0.8) < 1e-5
    assert on_ball.any() and (~on_ball).any()
    assert np.allclose(N[on_ball], P[on_ball] / 0.8, atol=1e-5)
    assert np.allclose(P[~on_ball, 2], 0.0) and np.allclose(N[~on_ball], [0, 0, 1])
    mats = [m_ball if b else m_plane for b in on_ball]
    check(rgb, np_model(P, N, mats, lights, eye=[0, 0, 2]), tol=2e-5)


@pytest.mark.parametrize("variant", VARIANTS)
def test_clamp_on_and_off(variant):
    mat = {"kd": [0.6, 0.6, 0.6], "ks": 0.4, "n": 3}
    lights = [{"type": "phong_point", "position": [0.0, 0.0, 0.8], "intensity": [3.0, 1.0, 0.2]}]
    rgb_c, P, N, eye = plane_case(variant, mat, lights)
    rgb_u, _, _, _ = plane_case(variant, mat, lights, clamp=False)
    exp_u = np_model(P, N, mat, lights, eye=eye, clamp=False)
    assert exp_u.max() > 1.5
    check(rgb_u, exp_u, tol=TOL * exp_u.max())
    check(rgb_c, np.clip(exp_u, 0, 1))
    assert rgb_c.max() <= 1.0


@pytest.mark.parametrize("variant", VARIANTS)
def test_background_and_alpha_free_aovs_on_miss(variant):
    use(variant)
    res = 4
    scene = {"sensor": ortho_sensor(res, half=2.0),
             "ball": {"type": "sphere", "center": [0, 0, 0], "radius": 0.8, "bsdf": bsdf_dict({"kd": 0.5, "e": 0.25})}}
    rgb, P, N = render(scene, background={"type": "rgb", "value": [0.1, 0.2, 0.3]})
    miss = np.linalg.norm(N, axis=1) == 0
    assert miss.sum() == 12  # the 4 centre pixels hit the ball
    check(rgb[miss], np.tile([0.1, 0.2, 0.3], (12, 1)), tol=1e-7)
    check(rgb[~miss], np.full((4, 3), 0.25), tol=1e-7)
    assert np.all(P[miss] == 0)


@pytest.mark.parametrize("variant", VARIANTS)
def test_non_phong_bsdf_fallback(variant):
    # Mitsuba's diffuse: kd = its reflectance, ka = ks = e = 0 (ambient A has no effect on it).
    use(variant)
    lights = [{"type": "phong_point", "position": [0.3, 0.0, 1.0], "ambient": [0.5, 0.5, 0.5]}]
    scene = {"sensor": ortho_sensor(6), "plane": plane(None, {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.6, 0.9]}}),
             "l": lights[0]}
    rgb, P, N = render(scene, ambient=0.5)
    check(rgb, np_model(P, N, {"kd": [0.3, 0.6, 0.9], "ka": 0.0}, lights, eye=[0, 0, 2]))


# ---------------------------------------------------------------------------
# The rendered sphere-and-plane image (perspective, shadows) vs float64 at the AOV hit points
# ---------------------------------------------------------------------------

SPHERE_C = np.array([0.0, 0.5, 0.0])
SPHERE_R = 0.5


def sphere_occluded(P, L, d):
    """Segment p -> light (or ray for d None) hits the sphere (analytic, float64)."""
    oc = P - SPHERE_C
    b = np.sum(oc * L, -1)
    c = np.sum(oc * oc, -1) - SPHERE_R ** 2
    disc = b * b - c
    sq = np.sqrt(np.maximum(disc, 0))
    t1, t2 = -b - sq, -b + sq
    tmax = np.inf if d is None else d
    eps = 1e-4
    hit = (disc > 0) & (((t1 > eps) & (t1 < tmax)) | ((t2 > eps) & (t2 < tmax)))
    return hit


def sphere_shadow_fragile(P, L):
    oc = P - SPHERE_C
    b = np.sum(oc * L, -1)
    closest = np.sqrt(np.maximum(np.sum(oc * oc, -1) - b * b, 0))
    return (np.abs(closest - SPHERE_R) < 2e-3) & (b < 0)


@pytest.mark.parametrize("variant,res", [("scalar_rgb", 8), ("llvm_ad_rgb", 48)])
def test_sphere_and_plane_image_matches_float64(variant, res):
    use(variant)
    T = mi.ScalarTransform4f
    eye = np.array([0.3, 1.6, 3.0])
    m_ball = {"kd": [0.6, 0.2, 0.2], "ka": [0.3, 0.1, 0.1], "ks": [0.4, 0.4, 0.4], "n": 25}
    m_floor = {"kd": [0.3, 0.5, 0.3], "ks": [0.2, 0.2, 0.2], "n": 6, "lobe": "blinn"}
    lights = [
        {"type": "phong_point", "position": [1.2, 2.0, 1.0], "intensity": [0.7, 0.7, 0.6], "ambient": [0.05, 0.05, 0.05],
         "attenuation": "gl", "gl_attenuation": [0.8, 0.1, 0.05]},
        {"type": "phong_spot", "position": [-1.0, 2.5, 0.5], "direction": [0.4, -1.0, -0.2], "cutoff_angle": 40,
         "exponent": 2, "softness": 0.3, "intensity": [0.3, 0.3, 0.5]},
        {"type": "phong_directional", "direction": [-0.3, -1.0, -0.5], "irradiance": [0.2, 0.15, 0.1]},
    ]
    A = [0.1, 0.1, 0.1]
    scene = {
        "sensor": {"type": "perspective", "fov": 50, "to_world": T().look_at(list(eye), [0, 0.4, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}},
        "ball": {"type": "sphere", "center": list(SPHERE_C), "radius": SPHERE_R, "bsdf": bsdf_dict(m_ball)},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(3.0), "bsdf": bsdf_dict(m_floor)},
        **{f"l{i}": l for i, l in enumerate(lights)},
    }
    rgb, P, N = render(scene, ambient={"type": "rgb", "value": A}, shadows=True)
    hit = np.linalg.norm(N, axis=1) > 0
    on_ball = hit & (np.abs(np.linalg.norm(P - SPHERE_C, axis=1) - SPHERE_R) < 1e-5)
    on_floor = hit & ~on_ball
    assert on_ball.sum() > 0.05 * res * res and on_floor.sum() > 0.2 * res * res
    # AOVs lie on the analytic surfaces with the analytic normals.
    assert np.allclose(N[on_ball], (P[on_ball] - SPHERE_C) / SPHERE_R, atol=2e-5)
    assert np.allclose(P[on_floor, 1], 0.0, atol=1e-5) and np.allclose(N[on_floor], [0, 1, 0], atol=1e-6)
    assert np.all(np.abs(P[on_floor][:, [0, 2]]) <= 3.0 + 1e-5)
    check(rgb[~hit], np.zeros(((~hit).sum(), 3)), tol=0)

    Ph, Nh = P[hit], N[hit]
    mats = [m_ball if b else m_floor for b in on_ball[hit]]
    exp = np_model(Ph, Nh, mats, lights, A=A, eye=eye, occluded=sphere_occluded)
    # Exclude hits where float32 and float64 may decide differently: shadow edges, terminators, cone edge.
    fragile = np.zeros(len(Ph), bool)
    for l in map(light_params, lights):
        L = normalize(l["pos"] - Ph) if "pos" in l else np.broadcast_to(-l["dir"], Ph.shape)
        fragile |= sphere_shadow_fragile(Ph, L) | (np.abs(np.sum(Nh * L, -1)) < 1e-4)
        if l["kind"] == "spot":
            fragile |= np.abs(np.sum(-L * l["dir"], -1) - math.cos(math.radians(l["theta"]))) < 1e-4
    assert fragile.mean() < 0.05
    # the shadow of the ball is in the image
    assert any(sphere_occluded(Ph, normalize(l["pos"] - Ph) if "pos" in l else -l["dir"],
                               np.linalg.norm(l["pos"] - Ph, axis=1) if "pos" in l else None)[~on_ball[hit]].any()
               for l in map(light_params, lights))
    check(rgb[hit], exp, ~fragile)


# ---------------------------------------------------------------------------
# XML loading
# ---------------------------------------------------------------------------

XML = """<scene version="3.0.0">
  <integrator type="phong_local">
    <rgb name="ambient" value="0.2, 0.1, 0.0"/>
    <boolean name="aovs" value="true"/>
    <boolean name="clamp" value="false"/>
  </integrator>
  <sensor type="orthographic">
    <transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="1"/><integer name="height" value="1"/>
      <string name="pixel_format" value="rgb"/><rfilter type="box"/></film>
    <sampler type="stratified"><integer name="sample_count" value="1"/><boolean name="jitter" value="false"/></sampler>
  </sensor>
  <shape type="rectangle">
    <transform name="to_world"><scale value="5"/></transform>
    <bsdf type="phong"><rgb name="diffuse_reflectance" value="0.5, 0.4, 0.3"/>
      <rgb name="ambient_reflectance" value="1, 1, 1"/></bsdf>
  </shape>
  <emitter type="phong_point">
    <point name="position" value="0, 0, 1"/>
    <rgb name="intensity" value="0.5, 0.5, 0.5"/>
    <string name="attenuation" value="linear"/><float name="radius" value="2"/>
  </emitter>
  <emitter type="phong_spot">
    <point name="position" value="0, 0, 2"/><vector name="direction" value="0, 0, -1"/>
    <float name="cutoff_angle" value="10"/><float name="exponent" value="2"/>
    <rgb name="intensity" value="0.1, 0.2, 0.3"/>
  </emitter>
  <emitter type="phong_directional">
    <vector name="direction" value="0, 0, -1"/><rgb name="irradiance" value="0.0, 0.0, 0.25"/>
  </emitter>
</scene>"""


@pytest.mark.parametrize("variant", VARIANTS)
def test_load_from_xml(variant):
    use(variant)
    sc = mi.load_string(XML)
    kinds = sorted(getattr(e, "kind", "?") for e in sc.emitters())
    assert kinds == ["directional", "point", "spot"]
    img = np.array(mi.render(sc), dtype=np.float64).reshape(-1)
    assert img.shape == (9,)
    kd = np.array([0.5, 0.4, 0.3])
    exp = np.array([0.2, 0.1, 0.0]) + kd * (0.5 * 0.5 + np.array([0.1, 0.2, 0.3]) + np.array([0, 0, 0.25]))
    check(img[None, :3], exp[None], tol=2e-6)


# ---------------------------------------------------------------------------
# "Model only what the scene needs": the traced kernel shrinks with the features
# ---------------------------------------------------------------------------

def _render_ops(scene_extra: dict, mat: dict, **integ) -> int:
    scene = {"type": "scene", "integrator": {"type": "phong_local", **integ}, "sensor": ortho_sensor(4),
             "plane": plane(mat), **scene_extra}
    sc = mi.load_dict(scene)
    dr.kernel_history()  # clear
    img = mi.render(sc)
    dr.eval(img)
    dr.sync_thread()
    hist = dr.kernel_history([dr.KernelType.JIT])
    assert hist, "no kernel recorded"
    return max(k["operation_count"] for k in hist)


def test_kernel_contains_only_used_terms():
    use("llvm_ad_rgb")
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        pt = {"type": "phong_point", "position": [0, 0, 1]}
        diffuse = {"kd": 0.5}
        ops = lambda lights, mat=diffuse, **kw: _render_ops({f"l{i}": l for i, l in enumerate(lights)}, mat, **kw)  # noqa: E731
        base = ops([pt])
        # Features that are absent or zero add no code.
        assert ops([pt], {"kd": 0.5, "ks": 0.0, "lobe": "blinn"}) == base           # ks = 0: no specular code
        assert ops([pt], ambient=0.0) == base                                        # A = 0, no Ca: no ambient code
        assert ops([dict(pt, ambient=[0, 0, 0])]) == base                            # Ca = 0 explicitly
        assert ops([dict(pt, type="phong_spot", direction=[0, 0, -1])]) == base      # cutoff 180: no cone code
        assert ops([dict(pt, attenuation="none")]) == base
        assert ops([pt], {"kd": 0.5, "ka": 0.0}, ambient=0.3) == base                # ka = 0: A cannot show
        # Features that are present add code.
        spec_phong = ops([pt], {"kd": 0.5, "ks": 0.5})
        spec_blinn = ops([pt], {"kd": 0.5, "ks": 0.5, "lobe": "blinn"})
        assert spec_phong > base and spec_blinn > base
        both = _render_ops({"l0": pt, "ball": {"type": "sphere", "radius": 0.2, "center": [0, 0, 0.5],
                                                "bsdf": bsdf_dict({"ks": 0.5, "lobe": "blinn"})}},
                           {"kd": 0.5, "ks": 0.5})
        assert both > max(spec_phong, spec_blinn)                                    # both lobes: per-hit select
        assert ops([pt], ambient=0.3) > base
        assert ops([dict(pt, ambient=[0.1, 0.1, 0.1])]) > base
        assert ops([pt], shadows=True) > base
        assert ops([dict(pt, attenuation="gl", gl_attenuation=[1.0, 0.5, 0.25])]) > base
        assert ops([dict(pt, type="phong_spot", direction=[0, 0, -1], cutoff_angle=30)]) > base
        assert ops([pt], {"kd": 0.5, "e": 0.1}) > base
        # Lights are data in a loop per group of shared features (no longer unrolled): another light with
        # the same features adds no code, one with other features adds its group's loop.
        assert ops([pt, dict(pt, position=[1, 0, 1])]) == base
        assert ops([pt, dict(pt, position=[1, 0, 1], intensity=[0.2, 0.3, 0.4])] * 8) == base
        assert ops([pt, dict(pt, attenuation="smooth", radius=2.0)]) > base
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


@pytest.mark.parametrize("variant", VARIANTS)
def test_bitmap_texture_in_phong_local(variant):
    """A bitmap diffuse_reflectance (nearest filtering) under phong_local: I = kd(uv) * C * (L.N), checked
    per pixel against the texel each hit's uv falls in (orthographic view of a unit rectangle)."""
    use(variant)
    rng = np.random.default_rng(5)
    tex = rng.uniform(0.1, 0.9, size=(4, 4, 3)).astype(np.float32)
    res = 16 if variant != "scalar_rgb" else 8
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "phong_local", "aovs": True},
        "sensor": {"type": "orthographic",
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}},
        "rect": {"type": "rectangle", "bsdf": {"type": "phong", "diffuse_reflectance": {
            "type": "bitmap", "bitmap": mi.Bitmap(tex), "filter_type": "nearest", "raw": True}}},
        "light": {"type": "phong_directional", "direction": [0, 0, -1], "intensity": {"type": "rgb", "value": [0.8, 0.8, 0.8]}},
    })
    img = np.array(mi.render(scene, spp=1), dtype=np.float64)
    rgb, pos = img[..., :3], img[..., 3:6]
    # Mitsuba's rectangle maps uv = ((x + 1) / 2, (y + 1) / 2); either row order of the bitmap is accepted
    # (the test is about the texture reaching the model, not Mitsuba's image convention):
    u, v = (pos[..., 0] + 1) / 2, (pos[..., 1] + 1) / 2
    col = np.clip((u * 4).astype(int), 0, 3)
    row = np.clip((v * 4).astype(int), 0, 3)
    expected_a = tex[row, col] * 0.8              # v measured from the first row
    expected_b = tex[3 - row, col] * 0.8          # v measured from the last row
    err = min(np.abs(rgb - expected_a).max(), np.abs(rgb - expected_b).max())
    assert rgb.max() > 0.05
    assert err < 1e-5


@pytest.mark.parametrize("variant", VARIANTS)
def test_scene_without_shapes_gives_the_background(variant):
    use(variant)
    s = mi.load_dict({"type": "scene",
                      "integrator": {"type": "phong_local", "aovs": True,
                                     "background": {"type": "rgb", "value": [0.1, 0.2, 0.3]}},
                      "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 3,
                                                                 "pixel_format": "rgb", "rfilter": {"type": "box"}}},
                      "key": {"type": "phong_point", "position": [0, 1, 0]}})
    img = np.array(mi.render(s, spp=1), dtype=np.float64)
    np.testing.assert_allclose(img[..., :3], np.broadcast_to([0.1, 0.2, 0.3], (3, 4, 3)), rtol=1e-6)
    assert np.all(img[..., 3:] == 0)
