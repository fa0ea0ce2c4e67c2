"""phong_local with many lights: lights as data in a loop, one kernel per feature set, exact culling.

Expected values come from the float64 closed form ``np_model`` of
tests/plugin/test_plugin_classic.py (written from docs/model.md §2, never from
phong_plugin code); kernel facts from Dr.Jit's kernel history; culling
exactness from a bitwise comparison of the image with culling off, and from
float64 distances on the host for the grid itself.
"""
from __future__ import annotations

import math
import os
import struct

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

from phong_plugin.light_grid import build_grid  # noqa: E402
from helpers.classic_oracle import bsdf_dict, np_model, ortho_sensor, plane, use# noqa: E402
from helpers.paths import ROOT  # noqa: E402
from helpers.paths import DATA  # noqa: E402



def _lights(n: int, seed: int = 0) -> list[dict]:
    """n lights of mixed features over the plane z = 0 (|x|, |y| < 1.5)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p = [float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(0.05, 0.8))]
        c = [float(x) for x in rng.uniform(0.05, 0.3, 3)]
        kind = i % 5
        if kind == 0:
            out.append({"type": "phong_point", "position": p, "intensity": c, "attenuation": "smooth",
                        "radius": float(rng.uniform(0.3, 1.0))})
        elif kind == 1:
            out.append({"type": "phong_spot", "position": p, "direction": [float(rng.uniform(-0.5, 0.5)), 0.2, -1.0],
                        "intensity": c, "attenuation": "linear", "radius": float(rng.uniform(0.5, 1.5)),
                        "cutoff_angle": float(rng.uniform(10, 60)), "exponent": 2.0, "softness": 0.3,
                        "specular": [0.2, 0.2, 0.2]})
        elif kind == 2:
            out.append({"type": "phong_point", "position": p, "intensity": c, "attenuation": "quadratic",
                        "radius": float(rng.uniform(0.3, 1.0)), "ambient": [0.02, 0.01, 0.03]})
        elif kind == 3:
            out.append({"type": "phong_spot", "position": p, "direction": [0.0, 0.0, -1.0], "intensity": c,
                        "cutoff_angle": float(rng.uniform(5, 40))})   # no attenuation: not in the grid
        else:
            out.append({"type": "phong_point", "position": p, "intensity": c, "attenuation": "gaussian",
                        "radius": 0.4})
    out.append({"type": "phong_directional", "direction": [0.3, -0.2, -1.0], "intensity": [0.05, 0.05, 0.05]})
    return out


def _scene(lights, res=24, shadows=False, culling=True, mat=None):
    mat = mat or {"kd": [0.6, 0.5, 0.4], "ka": [0.3, 0.3, 0.3], "ks": [0.3, 0.3, 0.3], "n": 20.0}
    d = {"type": "scene",
         "integrator": {"type": "phong_local", "aovs": True, "clamp": False, "shadows": shadows,
                        "culling": culling, "ambient": [0.05, 0.05, 0.05]},
         "sensor": ortho_sensor(res), "plane": plane(mat)}
    if shadows:
        d["ball"] = {"type": "sphere", "center": [0.2, 0.1, 0.3], "radius": 0.25, "bsdf": bsdf_dict(mat)}
    for i, l in enumerate(lights):
        d[f"l{i:04d}"] = dict(l)
    return mi.load_dict(d)


def _render(scene) -> np.ndarray:
    img = mi.render(scene, spp=1)
    dr.eval(img)
    dr.sync_thread()
    return np.array(img, dtype=np.float32)


def _jit_kernels(fn):
    """Run fn with the kernel history on; return the JIT kernels it launched."""
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        fn()
        dr.sync_thread()
        return dr.kernel_history([dr.KernelType.JIT])
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


def test_many_lights_match_float64_model():
    use("llvm_ad_rgb")
    lights = _lights(60)
    img = _render(_scene(lights))
    rgb, P, N = (img[..., k:k + 3].reshape(-1, 3).astype(np.float64) for k in (0, 3, 6))
    mat = {"kd": [0.6, 0.5, 0.4], "ka": [0.3, 0.3, 0.3], "ks": [0.3, 0.3, 0.3], "n": 20.0}
    exp = np_model(P, N, mat, lights, A=(0.05, 0.05, 0.05), eye=np.array([0.0, 0.0, 2.0]), clamp=False)
    assert exp.max() > 0.2
    assert np.abs(rgb - exp).max() <= 1e-5 * max(1.0, exp.max())


@pytest.mark.parametrize("shadows", [False, True])
def test_culling_on_and_off_bitwise_identical(shadows):
    use("llvm_ad_rgb")
    lights = _lights(150, seed=3)
    on_scene = _scene(lights, res=32, shadows=shadows, culling=True)
    on = _render(on_scene)
    off = _render(_scene(lights, res=32, shadows=shadows, culling=False))
    assert np.isfinite(on).all() and on[..., :3].max() > 0.1
    assert np.array_equal(on.view(np.uint32), off.view(np.uint32))   # to 0 ulp, sign of zero included
    # The culling really skipped lights: per cell far fewer than the bounded lights of a group.
    grid = on_scene.integrator().last_grid
    assert grid is not None and grid.lists
    for offsets, _ in grid.lists.values():
        counts = np.diff(offsets.astype(np.int64))
        assert counts.mean() < 0.5 * 30


@pytest.mark.slow
def test_grid_lists_every_light_that_can_reach_a_point():
    """Host-side, float64: a light left out of a point's cell is beyond its radius (or outside its cone)."""
    rng = np.random.default_rng(7)
    n = 400
    pos = rng.uniform(-5, 5, (n, 3))
    rad = rng.uniform(0.2, 1.5, n)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    cos_cut = np.cos(np.radians(rng.uniform(0, 80, n)))
    lo, hi = np.full(3, -5.0), np.full(3, 5.0)
    grid = build_grid({0: (pos, rad, None), 1: (pos, rad, (axis, cos_cut))}, lo, hi)
    pts = rng.uniform(-5, 5, (20000, 3))
    cells = grid.cell_of(pts)
    assert (cells >= 0).all()
    v = pts[:, None, :] - pos[None, :, :]
    d = np.linalg.norm(v, axis=-1)
    reach = d < rad[None, :]
    in_cone = np.einsum("kij,ij->ki", v / d[..., None], axis) >= cos_cut[None, :]
    for g, must in ((0, reach), (1, reach & in_cone)):
        off, idx = grid.lists[g]
        listed = np.zeros_like(must)
        for k, c in enumerate(cells):
            listed[k, idx[off[c]:off[c + 1]]] = True
        assert not (must & ~listed).any()
        assert listed.sum() < 0.25 * listed.size          # and it does cull
        # lists are in ascending light order (the unculled summation order)
        for c in range(grid.cells):
            seg = idx[off[c]:off[c + 1]]
            assert np.all(np.diff(seg.astype(np.int64)) > 0)


