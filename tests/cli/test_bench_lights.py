"""``scenecompiler bench --lights``: the generated many-lights scene and the command end to end (small)."""
from __future__ import annotations

import json
import os

import pytest

from scenecompiler.bench.lights import LIGHT_RADIUS, floor_side, lights_scene_usda
from scenecompiler.cli import main


def test_generated_scene_has_what_the_bench_promises(tmp_path):
    from scenecompiler.usd import read_stage
    p = tmp_path / "l.usda"
    p.write_text(lights_scene_usda(40, width=64, height=40))
    s = read_stage(str(p))
    assert len(s.lights) == 40 and {l.kind for l in s.lights} == {"point", "spot"}
    assert all(l.attenuation == "smooth" and l.radius == pytest.approx(LIGHT_RADIUS) for l in s.lights)
    assert len(s.shapes) == 10 and s.light_model.shadows
    assert (s.camera.width, s.camera.height) == (64, 40)
    h = floor_side(40) / 2
    assert all(abs(l.position[0]) <= h and abs(l.position[2]) <= h and 0.3 <= l.position[1] <= 1.5 for l in s.lights)
    spots = [l for l in s.lights if l.kind == "spot"]
    assert all(l.direction[1] < -0.9 for l in spots)        # aimed down, within 20 degrees
    assert lights_scene_usda(40, width=64, height=40) == p.read_text()   # deterministic


@pytest.mark.slow
def test_bench_lights_command(tmp_path, capsys, variant):
    rc = main(["bench", "--variant", variant, "--lights", "2,8", "--width", "32", "--repeats", "1", "--physical-max", "2",
               "--raycast-width", "48", "--no-progress", "--report", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "| lights |" in out and "ratio to 8 lights" in out
    res = json.loads((tmp_path / "lights.json").read_text())
    rows = {r["lights"]: r for r in res["rows"]}
    assert set(rows) == {2, 8} and res["variant"] == variant and variant in out
    assert "validate_physical" in rows[2] and "validate_physical" not in rows[8]
    assert rows[8]["ratios"]["render"] == 1.0 and rows[2]["ratios"]["validate_physical"] == 1.0
    assert rows[2]["classic_passed"] and rows[8]["classic_passed"]
    assert all(rows[n][k] > 0 for n in rows for k in ("compile", "render", "reference_aov", "validate_classic"))
    assert os.path.getsize(tmp_path / "lights.png") > 1000
    rcast = res["raycast"]
    assert (rcast["width"], rcast["height"], rcast["lights"], rcast["shadows"]) == (48, 48, 8, False)
    assert rcast["ratio"] == rcast["phong_local_s"] / rcast["raycast_s"] and "bare ray cast" in out
    assert rcast["ratio_mitsuba_pass"] == rcast["phong_local_mitsuba_pass_s"] / rcast["raycast_s"]
    assert "Mitsuba's own render pass" in out


@pytest.mark.parametrize("argv", [["bench", "--lights", "0"], ["bench", "--lights", "a,b"],
                                  ["bench", "--lights", "4", "scene.usda"], ["bench"],
                                  ["bench", "--lights", "4", "--raycast-width", "-1"],
                                  ["bench", "--lights", "4", "--variant", "llvm_ad_rgb,scalar_rgb"]])
def test_bench_lights_bad_input(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err
