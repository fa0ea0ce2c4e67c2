"""``scenecompiler bench --quick``: bench.json's structure and what its numbers must show.

One quick bench run (llvm_ad_rgb 32x32 sweep 1..64 spp with both samplers, a tiny
scalar_rgb sweep when scalar works, reference cost at 128x128) is shared by the tests
(about 30 s on 2 cores).  Independent expectations:

- phong_local is a deterministic sum over the lights: its 1 spp image is within
  float32 rounding (< 1e-4) of its float64 reference;
- the Monte Carlo integrators (direct, path; ours and built-in) with the independent
  sampler lose error as spp grows (RMSE ~ 1/sqrt(spp): 64x the samples ~ 1/8 the RMSE);
- the per-light reference (a sum of noise-free one-light Mitsuba renders) agrees with
  the float64 model, which is computed without Mitsuba;
- the classic equivalent's diffuse term is the physical direct lighting (a
  closed-form check on a diffuse-only scene, float64, no Mitsuba).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers.paths import ROOT  # noqa: E402

SCENE = os.path.join(ROOT, "scenes_usd", "bench", "eight_lights.usda")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    proc = subprocess.run([sys.executable, "-m", "scenecompiler", "bench", SCENE, "--quick", "--report", str(out),
                           "--no-progress"], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with open(out / "bench.json") as f:
        data = json.load(f)
    return data, proc.stdout, out


def _series(rows, **key):
    rs = [r for r in rows if all(r[k] == v for k, v in key.items())]
    return sorted(rs, key=lambda r: r["spp"])


@pytest.mark.slow
def test_structure(bench):
    data, stdout, out = bench
    assert data["schema"] == "scenecompiler-bench/1" and data["quick"] is True
    assert "llvm_ad_rgb" in data["variants"]
    assert set(data["configs"]) == {"phong_local", "direct", "path", "direct_builtin", "path_builtin"}
    keys = {"scene", "config", "variant", "sampler", "width", "height", "spp", "compile_s", "first_render_s",
            "render_s", "rmse", "max_abs", "efficiency", "reference_kind"}
    assert data["rows"]
    for r in data["rows"]:
        assert keys <= set(r), keys - set(r)
        assert r["render_s"] > 0 and r["compile_s"] >= 0
        assert r["nan_pixels"] == 0 and r["inf_pixels"] == 0
        assert r["rmse"] >= 0 and r["max_abs"] >= r["rmse"] * 0.999
        if r["rmse"] > 0:
            assert math.isclose(r["efficiency"], 1.0 / (r["rmse"] ** 2 * r["render_s"]), rel_tol=1e-9)
    llvm = [r for r in data["rows"] if r["variant"] == "llvm_ad_rgb" and r["width"] == 32]
    for cfg in data["configs"]:
        assert sorted({r["spp"] for r in llvm if r["config"] == cfg and r["sampler"] == "stratified"}) == [1, 4, 16, 64]
    # every configuration has its built-in ratio in the same run
    got = {(r["config"], r["baseline"]) for r in data["ratios"] if r["kind"] == "builtin"}
    assert {("phong_local", "direct_builtin"), ("direct", "direct_builtin"), ("path", "path_builtin")} <= got
    tt = {(d["variant"], d["width"], d["sampler"], d["config"]): d for d in data["time_to_target"]}
    assert tt[("llvm_ad_rgb", 32, "stratified", "phong_local")]["how"] == "measured"
    h = data["headlines"]["eight_lights"]
    assert h["phong_local_vs_direct_builtin_independent_time_to_1e-3"]["ratio"] > 0
    assert h["reference_cost"]["width"] == 128
    if "scalar_rgb" in data["variants"]:
        assert any(r["kind"] == "variant" for r in data["ratios"])
        assert "scalar_vs_jit_time_ratio" in h
    # outputs
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3 and "src=\"http" not in html
    # the sweeps' first and last images (run_bench's previews, kept out of bench.json)
    assert "Images (first and last spp of each sweep)" in html and "reference (" in html
    assert "previews" not in data and "_previews" not in data
    assert "efficiency" in stdout and "time to RMSE" in stdout


@pytest.mark.slow
def test_phong_local_is_exact_at_1_spp(bench):
    data, _, _ = bench
    for r in data["rows"]:
        if r["config"] == "phong_local" and r["spp"] == 1:
            assert r["rmse"] < 1e-4 and r["max_abs"] < 1e-4, r


@pytest.mark.slow
def test_error_decreases_with_spp(bench):
    data, _, _ = bench
    for cfg in ("direct", "path", "direct_builtin", "path_builtin"):
        rs = _series(data["rows"], config=cfg, variant="llvm_ad_rgb", width=32, sampler="independent")
        e = [r["rmse"] for r in rs]
        assert [r["spp"] for r in rs] == [1, 4, 16, 64]
        # Monte Carlo: each 4x the samples halves the RMSE; allow generous slack for one small image
        for a, b in zip(e, e[1:]):
            assert b < 0.8 * a, (cfg, e)
        assert e[-1] < e[0] / 4, (cfg, e)
        # the stratified sampler (light choice on stratum centres) ends far below its 1 spp error too
        st = [r["rmse"] for r in _series(data["rows"], config=cfg, variant="llvm_ad_rgb", width=32,
                                         sampler="stratified")]
        assert st[-1] < st[0] / 4, (cfg, st)


@pytest.mark.slow
def test_per_light_reference_matches_float64(bench):
    data, _, _ = bench
    s = data["scenes"][0]
    assert s["per_light_vs_float64_max_abs"]["ours"] < 1e-4
    # the scene has a specular sphere: classic (no N.L on the specular term) and physical differ there
    assert s["equivalence_max_abs"] > 1e-3 and s["builtin_exact"] is False


def test_classic_equivalent_is_direct_lighting_for_diffuse():
    """Closed form: a diffuse plane under one point light, kd/pi (N.L) C / d^2."""
    from scenecompiler.bench import classic_equivalent, physical_scene
    from scenecompiler.model import Camera, Light, LightModel, Material, Rectangle, Scene
    from scenecompiler.reference import shade
    mat = Material(name="m", ka=(0.2, 0.4, 0.6), kd=(0.2, 0.4, 0.6))
    light = Light("/L", "point", color=(3.0, 2.0, 1.0), position=(0.3, 2.0, -0.1), attenuation="gl")
    sc = Scene(camera=Camera(position=(0, 3, 3), forward=(0, -0.7071067811865476, -0.7071067811865476),
                             up=(0, 0.7071067811865476, -0.7071067811865476), width=8, height=8),
               shapes=(Rectangle("/F", (0, 0, 0), (0, 0, 2), (2, 0, 0), mat),),
               lights=(light,), light_model=LightModel(ambient=(0.5, 0.5, 0.5), clamp=True))
    P = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, -0.7], [-1.2, 0.0, 0.4]])
    N = np.tile([0.0, 1.0, 0.0], (3, 1))
    v = np.array(light.position) - P
    d2 = np.sum(v * v, axis=1)
    cos = v[:, 1] / np.sqrt(d2)
    want = np.array(mat.kd)[None] / math.pi * (cos / d2)[:, None] * np.array(light.color)[None]
    ids = np.zeros(3, int)
    eq = classic_equivalent(sc)
    got_classic = shade(eq, P, N, ids, mode="classic")
    got_physical = shade(physical_scene(sc), P, N, ids, mode="physical")
    assert np.allclose(got_classic, want, rtol=1e-12, atol=0)
    assert np.allclose(got_physical, want, rtol=1e-12, atol=0)
    assert eq.light_model.shadows and not eq.light_model.clamp and eq.lights[0].attenuation == "inverse_square"


def test_time_to_rmse():
    from scenecompiler.bench import time_to_rmse
    assert time_to_rmse([(0.01, 1e-7)]) == (0.01, "measured")
    t, how = time_to_rmse([(1.0, 4e-3), (4.0, 2e-3)])
    assert how == "extrapolated" and math.isclose(t, 16.0)
    t, how = time_to_rmse([(1.0, 4e-3), (16.0, 0.5e-3)])
    assert how == "interpolated" and 1.0 < t < 16.0
    # log-log interpolation: the point on the straight line through both
    a = (math.log(1e-3) - math.log(4e-3)) / (math.log(0.5e-3) - math.log(4e-3))
    assert math.isclose(t, math.exp(a * math.log(16.0)))


def test_bad_input_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "scenecompiler", "bench", SCENE, "--quick", "--spp", "1,3",
                           "--variant", "llvm_ad_rgb", "--no-progress", "--config", "direct"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "not a perfect square" in proc.stderr and "Traceback" not in proc.stderr


def test_area_reference_cost_at_equal_error(variant):
    """bench.area: both sides converge (reference with quadrature order, render with spp) against the
    order-32 reference, and the equal-error ratio is a finite, positive number."""
    from scenecompiler.load import load_scene as load
    from scenecompiler.bench.area import area_cost, format_lines, has_extended_sources
    scene = load(os.path.join(ROOT, "scenes_usd", "area_light.usda"))
    assert has_extended_sources(scene)
    res = area_cost(scene, width=12, repeats=1, orders=(2, 8), spps=(16, 256))
    ref, ren = res["reference"], res["render"]
    assert ref[1]["rmse"] < ref[0]["rmse"] and ren[1]["rmse"] < ren[0]["rmse"]
    q = res["equal_error"]
    assert q["order"] == 8 and q["ratio_reference_vs_render"] > 0 and math.isfinite(q["ratio_reference_vs_render"])
    assert "ratio x" in format_lines("area_light", res)[-1]