def _brute_force_lists(grid, pos, rad, scene_lo, scene_hi):
    """Per cell, the lights whose sphere (grown by the grid's margins) meets the cell box (grown too):
    every (cell, light) pair tested in float64, the definition in phong_plugin.light_grid's docstring."""
    from phong_plugin import light_grid as lg
    scale = max(np.abs(scene_lo).max(), np.abs(scene_hi).max(), np.abs(pos).max())
    absm = lg.ABS_MARGIN * scale
    margin = absm + lg.CELL_MARGIN * grid.cell
    R = rad * (1.0 + lg.REL_MARGIN) + absm
    d = np.array(grid.dims)
    q = np.stack(np.meshgrid(*(np.arange(k) for k in d), indexing="ij"), axis=-1).reshape(-1, 3)
    flat = q[:, 0] + d[0] * (q[:, 1] + d[1] * q[:, 2])
    lo = grid.origin + q * grid.cell - margin
    hi = grid.origin + (q + 1) * grid.cell + margin
    dd = np.maximum(np.maximum(lo[:, None, :] - pos[None], 0.0), pos[None] - hi[:, None, :])
    meets = np.einsum("cld,cld->cl", dd, dd) <= R[None] ** 2
    out = [None] * len(flat)
    for row, c in enumerate(flat):
        out[c] = np.nonzero(meets[row])[0]
    return out


