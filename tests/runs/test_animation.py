"""Every command over frames (scenecompiler/runs/animation.py, mitsuba/live.py, report/frames.py), on animated
.usda files written here: per-frame values against closed forms from the authored time samples (USD
interpolates linearly between samples), in-place updates against fresh renders, Dr.Jit's kernel
history, output names, bad frame specs and out-of-range frames."""
from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np
import pytest

from scenecompiler import cli
from scenecompiler.validation.record import FAIL, PASS, ValidationRecord

from helpers.usd_text import write
from helpers.paths import ROOT  # noqa: E402

MOVING = os.path.join(ROOT, "scenes_usd", "anim", "moving_light.usda")
RANGE = "startTimeCode = 1\nendTimeCode = 35\n"

# A camera looking straight down (-Y) at a floor, clamp off, no ambient: at the floor point below the
# camera (the centre pixel of an odd-sized image) I = kd * C(t) * (L.N), docs/model.md §2.
GREY = """
def Material "Grey" { token outputs:surface.connect = </W/Grey/P.outputs:surface>
  def Shader "P" { uniform token info:id = "PhongSurface"
    color3f inputs:ambientColor = (0, 0, 0)
    color3f inputs:diffuseColor.timeSamples = {KD}
    color3f inputs:specularColor.timeSamples = {KS}
    token outputs:surface } }
"""
FLOOR = """
def Mesh "Floor" ( prepend apiSchemas = ["MaterialBindingAPI"] ) {
  int[] faceVertexCounts = [4]
  int[] faceVertexIndices = [0, 1, 2, 3]
  point3f[] points.timeSamples = {POINTS}
  uniform token subdivisionScheme = "none"
  rel material:binding = </W/Grey> }
"""


def scene_text(*, intensity="{1: 1, 35: 35}", light_xf="{1: (0, 2, 0), 35: (3.4, 2, 0)}",
               cam_xf="{1: (0, 4, 0), 35: (0, 5.7, 0)}", focal="{1: 20, 35: 20}",
               kd="{1: (0.5, 0.5, 0.5)}", ks="{1: (0, 0, 0)}",
               points="{1: [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]}", ball="{1: (-2, 0.6, -1)}") -> str:
    return f"""
def Xform "W" {{
  def RenderSettings "S" {{ bool phong:clamp = false
    rel camera = </W/Cam> }}
  {FLOOR.replace("{POINTS}", points)}
  def Sphere "Ball" ( prepend apiSchemas = ["MaterialBindingAPI"] ) {{ double radius = 0.5
    double3 xformOp:translate.timeSamples = {ball}
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </W/Grey> }}
  def SphereLight "Key" {{ bool treatAsPoint = true
    float inputs:intensity.timeSamples = {intensity}
    double3 xformOp:translate.timeSamples = {light_xf}
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
  def Camera "Cam" {{ float focalLength.timeSamples = {focal}
    float horizontalAperture = 20
    float verticalAperture = 20
    double3 xformOp:translate.timeSamples = {cam_xf}
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"] }}
  {GREY.replace("{KD}", kd).replace("{KS}", ks)}
}}
"""


def read_exr(path):
    import mitsuba as mi
    return np.array(mi.Bitmap(str(path)), dtype=np.float64)[..., :3]


def centre_value(t: float) -> float:
    """kd * C(t) * L.N at the origin: C = t, light at (0.1 (t - 1), 2, 0), N = +Y, kd = 0.5."""
    x = 0.1 * (t - 1.0)
    return 0.5 * t * 2.0 / math.sqrt(x * x + 4.0)


# ---------------------------------------------------------------------------- reading frames

def test_each_frame_reads_every_animated_value(tmp_path):
    from scenecompiler.load import load_frame, open_scene
    p = write(tmp_path, scene_text(focal="{1: 20, 35: 54}", kd="{1: (0.5, 0.5, 0.5), 35: (0.1, 0.2, 0.3)}",
                                   points="{1: [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)], "
                                          "35: [(-4, 1, 4), (4, 1, 4), (4, 1, -4), (-4, 1, -4)]}"), extra=RANGE)
    opened = open_scene(p)
    assert opened.time_range == (1.0, 35.0)
    for t in (1.0, 18.0, 35.0):
        s = load_frame(opened, t)
        u = (t - 1.0) / 34.0  # linear interpolation between the samples at 1 and 35
        light = s.lights[0]
        assert light.color == pytest.approx((t, t, t), rel=1e-6)
        assert light.position == pytest.approx((3.4 * u, 2.0, 0.0), abs=1e-9)
        assert s.camera.position == pytest.approx((0.0, 4.0 + 1.7 * u, 0.0), abs=1e-9)
        focal = 20.0 + 34.0 * u
        assert s.camera.fov_x == pytest.approx(math.degrees(2 * math.atan(10.0 / focal)), rel=1e-5)
        floor = next(x for x in s.shapes if x.prim_path == "/W/Floor")
        assert np.allclose(floor.positions[:, 1], u, atol=1e-6)
        assert floor.material.kd == pytest.approx(tuple(0.5 + (np.array([0.1, 0.2, 0.3]) - 0.5) * u), abs=1e-6)


