"""``render``'s Monte Carlo estimate is unbiased at the spp a user asks for (docs/model.md §5).

The expectation is independent of the code under test: Mitsuba's ``independent`` sampler, set in
the test on the scene dict, at 2,048 spp (8 renders of 256 with their own seeds).  ``render``'s image
mean must agree with it within 4 standard errors of the difference; the standard errors come from
the spread of the 8 reference renders (a render of n spp has sd(256 spp) * sqrt(256 / n)).

scenes_usd/lecture/14_physical.usda (one point light, ``path``) at 48 x 48: with Mitsuba's jittered
``stratified`` sampler ``render`` was -1.9% off at 4 spp (z = -6.0) and +0.46% at 256 spp (16
passes of 16; z = +11); with ``independent`` within 2 standard errors at both.

Also: ``render``'s passes are validation's passes (the same loop, sampler, spp per pass and seeds),
and ``compile``'s XML carries the same sampler.
"""
from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
from helpers.paths import ROOT  # noqa: E402

SCENE = os.path.join(ROOT, "scenes_usd", "lecture", "14_physical.usda")
SIZE = 48
REF_RENDERS, REF_SPP = 8, 256


@pytest.fixture(scope="module")
def expected(variant):
    """(scene model, image mean of a 2,048 spp independent render, sd of one 256 spp render's mean)."""
    import mitsuba as mi
    from scenecompiler.load import load_scene
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.mitsuba.loading import load_built
    scene = load_scene(SCENE, width=SIZE, height=SIZE)
    built = build_scene(scene, BuildOptions(mode="physical", integrator="path", spp=REF_SPP))
    sensor = dict(built.plugins["sensor"], sampler={"type": "independent", "sample_count": REF_SPP})
    ms = load_built(replace(built, plugins=dict(built.plugins, sensor=sensor)))
    means = [np.array(mi.render(ms, spp=REF_SPP, seed=10 ** 6 + k), np.float64)[..., :3].mean()
             for k in range(REF_RENDERS)]
    return scene, float(np.mean(means)), float(np.std(means, ddof=1))


@pytest.mark.parametrize("spp", [4, 256])
@pytest.mark.slow
def test_render_image_mean_is_unbiased(expected, tmp_path, spp):
    from scenecompiler.api import render_model
    scene, mean, sd256 = expected
    got = float(render_model(scene, str(tmp_path / "r.exr"), spp=spp).image.astype(np.float64).mean())
    se = np.hypot(sd256 * np.sqrt(REF_SPP / spp), sd256 / np.sqrt(REF_RENDERS))
    z = (got - mean) / se
    assert abs(z) < 4, f"{spp} spp: image mean {got:.6f} against {mean:.6f} ({got / mean - 1:+.3%}, z = {z:.1f})"


def test_render_passes_are_validations_passes(expected, tmp_path):
    """A 64 spp render is, bit for bit, the mean of validation's pass loop (render_passes: 4 passes of
    16 spp, seeds pass_seeds(0, 4)) on the same scene, and the XML of compile and validation's Monte
    Carlo build use the sampler render uses."""
    from scenecompiler.api import render_model
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.loading import load_built
    from scenecompiler.mitsuba.passes import monte_carlo_build, render_passes
    from scenecompiler.mitsuba.sampling import PASS_SPP, render_options
    from scenecompiler.validation.statistics import DEFAULT_SPP_PER_PASS
    scene = expected[0]
    assert PASS_SPP == DEFAULT_SPP_PER_PASS
    opts = render_options("physical", 64)
    built = build_scene(scene, opts)
    sampler = built.plugins["sensor"]["sampler"]
    assert sampler["type"] == "independent"
    assert monte_carlo_build(built, PASS_SPP).plugins["sensor"]["sampler"]["type"] == sampler["type"]
    img = render_model(scene, str(tmp_path / "r.exr"), spp=64).image
    passes = render_passes(load_built(built), passes=64 // PASS_SPP, spp=PASS_SPP, seed=0)
    np.testing.assert_array_equal(img, passes.mean.astype(np.float32))