@pytest.mark.parametrize("max_candidates", [None, 2000])
def test_grid_lists_are_the_lights_whose_spheres_meet_each_cell(monkeypatch, max_candidates):
    """The per-column sphere runs give exactly the brute-force (cell, light) pairs; with a small
    candidate budget the cells grow (fewer, larger cells) and the lists are still exactly those."""
    from phong_plugin import light_grid as lg
    if max_candidates is not None:
        monkeypatch.setattr(lg, "MAX_CANDIDATES", max_candidates)
    rng = np.random.default_rng(11)
    n = 60
    pos = rng.uniform(-4, 4, (n, 3))
    rad = rng.uniform(0.3, 2.0, n)
    lo, hi = np.array([-5.0, -1.0, -5.0]), np.array([5.0, 3.0, 5.0])
    grid = build_grid({0: (pos, rad, None)}, lo, hi)
    off, idx = grid.lists[0]
    want = _brute_force_lists(grid, pos, rad, lo, hi)
    for c in range(grid.cells):
        assert np.array_equal(idx[off[c]:off[c + 1]], want[c]), c
    fine = lg.CELLS_PER_RADIUS / np.median(rad)
    if max_candidates is None:
        assert np.allclose(grid.cell, 1.0 / fine, rtol=0.2)             # the finest grid: r/4 per cell
    else:
        assert np.all(grid.cell > 1.5 / fine)                           # coarsened to fit the budget
        assert len(idx) <= max_candidates


def _llvm_literal(v: float) -> str:
    """How LLVM IR spells the float32 constant v (a double in hex)."""
    return "0x%016x" % struct.unpack("<Q", struct.pack("<d", float(np.float32(v))))[0]


def test_kernel_does_not_depend_on_the_number_of_lights():
    use("llvm_ad_rgb")
    ops = []
    odd = (0.1234567, 0.7654321, 0.3141593, 1.2345678)   # x step, z, colour, radius: values no kernel needs
    for n in (1, 7, 200):
        sc = _scene([{"type": "phong_point", "position": [odd[0] * i, 0.0, odd[1]], "attenuation": "smooth",
                      "radius": odd[3], "intensity": [odd[2]] * 3} for i in range(n)], res=8)
        hist = _jit_kernels(lambda: _render(sc))
        ops.append(max(k["operation_count"] for k in hist))
        ir = "".join(str(k["ir"].getvalue() if hasattr(k["ir"], "getvalue") else k["ir"]) for k in hist)
        for v in odd[1:] + (odd[0] * (n - 1),):
            assert _llvm_literal(v) not in ir, f"light value {v} is a kernel literal"
    assert ops[0] == ops[1] == ops[2]