# ---------------------------------------------------------------------------- render --frames

def test_render_frames_pixel_follows_intensity_and_position(variant, tmp_path, capsys):
    p = write(tmp_path, scene_text(), extra=RANGE)
    out = tmp_path / "out.####.exr"
    assert cli.main(["render", str(p), "-o", str(out), "--frames", "1:35x17", "--width", "33", "--height", "33"]) == 0
    assert sorted(os.listdir(tmp_path)) == ["out.0001.exr", "out.0018.exr", "out.0035.exr", "s.usda"]
    for t in (1, 18, 35):
        img = read_exr(tmp_path / f"out.{t:04d}.exr")
        assert img[16, 16] == pytest.approx([centre_value(t)] * 3, rel=2e-6)
    assert "wrote 3 frame(s)" in capsys.readouterr().out


@pytest.mark.parametrize("opts", [{}, {"mode": "physical", "integrator": "direct", "spp": 4}], ids=["classic", "physical"])
def test_in_place_updates_render_as_a_fresh_build(variant, tmp_path, opts):
    """Values mi.traverse reaches (light intensity, material, mesh points, sphere, fov, camera) are updated
    in the loaded scene, and each frame equals a render of a scene built from scratch at that time
    (physical: the same sampler seed, so the same Monte Carlo samples)."""
    from scenecompiler.load import load_frame, load_scene, open_scene
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.live import BUILT, UPDATED, LiveScene
    from scenecompiler.mitsuba.render import render_scene
    p = write(tmp_path, scene_text(light_xf="{1: (0.5, 2, 0.3)}", focal="{1: 20, 35: 30}",
                                   cam_xf="{1: (0, 4, 0), 35: (0.3, 5, 0.2)}",
                                   kd="{1: (0.5, 0.5, 0.5), 35: (0.1, 0.2, 0.3)}", ks="{1: (0.2, 0.2, 0.2)}",
                                   points="{1: [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)], "
                                          "35: [(-4, 0.5, 4), (4, 0, 4), (4, 0.5, -4), (-4, 0, -4)]}",
                                   ball="{1: (-2, 0.6, -1), 35: (1, 0.6, 1)}"), extra=RANGE)
    opened = open_scene(p)
    live = LiveScene(BuildOptions(**opts))
    actions = []
    for t in (1.0, 12.0, 35.0):
        scene = load_frame(opened, t, width=24, height=24)
        actions.append(live.set(scene))
        got = np.array(live.render(), dtype=np.float64)[..., :3]
        fresh = render_scene(load_scene(p, time=t, width=24, height=24), BuildOptions(**opts)).image
        assert np.allclose(got, fresh, rtol=1e-6, atol=1e-7), t
    assert actions == [BUILT, UPDATED, UPDATED]
    assert {"light0.intensity", "sensor.to_world", "sensor.x_fov", "shape0.vertex_positions",
            "shape1.to_world"} <= set(live.updated_keys)
    assert live.builds == 1


