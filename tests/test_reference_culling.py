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


@pytest.mark.parametrize("batch", [1, 64, 1 << 22])
def test_within_each_is_brute_force_within_r(monkeypatch, batch):
    """PointBins.within_each (all lights in a few numpy passes, candidates in batches) gives each light
    exactly the points at float64 distance < r, ascending (brute force over every point), as within()."""
    from scenecompiler.reference import point_bins
    monkeypatch.setattr(point_bins, "CANDIDATE_BATCH", batch)
    rng = np.random.default_rng(7)
    for trial in range(12):
        P = rng.normal(size=(int(rng.integers(65, 2500)), 3)) * rng.uniform(0.2, 8.0, 3)
        if trial % 3 == 0:
            P[:, 1] = 0.0  # a flat floor: one row of cells
        C = rng.normal(size=(40, 3)) * 5.0
        R = rng.uniform(0.0, 3.0, 40) ** 2
        R[::9] = 0.0  # no points (the caller reports r <= 0 before asking)
        bins = point_bins.PointBins(P, float(np.median(R)))
        got = list(bins.within_each(C, R))
        assert len(got) == len(C)
        for c, r, idx in zip(C, R, got):
            v = P - c
            expect = np.nonzero(np.sqrt(np.einsum("ij,ij->i", v, v)) < r)[0]
            assert np.array_equal(idx, expect)
            if r > 0:
                assert np.array_equal(idx, bins.within(c, r))
        assert sum(i.size for i in got) > 0
