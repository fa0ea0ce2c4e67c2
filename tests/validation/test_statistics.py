"""The statistical pass rule for Monte Carlo renders (docs/model.md §5).

- the Student-t / binomial / power functions against tabulated values, brute-force sums and simulation;
- ``statistical_check`` on synthetic renders with known Gaussian noise: unbiased passes (false-alarm
  rate measured), a 1% bias, a local defect, a deterministic mismatch and NaN fail;
- ``render_passes`` against its definition (K renders with the same seeds, mean and standard error),
  and with ``pixel_centres`` against the exact radiance at the pixel centres;
- real Mitsuba renders of a floor lit by a point light and a sphere area light (``path``: Monte
  Carlo emitter choice, area-light and BSDF sampling) against an exact float64 reference: a sphere
  light of radius r and radiance Le entirely above a diffuse plane gives the irradiance of a point
  light of intensity pi r^2 Le at its centre (exact: a uniform sphere's projected solid angle), so
  ``reference_image`` of that point-light scene is the exact image.  Unbiased renders over several
  seeds pass, and the same render with kd * 1.01 (in the render only) fails at the default count.
  benchmarks/stat_false_failures.py runs the same over 200 seeds.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from scenecompiler.model import AreaSource, Camera, Light, LightModel, Material, Rectangle, Scene
from scenecompiler.validation.statistics import (DEFAULT_PASSES, DEFAULT_PIXEL_ALPHA, DEFAULT_SPP_PER_PASS, binomial_upper_bound, detection_probability, min_detectable_bias, min_detectable_delta, statistical_check, t_cdf, t_quantile)

# ------------------------------------------------------------------ the test scene (also used by the benchmark)

LAMP_RADIANCE = (4.0, 3.0, 2.0)
LAMP_RADIUS = 0.25
LAMP_CENTER = (2.6, 1.2, 0.3)   # outside the camera's view, 1.2 m > r above the floor: fully above its horizon
FLOOR_KD = (0.6, 0.5, 0.4)


def area_floor_scene(res: int = 96, kd=FLOOR_KD, equivalent: bool = False) -> Scene:
    """A 3 m x 3 m diffuse floor seen from above (orthographic, 4 m wide: its edges lie on pixel
    boundaries, so no pixel is partly covered), a point light, and a sphere area light; with
    ``equivalent`` the sphere light is replaced by the point light of intensity pi r^2 Le that lights
    the floor identically (the exact reference)."""
    c = LAMP_CENTER
    to_world = ((1.0, 0.0, 0.0, c[0]), (0.0, 1.0, 0.0, c[1]), (0.0, 0.0, 1.0, c[2]), (0.0, 0.0, 0.0, 1.0))
    key = Light("/Key", "point", position=(-0.5, 1.0, 0.5), color=(0.5, 0.6, 0.7))
    if equivalent:
        lamp = Light("/Lamp", "point", position=c, color=tuple(math.pi * LAMP_RADIUS ** 2 * x for x in LAMP_RADIANCE))
    else:
        lamp = Light("/Lamp", "point", position=c, color=LAMP_RADIANCE,
                     area=AreaSource("sphere", LAMP_RADIANCE, to_world, radius=LAMP_RADIUS))
    cam = Camera(position=(0.0, 5.0, 0.0), forward=(0.0, -1.0, 0.0), up=(0.0, 0.0, -1.0), projection="orthographic",
                 ortho_width=4.0, ortho_height=4.0, width=res, height=res)
    kd = tuple(float(x) for x in kd)
    floor = Rectangle("/Floor", (0.0, 0.0, 0.0), (1.5, 0.0, 0.0), (0.0, 0.0, -1.5),
                      Material(name="floor", ka=kd, kd=kd))
    return Scene(camera=cam, shapes=(floor,), lights=(key, lamp), light_model=LightModel(mode="physical"))


def exact_reference(res: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """The float64 reference of the box-filtered pixel (8 x 8 stratum centres) and its quadrature error
    estimate |ref(64) - ref(16)| (the floor is smooth inside every pixel: both are ~1e-7)."""
    from scenecompiler.reference import reference_image
    eq = area_floor_scene(res, equivalent=True)
    ref = reference_image(eq, spp=64, mode="physical")
    return ref, np.abs(ref - reference_image(eq, spp=16, mode="physical"))


def mitsuba_scene(res: int = 96, kd=FLOOR_KD):
    """The loaded Mitsuba scene (``path``, independent sampler) of :func:`area_floor_scene`."""
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.mitsuba.loading import load_built
    from scenecompiler.mitsuba.passes import monte_carlo_build
    d = build_scene(area_floor_scene(res, kd), BuildOptions(mode="physical", integrator="path"))
    return load_built(monte_carlo_build(d, DEFAULT_SPP_PER_PASS))


# ------------------------------------------------------------------ distributions

@pytest.mark.parametrize("p,dof,expected", [
    (0.975, 1, 12.7062047), (0.975, 15, 2.1314495), (0.995, 15, 2.9467129), (0.999, 5, 5.8934295),
    (0.95, 30, 1.6972609), (0.975, math.inf, 1.9599640)])
def test_t_quantile_matches_tables(p, dof, expected):
    assert t_quantile(p, dof) == pytest.approx(expected, abs=2e-6)
    assert t_cdf(expected, dof) == pytest.approx(p, abs=1e-7)
    assert t_quantile(1.0 - p, dof) == pytest.approx(-expected, abs=2e-6)


def test_t_cdf_closed_forms():
    # dof 1 is Cauchy: F = 1/2 + atan(t)/pi; dof 2: F = 1/2 + t / (2 sqrt(2 + t^2))
    for t in (-3.0, -0.5, 0.0, 0.7, 4.0, 40.0):
        assert t_cdf(t, 1) == pytest.approx(0.5 + math.atan(t) / math.pi, abs=1e-12)
        assert t_cdf(t, 2) == pytest.approx(0.5 + t / (2.0 * math.sqrt(2.0 + t * t)), abs=1e-12)


@pytest.mark.parametrize("n,p,alpha", [(50, 0.01, 1e-3), (200, 0.05, 1e-2), (1000, 0.01, 1.7e-4), (30, 0.5, 0.1)])
def test_binomial_upper_bound_is_the_exact_quantile(n, p, alpha):
    k = binomial_upper_bound(n, p, alpha)
    tail = lambda j: sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(j + 1, n + 1))  # noqa: E731
    assert tail(k) <= alpha < tail(k - 1)


def test_detection_probability_matches_simulation():
    rng = np.random.default_rng(5)
    dof, delta = 15, 6.0
    t_crit = t_quantile(1 - 1e-3 / 2, dof)
    z = rng.standard_normal(200_000) + delta
    s = np.sqrt(rng.chisquare(dof, 200_000) / dof)
    simulated = np.mean(np.abs(z / s) > t_crit)
    assert detection_probability(delta, dof, t_crit) == pytest.approx(simulated, abs=0.005)
    assert detection_probability(0.0, dof, t_crit) == pytest.approx(1e-3, rel=1e-3)  # the false-alarm rate itself
    d99 = min_detectable_delta(dof, t_crit)
    assert detection_probability(d99, dof, t_crit) == pytest.approx(0.99, abs=1e-6)


# ------------------------------------------------------------------ synthetic renders with known noise

def synthetic(rng, truth, sigma, passes=DEFAULT_PASSES, bias=1.0):
    """K pass images truth*bias + sigma*N(0, 1) and their mean, standard error, per-pass image means."""
    x = truth[None] * bias + sigma[None] * rng.standard_normal((passes,) + truth.shape)
    return x.mean(0), x.std(0, ddof=1) / math.sqrt(passes), x.reshape(passes, -1, 3).mean(1)


def truth_image(h=48, w=64):
    y, x = np.mgrid[0:h, 0:w]
    t = np.stack([0.5 + 0.3 * np.sin(x / 7.0), 0.4 + 0.2 * np.cos(y / 5.0), 0.3 + 0.001 * x], -1)
    t[:8] = 0.0                                 # a band of background: deterministic pixels
    sigma = 0.05 * t                            # noise proportional to the signal; 0 on the background
    return t, sigma


@pytest.mark.slow
def test_unbiased_synthetic_renders_pass_at_the_nominal_rate():
    rng = np.random.default_rng(1)
    t, sigma = truth_image()
    fails, shares = 0, []
    for _ in range(300):
        m, s, pm = synthetic(rng, t, sigma)
        r = statistical_check(m, s, t, passes=DEFAULT_PASSES, pass_image_means=pm)
        fails += not r.passed
        shares.append(np.mean(r.exceed_share))
        assert r.deterministic_pixels == (8 * 64,) * 3 and r.deterministic_mismatches == (0, 0, 0)
    assert fails <= 3                           # nominal 1e-3: P(> 3 of 300) < 1e-4
    assert np.mean(shares) == pytest.approx(DEFAULT_PIXEL_ALPHA, rel=0.1)   # t quantiles: the share is the nominal one


def test_one_percent_bias_fails_and_is_reported():
    rng = np.random.default_rng(2)
    t, sigma = truth_image()
    m, s, pm = synthetic(rng, t, sigma, bias=1.01)
    r = statistical_check(m, s, t, passes=DEFAULT_PASSES, pass_image_means=pm)
    assert not r.passed and r.powered
    assert any("image-mean bias" in x for x in r.reasons)
    assert all(b == pytest.approx(0.01 * rm, rel=0.1) for b, rm in zip(r.bias, r.reference_mean))
    assert min(abs(z) for z in r.bias_z) > r.bias_t_crit
    # the same images without pass means: se_M from the pixel standard errors (independent pixels)
    assert not statistical_check(m, s, t, passes=DEFAULT_PASSES).passed


def test_a_black_reference_is_reported_without_a_relative_bias():
    """A render with light where the reference is black everywhere (image mean 0): it fails, and its
    reason gives the absolute bias and says the reference's mean is 0, not "+inf%"; the relative bias
    and the power have no scale (inf), which the record's JSON writes as null."""
    rng = np.random.default_rng(4)
    t, sigma = truth_image()
    m, s, pm = synthetic(rng, t, sigma)
    r = statistical_check(m, s, np.zeros_like(t), passes=DEFAULT_PASSES, pass_image_means=pm)
    assert not r.passed
    text = " ".join(r.reasons)
    assert "the reference's image mean is 0" in text and "inf%" not in text and "nan" not in text
    assert r.min_detectable_bias == math.inf and not r.powered


