"""The float64 reference with many lights: exact culling (bitwise the same as evaluating every light),
bounded blocks, and agreement with phong_local on the generated many-lights scene."""
from __future__ import annotations

import numpy as np
import pytest

from scenecompiler.bench.lights import lights_scene_usda
from scenecompiler.reference import reference_image, shade_points
from scenecompiler.reference import classic
from scenecompiler.usd import read_stage


@pytest.fixture(scope="module")
def many_lights_scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("lights") / "lights_96.usda"
    path.write_text(lights_scene_usda(96, width=48, height=30))
    return str(path)


@pytest.mark.parametrize("shadows", [False, True])
def test_classic_culling_is_bitwise_exact(many_lights_scene, shadows):
    from dataclasses import replace
    scene = read_stage(many_lights_scene)
    scene = replace(scene, light_model=replace(scene.light_model, shadows=shadows))
    assert len(scene.lights) == 96 and all(l.attenuation == "smooth" for l in scene.lights)
    culled = reference_image(scene, spp=1, mode="classic")
    every = reference_image(scene, spp=1, mode="classic", classic_culling=False)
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
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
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


def _varied(scene):
    """The many-lights scene with every kind of light parameter the batched path groups by: linear /
    quadratic / smooth radii, ambient, diffuse and specular colours, cones (180: none, no softness,
    exponent 0), unbounded lights breaking the runs, a directional light, a light at a shading point
    (d = 0), and Phong and Blinn materials with different exponents."""
    from dataclasses import replace

    from scenecompiler.model import Light
    lights = []
    for k, l in enumerate(scene.lights):
        kw = [{}, dict(attenuation="linear", radius=1.5), dict(attenuation="quadratic", radius=3.0, ambient=(0.05, 0.02, 0.0)),
              dict(diffuse=(0.3, 0.6, 0.1), specular=(1.0, 0.2, 0.2)), dict(cutoff_angle=180.0) if l.kind == "spot" else {},
              dict(attenuation="none", color=(0.01, 0.01, 0.01)), dict(spot_exponent=0.0, softness=0.0, cutoff_angle=25.0)
              if l.kind == "spot" else dict(radius=0.7), dict(attenuation="inverse_square", color=(0.02, 0.02, 0.02))][k % 8]
        lights.append(replace(l, **kw))
    lights.append(Light("/Sun", "directional", color=(0.05, 0.05, 0.05), direction=(0.0, -0.8, 0.6)))
    lights.append(replace(scene.lights[0], prim_path="/AtPoint", position=(0.25, 0.0, 0.25)))
    shapes = [replace(s, material=replace(s.material, ks=(0.4, 0.4, 0.4), exponent=12.0 + i, lobe="blinn"))
              if i % 2 else s for i, s in enumerate(scene.shapes)]
    return replace(scene, lights=tuple(lights), shapes=tuple(shapes))


@pytest.mark.parametrize("shadows", [False, True])
def test_batched_light_runs_are_bitwise_every_light_everywhere(many_lights_scene, monkeypatch, shadows):
    """Runs of culled lights evaluated together (shade's ``classic_batch``) give bitwise the image of the plain
    loop over every light at every point (no culling, no batches), terms included."""
    from dataclasses import replace
    scene = _varied(read_stage(many_lights_scene))
    scene = replace(scene, light_model=replace(scene.light_model, shadows=shadows, ambient=(0.02, 0.02, 0.02)))
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-4, 4, 4000), np.zeros(4000), rng.uniform(-4, 4, 4000)])
    P[0] = (0.25, 0.0, 0.25)  # the /AtPoint light's position: d = 0
    N = np.tile([0.0, 1.0, 0.0], (4000, 1))
    mats = rng.integers(0, len(scene.materials), 4000)
    monkeypatch.setattr(classic, "_PAIR_BATCH", 500)  # several batches per run
    batched = shade_points(scene, P, N, material_ids=mats, mode="classic", terms=True)
    image = reference_image(scene, spp=1, mode="classic")
    every = shade_points(scene, P, N, material_ids=mats, mode="classic", terms=True, classic_culling=False)
    every_image = reference_image(scene, spp=1, mode="classic", classic_culling=False)
    assert every["total"].max() > 0.2 and np.count_nonzero(every["specular"]) > 100
    for k in every:
        assert np.array_equal(batched[k].view(np.uint64), every[k].view(np.uint64)), k
    assert np.array_equal(image.view(np.uint64), every_image.view(np.uint64))
