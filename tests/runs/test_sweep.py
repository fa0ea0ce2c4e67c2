"""Sweeps: PRIM.ATTR parsing, values typed by the stage, session-layer overrides, the cartesian product,
the report, exit codes.  The stand-in job makes the scheduling and report tests independent of rendering;
the end-to-end tests render 32x24 points.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import pytest
from pxr import Gf, Usd

from scenecompiler.validation import pipeline
from scenecompiler.runs import sweep
from scenecompiler.util.errors import SceneError
from scenecompiler.usd.overrides import apply_overrides, parse_value
from helpers.paths import ROOT  # noqa: E402

DEFAULT = os.path.join(ROOT, "scenes_usd", "default.usda")


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "scenecompiler", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


@pytest.fixture
def tiny(tmp_path):
    """default.usda at 32x24 (a copy: the sweep must never touch the user's file)."""
    text = open(DEFAULT).read()
    assert "resolution = (320, 240)" in text
    p = tmp_path / "tiny.usda"
    p.write_text(text.replace("resolution = (320, 240)", "resolution = (32, 24)"))
    return str(p)


# ---------------------------------------------------------------------------- parsing

@pytest.mark.parametrize("target,prim,attr", [
    ("/World/Key.inputs:intensity", "/World/Key", "inputs:intensity"),
    ("/World/Looks/RedPlastic/Phong.inputs:shininess", "/World/Looks/RedPlastic/Phong", "inputs:shininess"),
    ("/Render/Settings.phong:mode", "/Render/Settings", "phong:mode"),
    ("/A.b/C.d", "/A.b/C", "d"),  # only a '.' after the last '/' separates
])
def test_split_target(target, prim, attr):
    assert sweep.split_target(target) == (prim, attr)


@pytest.mark.parametrize("bad", ["World/Key.x", "/World/Key", "/World/Key.", "/World.a/Key"])
def test_split_target_rejects(bad):
    with pytest.raises(SceneError):
        sweep.split_target(bad)


def test_split_values_respects_parentheses():
    assert sweep.split_values("(1,0,0),(0,1,0), 0.5;0.5;1") == ["(1,0,0)", "(0,1,0)", "0.5;0.5;1"]
    assert sweep.split_values("1,2.5,1e-3") == ["1", "2.5", "1e-3"]
    with pytest.raises(ValueError):
        sweep.split_values("(1,2")


def test_parse_params_types_from_the_stage():
    ps = sweep.parse_params(DEFAULT, [
        "/World/Key.inputs:intensity=0.5,1,2e1",
        "/World/Looks/RedPlastic/Phong.inputs:diffuseColor=(1,0,0),0.2;0.4;0.6,0.5",
        "/World/Key.treatAsPoint=true,0",
        "/Render/Settings.phong:mode=classic,physical",
        "/Render/Settings.resolution=(32,24)",
    ])
    assert [p.type_name for p in ps] == ["float", "color3f", "bool", "token", "int2"]
    assert ps[0].values == (0.5, 1.0, 20.0) and ps[0].numeric
    assert ps[1].values == ([1.0, 0.0, 0.0], [0.2, 0.4, 0.6], [0.5, 0.5, 0.5]) and not ps[1].numeric
    assert ps[2].values == (True, False)
    assert ps[3].values == ("classic", "physical")
    assert ps[4].values == ([32, 24],)
    assert len(sweep.sweep_points(ps)) == 3 * 3 * 2 * 2 * 1


@pytest.mark.parametrize("spec,where", [
    ("/World/Nope.inputs:intensity=1,2", ("/World/Nope", "inputs:intensity", "no such prim")),
    ("/World/Key.inputs:nope=1,2", ("/World/Key", "inputs:nope", "no such attribute")),
    ("/World/Key.inputs:intensity=1,abc", ("/World/Key", "inputs:intensity", "not a finite number")),
    ("/World/Key.inputs:intensity=1,1.0", ("/World/Key", "inputs:intensity", "twice")),
    ("/World/Key.inputs:color=(1,0)", ("/World/Key", "inputs:color", "components")),
    ("/World/Key.treatAsPoint=maybe", ("/World/Key", "treatAsPoint", "not a bool")),
    ("/World/Key.xformOpOrder=a", ("/World/Key", "xformOpOrder", "cannot be overridden")),
    ("/World/Key.inputs:intensity", ("", "", "no values")),
])
def test_parse_params_errors_name_file_prim_attribute(spec, where):
    with pytest.raises(SceneError) as e:
        sweep.parse_params(DEFAULT, [spec])
    msg = str(e.value)
    assert DEFAULT in msg and "\n" not in msg
    for part in where:
        assert part in msg


def test_parse_value_forms():
    assert parse_value("color3f", "(0.1, 0.2, 0.3)") == [0.1, 0.2, 0.3]
    assert parse_value("double3", "1;2;3") == [1.0, 2.0, 3.0]
    assert parse_value("int", "7") == 7
    with pytest.raises(ValueError):
        parse_value("int", "7.5")
    with pytest.raises(ValueError):
        parse_value("float", "inf")


# ---------------------------------------------------------------------------- overrides

def test_apply_overrides_uses_the_session_layer_only(tiny):
    before = hashlib.sha256(open(tiny, "rb").read()).hexdigest()
    stage = Usd.Stage.Open(tiny)
    key = stage.GetPrimAtPath("/World/Key")
    key.GetAttribute("inputs:intensity").Set(9.0, 3.0)  # a time sample in the root layer (in memory)
    apply_overrides(stage, [("/World/Key", "inputs:intensity", 2.5),
                            ("/World/Looks/RedPlastic/Phong", "inputs:diffuseColor", [0.1, 0.2, 0.3]),
                            ("/Render/Settings", "resolution", [16, 12]),
                            ("/World/Key", "treatAsPoint", False)])
    attr = key.GetAttribute("inputs:intensity")
    assert attr.Get() == 2.5 and attr.Get(3.0) == 2.5  # the session default wins over root time samples
    c = stage.GetPrimAtPath("/World/Looks/RedPlastic/Phong").GetAttribute("inputs:diffuseColor").Get()
    assert isinstance(c, Gf.Vec3f) and tuple(c) == pytest.approx((0.1, 0.2, 0.3))
    assert tuple(stage.GetPrimAtPath("/Render/Settings").GetAttribute("resolution").Get()) == (16, 12)
    session = stage.GetSessionLayer().ExportToString()
    assert "inputs:intensity = 2.5" in session and "resolution = (16, 12)" in session
    root = stage.GetRootLayer()
    assert root.GetAttributeAtPath("/World/Key.inputs:intensity").default == 1.0  # root opinion untouched
    assert hashlib.sha256(open(tiny, "rb").read()).hexdigest() == before


def test_apply_overrides_checks_everything_before_changing_anything(tiny):
    stage = Usd.Stage.Open(tiny)
    with pytest.raises(SceneError) as e:
        apply_overrides(stage, [("/World/Key", "inputs:intensity", 3.0), ("/World/Key", "inputs:color", [1, 2])])
    assert "inputs:color" in str(e.value) and "/World/Key" in str(e.value) and "tiny.usda" in str(e.value)
    assert stage.GetPrimAtPath("/World/Key").GetAttribute("inputs:intensity").Get() == 1.0
    with pytest.raises(SceneError, match="no such prim"):
        apply_overrides(stage, [("/World/Gone", "inputs:intensity", 3.0)])


# ---------------------------------------------------------------------------- the sweep with a stand-in job

def fake_job(job: dict) -> dict:
    """max_abs = intensity * exponent * 1e-6: a deterministic stand-in for the render's error."""
    vals = {a: v for _, a, v in job["overrides"]}
    e = vals.get("inputs:intensity", 1.0) * vals.get("inputs:shininess", 1.0) * 1e-6
    return {"passed": e <= 1e-4, "primary": "aov", "tol": 1e-4, "mode": "classic",
            "metrics": {"aov": {"max_abs": e, "rmse": e / 2, "psnr": -20.0 * __import__("math").log10(e / 2)}}}


@pytest.mark.slow
def test_sweep_report_with_a_stand_in_job(tmp_path):
    rep = tmp_path / "rep"
    res = sweep.run_sweep(DEFAULT, ["/World/Key.inputs:intensity=0.1,1,1000",
                                    "/World/Looks/RedPlastic/Phong.inputs:shininess=1,50"],
                          report=str(rep), workers=1, job_fn=fake_job)
    assert len(res.points) == 6 and not res.passed  # 1000*50*1e-6 > 1e-4
    assert [p["values"] for p in res.points][:2] == [
        {"/World/Key.inputs:intensity": 0.1, "/World/Looks/RedPlastic/Phong.inputs:shininess": 1.0},
        {"/World/Key.inputs:intensity": 0.1, "/World/Looks/RedPlastic/Phong.inputs:shininess": 50.0}]
    data = json.loads((rep / "report.json").read_text())
    assert data["passed"] is False and len(data["points"]) == 6
    assert [p["passed"] for p in data["points"]] == [True, True, True, True, False, False]
    assert data["points"][5]["record"]["metrics"]["aov"]["max_abs"] == pytest.approx(1000 * 50 * 1e-6)
    assert len((rep / "results.jsonl").read_text().splitlines()) == 6
    html = (rep / "report.html").read_text()
    # 3 metrics x 2 parameters; intensity spans 4 decades -> log x; shininess 1..50 does not
    assert html.count("<figure>") == 6
    assert "max_abs against /World/Key.inputs:intensity (log x) (log y)" in html
    assert "max_abs against /World/Looks/RedPlastic/Phong.inputs:shininess (log y)" in html
    assert "psnr against /World/Looks/RedPlastic/Phong.inputs:shininess<" in html  # psnr: linear axes
    assert html.count("<tr><td>") >= 6 + 2


def test_spans_decades():
    assert sweep.spans_decades([0.1, 1, 10.01])
    assert not sweep.spans_decades([0.1, 10])
    assert not sweep.spans_decades([0, 1, 1000])


@pytest.mark.slow
def test_cli_bad_param_exits_2_with_one_line(tmp_path):
    p = cli("sweep", DEFAULT, "--param", "/World/Key.inputs:nope=1,2", "--workers", "1")
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "default.usda" in err and "/World/Key" in err and "inputs:nope" in err
    p = cli("sweep", DEFAULT, "--param", "/World/Key.inputs:intensity=one", "--workers", "1")
    assert p.returncode == 2 and "inputs:intensity" in p.stderr


# ---------------------------------------------------------------------------- end to end (real renders, 32x24)

@pytest.mark.slow
def test_a_sweep_point_equals_the_file_edited_by_hand(tmp_path, tiny):
    """The session-layer override must give exactly what authoring the value in the file gives."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    import numpy as np
    before = open(tiny).read()
    res = sweep.run_sweep(tiny, ["/World/Key.inputs:intensity=0.5,2",
                                 "/World/Looks/RedPlastic/Phong.inputs:shininess=8"],
                          report=str(tmp_path / "rep"), workers=1)
    assert res.passed and len(res.points) == 2
    assert open(tiny).read() == before  # the user's file is never rewritten
    edited = tmp_path / "edited.usda"
    assert "float inputs:intensity = 1" in before
    edited.write_text(before.replace("float inputs:intensity = 1", "float inputs:intensity = 2")
                      .replace("float inputs:shininess = 50", "float inputs:shininess = 8"))
    direct = validate_scene(str(edited), ValidateOptions())
    point = res.points[1]["record"]
    assert point.metrics == direct.metrics
    import mitsuba as mi
    img = np.array(mi.Bitmap(str(tmp_path / "rep" / point.images["render"])), dtype=np.float32)
    assert np.array_equal(img, direct.render.astype(np.float32))
    # the two points differ: the override reached the render
    assert res.points[0]["record"].metrics["aov"]["rmse"] != point.metrics["aov"]["rmse"]


@pytest.mark.slow
def test_cli_sweep_parallel_report_and_exit_0(tmp_path, tiny):
    rep = tmp_path / "rep"
    p = cli("sweep", tiny, "--param", "/World/Key.inputs:intensity=0.01,1,5", "--param",
            "/World/Key.inputs:color=(1,1,1),(1,0.5,0.25)", "--workers", "2", "--report", str(rep))
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("PASS #") == 6 and "6 of 6 PASS" in p.stdout
    data = json.loads((rep / "report.json").read_text())
    assert data["passed"] and [q["type"] for q in data["params"]] == ["float", "color3f"]
    assert len({q["key"] for q in data["points"]}) == 6
    workers = {q["record"]["worker"] for q in data["points"]}
    assert len(workers) >= 1 and all(w.split(":")[1] != str(os.getpid()) for w in workers)
    html = (rep / "report.html").read_text()
    assert "max_abs against /World/Key.inputs:intensity (log x)" in html
    assert "delta_e2000_mean against /World/Key.inputs:color" in html  # CIEDE2000 mean plotted when present
    lines = (rep / "results.jsonl").read_text().splitlines()
    assert len(lines) == 6


@pytest.mark.slow
def test_cli_sweep_exit_1_when_a_point_fails(monkeypatch, tmp_path):
    from scenecompiler import cli as cli_mod
    monkeypatch.setattr(pipeline, "validate_job", fake_job)  # serial: the pipeline's default job, in-process
    code = cli_mod.main(["sweep", DEFAULT, "--param", "/World/Key.inputs:intensity=1,1000", "--param",
                         "/World/Looks/RedPlastic/Phong.inputs:shininess=50", "--workers", "1",
                         "--report", str(tmp_path / "r")])
    assert code == 1
    code = cli_mod.main(["sweep", DEFAULT, "--param", "/World/Key.inputs:intensity=1,2", "--workers", "1"])
    assert code == 0


def test_cli_sweep_exit_2_when_a_point_is_bad_input(tmp_path, tiny, capsys):
    """A value the reader rejects (negative radius) is bad input: report written, one line, exit 2."""
    from scenecompiler import cli as cli_mod
    code = cli_mod.main(["sweep", tiny, "--param", "/World/Ball.radius=1,-1", "--workers", "1",
                         "--report", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and "/World/Ball" in err and "radius" in err
    data = json.loads((tmp_path / "r" / "report.json").read_text())
    assert [p["passed"] for p in data["points"]] == [True, False]
    assert "radius" in data["points"][1]["record"]["error"]
