"""The float64 reference with many lights: exact culling (bitwise the same as evaluating every light),
bounded blocks, and agreement with phong_local on the generated many-lights scene."""
from __future__ import annotations

import numpy as np
import pytest

from scenecompiler.bench.lights import lights_scene_usda
from scenecompiler.reference import reference_image, shade_points
from scenecompiler.reference import shading
from scenecompiler.usd import read_stage


@pytest.fixture(scope="module")
def many_lights_scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("lights") / "lights_96.usda"
    path.write_text(lights_scene_usda(96, width=48, height=30))
    return str(path)


@pytest.mark.parametrize("shadows", [False, True])
def test_classic_culling_is_bitwise_exact(many_lights_scene, monkeypatch, shadows):
    from dataclasses import replace
    scene = read_stage(many_lights_scene)
    scene = replace(scene, light_model=replace(scene.light_model, shadows=shadows))
    assert len(scene.lights) == 96 and all(l.attenuation == "smooth" for l in scene.lights)
    culled = reference_image(scene, spp=1, mode="classic")
    monkeypatch.setattr(shading, "CLASSIC_CULLING", False)
    every = reference_image(scene, spp=1, mode="classic")
    assert every.max() > 0.2
    assert np.array_equal(culled.view(np.uint64), every.view(np.uint64))


def test_classic_culling_points_within_r_only(many_lights_scene):
    """_PointBins-free check: the lights culled at a point are farther than r (float64, brute force)."""
    scene = read_stage(many_lights_scene)
    rng = np.random.default_rng(2)
    P = np.column_stack([rng.uniform(-5, 5, 3000), rng.uniform(0, 2, 3000), rng.uniform(-5, 5, 3000)])
    N = np.tile([0.0, 1.0, 0.0], (3000, 1))
    mats = np.zeros(3000, np.int64)
    a = shade_points(scene, P, N, material_ids=mats, mode="classic")
    # the same points one by one (64 points or fewer are never culled: every light is evaluated)
    b = np.concatenate([shade_points(scene, P[k:k + 50], N[k:k + 50], material_ids=mats[k:k + 50], mode="classic")
                        for k in range(0, 3000, 50)])
    assert np.array_equal(a, b)
    assert (a > 0).any()


def test_reference_matches_phong_local_with_many_lights(many_lights_scene):
    from scenecompiler.validate import ValidateOptions, validate_scene
    res = validate_scene(many_lights_scene, ValidateOptions(mode="classic"))
    assert res.passed, res.metrics[res.primary]
    assert res.metrics["aov"]["max_scaled_error"] < 1e-4
