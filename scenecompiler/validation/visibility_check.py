"""Which pixels over tol are the float32-versus-float64 visibility ambiguity (docs/model.md §5, §7).

One rule for both deterministic comparisons (:func:`explain_visibility`): a pixel over ``tol`` is
*explained* when the render agrees within ``tol`` (the scaled error) with the reference
re-evaluated with every delta light's shadow ray started where the float32 renderer starts it
(p + delta(p) n, :mod:`scenecompiler.reference.visibility`).  The two comparisons differ only in
the hit points re-evaluated:

- **aov**: Mitsuba's own hit points (the ``aov`` integrator's position, normals and shape), the
  pixels that hit a shape (:func:`aov_reevaluation`);
- **analytic**: the float64 caster's own hit points through the pixel's samples
  (:func:`analytic_reevaluation`, :func:`scenecompiler.reference.visibility.float32_origin_pixels`).

The metrics (``visibility_explained_pixels``, ``fraction_unexplained_over_tol``) are what
:func:`scenecompiler.validation.passrule.judge` holds to each comparison's allowance.
"""
from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np

from ..model import Scene
from .passrule import over_tol
from ..reference.visibility import float32_origin_pixels, float32_origin_reference

__all__ = ["EXPLAIN_MAX_SHARE", "EXPLAIN_MIN_PIXELS", "explain_visibility", "aov_reevaluation", "analytic_reevaluation"]

#: The re-evaluation runs where at most this share of the pixels, or at most EXPLAIN_MIN_PIXELS of
#: them, are over tol.  Shadow-edge flips are thin bands, but a light within float32 reach of an
#: occluder's surface (a point light 0.2 mm inside a sphere, under Mitsuba's 0.3 mm ray offset) flips
#: its whole shadow: areas of any size that the float32 re-evaluation explains.  Beyond the share
#: the re-evaluation, which costs what the reference costs at those pixels, is not paid.
EXPLAIN_MAX_SHARE = 0.5
EXPLAIN_MIN_PIXELS = 4096

#: pixel indices (K,) -> the reference (K, 3) there with float32 shadow-ray origins
Reevaluation = Callable[[np.ndarray], np.ndarray]


def explain_visibility(render: np.ndarray, ref: np.ndarray, tol: float, reevaluate: Reevaluation,
                       candidates: Optional[np.ndarray] = None) -> dict[str, Any]:
    """The pixels over ``tol`` (restricted to ``candidates``, (H*W,) bool, when given) that agree
    within ``tol`` with ``reevaluate(pixels)`` (module docstring).

    Returns ``visibility_explained_pixels`` (their number) and ``fraction_unexplained_over_tol`` (the
    share of all pixels that is over tol and not explained).  Where more than
    :data:`EXPLAIN_MAX_SHARE` of the pixels, and more than :data:`EXPLAIN_MIN_PIXELS`, are over tol
    nothing is re-evaluated (the render is wrong for another reason, and the re-evaluation would cost
    as much as the reference)."""
    h, w = ref.shape[:2]
    over = over_tol(render, ref, tol).reshape(-1)
    sel = over if candidates is None else over & np.asarray(candidates, bool).reshape(-1)
    affordable = over.mean() <= EXPLAIN_MAX_SHARE or int(over.sum()) <= EXPLAIN_MIN_PIXELS
    cand = np.nonzero(sel)[0] if affordable else np.zeros(0, np.int64)
    explained = 0
    if cand.size:
        alt = reevaluate(cand)
        explained = int(np.count_nonzero(~over_tol(np.asarray(render).reshape(-1, 3)[cand], alt, tol)))
    return {"visibility_explained_pixels": explained,
            "fraction_unexplained_over_tol": float((int(over.sum()) - explained) / max(1, h * w))}


def aov_reevaluation(scene: Scene, mode: str, ref: np.ndarray, hits: dict) -> tuple[Reevaluation, np.ndarray]:
    """(re-evaluation, candidates) of the aov comparison: the reference at Mitsuba's hit points
    ``hits`` (flat ``positions``, ``normals``, ``shape_ids``, optional ``uvs`` and ``geo_normals``, the
    normals Mitsuba offsets along); the candidates are the pixels that hit a shape."""
    ids = np.asarray(hits["shape_ids"]).reshape(-1)
    uvs, ng = hits.get("uvs"), hits.get("geo_normals")
    # the aov reference at those points is the re-evaluation's I where no clamp applies
    unclamped = mode == "physical" or not scene.light_model.clamp
    flat = np.asarray(ref).reshape(-1, 3)

    def reevaluate(cand: np.ndarray) -> np.ndarray:
        return float32_origin_reference(scene, hits["positions"][cand], hits["normals"][cand], ids[cand], mode=mode,
                                        uvs=None if uvs is None else uvs[cand],
                                        offset_normals=None if ng is None else ng[cand],
                                        reference=flat[cand] if unclamped else None)
    return reevaluate, ids >= 0


def analytic_reevaluation(scene: Scene, mode: str, spp: int = 1) -> Reevaluation:
    """The re-evaluation of the analytic comparison: the analytic reference of those pixels (the
    caster's own hits through their ``spp`` samples) with float32 shadow-ray origins."""
    return lambda cand: float32_origin_pixels(scene, cand, spp=spp, mode=mode)
