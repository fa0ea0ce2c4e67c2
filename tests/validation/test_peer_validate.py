"""``validate SCENE --image ...``: another renderer's images judged against the float64 reference.

The "other renderer" here is Mitsuba itself: K independent renders of a conformance scene (a RectLight
over a Lambertian floor, scenecompiler/peers/suite.py), each through the pixel centres, written as EXR
files.  Unaltered they must PASS; one light 10% too bright (every image times 1.1: the scene has one
light) must FAIL; a single image gets the "cannot separate noise from bias" wording.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.peers.judge import SINGLE_WORDING, judge_images, summary_line
from scenecompiler.peers.suite import write_case

K, SPP = 6, 16


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    """(scene path, K linear images (H, W, 3) of our own Monte Carlo render, their EXR paths)."""
    from scenecompiler.load import load_scene
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.passes import centre_pass
    from scenecompiler.mitsuba.render import load_checked, write_image
    from scenecompiler.mitsuba.variants import set_variant
    d = tmp_path_factory.mktemp("peer_validate")
    path = write_case("rect", str(d))
    set_variant("auto")
    scene = load_scene(path)
    paths, images = [], []
    for k in range(K):
        mscene = load_checked(scene, BuildOptions(mode="physical", integrator="direct", spp=SPP, seed=1000 + k))
        img = centre_pass(mscene, SPP, 1000 + k)
        p = os.path.join(d, f"ours_{k}.exr")
        write_image(p, img)
        paths.append(p)
        images.append(img)
    return path, images, paths


def _text(path: str) -> str:
    with open(path) as f:
        return f.read()


def _write(d, images, factor: float) -> list[str]:
    from scenecompiler.mitsuba.render import write_image
    out = []
    for k, img in enumerate(images):
        p = os.path.join(d, f"scaled_{factor:g}_{k}.exr")
        write_image(p, np.asarray(img) * factor)
        out.append(p)
    return out


def test_unaltered_renders_pass(renders):
    path, _, paths = renders
    res = judge_images(path, paths, renderer="mitsuba")
    st = res.record.metrics["statistical"]
    assert res.record.status == "PASS", res.record.notes
    assert st["passes"] == K and st["powered"]
    assert "PASS" in summary_line(res)


def test_light_ten_percent_too_bright_fails(renders, tmp_path):
    path, images, _ = renders
    res = judge_images(path, _write(tmp_path, images, 1.1), renderer="mitsuba x 1.1")
    assert res.record.status == "FAIL"
    st = res.record.metrics["statistical"]
    # the measured bias is the 10% put in, to well within the noise
    assert all(abs(b - 0.1) < 0.02 for b in np.array(st["image_mean"]) / np.array(st["reference_mean"]) - 1)


def test_one_percent_too_bright_fails(renders, tmp_path):
    """docs/model.md §5: a 1% bias of the image mean must fail at the default sample count (here K x 16 spp)."""
    path, images, _ = renders
    assert judge_images(path, _write(tmp_path, images, 1.01)).record.status == "FAIL"


def test_single_image_says_it_cannot_separate_noise_from_bias(renders, tmp_path):
    path, images, paths = renders
    res = judge_images(path, paths[:1])
    line = summary_line(res)
    assert "cannot separate noise from bias" in line and SINGLE_WORDING in res.record.criterion
    assert res.record.status == "PASS" and "statistical" not in res.record.metrics
    ratio = res.record.metrics["single_image"]["mean_ratio"]
    assert all(abs(r - 1) < 0.05 for r in ratio)
    bright = judge_images(path, _write(tmp_path, images[:1], 1.1))
    assert bright.record.status == "FAIL"
    assert all(abs(r - 1.1) < 0.05 for r in bright.record.metrics["single_image"]["mean_ratio"])


def test_wrong_size_is_a_one_line_error(renders, tmp_path):
    from scenecompiler.mitsuba.render import write_image
    path, _, _ = renders
    p = os.path.join(tmp_path, "small.exr")
    write_image(p, np.zeros((4, 5, 3), np.float32))
    with pytest.raises(SceneError, match=r"5 x 4 pixels; the scene's camera renders 48 x 36"):
        judge_images(path, [p])


def test_cli_validate_image_line_exit_status_and_report(renders, tmp_path, capsys):
    from scenecompiler import cli
    path, images, paths = renders
    rep = str(tmp_path / "rep")
    args = ["validate", path, "--renderer", "mitsuba", "--report", rep]
    assert cli.main(args + sum((["--image", p] for p in paths), [])) == 0
    out = capsys.readouterr().out
    assert out.startswith("PASS rect: 6 external images (mitsuba)") and f"report: {rep}/report.html" in out
    assert "mitsuba: the mean of 6 external images" in _text(os.path.join(rep, "report.html"))
    images_of = json.loads(_text(os.path.join(rep, "report.json")))["scenes"][0]["images"]
    for kind in ("render_png", "reference_png", "error_png", "values", "mc_z"):
        assert os.path.isfile(os.path.join(rep, images_of[kind]))
    bright = _write(tmp_path, images, 1.1)
    assert cli.main(["validate", path] + sum((["--image", p] for p in bright), [])) == 1
    assert capsys.readouterr().out.startswith("FAIL rect:")
    assert cli.main(["validate", path, "--image", paths[0], "--spp", "4"]) == 2
    assert "--spp does not apply with --image" in capsys.readouterr().err


def test_suite_page_shows_images_side_by_side(renders, tmp_path):
    from scenecompiler.peers.table import Row, markdown_table, write_suite_report
    path, images, paths = renders
    res = judge_images(path, paths, name="rect", renderer="mitsuba")
    row = Row("rect", "RectLight", res.record, "AREA, energy 1")
    page = _text(write_suite_report([row], [res], str(tmp_path)))
    assert page.count("<img") == 3 and "PASS" in page and "report.html" in page
    line = markdown_table([row]).splitlines()[2]
    assert line.startswith("| rect | RectLight | AREA, energy 1 | ") and "| PASS | bias " in line
