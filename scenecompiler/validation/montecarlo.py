"""Physical validation of the extended sources: a Monte Carlo render judged statistically (docs/model.md §5).

- :func:`extended_scene` -- the part of a physical scene lit by its extended sources only (area lights,
  DistantLights with an angle, the DomeLight), or None when it has none.
- :func:`check_extended` -- render that part in K independent passes, evaluate the float64 reference
  with its quadrature error, and judge the difference with :func:`scenecompiler.validation.statistics.statistical_check`.

Delta lights and the emission the camera sees are validated deterministically, at pixel centres
(:func:`scenecompiler.validation.scene.render_per_light`); the extended sources need sampling, so their render
is a Monte Carlo estimate: Mitsuba's ``direct`` (emitter and BSDF samples with MIS: direct lighting,
as the reference computes it) with the ``independent`` sampler, K = 16 passes of 16 spp by default
(:mod:`scenecompiler.validation.statistics` gives the power calculation).  The reference samples each pixel's
centre and so does the render: every camera ray passes through its pixel's centre
(:func:`scenecompiler.mitsuba.passes.centre_pass`; a box-filtered render averages the pixel's area,
which on small images differs from the centre by more than the noise: docs/model.md §5).  Pixels on
silhouettes (:func:`scenecompiler.reference.pixels.silhouettes`), where float32 and float64 rays grazing
an outline may hit different shapes, are left out of the statistical check and counted in the result.  When the check cannot detect a 1% bias of the image mean (``powered`` false), it is
rendered again with 4x, then 16x the samples per pass; a render still underpowered then says so in
its record (``powered`` false, ``min_detectable_bias``) and in the notes.  A failed check is rendered
again with fresh seeds and 4x the samples, then 16x (``failed_at_spp`` records the counts that
failed), and the last render's verdict stands: the per-pixel t test trusts the K pass means to be
near normal, which an estimator whose value comes from rare samples breaks at low counts (an
emissive folded quad lighting itself from a sliver of its other face: 1.8% of the emitter samples
carry 90% of the light; at 64 spp a third of the pixels draw none and sit below the reference with
a tiny standard error); a real bias stays and grows in z with the samples.  A failed check is judged
once more against the reference whose shadow rays start where a float32 renderer starts them
(docs/model.md §7 "Visibility ambiguity"): whether the render passes there (``float32_origins_pass``)
names the likely cause of the failure; the failure stands (docs/model.md §5).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..mitsuba.build import BuildOptions, build_scene
from ..mitsuba.passes import PassStats, render_passes
from ..model import BLACK, Scene
from ..reference import reference_image
from ..reference.area import DEFAULT_ORDER
from ..reference.emissive import emitting_shapes
from ..reference.environment import environment_readable
from ..reference.pixels import silhouettes
from .statistics import DEFAULT_PASSES, StatResult, pixel_z, statistical_check

__all__ = ["extended_scene", "check_extended", "ExtendedCheck", "MC_INTEGRATOR"]

MC_INTEGRATOR = "direct"
#: The samples per pass the check starts with; how many times they grow when a render is underpowered
#: (it cannot detect a 1% image-mean bias, docs/model.md §5), and how often at most: 4, 16, 64, 256.
#: Most scenes are powered many times over at the start (default.usda at 16 x 4 spp: biases of
#: 0.09% and more), so the render costs what the verdict needs, and a scene that needs more gets it.
START_SPP_PER_PASS = 4
POWER_RETRY = 4
POWER_RETRIES = 3
#: A failed check is rendered again, with fresh seeds, at 4x then 16x the samples (at most
#: MAX_CONFIRM_SPP in all): the verdict is the last render's (module docstring).
CONFIRM_RETRY = 4
CONFIRM_RETRIES = 2
MAX_CONFIRM_SPP = 16384


@dataclass(frozen=True)
class ExtendedCheck:
    """The statistical check of the extended sources: the result, the images and what it cost.

    mean, stderr: the K-pass render (H, W, 3); reference, reference_error: the float64 reference and
    its quadrature error estimate; mask: the pixels compared (False on silhouettes); spp: samples per
    pixel in all; timings: stage -> seconds.
    """

    stat: StatResult
    mean: np.ndarray
    stderr: np.ndarray
    reference: np.ndarray
    reference_error: np.ndarray
    mask: np.ndarray
    passes: int
    spp: int
    timings: dict
    #: Only where the check failed and shadow rays started as a float32 renderer starts them change the
    #: reference: whether the render passes against that reference (the failure is the renderer's ray
    #: offset, docs/model.md §7 "Visibility ambiguity"); else None.
    float32_origins_pass: Optional[bool] = None
    #: The sample counts (in all) of earlier renders that failed the check before this one was made
    #: with 4x the samples (module docstring); empty when the first verdict stands.
    failed_at_spp: tuple = ()

    def pixel_z(self) -> np.ndarray:
        """(H, W, 3) the statistic rule (a) compares with ``stat.pixel_t_crit``, per pixel and channel:
        |mean - reference| / sqrt(stderr^2 + reference_error^2), floored as
        :func:`scenecompiler.validation.statistics.pixel_z` says (docs/model.md §5); the viewer's z panel.
        Silhouette pixels (``~mask``) have a z too, but the check leaves them out."""
        return pixel_z(self.mean, self.stderr, self.reference, self.reference_error, t_crit=self.stat.pixel_t_crit,
                       atol=self.stat.atol)

    def to_dict(self) -> dict:
        """The record's ``statistical`` metrics: the StatResult and how it was obtained."""
        return {**self.stat.to_dict(), "integrator": MC_INTEGRATOR, "sampler": "independent", "passes": self.passes,
                "spp": self.spp, "pixels_compared": int(self.mask.sum()),
                "silhouette_pixels_left_out": int(self.mask.size - self.mask.sum()),
                "float32_origins_pass": self.float32_origins_pass, "failed_at_spp": list(self.failed_at_spp)}