def test_local_defect_fails_by_the_pixel_share():
    rng = np.random.default_rng(3)
    t, sigma = truth_image()
    m, s, pm = synthetic(rng, t, sigma)
    m = m.copy()
    m[20:28, 10:22] *= 1.2                      # 96 pixels 20% too bright: 3% of the image
    r = statistical_check(m, s, t, passes=DEFAULT_PASSES, pass_image_means=pm)
    assert not r.passed
    assert any("pixels beyond" in x for x in r.reasons)
    assert 20 <= r.worst["y"] < 28 and 10 <= r.worst["x"] < 22 and r.worst["excess"] > 1


def test_deterministic_pixels_use_the_tolerance():
    rng = np.random.default_rng(4)
    t, sigma = truth_image()
    m, s, pm = synthetic(rng, t, sigma)
    ok = statistical_check(m, s, t + np.where(sigma == 0, 5e-5, 0.0), passes=DEFAULT_PASSES, pass_image_means=pm)
    assert ok.passed and ok.deterministic_mismatches == (0, 0, 0)   # within tau = 1e-4
    bad_ref = t.copy()
    bad_ref[0:2, :, 1] = 0.01                   # 128 background pixels the render misses (> 0.1% allowance)
    r = statistical_check(m, s, bad_ref, passes=DEFAULT_PASSES, pass_image_means=pm)
    assert not r.passed and r.deterministic_mismatches[1] == 128
    assert r.worst["channel"] == 1 and r.worst["z"] is not None and math.isinf(r.worst["z"])


