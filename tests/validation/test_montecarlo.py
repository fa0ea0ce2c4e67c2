"""Physical validation of extended sources: a Monte Carlo render judged by the statistical rule
(docs/model.md §5; scenecompiler/validation/montecarlo.py)."""
from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.validation import montecarlo
from scenecompiler.load import load_scene
from scenecompiler.reference.pixels import silhouettes
from scenecompiler.validation.scene import ValidateOptions, validate_scene
from helpers.paths import ROOT  # noqa: E402
from helpers.paths import DATA  # noqa: E402

AREA = os.path.join(ROOT, "scenes_usd", "area_light.usda")
PHYSICAL = ValidateOptions(mode="physical")


def test_an_area_light_scene_is_compared_statistically_and_passes(variant):
    r = validate_scene(AREA, PHYSICAL)
    st = r.metrics["statistical"]
    assert r.status == "PASS", (st["reasons"], r.notes)
    assert st["powered"] and st["min_detectable_bias"] <= 0.01 and st["integrator"] == "direct"
    assert all(abs(b) < 0.003 for b in st["bias_rel"])
    # the record's images are the whole physical image: the extended sources' part is not black
    assert float(r.reference.mean()) > 0.01 and abs(float(r.render.mean()) / float(r.reference.mean()) - 1) < 0.01
    assert "statistical rule" in r.criterion and not r.left_out


@pytest.mark.slow
def test_a_render_one_percent_too_bright_fails(variant, monkeypatch):
    """kd scaled by 1.01 in the Monte Carlo render only (the reference keeps kd): a 1% bias must fail."""
    build = montecarlo.build_scene

    def brighter(scene, opts):
        shapes = tuple(replace(s, material=replace(s.material, kd=tuple(1.01 * k for k in s.material.kd)))
                       for s in scene.shapes)
        return build(replace(scene, shapes=shapes), opts)

    monkeypatch.setattr(montecarlo, "build_scene", brighter)
    r = validate_scene(AREA, PHYSICAL)
    st = r.metrics["statistical"]
    assert r.status == "FAIL" and st["status"] == "fail"
    assert all(b == pytest.approx(0.01, abs=0.004) for b in st["bias_rel"])
    assert any("image mean" in n or "bias" in n for n in st["reasons"])
    # confirmed twice, with 4x and 16x the samples: a real bias stays
    assert len(st["failed_at_spp"]) == 2 and st["spp"] == 16 * st["failed_at_spp"][0]


def test_a_failure_that_does_not_persist_with_more_samples_is_not_the_verdict(variant, monkeypatch):
    """The last render before the first verdict 5% too bright: rendered again with 4x the samples, the check
    passes, and the record and the notes say that the first one failed (docs/model.md §5)."""
    build = montecarlo.build_scene
    calls = []

    def first_brighter(scene, opts):
        calls.append(opts.spp)
        # the first render powered for a 1% bias (area_light.usda at 64 x 48: 64 spp per pass)
        if opts.spp == 64:
            scene = replace(scene, shapes=tuple(replace(s, material=replace(s.material, kd=tuple(
                1.05 * k for k in s.material.kd))) for s in scene.shapes))
        return build(scene, opts)

    monkeypatch.setattr(montecarlo, "build_scene", first_brighter)
    r = validate_scene(AREA, replace(PHYSICAL, width=64, height=48))
    st = r.metrics["statistical"]
    assert calls[-2:] == [64, 256], calls
    assert r.status == "PASS", st["reasons"]
    first = 64 * st["passes"]
    assert st["failed_at_spp"] == [first] and st["spp"] == 4 * first
    assert any(f"failed at {first} spp" in n for n in r.notes)


ONE_PIXEL_BALL = """#usda 1.0
(
    upAxis = "Z"
)
def Sphere "Ball" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{
    double radius = 0.2
    rel material:binding = </Looks/M>
    double3 xformOp:translate = (-0.31, 1.26, 0.01)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DomeLight "Dome"
{
    color3f inputs:color = (0.8, 1.0, 0.96)
    float inputs:intensity = 2.75
}
def Camera "Cam"
{
    double3 xformOp:translate = (0, 0, 9)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Scope "Looks"
{
    def Material "M"
    {
        token outputs:surface.connect = </Looks/M/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
            color3f inputs:specularColor = (0.5, 0.5, 0.5)
            float inputs:shininess = 165
            token inputs:lobe = "blinn"
            token outputs:surface
        }
    }
}
def RenderSettings "Settings"
{
    token phong:mode = "physical"
    rel camera = </Cam>
    int2 resolution = (16, 12)
}
"""