def test_sweep_over_light_colour_and_position_compiles_once():
    use("llvm_ad_rgb")
    lights = _lights(40, seed=11)
    sc = _scene(lights, res=16, shadows=True)
    first = _render(sc)
    params = mi.traverse(sc)
    for step in range(2):
        params["l0003.intensity"] = mi.Color3f(0.9, 0.2 + 0.3 * step, 0.1)
        params["l0002.position"] = mi.Point3f(0.3, -0.2 - 0.1 * step, 0.4)
        params["l0000.position"] = mi.Point3f(-0.1, 0.1, 0.3 + 0.1 * step)
        params.update()
        out = {}
        hist = _jit_kernels(lambda: out.setdefault("img", _render(sc)))
        assert hist and all(k["cache_hit"] for k in hist), [k["cache_hit"] for k in hist]
        img = out["img"]
        assert not np.array_equal(img, first)
        # ... and the new values are the ones rendered (float64 model with the moved lights).
        moved = [dict(l) for l in lights]
        moved[3]["intensity"] = [0.9, 0.2 + 0.3 * step, 0.1]
        moved[3].pop("diffuse", None)
        moved[3].pop("specular", None)
        moved[2]["position"] = [0.3, -0.2 - 0.1 * step, 0.4]
        moved[0]["position"] = [-0.1, 0.1, 0.3 + 0.1 * step]
        rgb, P, N = (img[..., k:k + 3].reshape(-1, 3).astype(np.float64) for k in (0, 3, 6))
        on_plane = np.abs(P[:, 2]) < 1e-6
        mat = {"kd": [0.6, 0.5, 0.4], "ka": [0.3, 0.3, 0.3], "ks": [0.3, 0.3, 0.3], "n": 20.0}
        exp = np_model(P, N, mat, moved, A=(0.05, 0.05, 0.05), eye=np.array([0.0, 0.0, 2.0]), clamp=False,
                       occluded=_ball_occludes)
        err = np.abs(rgb - exp)[on_plane]
        assert err.max() <= 2e-5 * max(1.0, exp.max()), err.max()


def _ball_occludes(P, L, d):
    """The sphere of _scene (centre (0.2, 0.1, 0.3), r 0.25) blocks the segment P -> P + d L (float64)."""
    c, r = np.array([0.2, 0.1, 0.3]), 0.25
    oc = P - c
    b = np.sum(oc * L, -1)
    disc = b * b - (np.sum(oc * oc, -1) - r * r)
    sq = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    far = np.full(len(P), np.inf) if d is None else d
    hit = (disc > 0) & (((t0 > 1e-4) & (t0 < far)) | ((t1 > 1e-4) & (t1 < far)))
    return hit


def test_scalar_variant_loops_over_the_same_groups():
    if "scalar_rgb" not in mi.variants():
        pytest.skip("scalar_rgb not available")
    lights = _lights(10, seed=5)
    use("scalar_rgb")
    s = _render(_scene(lights, res=4))
    use("llvm_ad_rgb")
    j = _render(_scene(lights, res=4))
    assert np.abs(s - j).max() <= 1e-5 * max(1.0, float(np.abs(j).max()))
    assert math.isfinite(float(s.max())) and s[..., :3].max() > 0.0


def test_each_group_traces_only_its_features():
    """Per group "model only what the scene needs": with a specular material, a second group of lights
    without a specular colour (or without ambient, cone, ...) traces less code than the same group with it."""
    use("llvm_ad_rgb")
    spec = {"kd": [0.5, 0.5, 0.5], "ks": [0.4, 0.4, 0.4], "n": 10.0, "ka": [0.2, 0.2, 0.2]}
    first = {"type": "phong_point", "position": [0.0, 0.0, 0.6]}

    def ops(second):
        sc = _scene([first, second], res=8, mat=spec)
        return max(k["operation_count"] for k in _jit_kernels(lambda: _render(sc)))
    smooth = {"type": "phong_point", "position": [0.3, 0.0, 0.5], "attenuation": "smooth", "radius": 2.0}
    assert ops(dict(smooth, specular=[0, 0, 0])) < ops(smooth)                       # no specular code
    assert ops(smooth) < ops(dict(smooth, ambient=[0.1, 0.1, 0.1]))                  # ambient only with Ca
    spot = dict(smooth, type="phong_spot", direction=[0, 0, -1], cutoff_angle=40.0)
    assert ops(smooth) < ops(spot) < ops(dict(spot, softness=0.3))                   # cone, then soft edge
    assert ops(spot) < ops(dict(spot, exponent=2.0))                                 # power only if alpha != 0