def test_reference_error_widens_sigma():
    rng = np.random.default_rng(6)
    t, sigma = truth_image()
    m, s, pm = synthetic(rng, t, sigma)
    off = t + 4 * s                             # a reference off by 4 standard errors everywhere
    assert not statistical_check(m, s, off, passes=DEFAULT_PASSES, pass_image_means=pm).passed
    # ... declared as its own error of 10 render standard errors (per pixel and, fully correlated, in the mean)
    assert statistical_check(m, s, off, 10 * s + 1e-3 * (sigma > 0), passes=DEFAULT_PASSES,
                             pass_image_means=pm).passed
    # a reference error independent per pixel (reference_mean_error = its rms / sqrt(N)) keeps the power
    e = 0.5 * s
    se_r = np.sqrt((e ** 2).reshape(-1, 3).sum(0)) / (t.shape[0] * t.shape[1])
    mb, sb, pmb = synthetic(rng, t, sigma, bias=1.01)
    conservative = statistical_check(mb, sb, t, e, passes=DEFAULT_PASSES, pass_image_means=pmb)
    known = statistical_check(mb, sb, t, e, passes=DEFAULT_PASSES, pass_image_means=pmb, reference_mean_error=se_r)
    assert not known.passed and known.min_detectable_bias < conservative.min_detectable_bias


