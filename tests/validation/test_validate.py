"""The cross-check harness end to end: validate passes on a good scene, fails on a wrong parameter,
its HTML and JSON agree, and the two reference paths agree."""
from __future__ import annotations

import json
import os

import numpy as np

from scenecompiler import cli
from scenecompiler.reference import reference_image, shade_points
from scenecompiler.reference.camera import camera_rays
from scenecompiler.reference.caster import cast
from scenecompiler.validation.scene import ValidateOptions, validate_scene
from helpers.paths import ROOT  # noqa: E402

SCENES = os.path.join(ROOT, "scenes_usd")

DEFAULT = os.path.join(SCENES, "default.usda")
SMALL = ValidateOptions(width=64, height=48)


def test_default_scene_passes(variant, tmp_path):
    rc = cli.main(["validate", DEFAULT, "--width", "64", "--height", "48", "--report", str(tmp_path)])
    assert rc == 0
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["passed"] is True
    s = data["scenes"][0]
    assert s["metrics"]["aov"]["max_abs"] <= s["tol"]
    assert s["metrics"]["analytic"]["fraction_over_tol"] <= 0.01
    html = (tmp_path / "report.html").read_text()
    # The HTML shows the same numbers as the JSON (formatted to 6 significant digits).
    for key in ("max_abs", "rmse"):
        v = s["metrics"]["aov"][key]
        assert f"{v:.6g}" in html
    assert html.count("data:image/png;base64,") >= 3  # render, reference, error map: self-contained
    assert "src=\"http" not in html


def test_wrong_exponent_fails_with_worst_pixel(variant, tmp_path, monkeypatch, capsys):
    """An exponent off by one in the compiled scene (not in the model) must be caught."""
    from scenecompiler.mitsuba import build
    real = build.material_dict

    def off_by_one(m, **kw):
        d = real(m, **kw)
        if "exponent" in d:
            d["exponent"] = d["exponent"] + 1.0
        return d
    monkeypatch.setattr(build, "material_dict", off_by_one)
    rc = cli.main(["validate", DEFAULT, "--width", "64", "--height", "48", "--report", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 1
    assert "FAIL" in out and "worst pixel" in out
    s = json.loads((tmp_path / "report.json").read_text())["scenes"][0]
    m = s["metrics"]["aov"]
    assert m["max_abs"] > s["tol"]
    x, y = m["worst_pixel"]
    assert 0 <= x < 64 and 0 <= y < 48


def test_two_reference_paths_agree_in_float64(variant):
    """Analytic caster positions fed to the AOV-path shading give the analytic image to 1e-9."""
    from scenecompiler.usd import read_stage
    scene = read_stage(DEFAULT, width=48, height=36)
    rays = camera_rays(scene.camera, 1)
    hits = cast(scene, rays.origins.reshape(-1, 3), rays.directions.reshape(-1, 3))
    ids = np.where(hits.hit, hits.shape_index, -1)
    pos = np.where(hits.hit[:, None], hits.position, 0.0)
    nrm = np.where(hits.hit[:, None], hits.shading_normal, 0.0)
    via_points = shade_points(scene, pos, nrm, ids).reshape(36, 48, 3)
    direct = reference_image(scene)
    assert hits.hit.sum() > 100
    np.testing.assert_allclose(via_points, direct, rtol=0, atol=1e-9)


def test_every_result_field_is_json(variant):
    r = validate_scene(DEFAULT, SMALL)
    json.dumps(r.record.to_dict())
    assert r.passed and r.mode == "classic" and r.spp == 1


def test_bad_tolerance_is_exit_2(capsys):
    assert cli.main(["validate", DEFAULT, "--tol", "-1"]) == 2
    assert "--tol" in capsys.readouterr().err


def test_classic_validation_loads_the_scene_once(variant, monkeypatch):
    """The AOV reference renders the loaded scene of the classic render (loading N emitters is what grows
    with the light count): one load per validation, and the same reference as from a scene of its own."""
    from scenecompiler.validation import scene as v
    from scenecompiler.mitsuba import render
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.usd import read_stage
    loads = []
    real = render.load_built
    monkeypatch.setattr(render, "load_built", lambda b: loads.append(b) or real(b))
    monkeypatch.setattr(v, "load_built", lambda b: loads.append(b) or real(b))
    r = validate_scene(DEFAULT, SMALL)
    assert r.passed and len(loads) == 1
    scene = read_stage(DEFAULT, width=64, height=48)
    opts = BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0)
    rendered = render.render_scene(scene, opts)
    assert rendered.mscene is not None and len(loads) == 2
    shared, _, _ = v._aov_reference(scene, opts, "classic", rendered=rendered)
    assert len(loads) == 2
    own, _, _ = v._aov_reference(scene, opts, "classic")
    assert len(loads) == 3
    assert np.array_equal(shared, own) and np.array_equal(shared, r.reference)


def test_physical_validation_reuses_the_render_only_where_the_hits_are_the_same(variant, monkeypatch):
    """Physical mode: the AOV reference renders the physical render's loaded scene (no second load of N
    emitters) when the classic build would have the same camera and shapes; not with an area light (a
    shape only in the physical build) nor an emissive shape (an emitter on it). The reference is the one
    a classic build of its own gives."""
    from dataclasses import replace

    from scenecompiler.validation import scene as v
    from scenecompiler.mitsuba import render
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.usd import read_stage
    loads = []
    real = render.load_built
    monkeypatch.setattr(render, "load_built", lambda b: loads.append(b) or real(b))
    monkeypatch.setattr(v, "load_built", lambda b: loads.append(b) or real(b))
    r = validate_scene(DEFAULT, ValidateOptions(mode="physical", width=64, height=48))
    assert r.passed and len(loads) == 1
    scene, _ = v.physical_validation_scene(read_stage(DEFAULT, width=64, height=48, mode="physical"))
    popts = BuildOptions(mode="physical", integrator="direct", spp=1, seed=0)
    rendered = v.render_per_light(scene, popts)
    shared, _, _ = v._aov_reference(scene, popts, "physical", rendered=rendered)
    own, _, _ = v._aov_reference(scene, popts, "physical")
    assert np.array_equal(shared, own) and np.array_equal(shared, r.deterministic[1] if r.deterministic else r.reference)
    classic = build_scene(scene, BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0))
    assert v._same_hits(classic, rendered.built, scene)
    glowing = replace(scene, shapes=(replace(scene.shapes[0], material=replace(
        scene.shapes[0].material, emission=(1.0, 0.5, 0.25))),) + scene.shapes[1:])
    for other in (glowing, read_stage(os.path.join(SCENES, "area_light.usda"), width=32, mode="physical")):
        c = build_scene(other, BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0))
        p = build_scene(other, popts)
        assert not v._same_hits(c, p, other)


