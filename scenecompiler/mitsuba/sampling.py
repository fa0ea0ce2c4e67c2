"""How ``render`` samples, in one place: its options, its passes and their seeds (docs/model.md §5).

Every command that renders what ``render`` renders takes it from here: ``render`` (one scene and
frames, in this process or as a Dask job), ``compile`` (the XML carries the same options), and the
Monte Carlo renders of ``validate`` (its Monte Carlo part and ``--global``).

- :func:`render_options` -- the build options: classic mode ``phong_local`` at pixel centres (1 spp, a
  deterministic quadrature); physical mode ``path`` at :data:`RENDER_DEFAULT_SPP` spp with the
  ``independent`` sampler (``BuildOptions.monte_carlo``; why not Mitsuba's jittered ``stratified``:
  :func:`scenecompiler.mitsuba.sensor.sampler_dict`).
- :func:`render_passes_count` -- a Monte Carlo render of ``spp`` >= 4 * :data:`PASS_SPP` (a multiple
  of it) goes in ``spp / PASS_SPP`` passes of :data:`PASS_SPP` spp (a progress bar can move); the
  passes of base seed s use the seeds ``s * K + k`` (:func:`scenecompiler.mitsuba.passes.pass_seeds`).
- :func:`render_image` -- the image of a loaded scene under those rules: one ``mi.render`` or the mean
  of :func:`scenecompiler.mitsuba.passes.render_passes`, the one multi-pass loop (the same that
  validation's Monte Carlo part runs, with the same sampler and spp per pass).

With the independent sampler K passes of n spp estimate exactly what one render of K * n spp
estimates (the mean of K * n independent samples per pixel).
"""
from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np

from .build import BuildOptions
from .passes import DEFAULT_SPP_PER_PASS, render_passes

__all__ = ["RENDER_DEFAULT_SPP", "PASS_SPP", "render_mode", "render_options", "render_passes_count", "render_image"]

#: ``render``'s samples per pixel when ``--spp`` is not given: pixel centres in classic mode; a Monte
#: Carlo estimate in physical mode.  ``compile`` writes the same into the XML.
RENDER_DEFAULT_SPP = {"classic": 1, "physical": 64}

#: samples per pixel of one pass: ``render``'s long renders and validation's Monte Carlo part alike.
PASS_SPP = DEFAULT_SPP_PER_PASS


def render_mode(mode: str, integrator: Optional[str] = None) -> str:
    """The mode ``render`` renders: ``integrator`` phong_local draws the classic model whatever the mode."""
    return "classic" if integrator == "phong_local" else mode


def render_options(mode: str, spp: Optional[int] = None, integrator: Optional[str] = None,
                   seed: int = 0) -> BuildOptions:
    """``render``'s build options: ``spp`` or RENDER_DEFAULT_SPP[mode]; a physical render is a Monte
    Carlo estimate (the independent sampler), a classic one samples stratum centres."""
    m = render_mode(mode, integrator)
    return BuildOptions(mode=m, integrator=integrator, spp=spp or RENDER_DEFAULT_SPP[m], seed=int(seed),
                        monte_carlo=(m == "physical"))


def render_passes_count(opts: BuildOptions) -> int:
    """The number of passes of a render with ``opts``: spp / PASS_SPP for a Monte Carlo render of at least
    4 passes' worth that PASS_SPP divides, else 1."""
    spp = int(opts.spp)
    if opts.monte_carlo and spp >= 4 * PASS_SPP and spp % PASS_SPP == 0:
        return spp // PASS_SPP
    return 1


def render_image(mscene: Any, opts: BuildOptions, progress: Optional[Callable[[int], None]] = None) -> np.ndarray:
    """The image ``render`` writes of the loaded ``mscene`` (built with ``opts``): (H, W, C) float32.

    One pass: ``mi.render(spp=opts.spp, seed=opts.seed)`` (every channel, AOVs included).  Several
    (:func:`render_passes_count`): the RGB mean of :func:`~scenecompiler.mitsuba.passes.render_passes`
    with PASS_SPP spp per pass and seeds ``pass_seeds(opts.seed, K)``; ``progress(k)`` after pass k."""
    import mitsuba as mi
    passes = render_passes_count(opts)
    if passes == 1:
        return np.array(mi.render(mscene, spp=int(opts.spp), seed=int(opts.seed)), dtype=np.float32)
    stats = render_passes(mscene, passes=passes, spp=PASS_SPP, seed=int(opts.seed), progress=progress)
    return stats.mean.astype(np.float32)