def extended_scene(scene: Scene) -> Optional[Scene]:
    """``scene`` with only its extended sources (no delta light; emission only on the emissive surfaces that
    are lights, :func:`scenecompiler.reference.emissive.emitting_shapes`), or None when it has none.

    Only what the reference models: a DomeLight image the reference cannot decode is left out of this
    render too (the validation names it, docs/model.md §5), or the check would compare a render lit by
    it with a reference that is not."""
    # light links of extended sources: Mitsuba's integrators light every shape (coverage.unrendered_links
    # names them, INCOMPLETE), so render and reference compare the unlinked light
    ext = tuple(replace(l, light_link=None, shadow_link=None) for l in scene.lights
                if l.area is not None or (l.kind == "directional" and l.angle > 0.0))
    lm = scene.light_model
    env = lm.environment if lm.environment is not None and environment_readable(lm.environment) else None
    lamps = {id(s) for s in emitting_shapes(scene)}
    if not ext and not any(c != 0 for c in lm.ambient) and env is None and not lamps:
        return None
    dark = tuple(replace(s, material=replace(s.material, emission=BLACK))
                 if s.material.has_emission and id(s) not in lamps else s for s in scene.shapes)
    cam = replace(scene.camera, aperture_radius=0.0, focus_distance=0.0)  # the pinhole, as validated
    return replace(scene, lights=ext, shapes=dark, camera=cam, light_model=replace(lm, environment=env))


def _render(scene: Scene, passes: int, spp: int, seed: int, mask: np.ndarray) -> PassStats:
    built = build_scene(scene, BuildOptions(mode="physical", integrator=MC_INTEGRATOR, spp=spp, seed=seed))
    return render_passes(built, passes=passes, spp=spp, seed=seed, pixel_mask=mask, pixel_centres=True)