def test_the_summary_line_says_when_the_analytic_reference_was_skipped():
    """A scene too large for the float64 caster is compared at the aov hit points only; the one-line
    summary says so (it was only in the report's notes)."""
    from scenecompiler.commands.validate import record_line
    from scenecompiler.validation.record import ValidationRecord
    note = ("analytic reference skipped: reference caster: 3072 rays x 100352 triangles = 3.08e+08 "
            "ray-triangle tests exceed its budget of 2e+08 (no BVH)")
    r = ValidationRecord(name="s", scene="/s.usda", status="PASS", mode="classic", primary="aov", tol=1e-4,
                         metrics={"aov": {"max_abs": 1e-7, "rmse": 1e-8, "psnr": 150.0}}, notes=(note,))
    assert record_line(r, "/s.usda").endswith("; analytic reference skipped (see the notes)")
    both = ValidationRecord(name="s", scene="/s.usda", status="PASS", mode="classic", primary="aov", tol=1e-4,
                            metrics={"aov": {"max_abs": 1e-7}, "analytic": {"max_abs": 1e-7}})
    assert "skipped" not in record_line(both, "/s.usda")


def test_each_pass_rule_allowance_is_one_option_of_the_same_name():
    """judge's allowances (visibility_fraction, silhouette_fraction) are ValidateOptions fields of the same name
    and default: one name for one setting, from the API's options dict to the pass rule."""
    import dataclasses
    import inspect

    import pytest

    from scenecompiler.validation.passrule import judge
    from scenecompiler.validation.pipeline import validate_options

    fields = {f.name: f.default for f in dataclasses.fields(ValidateOptions)}
    allowances = {n: p.default for n, p in inspect.signature(judge).parameters.items() if n.endswith("_fraction")}
    assert set(allowances) == {"visibility_fraction", "silhouette_fraction"}
    for name, default in allowances.items():
        assert fields.get(name, "missing") == default, name
    assert validate_options({"visibility_fraction": 0.25}).visibility_fraction == 0.25
    with pytest.raises(ValueError, match="shadow_fraction"):
        validate_options({"shadow_fraction": 0.25})
