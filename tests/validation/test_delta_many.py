"""Many delta lights in physical mode (tests/helpers/delta_scenes.py: 512 point and spot lights over a floor and
9 spheres, some inside or just outside a sphere or just above the floor).

The analytic comparison gets the visibility explanation of docs/model.md §7 "Visibility ambiguity" at
its own (the float64 caster's) hit points, as the aov comparison has at Mitsuba's
(scenecompiler/validation/visibility_check.py: one rule).  Seed 4 at 64 x 64, intensities x 4: 1.54% of the
pixels are over tol in the analytic comparison (a FAIL against its 1%) and 61 of them are shadow-ray
flips at the float32 origin, the same 61 the aov comparison explains; 0.05% are left.
"""
from __future__ import annotations

import numpy as np
import pytest

from helpers.delta_scenes import delta_scene_usda


@pytest.fixture(scope="module")
def many(variant, tmp_path_factory):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = tmp_path_factory.mktemp("delta") / "many.usda"
    path.write_text(delta_scene_usda(4, width=64, height=64, intensity=4.0))
    return str(path), validate_scene(str(path), ValidateOptions())


@pytest.mark.slow
def test_the_analytic_check_explains_float32_shadow_flips(many):
    _, res = many
    a, v = res.metrics["analytic"], res.metrics["aov"]
    assert a["fraction_scaled_over_tol"] > 0.01          # over its 1% without the explanation
    assert a["visibility_explained_pixels"] >= 0.8 * v["visibility_explained_pixels"] > 20
    assert a["fraction_unexplained_over_tol"] <= 0.002
    assert res.passed, res.criterion
    assert "float32 offset explains" in res.criterion.split("analytic")[-1]


def test_the_analytic_reevaluation_is_the_reference_away_from_shadow_edges(many):
    """float32_origin_pixels is reference_image at the same pixels wherever no shadow ray passes near a
    silhouette: on the pixels within tol it agrees with the reference to rounding or, where the shadow ray of
    a dim light flips, by far less than tol."""
    from scenecompiler.load import load_scene
    from scenecompiler.validation.passrule import over_tol
    from scenecompiler.reference import reference_image
    from scenecompiler.reference.visibility import float32_origin_pixels
    from scenecompiler.validation.scene import physical_validation_scene
    path, res = many
    scene, _ = physical_validation_scene(load_scene(path))
    ref = reference_image(scene)
    ok = np.flatnonzero(~over_tol(res.render, ref, 1e-4).reshape(-1))[::16]
    alt = float32_origin_pixels(scene, ok)
    err = np.abs(alt - ref.reshape(-1, 3)[ok]) / np.maximum(1, np.abs(ref.reshape(-1, 3)[ok]))
    # to rounding on most pixels; elsewhere a dim light's shadow ray flips at the float32 origin (measured:
    # 4% of them, 1e-7 to 3e-5, how many depends on the CPU's float32 rounding), and such a flip is the
    # render's own: there the re-evaluation is the render to float32 rounding, and so within tol
    assert np.mean(np.all(err <= 1e-12, axis=1)) > 0.9
    assert np.all(err <= 1e-4)
    flipped = ~np.all(err <= 1e-5, axis=1)
    render = res.render.reshape(-1, 3)[ok][flipped]
    np.testing.assert_allclose(alt[flipped], render, rtol=0, atol=5e-6)


def test_lights_just_outside_a_sphere(variant, tmp_path):
    """64 point and spot lights 1-5 mm outside a sphere (seed 1).  Light L22 is 2.3 mm off Ball6 (r =
    0.552): the float64 segment from the floor point (1.62, 0, 5.71) to it passes 8 um inside the sphere
    (a 6 mm chord 48 mm before the light; the reference's 0 is right).  Mitsuba's float32 ray_test of a
    ray started at the floor point says free there (the render 0.13 too bright, 0.17% of the pixels
    unexplained in the aov check); traced from the light (phong_plugin/shadow_ray.py, docs/model.md §7)
    the sphere test is exact near its origin and the aov check has at most 0.1% left."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = tmp_path / "outside.usda"
    path.write_text(delta_scene_usda(1, lights=64, width=64, height=64, intensity=4.0, only="outside"))
    res = validate_scene(str(path), ValidateOptions())
    assert res.metrics["aov"]["fraction_unexplained_over_tol"] <= 0.001


@pytest.mark.slow
def test_seed_13_shadow_wedges(variant, tmp_path):
    """Seed 13 (512 lights, 64 x 64, intensities x 4): 5 pixels (0.12%) are unexplained in the aov check
    with the delta lights' rays traced from the shading point, none with them traced from the light
    (docs/model.md §7): the same misjudged sphere crossings as above."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = tmp_path / "seed13.usda"
    path.write_text(delta_scene_usda(13, width=64, height=64, intensity=4.0))
    res = validate_scene(str(path), ValidateOptions())
    assert res.metrics["aov"]["fraction_unexplained_over_tol"] <= 0.001
    assert res.passed, res.criterion