@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_emitters_loaded_one_by_one_are_the_scene_loads_own(variant, tmp_path, monkeypatch, mode):
    """load_built instantiates the phong_* emitters itself (not on load_dict's GIL-bound worker threads):
    the same emitters in the same order with the same ids and traverse keys, and the same image, as when
    the scene's load_dict builds them; a bad light still fails with the scene load's message."""
    import os
    from dataclasses import replace

    from scenecompiler.bench.lights import lights_scene_usda
    from scenecompiler.mitsuba import build, loading
    from scenecompiler.usd import read_stage
    if mode == "classic":
        path = tmp_path / "lights.usda"
        path.write_text(lights_scene_usda(40, width=32, height=20))
    else:
        path = os.path.join(ROOT, "scenes_usd",
                            "physical_mix.usda")
    scene = read_stage(str(path), width=32, height=20)
    b = build.build_scene(scene, build.BuildOptions(mode=mode, integrator="phong_local" if mode == "classic"
                                                    else "direct", spp=4 if mode == "physical" else 1))
    ours = loading.load_built(b)
    monkeypatch.setattr(loading, "_PYTHON_EMITTERS", ())
    theirs = loading.load_built(b)
    assert [e.id() for e in ours.emitters()] == [e.id() for e in theirs.emitters()]
    assert [type(e).__name__ for e in ours.emitters()] == [type(e).__name__ for e in theirs.emitters()]
    assert sorted(mi.traverse(ours).keys()) == sorted(mi.traverse(theirs).keys())
    assert sum(1 for k in b.light_ids if b.plugins[k]["type"].startswith("phong_")) >= 2
    a, c = np.array(mi.render(ours, seed=1)), np.array(mi.render(theirs, seed=1))
    assert a.max() > 0 and np.array_equal(a, c)
    bad = replace(b, plugins=dict(b.plugins, **{b.light_ids[0]: dict(b.plugins[b.light_ids[0]], radius=-1.0)}))
    with pytest.raises(Exception) as theirs_err:
        loading.load_built(bad)
    monkeypatch.undo()
    with pytest.raises(Exception) as ours_err:
        loading.load_built(bad)
    # the same error (the scene load's, naming the node; only its embedded traceback's line numbers differ)
    assert type(ours_err.value) is type(theirs_err.value)
    assert str(ours_err.value).splitlines()[0] == str(theirs_err.value).splitlines()[0]
    assert b.light_ids[0] in str(ours_err.value) and "'radius' must be > 0" in str(ours_err.value)


def _fast_paths(scene, on: bool) -> None:
    """Switch phong_local's performance forms (symbolic branches, packet loads of the light rows,
    restricted and coherent hit) on/off."""
    import phong_plugin.light_loop as light_loop
    light_loop.BRANCHES = light_loop.PACKET_LOADS = on
    integ = scene.integrator()
    integ._minimal_hit = integ._coherent = on