def test_a_ball_inside_one_pixel_is_compared_at_the_pixel_centre(variant, tmp_path, monkeypatch):
    """A glossy ball (Blinn n = 165) under a dome that fills about one pixel of a 16 x 12 image (found
    by fuzzing): its radiance varies strongly across that pixel, and a sliver of the pixel sees the
    dome, missed by the silhouette probes.  The reference evaluates the pixel centre; a render that
    averages the pixel's area (mi.render's box filter) is 0.05-0.07% darker in the image mean, at
    z = -6 to -8 on every seed, and fails.  Rendered through the pixel centres (docs/model.md §5) it
    is explained by its noise.  At 16 spp per pass from the start: a bias 15x under the 1% that the
    check must detect shows only with more samples than the check needs for 1%."""
    p = tmp_path / "ball.usda"
    p.write_text(ONE_PIXEL_BALL)
    ext = montecarlo.extended_scene(load_scene(str(p), mode="physical"))
    for seed in (0, 1):
        st = montecarlo.check_extended(ext, seed=seed, spp=16).stat
        assert st.passed, st.reasons
        assert all(abs(z) < 3.0 for z in st.bias_z)
    render = montecarlo.render_passes
    monkeypatch.setattr(montecarlo, "render_passes", lambda *a, **k: render(*a, **{**k, "pixel_centres": False}))
    st = montecarlo.check_extended(ext, seed=0, spp=16).stat
    assert not st.passed and all(b < -3e-4 for b in st.bias_rel) and all(z < -5.0 for z in st.bias_z)


def test_delta_lights_alone_need_no_statistics(variant):
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "14_physical.usda"), PHYSICAL)
    assert "statistical" not in r.metrics and r.status == "PASS"


def test_silhouettes_mark_outlines_only(tmp_path):
    """A sphere on an empty background: probes disagree only on its outline."""
    p = tmp_path / "ball.usda"
    p.write_text('''#usda 1.0
(
    upAxis = "Y"
)
def Sphere "Ball"
{
    double radius = 1
}
def Camera "Cam"
{
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    float focalLength = 35
    float horizontalAperture = 20.955
    float verticalAperture = 20.955
}
def Scope "Render"
{
    def RenderSettings "Settings"
    {
        rel camera = </Cam>
        int2 resolution = (48, 48)
    }
}
''')
    with pytest.warns(RuntimeWarning):  # no light: rendered black, said once
        s = load_scene(str(p))
    sil = silhouettes(s)
    assert sil.shape == (48, 48) and not sil[24, 24] and not sil[0, 0]
    # the outline: a ring of pixels, about the circumference in pixels (radius r_px ~ 48 * tan(asin(1/5)) / ...)
    ys, xs = np.nonzero(sil)
    rad = np.hypot(xs + 0.5 - 24, ys + 0.5 - 24)
    assert sil.sum() > 20 and np.ptp(rad) < 3.0


def test_the_summary_line_survives_undefined_statistics():
    """A black reference makes the relative bias undefined (None in the record): still one line, no crash
    (found by fuzzing: a mutated scene whose extended part was black gave exit 3), and it gives the
    absolute bias instead of "+nan%"."""
    from scenecompiler.commands.validate import record_line
    from scenecompiler.validation.record import ValidationRecord
    st = {"spp": 256, "bias_rel": [None, None, None], "bias": [0.0, -2e-3, 1e-3], "exceed_share": [0.0, 0.0, 0.0],
          "allowed_share": [0.02] * 3}
    r = ValidationRecord(name="s", scene="/s.usda", status="PASS", mode="physical", primary="aov", tol=1e-4,
                         metrics={"aov": {"max_abs": 0.0, "rmse": 0.0, "psnr": None}, "statistical": st})
    line = record_line(r, "/s.usda")
    # the absolute bias where the relative one has no scale
    assert line.startswith("PASS /s.usda") and "image-mean bias -0.002 (the reference's mean is 0)" in line
    assert "nan" not in line


def test_an_authored_normal_toward_a_source_behind_the_face_is_lit_in_both(variant):
    """A floor (geometric normal +Y) with an authored normal tilted 60 degrees toward +X, and a
    SphereLight below the floor's plane but on the authored normal's side: Mitsuba's `direct` lights
    it (its shadow rays leave along the geometric normal, toward the light's side), and so must the
    reference: the delta lights' two-ray shadow rule (reference/shading.py) applies to extended
    sources too.  With the first ray alone (from p + eps*N, which crosses the floor to reach the
    light) the reference was black: a +48% image-mean bias, every pixel beyond the noise."""
    src = os.path.join(DATA, "authored_normal_sphere_light.usda")
    res = validate_scene(src, ValidateOptions(mode="physical"))
    assert res.status == "PASS", res.record.criterion
    assert float(np.mean(res.reference)) > 0.01   # lit, not black: the light is seen through the normal
