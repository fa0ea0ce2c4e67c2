"""Every example scene in scenes_usd/ (the lecture's figures and the default) passes validate
(or is INCOMPLETE, naming exactly what the reference leaves out)."""
from __future__ import annotations

import glob
import os

import numpy as np
import pytest

from scenecompiler.validation.scene import ValidateOptions, validate_scene
from helpers.shipped import SCENES  # noqa: E402,F401
from helpers.paths import ROOT  # noqa: E402

#: every shipped scene: the lecture's, the top-level ones, the bench's and the animated ones; all but
#: the default scene are slow (run with --slow, as CI does)
QUICK = {"default.usda"}
SCENE_PARAMS = [pytest.param(p, id=os.path.basename(p),
                             marks=() if os.path.basename(p) in QUICK else pytest.mark.slow) for p in SCENES]


def test_the_lecture_series_is_complete():
    names = {os.path.basename(p) for p in SCENES}
    for required in ("01_ambient_only", "02_diffuse_point", "03_diffuse_directional", "04_specular_n5",
                     "04_specular_n50", "04_specular_n500", "05_multiple_lights", "06_attenuation_four",
                     "07_attenuation_gl", "08_spot", "09_open_surface_one_sided", "09_open_surface_two_sided",
                     "10_viewer_local", "10_viewer_infinite", "11_opengl_example", "12_preview_surface",
                     "13_display_color", "14_physical"):
        assert required + ".usda" in names


#: Shipped scenes whose light is not all in the reference: what INCOMPLETE must name (docs/model.md §5).
LEFT_OUT: dict = {}


@pytest.mark.parametrize("path", SCENE_PARAMS)
def test_scene_validates(variant, path):
    r = validate_scene(path, ValidateOptions())
    m = r.metrics[r.primary]
    expected = LEFT_OUT.get(os.path.basename(path), [])
    assert r.status == ("INCOMPLETE" if expected else "PASS"), (r.criterion, m["max_abs"], m["worst_pixel"],
                                                                 r.left_out)
    assert len(r.left_out) == len(expected) and all(e in x for e, x in zip(expected, r.left_out)), r.left_out
    assert m["nan_pixels"] == 0 and m["inf_pixels"] == 0
    # Not a black image: every scene shows something lit.
    assert float(np.max(r.render)) > 0.05


#: Shipped scenes that do not pass in a mode, and why (each is an open problem, not a tolerance).
#: (09_open_surface_two_sided physical was one, 0.23% of pixels at the terminator of its smooth normals,
#: until the reference's two-ray shadow rule; it passes with max error 5e-10 now.)
KNOWN: dict = {}


#: (scene, mode) -> what INCOMPLETE must name there: the classic model has no environment, so a
#: textured DomeLight lights a classic render that no reference of classic mode holds (docs/model.md §5).
LEFT_OUT_IN: dict = {("dome_exr.usda", "classic"): ["DomeLight </Sky> with a latlong texture"]}

#: Scenes whose statistical check cannot reach the 1% promise of docs/model.md §5, and why (the record
#: says so too: ``powered`` false, with its ``min_detectable_bias``).
#: (04_specular_n500 was, at 1.4%, until the dome's specular integral got nodes that follow the lobe: 0.30% now.)
UNDERPOWERED: dict = {
    ("dome_exr.usda", "physical"): "an EXR sky whose bright texels cover a few pixels of a 64-pixel image: the "
                                   "image mean's noise allows 19% at this size (at 160 pixels, 4096 spp: "
                                   "bias +0.075%, powered; docs/gallery/features.md)",
}