@pytest.mark.parametrize("textured", [False, True])
def test_fast_paths_bitwise_identical_to_the_plain_forms(textured):
    """The specular and cone branches, the packet loads, the restricted hit record and the coherent hint
    change no bit.

    A glossy sphere over a diffuse plane (packets with and without ks, lit and unlit, inside and outside
    soft cones, one Blinn material), with the terms AOVs; with a textured kd the hit must keep its uv.
    """
    use("llvm_ad_rgb")
    import phong_plugin.light_loop as light_loop
    lights = _lights(40, seed=5)
    floor_bsdf = bsdf_dict({"kd": [0.6, 0.5, 0.4], "ka": [0.3, 0.3, 0.3]})
    if textured:
        tex = np.random.default_rng(1).uniform(0.1, 0.8, (8, 8, 3)).astype(np.float32)
        floor_bsdf["diffuse_reflectance"] = {"type": "bitmap", "bitmap": mi.Bitmap(tex), "raw": True,
                                             "filter_type": "nearest"}
    d = {"type": "scene",
         "integrator": {"type": "phong_local", "aovs": True, "terms": True, "clamp": False,
                        "ambient": [0.05, 0.05, 0.05]},
         "sensor": ortho_sensor(40), "plane": plane(None, floor_bsdf),
         "ball": {"type": "sphere", "center": [0.2, 0.1, 0.3], "radius": 0.5,
                  "bsdf": bsdf_dict({"kd": [0.5, 0.3, 0.2], "ks": [0.4, 0.4, 0.4], "n": 25.0})},
         "ball2": {"type": "sphere", "center": [-0.7, -0.6, 0.2], "radius": 0.3,
                   "bsdf": bsdf_dict({"kd": [0.2, 0.3, 0.5], "ks": [0.3, 0.3, 0.3], "n": 8.0, "lobe": "blinn"})}}
    for i, l in enumerate(lights):
        d[f"l{i:04d}"] = dict(l)
    try:
        fast = mi.load_dict(d)
        _fast_paths(fast, True)
        a = _render(fast)
        plain = mi.load_dict(d)
        _fast_paths(plain, False)
        b = _render(plain)
    finally:
        light_loop.BRANCHES = light_loop.PACKET_LOADS = True
    assert fast.integrator().last_plan.uv == textured   # a texture keeps the uv in the hit record
    assert np.isfinite(a).all() and a[..., :3].max() > 0.1
    spec = a[..., 9 + 9:9 + 12]   # the specular term: present on the spheres only
    assert spec.max() > 0.01 and (spec.sum(axis=-1) == 0).mean() > 0.5
    assert np.array_equal(a.view(np.uint32), b.view(np.uint32))   # to 0 ulp, sign of zero included


def test_specular_branch_keeps_the_derivative_where_ks_is_zero():
    """d mean(I) / d ks at ks = 0 (unclamped, so I is linear in ks): AD equals the finite difference.

    The specular branch skips points with ks = 0; with ks being differentiated it must not, since
    d(ks*Cs*S)/dks = Cs*S there too.
    """
    use("llvm_ad_rgb")

    def scene(ks):
        return mi.load_dict({
            "type": "scene", "integrator": {"type": "phong_local", "clamp": False},
            "sensor": ortho_sensor(16), "plane": plane({"kd": [0.5, 0.5, 0.5], "ks": [ks] * 3, "n": 10.0}),
            "l0": {"type": "phong_spot", "position": [0.2, 0.1, 1.0], "direction": [0, 0, -1],
                   "intensity": [1, 1, 1], "cutoff_angle": 30.0, "exponent": 2.0, "softness": 0.3,
                   "specular": [0.5, 0.5, 0.5]}})

    sc = scene(0.0)
    params = mi.traverse(sc)
    key = next(k for k in params.keys() if "specular_reflectance" in k)
    dr.enable_grad(params[key])
    params.update()
    img = mi.render(sc, params, spp=1)
    dr.backward(dr.mean(img, axis=None))
    g = np.array(dr.grad(params[key]), dtype=np.float64).ravel()
    h = 0.25
    fd = (_render(scene(h)).astype(np.float64).mean() - _render(scene(0.0)).astype(np.float64).mean()) / h
    assert fd > 1e-4
    assert abs(g.sum() - fd) <= 1e-3 * fd


def test_a_colour_sweep_keeps_the_culling_grid():
    """Changing a light's colour uploads its table again but keeps the grid (the same object); moving a
    light builds a new one.  Both renders equal a fresh scene's with the new values (bitwise)."""
    use("llvm_ad_rgb")
    lights = _lights(30, seed=5)
    assert lights[0]["type"] == "phong_point" and lights[0]["attenuation"] == "smooth"
    sc = _scene(lights, res=16)
    integ = sc.integrator()
    _render(sc)
    grid = integ.last_grid
    assert grid is not None
    params = mi.traverse(sc)
    params["l0000.intensity"] = mi.Color3f(0.9, 0.1, 0.4)
    params.update()
    img = _render(sc)
    assert integ.last_grid is grid
    changed = [dict(l) for l in lights]
    changed[0]["intensity"] = [0.9, 0.1, 0.4]
    assert np.array_equal(img.view(np.uint32), _render(_scene(changed, res=16)).view(np.uint32))
    params["l0000.position"] = mi.Point3f(0.3, -0.2, 0.4)
    params.update()
    img = _render(sc)
    assert integ.last_grid is not grid
    changed[0]["position"] = [0.3, -0.2, 0.4]
    assert np.array_equal(img.view(np.uint32), _render(_scene(changed, res=16)).view(np.uint32))


