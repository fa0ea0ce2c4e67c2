"""Monte Carlo renders in K independent passes: per-pixel mean and standard error (docs/model.md §5).

:func:`render_passes` loads a Mitsuba scene once (a dict of
``scenecompiler.mitsuba.build.build_scene``, or an ``mi.Scene``) and renders it K times with
seeds ``seed * K + k`` (k = 0 .. K-1: two base seeds never share a pass), ``spp`` samples per pixel
each, with Mitsuba's ``independent`` sampler, the one sampler whose passes behave as the
statistics assume (benchmarks/stat_false_failures.py, tests/validation/test_statistics.py's scene: a point
light and a sphere area light under ``path``, 96 x 96, 16 x 16 spp, Mitsuba 3.9.1):

- independent: no bias; share of |t| > t_crit 1.006% for the nominal 1%, image-mean z sd 1.02 (t_15:
  1.07) over 200 seeds;
- jittered stratified: 40x less noise, but biased by +0.02% of the image mean when the integrator
  also picks one of two emitters at random (each light alone shows no bias): every one of 30 seeds
  fails at z ~ 8 to 10;
- multijitter, ldsampler: image-mean z sd ~0.3 and pixel shares 0.4% / 0.7% (the passes' spread
  does not match the seed-to-seed spread); orthogonal: pixel share 1.7% (12 seeds each).

From the K pass images x_k (float64):

    mean    = (1/K) sum_k x_k
    stderr  = sqrt( sum_k (x_k - mean)^2 / (K - 1) / K )    (standard error of the mean)

accumulated with Welford's update (no K images kept), and the K per-pass image means (what
``scenecompiler.validation.statistics.statistical_check`` needs for the standard error of the image mean).
The first pass traces and JIT-compiles the kernel; the others reuse it (the seed is not baked
into the kernel), so ``render_seconds`` times passes 2..K only, each ended by ``dr.sync_thread()``.

``pixel_centres`` (:func:`centre_pass`): the camera rays of every pass go through the pixel centres
instead, so that a pass estimates the radiance at the centre, what a pixel-centre reference computes
(the physical validation of extended sources, docs/model.md §5).

Needs an active Mitsuba variant with phong_plugin registered (``variants.set_variant``).
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Optional

import numpy as np

from .build import BuiltScene
from .loading import load_built
from .sensor import sampler_dict

#: Default number of independent passes K (docs/model.md §5; see the module docstring's power calculation).
DEFAULT_PASSES = 16
#: Default samples per pixel in each pass (K x spp = 256 samples per pixel in all).
DEFAULT_SPP_PER_PASS = 16


@dataclass(frozen=True)
class PassStats:
    """K independent passes of one scene: ``mean``, ``stderr`` (H, W, 3) float64, ``pass_image_means``
    (K, 3); ``spp`` = passes * spp_per_pass samples per pixel in all; ``seeds`` used, in order."""

    mean: np.ndarray
    stderr: np.ndarray
    pass_image_means: np.ndarray
    passes: int
    spp_per_pass: int
    seeds: tuple[int, ...]
    variant: str = ""
    warmup_seconds: float = 0.0
    render_seconds: float = 0.0

    @property
    def spp(self) -> int:
        return self.passes * self.spp_per_pass


def pass_seeds(seed: int, passes: int) -> tuple[int, ...]:
    """The seeds of the K passes of base ``seed``: seed*K .. seed*K + K-1 (disjoint across base seeds)."""
    return tuple(int(seed) * int(passes) + k for k in range(int(passes)))


def monte_carlo_build(built: BuiltScene, spp: int, seed: int = 0) -> BuiltScene:
    """A copy of ``built`` whose sensor has an ``independent`` sampler of ``spp`` samples (unbiased
    Monte Carlo estimates; see the module docstring for why not the jittered stratified sampler)."""
    sensor = copy.copy(built.plugins["sensor"])
    sensor["sampler"] = sampler_dict(int(spp), int(seed), monte_carlo=True)
    return replace(built, plugins=dict(built.plugins, sensor=sensor))


def render_passes(scene: Any, *, passes: int = DEFAULT_PASSES, spp: int = DEFAULT_SPP_PER_PASS,
                  seed: int = 0, pixel_mask: Optional[np.ndarray] = None, pixel_centres: bool = False,
                  progress: Optional[Callable[[int], None]] = None) -> PassStats:
    """Render ``scene`` in ``passes`` independent passes of ``spp`` samples per pixel.

    scene: a :class:`~scenecompiler.mitsuba.build.BuiltScene` (its sampler is replaced by an independent
    one, :func:`monte_carlo_build`), or a loaded ``mi.Scene`` (rendered with its own sampler, which
    should then be ``independent``).  Returns :class:`PassStats` (mean, standard error, per-pass image means).
    pixel_mask: (H, W) bool, the pixels the per-pass image means are taken over (default: all).
    pixel_centres: every camera ray through its pixel's centre (:func:`centre_pass`: the radiance
    at the pixel centre, what a pixel-centre reference computes) instead of ``mi.render``'s box
    filter over the pixel's area (in a scalar variant one ray at a time from Python, about as slow
    as ``mi.render`` there, whose Python plugins run per ray anyway).
    progress: called with k after pass k (``render``'s progress bar).
    This is the one multi-pass loop: ``render`` runs it too (:func:`scenecompiler.mitsuba.sampling.render_image`).
    """
    import drjit as dr
    import mitsuba as mi
    if passes < 2:
        raise ValueError("render_passes needs at least 2 passes (the standard error comes from them)")
    if spp < 1:
        raise ValueError("spp must be >= 1")
    mscene = load_built(monte_carlo_build(scene, spp, seed)) if isinstance(scene, BuiltScene) else scene
    seeds = pass_seeds(seed, passes)
    centres = bool(pixel_centres)
    mean = m2 = None
    image_means = np.empty((passes, 3))
    warm = 0.0
    t_start = time.perf_counter()
    for k, sd in enumerate(seeds):
        img = centre_pass(mscene, spp, sd) if centres else mi.render(mscene, spp=spp, seed=sd)
        x = np.array(img, dtype=np.float64)
        dr.sync_thread()
        if x.ndim == 2:
            x = x[..., None]
        x = x[..., :3] if x.shape[-1] >= 3 else np.repeat(x[..., :1], 3, axis=-1)
        if k == 0:
            warm = time.perf_counter() - t_start
            t_start = time.perf_counter()
            mean = x.copy()
            m2 = np.zeros_like(x)
        else:
            # Welford, n = k + 1 passes so far: mean_n = mean_{n-1} + (x - mean_{n-1}) / n;
            # M2 += (x - mean_{n-1}) (x - mean_n)
            delta = x - mean
            mean += delta / (k + 1)
            m2 += delta * (x - mean)
        image_means[k] = (x.reshape(-1, 3) if pixel_mask is None else x[pixel_mask]).mean(axis=0)
        if progress is not None:
            progress(k)
    render_s = time.perf_counter() - t_start
    stderr = np.sqrt(np.maximum(m2, 0.0) / (passes - 1) / passes)
    return PassStats(mean=mean, stderr=stderr, pass_image_means=image_means, passes=int(passes),
                     spp_per_pass=int(spp), seeds=seeds, variant=mi.variant(), warmup_seconds=warm,
                     render_seconds=render_s)


def centre_pass(mscene: Any, spp: int, seed: int) -> np.ndarray:
    """One pass of ``spp`` samples per pixel whose camera rays all pass through the pixel centres:
    (H, W, 3) float64, the mean of the integrator's estimates of the radiance L(centre).

    Why (docs/model.md §5): ``mi.render`` averages a pixel over its area (box filter), the
    reference evaluates the pixel centre, and the two differ wherever the radiance varies across a
    pixel: silhouettes, but also a small object's curvature, a highlight or a shadow edge inside
    one pixel.  On small images (fuzzing at 16 x 12: a ball covering one pixel) that difference
    reached 0.1-0.4% of the image mean at z ~ 5 to 20 (it vanishes against a reference averaged
    over 8 x 8 strata of each pixel), a bias of the comparison, not of the light transport.  With
    every ray through the centre, render and reference estimate the same quantity.

    The same steps as Mitsuba's ``SamplingIntegrator::render_sample`` (time, wavelength, film
    position, aperture sample, ``sensor.sample_ray``, ``integrator.sample``, times the ray weight)
    with the film position fixed at ((x + 1/2) / W, (y + 1/2) / H) of the crop window; the samples
    of a pixel are contiguous and averaged in float64.  The seed is opaque, so every pass reuses the
    first pass's kernel.
    """
    import drjit as dr
    import mitsuba as mi
    if not dr.is_jit_v(mi.Float):
        return _centre_pass_scalar(mscene, spp, seed)
    sensor = mscene.sensors()[0]
    w, h = (int(v) for v in sensor.film().crop_size())
    n = w * h * int(spp)
    sampler = sensor.sampler().clone()
    sampler.seed(dr.opaque(mi.UInt32, int(seed)), n)
    idx = dr.arange(mi.UInt32, n)
    pix = idx // mi.UInt32(spp)
    x = mi.Float(pix % mi.UInt32(w))
    y = mi.Float(pix // mi.UInt32(w))
    pos = mi.Point2f((x + 0.5) / w, (y + 0.5) / h)
    time = mi.Float(sensor.shutter_open())
    if sensor.shutter_open_time() > 0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    wav = sampler.next_1d() if mi.is_spectral else mi.Float(0.0)
    aperture = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    ray, ray_weight = sensor.sample_ray(time, wav, pos, aperture)
    L, _, _ = mscene.integrator().sample(mscene, sampler, ray, None, mi.Bool(True))
    value = mi.Color3f(L * ray_weight)
    dr.eval(value)  # one kernel for the three channels (each read below would otherwise trace its own)
    out = np.empty((h, w, 3))
    for c in range(3):
        # a channel that folded to a constant is one value: broadcast it to every sample
        x = np.broadcast_to(np.asarray(value[c], np.float64).reshape(-1), (n,))
        out[..., c] = x.reshape(h, w, int(spp)).mean(axis=-1)
    return out


def _centre_pass_scalar(mscene: Any, spp: int, seed: int) -> np.ndarray:
    """:func:`centre_pass` in a scalar variant: the same steps for one ray at a time, pixel by pixel.

    The sampler is seeded per pixel with ``seed * W * H + pixel`` (mod 2^32; Mitsuba's independent
    sampler hashes the seed, so neighbouring seeds give independent streams) and advanced after
    each of the pixel's ``spp`` samples, as Mitsuba's scalar render loop does.
    """
    import mitsuba as mi
    sensor = mscene.sensors()[0]
    integrator = mscene.integrator()
    w, h = (int(v) for v in sensor.film().crop_size())
    sampler = sensor.sampler().clone()
    t_open, t_len = float(sensor.shutter_open()), float(sensor.shutter_open_time())
    aperture_needed = bool(sensor.needs_aperture_sample())
    out = np.empty((h, w, 3))
    for y in range(h):
        for x in range(w):
            sampler.seed((int(seed) * w * h + y * w + x) & 0xFFFFFFFF, 1)
            pos = mi.Point2f((x + 0.5) / w, (y + 0.5) / h)
            acc = np.zeros(3)
            for _ in range(int(spp)):
                t = t_open + (sampler.next_1d() * t_len if t_len > 0 else 0.0)
                wav = sampler.next_1d() if mi.is_spectral else 0.0
                aperture = sampler.next_2d() if aperture_needed else mi.Point2f(0.5)
                ray, ray_weight = sensor.sample_ray(t, wav, pos, aperture)
                L, _, _ = integrator.sample(mscene, sampler, ray, None, True)
                acc += np.asarray(mi.Color3f(L * ray_weight), np.float64).reshape(3)
                sampler.advance()
            out[y, x] = acc / int(spp)
    return out