@pytest.mark.parametrize("mode", ["classic", "physical"])
@pytest.mark.parametrize("path", SCENE_PARAMS)
def test_scene_validates_in_both_modes(variant, path, mode):
    """Every shipped scene in both modes (64 pixels wide, to keep the suite short): PASS, or INCOMPLETE
    naming exactly what the reference leaves out.  In physical mode the extended sources (domes, area
    lights) are checked by the statistical rule, delta lights and emission deterministically."""
    name = os.path.basename(path)
    if (name, mode) in KNOWN:
        pytest.xfail(KNOWN[(name, mode)])
    r = validate_scene(path, ValidateOptions(mode=mode, width=64))
    expected = LEFT_OUT_IN.get((name, mode), LEFT_OUT.get(name, []) if mode == "physical" else [])
    st = r.metrics.get("statistical", {})
    assert r.status == ("INCOMPLETE" if expected else "PASS"), (r.criterion, r.metrics[r.primary]["max_abs"],
                                                                 st.get("reasons"), r.left_out)
    assert len(r.left_out) == len(expected) and all(e in x for e, x in zip(expected, r.left_out)), r.left_out
    if st and (name, mode) not in UNDERPOWERED:
        assert st["powered"], st["min_detectable_bias"]


def _scene(name):
    from scenecompiler.usd import read_stage
    return read_stage(os.path.join(ROOT, "scenes_usd", "lecture", name + ".usda"))


def test_specular_series_differs_only_in_n():
    a, b, c = (_scene(f"04_specular_n{n}") for n in (5, 50, 500))
    assert [s.shapes[0].material.exponent for s in (a, b, c)] == [5, 50, 500]


def test_opengl_example_matches_the_lecture():
    s = _scene("11_opengl_example")
    (light,) = s.lights
    assert light.position == pytest.approx((0, -10, 0))
    assert light.ambient == pytest.approx((0.1,) * 3)
    assert light.diffuse_color == pytest.approx((0.9,) * 3)
    assert light.specular_color == pytest.approx((1,) * 3)
    m = s.shapes[0].material
    assert m.ka == pytest.approx((1, 0, 0)) and m.kd == pytest.approx((1, 0, 0)) and m.ks == pytest.approx((1, 1, 1))
    assert m.exponent == 50 and m.lobe == "blinn"
    assert s.light_model.local_viewer and not s.light_model.two_sided


def test_one_and_two_sided_differ_on_back_faces(variant):
    one = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "09_open_surface_one_sided.usda"))
    two = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "09_open_surface_two_sided.usda"))
    assert np.abs(one.render - two.render).max() > 0.1


def test_local_and_infinite_viewer_differ(variant):
    loc = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "10_viewer_local.usda"))
    inf = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "10_viewer_infinite.usda"))
    assert np.abs(loc.render - inf.render).max() > 0.05


def test_physical_multi_light_validation_is_deterministic(variant):
    """8 lights, physical mode: phong_direct sums every light (no light-selection noise), so the render matches
    the float64 direct-lighting reference to float precision away from shadow terminators."""
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "bench", "eight_lights.usda"), ValidateOptions())
    m = r.metrics["aov"]
    assert r.mode == "physical" and "all 8 delta lights" in r.integrator   # one phong_direct render (was: 8 renders)
    assert m["rmse"] < 1e-3 and m["fraction_over_tol"] < 1e-3
    err = np.abs(r.render - r.reference).max(axis=-1)
    assert np.median(err) < 1e-6


def test_physical_blinn_lobe_matches_the_reference(variant, tmp_path):
    """lobe = blinn in physical mode: the BSDF's exactly normalised Blinn lobe against the reference's."""
    src = open(os.path.join(ROOT, "scenes_usd", "lecture", "14_physical.usda")).read()
    assert "float inputs:shininess = 40" in src
    p = tmp_path / "blinn.usda"
    p.write_text(src.replace("float inputs:shininess = 40", 'float inputs:shininess = 40\n                token inputs:lobe = "blinn"'))
    r = validate_scene(str(p), ValidateOptions())
    assert r.passed and r.metrics["aov"]["max_abs"] < 1e-5
    phong = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "14_physical.usda"), ValidateOptions())
    assert np.abs(phong.render - r.render).max() > 1e-3  # the lobe really changed