def test_kernel_compiled_once_over_frames(variant, tmp_path):
    """Unchanged topology, values in opaque arrays (material, mesh points, a sphere, the fov): frames after
    the first run the first frame's kernels (Dr.Jit's kernel history: no new kernel hash)."""
    import drjit as dr
    import mitsuba as mi
    if not dr.is_jit_v(mi.Float):
        pytest.skip("kernel history needs a JIT variant")
    from scenecompiler.runs.animation import open_frames
    from scenecompiler.load import load_frame
    from scenecompiler.mitsuba.live import LiveScene
    p = write(tmp_path, scene_text(intensity="{1: 3}", light_xf="{1: (0.5, 2, 0.3)}", cam_xf="{1: (0, 4, 0)}",
                                   focal="{1: 20, 35: 30}", kd="{1: (0.5, 0.5, 0.5), 35: (0.1, 0.2, 0.3)}",
                                   points="{1: [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)], "
                                          "35: [(-4, 0.5, 4), (4, 0, 4), (4, 0.5, -4), (-4, 0, -4)]}",
                                   ball="{1: (-2, 0.6, -1), 35: (1, 0.6, 1)}"), extra=RANGE)
    opened, fs = open_frames(str(p), "1:35x5")
    live = LiveScene()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    hashes = []
    try:
        for t in fs.frames:
            live.set(load_frame(opened, t, width=16, height=16))
            dr.kernel_history()  # clear
            img = live.render()
            dr.eval(img)
            dr.sync_thread()
            hashes.append({k["hash"] for k in dr.kernel_history([dr.KernelType.JIT])})
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(hashes) == 7 and hashes[0]  # 1, 6, ..., 31
    assert all(h == hashes[0] for h in hashes[1:])
    assert live.builds == 1 and live.updates == 6


def test_a_term_that_appears_rebuilds(variant, tmp_path):
    """ks 0 -> 0.5 adds the specular term (the kernel's terms are chosen when it is traced): a rebuild."""
    from scenecompiler.load import load_frame, open_scene
    from scenecompiler.mitsuba.live import BUILT, UNCHANGED, LiveScene
    p = write(tmp_path, scene_text(intensity="{1: 2}", light_xf="{1: (0, 2, 0)}", cam_xf="{1: (0, 4, 0)}",
                                   ks="{1: (0, 0, 0), 2: (0.5, 0.5, 0.5)}"), extra=RANGE)
    opened = open_scene(p)
    live = LiveScene()
    assert [live.set(load_frame(opened, t, width=8, height=8)) for t in (1.0, 2.0, 3.0)] == [BUILT, BUILT, UNCHANGED]


def test_compile_frames_explain_where_features_change(variant, tmp_path, capsys):
    p = write(tmp_path, scene_text(intensity="{1: 2}", light_xf="{1: (0, 2, 0)}", cam_xf="{1: (0, 4, 0)}",
                                   ks="{1: (0, 0, 0), 2: (0.5, 0.5, 0.5)}"), extra=RANGE)
    assert cli.main(["compile", str(p), "-o", str(tmp_path / "s.####.xml"), "--frames", "1:3", "--explain"]) == 0
    out = capsys.readouterr().out
    assert "-- frame 1\n" in out and "-- frame 2\n" in out and "-- frame 3" not in out
    f1, f2 = out.split("-- frame 2\n")
    assert "specular" not in f1.split("features", 1)[1].split("\n")[0]
    assert "specular" in f2.split("features", 1)[1].split("\n")[0]
    for t in (1, 2, 3):
        assert (tmp_path / f"s.{t:04d}.xml").is_file()


# ---------------------------------------------------------------------------- validate --frames

@pytest.mark.slow
def test_validate_frames_records_report_and_status(variant, tmp_path, capsys):
    rep = tmp_path / "rep"
    assert cli.main(["validate", MOVING, "--frames", "1:35x17", "--width", "33", "--height", "33",
                     "--report", str(rep)]) == 0
    out = capsys.readouterr().out
    for name in ("moving_light@0001", "moving_light@0018", "moving_light@0035"):
        assert f"PASS {name}:" in out
    assert "over 3 frames: PASS" in out
    data = json.loads((rep / "report.json").read_text())
    assert data["status"] == PASS and data["passed"] is True
    assert [s["options"]["time"] for s in data["scenes"]] == [1.0, 18.0, 35.0]
    bad = [f["max_scaled_error"] / f["tol"] for f in data["frames"]]
    assert bad == sorted(bad, reverse=True) and bad[0] > bad[-1]  # worst frame first
    page = (rep / "report.html").read_text()
    assert "max_abs against the frame" in page and "Frames, worst first" in page
    # the same frames with a tolerance that only the first frame meets: the worst status wins
    rep2 = tmp_path / "rep2"
    worst = max(f["max_scaled_error"] for f in data["frames"])
    first = next(f["max_scaled_error"] for f in data["frames"] if f["frame"] == 1.0)
    assert first < worst
    tol = math.sqrt(first * worst)
    code = cli.main(["validate", MOVING, "--frames", "1:35x17", "--width", "33", "--height", "33",
                     "--tol", repr(tol), "--report", str(rep2)])
    data2 = json.loads((rep2 / "report.json").read_text())
    assert code == 1 and data2["status"] == FAIL and data2["frames"][0]["status"] == FAIL
    assert data2["frames"][0]["max_scaled_error"] == worst
    assert data2["frames"][-1]["frame"] == 1.0 and data2["frames"][-1]["status"] == PASS  # the best, last