def _mean_error(diff: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(3,) the reference image mean's error from its signed refinement ``diff`` (I_2n - I_n) over the
    compared pixels: the refinement of the mean, floored at a tenth of the mean per-pixel refinement
    (quadrature errors cancel across an image, but not necessarily to nothing)."""
    return np.maximum(np.abs(diff[mask].mean(axis=0)), 0.1 * np.abs(diff[mask]).mean(axis=0))


def check_extended(ext: Scene, *, seed: int = 0, passes: int = DEFAULT_PASSES, spp: int = START_SPP_PER_PASS,
                   order: int = DEFAULT_ORDER) -> ExtendedCheck:
    """Render ``ext`` (an :func:`extended_scene`) in ``passes`` passes of ``spp`` and judge it (module
    docstring).  The reference is the quadrature of order 2 * ``order``, its per-pixel error the change
    from order ``order`` (|I_2n - I_n| of the summed terms).  Needs an active Mitsuba variant."""
    timings: dict[str, float] = {}
    t = time.perf_counter()
    mask = ~silhouettes(ext)
    if not mask.any():  # every pixel on a silhouette (a tiny image): compare them all rather than none
        mask = np.ones_like(mask)
    timings["silhouettes"] = time.perf_counter() - t
    t = time.perf_counter()
    ref, diff = reference_image(ext, spp=1, mode="physical", order=order, with_error=True, signed_error=True)
    ref_err = np.abs(diff)
    ref_mean_err = _mean_error(diff, mask)
    timings["reference_extended"] = time.perf_counter() - t
    t = time.perf_counter()
    p = _render(ext, passes, spp, seed, mask)

    def judge(p: PassStats, ref=ref, ref_err=ref_err, ref_mean_err=ref_mean_err) -> StatResult:
        return statistical_check(p.mean[mask][None], p.stderr[mask][None], ref[mask][None], ref_err[mask][None],
                                 passes=p.passes, pass_image_means=p.pass_image_means,
                                 reference_mean_error=ref_mean_err)

    stat = judge(p)
    for k in range(1, POWER_RETRIES + 1):
        if stat.powered:
            break
        p = _render(ext, passes, spp * POWER_RETRY ** k, seed, mask)
        stat = judge(p)
    failed_at = []
    for _ in range(CONFIRM_RETRIES):
        if stat.passed or p.spp * CONFIRM_RETRY > MAX_CONFIRM_SPP:
            break
        # a failure must persist with more samples (module docstring: rare-event noise)
        failed_at.append(p.spp)
        p = _render(ext, passes, (p.spp // passes) * CONFIRM_RETRY, seed + 1 + len(failed_at), mask)
        stat = judge(p)
    timings["render_extended"] = time.perf_counter() - t
    # The check saw the compared pixels in a row (1, M, 3): its worst pixel back in image coordinates.
    ys, xs = np.nonzero(mask)
    k = stat.worst.get("x")
    if k is not None and 0 <= k < ys.size:
        stat = replace(stat, worst={**stat.worst, "x": int(xs[k]), "y": int(ys[k])})
    f32 = None
    if not stat.passed and ext.shapes:
        # Why it failed: with every shadow ray started where the renderer starts it, does it pass?
        # (A diagnosis only: docs/model.md §5 asks Monte Carlo differences to be explained by noise.)
        t = time.perf_counter()
        ref32, diff32 = reference_image(ext, spp=1, mode="physical", order=order, with_error=True, signed_error=True,
                                        float32_origins=True)
        if not np.array_equal(ref32, ref):
            f32 = bool(judge(p, ref32, np.abs(diff32), _mean_error(diff32, mask)).passed)
        timings["reference_float32_origins"] = time.perf_counter() - t
    return ExtendedCheck(stat=stat, mean=p.mean, stderr=p.stderr, reference=ref, reference_error=ref_err, mask=mask,
                         passes=p.passes, spp=p.spp, timings=timings, float32_origins_pass=f32,
                         failed_at_spp=tuple(failed_at))