def test_nan_fails_and_bad_shapes_raise():
    rng = np.random.default_rng(7)
    t, sigma = truth_image()
    m, s, pm = synthetic(rng, t, sigma)
    m = m.copy()
    m[30, 30, 0] = np.nan
    r = statistical_check(m, s, t, passes=DEFAULT_PASSES, pass_image_means=pm)
    assert not r.passed and "NaN" in r.reasons[0]
    json.dumps(r.to_dict(), allow_nan=False)    # strict JSON for the report
    with pytest.raises(ValueError):
        statistical_check(m, s[:-1], t, passes=DEFAULT_PASSES)
    with pytest.raises(ValueError):
        statistical_check(m, s, t, passes=1)


def test_min_detectable_bias_follows_the_power_calculation():
    # the module docstring's figures: K = 16, false alarm 1e-3 over 6 tests -> t_crit 4.97, delta_min 8.08
    assert t_quantile(1 - 1e-3 / 12, 15) == pytest.approx(4.97, abs=0.005)
    assert min_detectable_bias(1.0) == pytest.approx(8.08, abs=0.01)
    assert min_detectable_bias(0.001) < 0.01 < min_detectable_bias(0.0015)


# ------------------------------------------------------------------ real Mitsuba renders

def test_render_passes_is_mean_and_standard_error_of_the_passes(variant):
    import mitsuba as mi
    from scenecompiler.mitsuba.passes import pass_seeds, render_passes
    ms = mitsuba_scene(res=24)
    p = render_passes(ms, passes=5, spp=4, seed=3)
    assert p.seeds == pass_seeds(3, 5) == (15, 16, 17, 18, 19) and p.spp == 20
    x = np.stack([np.array(mi.render(ms, spp=4, seed=k), dtype=np.float64)[..., :3] for k in p.seeds])
    np.testing.assert_allclose(p.mean, x.mean(0), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(p.stderr, x.std(0, ddof=1) / math.sqrt(5), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(p.pass_image_means, x.reshape(5, -1, 3).mean(1), rtol=1e-12)
    assert p.stderr.max() > 0 and np.all(p.stderr[0] == 0)   # noisy floor, deterministic (black) border rows


def test_pixel_centre_passes_trace_the_pixel_centres_only(variant):
    """``render_passes(pixel_centres=True)``: every camera ray through its pixel's centre.  A black
    quad covers column 0 of a 4 x 4 orthographic view (1 m pixels) and 0.3 of column 1, not its
    centre, in front of a constant dome of radiance A: exactly 0 in column 0 and A in columns 1-3
    (what a pixel-centre reference computes, noise-free: nothing else is lit), where the box filter
    of ``mi.render`` gives 0.7 A in column 1."""
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.mitsuba.passes import render_passes
    A = (0.5, 1.0, 2.0)
    cam = Camera(position=(0.0, 5.0, 0.0), forward=(0.0, -1.0, 0.0), up=(0.0, 0.0, -1.0), projection="orthographic",
                 ortho_width=4.0, ortho_height=4.0, width=4, height=4)
    black = Material(name="black", ka=(0.0, 0.0, 0.0), kd=(0.0, 0.0, 0.0))
    quad = Rectangle("/Quad", (-1.35, 0.0, 0.0), (0.65, 0.0, 0.0), (0.0, 0.0, -2.5), black)   # x in [-2, -0.7]
    scene = Scene(camera=cam, shapes=(quad,), lights=(), light_model=LightModel(mode="physical", ambient=A))
    built = build_scene(scene, BuildOptions(mode="physical", integrator="direct"))
    centre = render_passes(built, passes=2, spp=16, seed=1, pixel_centres=True)
    area = render_passes(built, passes=2, spp=256, seed=1)
    covered = np.all(centre.mean == 0.0, axis=(0, 2))           # the column wholly behind the quad
    assert covered.sum() == 1
    c0 = int(np.nonzero(covered)[0][0])
    c1 = 1 if c0 == 0 else 2                                     # the partly covered column, beside it
    expected = np.broadcast_to(np.asarray(A), (4, 4, 3)).copy()
    expected[:, c0] = 0.0
    np.testing.assert_allclose(centre.mean, expected, rtol=1e-6)
    assert np.all(centre.stderr == 0.0)
    np.testing.assert_allclose(area.mean[:, c1], 0.7 * expected[:, c1], rtol=0.1)   # the area average differs


@pytest.fixture(scope="module")
def floor_case(variant):
    ref, err = exact_reference(96)
    return ref, err, mitsuba_scene(96), mitsuba_scene(96, kd=tuple(1.01 * k for k in FLOOR_KD))


@pytest.mark.slow
def test_unbiased_monte_carlo_renders_pass(floor_case):
    from scenecompiler.mitsuba.passes import render_passes
    ref, err, ms, _ = floor_case
    shares = []
    for seed in range(8):
        p = render_passes(ms, seed=seed)
        r = statistical_check(p.mean, p.stderr, ref, err, passes=p.passes, pass_image_means=p.pass_image_means)
        assert r.passed, r.reasons
        assert r.powered and r.min_detectable_bias < 0.01      # the default count detects 1% at this size
        # the border outside the floor is exact zeros (a float32 sample on a pixel edge can rarely reach the floor)
        assert 96 * 96 - 72 * 72 - 8 <= r.deterministic_pixels[0] <= 96 * 96 - 72 * 72
        shares.extend(r.exceed_share)
    # the per-pixel t statistic has the tails the rule assumes (nominal 1%; 24 x 5184 pixel-channels)
    assert 0.006 < np.mean(shares) < 0.014


@pytest.mark.slow
def test_one_percent_brighter_render_fails_at_the_default_count(floor_case):
    from scenecompiler.mitsuba.passes import render_passes
    ref, err, _, biased = floor_case
    for seed in (0, 1):
        p = render_passes(biased, seed=seed)
        assert p.passes == DEFAULT_PASSES and p.spp_per_pass == DEFAULT_SPP_PER_PASS
        r = statistical_check(p.mean, p.stderr, ref, err, passes=p.passes, pass_image_means=p.pass_image_means)
        assert not r.passed
        assert any("image-mean bias" in x for x in r.reasons)
        assert all(b == pytest.approx(0.01, rel=0.25) for b in np.array(r.bias) / np.array(r.reference_mean))


@pytest.mark.parametrize("scale,offset,passes", [(3e-25, 6e-25, True), (0.5, 8e-5, True), (0.5, 2e-4, False)])
def test_a_noiseless_image_mean_is_held_to_the_deterministic_tolerance(scale, offset, passes):
    """Every pass gave the same image (se_M = se_R = 0): the image mean is a deterministic value and
    fails only beyond rule (a)'s tau = atol * max(1, |R|) (1e-4 here).  A fuzzed physical scene whose
    sun reaches nothing (an image of ~3e-25, rounding residue) failed on a bias of 6e-25; within tau on
    every pixel is within it for the mean; 2e-4 on every pixel fails both rules."""
    t = np.full((8, 8, 3), scale)
    m = t + offset
    s = np.zeros_like(t)
    pm = np.tile(m.reshape(-1, 3).mean(axis=0), (DEFAULT_PASSES, 1))
    r = statistical_check(m, s, t, passes=DEFAULT_PASSES, pass_image_means=pm)
    assert r.passed == passes, r.reasons
    if not passes:
        assert any("image-mean bias" in x for x in r.reasons) and any("pixels beyond" in x for x in r.reasons)