def _rec(name, status, err, t):
    return ValidationRecord(name=name, scene="/x.usda", status=status, tol=1e-4, primary="aov",
                            metrics={"aov": {"max_abs": 1.0, "max_scaled_error": err}}, options={"time": t})


def test_worst_first_and_status_over_frames():
    from scenecompiler.validation.record import ERROR, INCOMPLETE, exit_status
    from scenecompiler.report.frames import worst_first
    from scenecompiler.report.html import report_status
    recs = [_rec("a@0001", PASS, 1e-6, 1), _rec("a@0002", FAIL, 2e-4, 2), _rec("a@0003", PASS, 9e-5, 3),
            _rec("a@0004", INCOMPLETE, 1e-5, 4), _rec("a@0005", FAIL, 5e-4, 5)]
    assert [r.name for r in worst_first(recs)] == ["a@0005", "a@0002", "a@0004", "a@0003", "a@0001"]
    assert report_status(recs) == FAIL and exit_status(recs) == 1
    assert report_status([r for r in recs if r.status == PASS]) == PASS
    err = ValidationRecord.for_error("a@0006", "/x.usda", "bad", "SceneError", options={"time": 6})
    assert worst_first(recs + [err])[0].name == "a@0006" and report_status(recs + [err]) == ERROR


@pytest.mark.slow
def test_validate_frames_on_dask_gives_the_same_records(variant, tmp_path):
    """--workers: a Dask job per frame (the job carries its time); the records equal the in-process ones."""
    from scenecompiler.runs.animation import validate_frames
    from scenecompiler.validation.scene import ValidateOptions
    opts = ValidateOptions(width=17, height=17)
    here = validate_frames([MOVING], "1,35", opts, progress=False)
    dask = validate_frames([MOVING], "1,35", opts, workers=2, progress=False)
    assert [r.name for r in dask] == [r.name for r in here] == ["moving_light@0001", "moving_light@0035"]
    for a, b in zip(here, dask):
        assert a.status == b.status == PASS and a.options["time"] == b.options["time"]
        assert a.primary_metrics["max_abs"] == pytest.approx(b.primary_metrics["max_abs"], rel=1e-3, abs=1e-9)
    assert dask[0].worker != here[0].worker or dask[1].worker != here[1].worker