def test_references_do_not_depend_on_their_threads(tmp_path):
    """reference_image and shade_points split their points into blocks over ``threads`` threads (validate
    runs the two references side by side, each on half the threads): per-point work only, so one thread
    and five give the same images to the bit, physical and classic, on the bench scene of 64 lights."""
    from scenecompiler.bench.lights import lights_scene_usda
    from scenecompiler.load import load_scene
    from scenecompiler.reference.image import reference_image, shade_points
    p = tmp_path / "lights.usda"
    p.write_text(lights_scene_usda(64, width=96, height=60))
    for mode in ("physical", "classic"):
        scene = load_scene(str(p), mode=mode)
        one = reference_image(scene, threads=1)
        five = reference_image(scene, threads=5)
        assert one.tobytes() == five.tobytes() and np.count_nonzero(one) > one.size // 5, mode
        rng = np.random.default_rng(3)
        floor = next(i for i, s in enumerate(scene.shapes) if type(s).__name__ == "TriangleMesh")
        P = np.c_[rng.uniform(-4, 4, 9000), np.zeros(9000), rng.uniform(-4, 4, 9000)]
        N = np.tile([0.0, 1.0, 0.0], (9000, 1))
        ids = np.full(9000, floor)
        a = shade_points(scene, P, N, ids, threads=1)
        b = shade_points(scene, P, N, ids, threads=3)
        assert a.tobytes() == b.tobytes(), mode


def test_validation_is_the_same_side_by_side_and_one_after_the_other(tmp_path, monkeypatch, variant):
    """validate runs its two references side by side with two or more reference threads, one after the
    other with one (SCENECOMPILER_REFERENCE_THREADS=1): the same metrics and reference images."""
    from scenecompiler.bench.lights import lights_scene_usda
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = tmp_path / "lights.usda"
    p.write_text(lights_scene_usda(16, width=48, height=30))
    for mode in ("classic", "physical"):
        got = {}
        for threads in ("1", "2"):
            monkeypatch.setenv("SCENECOMPILER_REFERENCE_THREADS", threads)
            r = validate_scene(str(p), ValidateOptions(mode=mode, variant=variant))
            got[threads] = r
            assert r.passed and set(r.metrics) >= {"aov", "analytic"}, (mode, threads)
        assert got["1"].metrics == got["2"].metrics, mode
        assert got["1"].reference.tobytes() == got["2"].reference.tobytes(), mode


@pytest.mark.parametrize("name", ["cone_0.01_degrees", "cone_179.99_degrees_up", "focus_1e6"])
@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_spots_float32_cannot_decide_by_the_cosine(variant, name, mode):
    """A 0.01-degree cone (cos rounds to 1 in float32: lit 2.4x too wide), a 179.99-degree cone aimed
    away from the plane (cos rounds to -1: every direction lit) and a focus of 1e6 (the power of a cosine
    within 1e-7 of 1: up to 9% off) agree with the float64 reference in both modes: the spot factor uses
    1 -+ w.A = |w -+ A|^2 / 2 and the cuts of light_params.cone_cuts (each failed before)."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = os.path.join(DATA, "spot_float32", f"{name}.usda")
    r = validate_scene(path, ValidateOptions(mode=mode, variant=variant))
    assert r.passed, (r.criterion, r.metrics["aov"]["max_scaled_error"])
    assert r.metrics["aov"]["max_scaled_error"] < 1e-5 and float(np.max(r.reference)) > 0.05
