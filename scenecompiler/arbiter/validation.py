"""The arbiter applied to one physical validation (:func:`scenecompiler.validation.scene.validate_scene`).

The validated image is the deterministic part (delta lights and the emission seen, judged by tol)
plus, where the scene has extended sources, the Monte Carlo part (judged statistically,
docs/model.md §5).  How disputed a pixel is: max over channels of the scaled error over tol (the
deterministic part) and of the statistical rule's z over its t_crit (the Monte Carlo part, on the
compared pixels); above 1 the pass rule flags it.  The arbiter estimates the whole validated
quantity at the worst of them: every light of the scene, and the DomeLight image only where the
reference reads it (as the Monte Carlo part does).
"""
from __future__ import annotations

import time
from dataclasses import replace
from typing import Optional

import numpy as np

from ..model import Scene
from .verdict import ArbiterResult, arbitrate

__all__ = ["arbiter_scene", "disputed_score", "arbitrate_validation", "arbiter_of", "DEFAULT_PIXELS",
           "DEFAULT_SECONDS"]

#: how many pixels the arbiter estimates, and its time budget (seconds)
DEFAULT_PIXELS = 64
DEFAULT_SECONDS = 10.0


def arbiter_scene(full: Scene, ext: Optional[Scene]) -> Scene:
    """What the validation compared: ``full`` with the pinhole camera and its DomeLight image only
    where the Monte Carlo part (``ext``, :func:`scenecompiler.validation.montecarlo.extended_scene`) has it."""
    env = ext.light_model.environment if ext is not None else None
    return replace(full, camera=replace(full.camera, aperture_radius=0.0, focus_distance=0.0),
                   light_model=replace(full.light_model, environment=env))


def disputed_score(det: tuple[np.ndarray, np.ndarray], tol: float, mc=None) -> np.ndarray:
    """(H, W) the module docstring's score from the deterministic (render, reference) pair ``det`` and
    the Monte Carlo check ``mc`` (:class:`scenecompiler.validation.montecarlo.ExtendedCheck`, or None)."""
    r, f = (np.asarray(a, np.float64) for a in det)
    with np.errstate(invalid="ignore", over="ignore"):
        score = (np.abs(r - f) / np.maximum(1.0, np.abs(f))).max(axis=-1) / max(tol, 1e-300)
    score = np.nan_to_num(score, nan=np.inf)
    if mc is not None:
        z = mc.pixel_z().max(axis=-1) / max(mc.stat.pixel_t_crit, 1e-300)
        score = np.maximum(score, np.where(mc.mask, z, 0.0))
    return score


def arbitrate_validation(full: Scene, ext: Optional[Scene], render: np.ndarray, reference: np.ndarray,
                         det: tuple[np.ndarray, np.ndarray], tol: float, mc=None, *, seed: int = 0,
                         max_pixels: int = DEFAULT_PIXELS, seconds: float = DEFAULT_SECONDS) -> ArbiterResult:
    """The arbiter's verdict on a physical validation: ``render`` / ``reference`` the whole validated
    images, ``det`` their deterministic part, ``mc`` the Monte Carlo check (or None)."""
    return arbitrate(arbiter_scene(full, ext), render, reference, disputed_score(det, tol, mc), tol=tol,
                     render_se=None if mc is None else mc.stderr,
                     reference_error=None if mc is None else mc.reference_error,
                     render_passes=None if mc is None else mc.passes, max_pixels=max_pixels, seconds=seconds,
                     seed=seed)


def arbiter_of(mode: str, asked: bool, agrees: bool, full: Scene, ext: Optional[Scene], render: np.ndarray,
               reference: np.ndarray, det: Optional[tuple[np.ndarray, np.ndarray]], tol: float, mc=None, *,
               seed: int, timings: dict, notes: list) -> Optional[ArbiterResult]:
    """The arbiter in :func:`scenecompiler.validation.scene.validate_scene`: on a physical scene that failed
    (``agrees`` false) or where it was ``asked`` for; its time goes into ``timings`` and its summary into
    ``notes``.  ``det``: the deterministic part where the image has a Monte Carlo part too, else None
    (the whole image is deterministic).  Asked for on a classic scene: a note, no verdict."""
    if mode != "physical":
        if asked:
            notes.append("arbiter: physical scenes only (docs/arbiter.md): not run on this classic validation")
        return None
    if agrees and not asked:
        return None
    t = time.perf_counter()
    res = arbitrate_validation(full, ext, render, reference, det or (render, reference), tol, mc, seed=seed)
    timings["arbiter"] = time.perf_counter() - t
    notes.append(res.summary())
    return res