# ---------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("args, message", [
    (["--frames", "36"], "frame 36 is outside the stage's time-code range 1:35"),
    (["--frames", "0:3"], "frame 0 is outside"),
    (["--frames", "1:"], "invalid FrameSpec '1:'"),
    (["--frames", "1:5x0"], "stride cannot be zero"),
    (["--frames", "1:2", "--time", "1"], "--time and --frames cannot be used together"),
])
def test_bad_frames_exit_2_with_one_line(variant, tmp_path, capsys, args, message):
    p = write(tmp_path, scene_text(), extra=RANGE)
    out = tmp_path / "o.####.exr"
    assert cli.main(["render", str(p), "-o", str(out), "--width", "8", "--height", "8"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0 and "Traceback" not in err
    assert [f for f in os.listdir(tmp_path) if f.endswith(".exr")] == []  # nothing written


def test_output_placeholder_rules(variant, tmp_path, capsys):
    p = write(tmp_path, scene_text(), extra=RANGE)
    assert cli.main(["render", str(p), "-o", str(tmp_path / "o.exr"), "--frames", "1:2"]) == 2
    assert "exactly one frame placeholder" in capsys.readouterr().err
    assert cli.main(["render", str(p), "-o", str(tmp_path / "o.##.exr")]) == 2
    assert "no --frames" in capsys.readouterr().err
    assert cli.main(["validate", str(p), "--frames", "all", "--width", "8", "--tol", "-1"]) == 2


def test_stage_without_range_warns_once_and_reads_defaults(variant, tmp_path):
    from scenecompiler.runs.animation import render_frames
    p = write(tmp_path, scene_text(intensity="{1: 1, 35: 35}").replace(
        "float inputs:intensity.timeSamples = {1: 1, 35: 35}", "float inputs:intensity = 2"))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = render_frames(str(p), str(tmp_path / "o.####.exr"), "1,5", width=33, height=33, progress=False)
    assert sum("authors no time-code range" in str(x.message) for x in w) == 1
    assert [os.path.basename(r.path) for r in res] == ["o.0001.exr", "o.0005.exr"]
    # intensity has a default value: the same at every frame; the light still moves (its time samples)
    for t in (1, 5):
        x = 0.1 * (t - 1.0)
        assert read_exr(tmp_path / f"o.{t:04d}.exr")[16, 16] == pytest.approx([2.0 * 0.5 * 2 / math.sqrt(x * x + 4)] * 3,
                                                                              rel=2e-6)
    from scenecompiler.util.errors import SceneError
    with pytest.raises(SceneError, match="--frames all needs the stage's time-code range"):
        render_frames(str(p), str(tmp_path / "o.####.exr"), "all", progress=False)


@pytest.mark.slow
def test_render_frames_on_dask(variant, tmp_path, capsys):
    """--workers: a job per frame (each worker reads its frame's time); the same files and values."""
    p = write(tmp_path, scene_text(), extra=RANGE)
    assert cli.main(["render", str(p), "-o", str(tmp_path / "d.####.exr"), "--frames", "1,35", "--width", "33",
                     "--height", "33", "--workers", "2"]) == 0
    assert "2 job" in capsys.readouterr().out
    for t in (1, 35):
        assert read_exr(tmp_path / f"d.{t:04d}.exr")[16, 16] == pytest.approx([centre_value(t)] * 3, rel=2e-6)


def test_bench_frames_in_place_against_rebuilt(variant, tmp_path, capsys):
    """bench --frames: both ways in one run; in place must give the rebuilt images exactly."""
    p = write(tmp_path, scene_text(intensity="{1: 3}", light_xf="{1: (0.5, 2, 0.3)}", cam_xf="{1: (0, 4, 0)}",
                                   kd="{1: (0.5, 0.5, 0.5), 35: (0.1, 0.2, 0.3)}"), extra=RANGE)
    assert cli.main(["bench", str(p), "--frames", "1:3", "--width", "16", "--quick",
                     "--report", str(tmp_path / "b")]) == 0
    assert "live / rebuild" in capsys.readouterr().out
    data = json.loads((tmp_path / "b" / "bench_frames.json").read_text())[0]
    assert data["frames"] == [1.0, 2.0, 3.0] and data["builds"] == 1 and data["updates"] == 2
    assert data["max_abs_diff"] == 0.0 and data["fps"]["live"] > 0 and data["fps"]["rebuild"] > 0


@pytest.mark.parametrize("command", ["validate", "compile", "bench"])
def test_out_of_range_is_exit_2_for_every_command(variant, tmp_path, capsys, command):
    p = write(tmp_path, scene_text(), extra=RANGE)
    extra = {"validate": [], "compile": ["-o", str(tmp_path / "s.####.xml")], "bench": ["--quick"]}[command]
    assert cli.main([command, str(p), "--frames", "34:37", "--width", "8"] + extra) == 2
    err = capsys.readouterr().err.strip()
    assert "frame 36 is outside the stage's time-code range 1:35" in err and "\n" not in err
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".xml")]


def test_geometry_that_vanishes_and_returns(variant, tmp_path):
    """Animated visibility: frame 2 has no shapes (the background-only path), frame 3 has them again
    (a rebuild): every frame validates and renders what the stage shows at that time."""
    from scenecompiler.runs.animation import render_frames, validate_frames
    from scenecompiler.validation.scene import ValidateOptions
    text = scene_text(intensity="{1: 2}", light_xf="{1: (0, 2, 0)}", cam_xf="{1: (0, 4, 0)}")
    text = text.replace('def Xform "W" {', 'def Xform "W" {\n  def Xform "Geo" {\n'
                        '  token visibility.timeSamples = {1: "inherited", 2: "invisible", 3: "inherited"}', 1)
    text = text.replace('  def SphereLight "Key"', '  }\n  def SphereLight "Key"', 1)
    p = write(tmp_path, text, extra=RANGE)
    recs = validate_frames([str(p)], "1:3", ValidateOptions(width=17, height=17), progress=False)
    assert [r.status for r in recs] == [PASS, PASS, PASS]
    res = render_frames(str(p), str(tmp_path / "g.####.exr"), "1:3", width=17, height=17, progress=False)
    imgs = [read_exr(r.path) for r in res]
    assert imgs[0][8, 8] == pytest.approx([0.5 * 2.0] * 3, rel=2e-6)   # kd * C * L.N, light straight above
    assert np.all(imgs[1] == 0.0)                                       # nothing to see: the background
    assert np.array_equal(imgs[2], imgs[0])
