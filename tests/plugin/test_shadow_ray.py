"""The shadow ray of a point light traced from the light (phong_plugin/shadow_ray.py, docs/model.md §7).

Rays that graze a sphere 2.3 mm from a point light (the geometry of issue 30's light L22: r = 0.552,
floor points metres away): the truth is the float64 distance of the segment's line from the centre,
and Mitsuba's ``ray_test`` must agree with it on every ray at least 3 um from tangency.  The rule the
plugin traces is also the one the reference's visibility model traces (``light_segments``).
"""
from __future__ import annotations

import numpy as np
import pytest

C = np.array([1.3, 0.9, 4.6])
R = 0.552
GAP = 2.3e-3


def _grazing(n: int, seed: int = 7):
    """(light, floor points (n, 3), depth (n,)): float32-exact floor points whose segment to the light
    passes the sphere at depth r - h in +-3e-5 m (h the line's distance from the centre, float64)."""
    rng = np.random.default_rng(seed)
    u = np.array([0.3, 0.25, 0.92])
    light = (C + u / np.linalg.norm(u) * (R + GAP)).astype(np.float32).astype(np.float64)
    w = C - light
    D = np.linalg.norm(w)
    w /= D
    e1 = np.cross(w, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(w, e1)
    h = R + rng.uniform(-3e-5, 3e-5, n)
    sa = h / D
    ca = np.sqrt(1 - sa * sa)
    phi = rng.uniform(0, 2 * np.pi, n)
    d = ca[:, None] * w + sa[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    t = -light[1] / np.where(d[:, 1] < 0, d[:, 1], -1.0)
    keep = (d[:, 1] < -0.05) & (t > D * ca + 0.1)
    p = (light + t[keep, None] * d[keep]).astype(np.float32).astype(np.float64)
    p[:, 1] = 0.0
    # the truth for the segment traced: from the light to e = p + delta(p) y (Mitsuba's offset_p)
    e = p.copy()
    e[:, 1] = (1.0 + np.max(np.abs(p), axis=1)) * 1500.0 * 2.0 ** -24
    v = e - light
    s = np.clip(np.einsum("ij,j->i", -v, light - C) / np.einsum("ij,ij->i", v, v), 0, 1)
    closest = light + s[:, None] * v
    depth = R - np.linalg.norm(closest - C, axis=1)
    return light, p, depth


def _jit_only():
    import drjit as dr
    import mitsuba as mi
    if not dr.is_jit_v(mi.Float):
        pytest.skip("one ray at a time in scalar variants, whose sphere test is float64")


def _ray_test(rays_from_light: bool, light, p):
    import drjit as dr
    import mitsuba as mi
    from phong_plugin.shadow_ray import ray_from_light
    scene = mi.load_dict({"type": "scene", "ball": {"type": "sphere", "center": C.tolist(), "radius": R}})
    n = p.shape[0]
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(*[p[:, k].astype(np.float32) for k in range(3)])
    si.n = mi.Normal3f(0.0, 1.0, 0.0)
    pos = mi.Point3f(*[np.full(n, light[k], np.float32) for k in range(3)])
    ray = ray_from_light(si, pos) if rays_from_light else si.spawn_ray_to(pos)
    return np.array(scene.ray_test(ray), bool).reshape(-1)


def test_rays_from_the_light_see_every_crossing(variant):
    _jit_only()
    light, p, depth = _grazing(200_000)
    clear = np.abs(depth) > 3e-6
    assert clear.sum() > 50_000
    blocked = _ray_test(True, light, p)
    wrong = blocked[clear] != (depth[clear] > 0)
    assert wrong.sum() == 0, f"{wrong.sum()} of {clear.sum()} rays misjudged"


def test_rays_from_the_floor_misjudge_crossings_in_float32(variant):
    """The cause, measured: Mitsuba's own spawn_ray_to from the floor point misjudges some of the same
    rays where its sphere test is float32 (scalar variants solve it in float64)."""
    _jit_only()
    light, p, depth = _grazing(200_000)
    clear = np.abs(depth) > 3e-6
    wrong = _ray_test(False, light, p)[clear] != (depth[clear] > 0)
    assert wrong.sum() > 0


def test_the_reference_traces_the_plugins_ray(variant):
    """light_segments (reference/visibility.py) and ray_from_light give the same ray: origin, direction
    and extent to float32 rounding, for random points, normals on either side, and lights."""
    import drjit as dr
    import mitsuba as mi
    from phong_plugin.shadow_ray import ray_from_light
    from scenecompiler.reference.visibility import light_segments
    _jit_only()
    rng = np.random.default_rng(3)
    n = 1000
    P = rng.uniform(-9, 9, (n, 3)).astype(np.float32).astype(np.float64)
    X = rng.uniform(-9, 9, (n, 3)).astype(np.float32).astype(np.float64)
    N = rng.normal(size=(n, 3))
    N = (N / np.linalg.norm(N, axis=1, keepdims=True)).astype(np.float32).astype(np.float64)
    o, d, tmin, tmax, far = light_segments(X, P, N)
    assert far.all()
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(*[P[:, k] for k in range(3)])
    si.n = mi.Normal3f(*[N[:, k] for k in range(3)])
    ray = ray_from_light(si, mi.Point3f(*[X[:, k] for k in range(3)]))
    ro = np.stack([np.array(ray.o[k]) for k in range(3)], 1)
    rd = np.stack([np.array(ray.d[k]) for k in range(3)], 1)
    # the plugin's ray starts at x_l + t_min d; its maxt counts from there
    assert np.allclose(ro, o + tmin[:, None] * d, rtol=0, atol=1e-5)
    assert np.allclose(rd, d, rtol=0, atol=1e-5)
    assert np.allclose(np.array(ray.maxt), tmax - tmin, rtol=1e-5, atol=1e-5)
