"""The pass rule for deterministic renders (docs/model.md §5), in one place.

- :func:`scaled_error` -- max |render - reference| / max(1, |reference|).
- :func:`judge` -- does the render agree with the reference(s)? (agrees, the rule in words)

Rule, per comparison (``metrics`` from :func:`scenecompiler.validation.compare.compare`, each with
``max_scaled_error`` and ``fraction_scaled_over_tol`` added; "over tol" is always in the scaled
error, |r - ref| / max(1, |ref|), the per-pixel tolerance of docs/model.md §5):

- no NaN or Inf anywhere;
- **aov** (the reference evaluated at Mitsuba's own hit points): every pixel within ``tol``
  in the scaled error; where visibility is traced (classic with shadows on, and physical mode,
  which always traces shadows), instead:

  * a pixel over ``tol`` that agrees within ``tol`` with the reference re-evaluated with every
    shadow ray started where the float32 render starts it (p + delta(p) n, delta(p) =
    (1 + max|p_i|) * 1500 * 2^-24: :mod:`scenecompiler.reference.visibility`) is *explained*: its
    render differs from the model only by a shadow ray that passes within delta of a silhouette.
    Such pixels lie in bands along every shadow boundary, so their number grows with the number
    of lights x occluders (0.14% of the 64-light bench image, 0.13% at 512 lights) and no fixed
    share can bound it; each one is identified instead of estimated (the metric
    ``visibility_explained_pixels`` counts them);
  * at most ``visibility_fraction`` (0.1%) of the pixels over ``tol`` and *not* explained
    (``fraction_unexplained_over_tol``): a point on a cone edge or a terminator can still be
    lit in float32 and not in float64 (docs/model.md §5). Older records without the metric are
    held to the share of all pixels over ``tol``, as before;
- **analytic** (the float64 ray caster finds the surfaces itself): at most
  ``silhouette_fraction`` (1%) of the pixels over ``tol`` (samples on silhouettes may hit
  different surfaces in float32 and float64); where visibility is traced, of the pixels over
  ``tol`` that the same float32 shadow-ray origin, at the caster's own hit points, does not
  explain (:mod:`scenecompiler.validation.visibility_check`: one rule for both comparisons). It is the primary comparison when the aov one
  does not apply (N^2 spp) and an extra check otherwise.

What was compared is a separate question (INCOMPLETE, :mod:`scenecompiler.validation.record`).
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .compare import compare

__all__ = ["judge", "scaled_error", "scaled_fraction_over", "over_tol", "finite", "scaled_metrics", "compared",
           "SILHOUETTE_FRACTION", "VISIBILITY_FRACTION", "DEFAULT_TOL"]

#: Default tolerance of a deterministic render (classic, or physical delta lights at pixel centres).
DEFAULT_TOL = 1e-4
SILHOUETTE_FRACTION = 0.01
VISIBILITY_FRACTION = 0.001


def scaled_error(render: np.ndarray, reference: np.ndarray) -> float:
    """max |render - reference| / max(1, |reference|): absolute for values up to 1 (every clamped
    image), relative above 1, so one tolerance serves unclamped HDR values (1e24 at a light at the
    shading point) too.  Non-finite pixels give inf.

    >>> scaled_error(np.array([0.5, 10.0]), np.array([0.5001, 10.01]))  # doctest: +ELLIPSIS
    0.00099...
    """
    return _max_error(_errors(render, reference))


def _errors(render: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|render - reference| / max(1, |reference|) per value, float64 (NaN/Inf where a value is not finite)."""
    r = np.asarray(render, np.float64)
    ref = np.asarray(reference, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        return np.abs(r - ref) / np.maximum(1.0, np.abs(ref))


def _max_error(e: np.ndarray) -> float:
    if not np.all(np.isfinite(e)):
        return float("inf")
    return float(e.max()) if e.size else 0.0


def _share_over(e: np.ndarray, tol: float) -> float:
    over = ~(e <= tol)  # NaN compares False: over
    if over.ndim == 3:
        over = over.any(axis=-1)
    return float(over.mean()) if over.size else 0.0


def over_tol(render: np.ndarray, reference: np.ndarray, tol: float) -> np.ndarray:
    """(...) bool per pixel (the last axis is the channels): some channel's |render - reference| /
    max(1, |reference|) > tol, or not finite (:func:`scaled_fraction_over` is its mean)."""
    return np.any(~(_errors(render, reference) <= tol), axis=-1)  # NaN compares False: over


def scaled_fraction_over(render: np.ndarray, reference: np.ndarray, tol: float) -> float:
    """The share of pixels with some channel's |render - reference| / max(1, |reference|) > tol: the
    per-pixel tolerance of docs/model.md §5 (absolute up to 1, relative above, as :func:`scaled_error`),
    so an HDR value of 1e3 that is off by 1e-6 relative is not "over tol".  NaN/Inf pixels count as over.

    >>> scaled_fraction_over(np.array([[[0.5], [1e3]]]), np.array([[[0.5], [1e3 + 1e-3]]]), 1e-4)
    0.0
    """
    return _share_over(_errors(render, reference), tol)


def _share(m: Mapping[str, Any]) -> float:
    """The share of pixels over tol in the scaled error (older records: the absolute one)."""
    return m.get("fraction_scaled_over_tol", m["fraction_over_tol"])


def _unexplained(m: Mapping[str, Any]) -> float:
    """The share of pixels over tol that the float32 shadow-ray origin does not explain (module
    docstring); records without that metric: every pixel over tol."""
    return m.get("fraction_unexplained_over_tol", _share(m))


def scaled_metrics(render: np.ndarray, reference: np.ndarray, tol: float) -> dict[str, Any]:
    """The comparison's numbers on the tolerance's own scale (docs/model.md §5), added to its
    :func:`scenecompiler.validation.compare.compare` metrics: ``max_scaled_error`` (:func:`scaled_error`),
    ``fraction_scaled_over_tol`` (:func:`scaled_fraction_over`), ``worst_scaled_pixel`` ((x, y) of the
    largest finite error on that scale, None without one) and ``passed``: every pixel finite and within
    tol on that scale (compare's own ``passed`` and ``worst_pixel`` are on the absolute difference,
    which an unclamped image of values ~1e3 fails where it agrees to 1e-7)."""
    errors = _errors(render, reference)   # once, for all four numbers
    e = _max_error(errors)
    px = errors.reshape(errors.shape[0], errors.shape[1], -1).max(axis=-1)
    px = np.where(np.isfinite(px), px, -1.0)
    worst = None
    if px.size and px.max() >= 0.0:
        y, x = np.unravel_index(int(np.argmax(px)), px.shape)
        worst = [int(x), int(y)]
    return {"max_scaled_error": e, "fraction_scaled_over_tol": _share_over(errors, tol),
            "worst_scaled_pixel": worst, "passed": bool(e <= tol)}


def compared(render: np.ndarray, reference: np.ndarray, tol: float) -> dict[str, Any]:
    """A comparison's metrics as a validation records them: :func:`scenecompiler.validation.compare.compare`'s,
    with :func:`scaled_metrics` (its ``passed`` on the tolerance's scale) over them."""
    m = compare(render, reference, tol=tol).to_dict()
    m.update(scaled_metrics(render, reference, tol))
    return m


def finite(m: Mapping[str, Any]) -> bool:
    """No NaN and no Inf pixel in the render."""
    return m.get("nan_pixels", 0) == 0 and m.get("inf_pixels", 0) == 0


def _explained_words(m: Mapping[str, Any]) -> str:
    """The criterion's words for the pixels the float32 shadow-ray origin explains, if any."""
    n = m.get("visibility_explained_pixels")
    return (f", not counting the {n} pixels a shadow ray started at the float32 offset explains "
            "(docs/model.md §5)") if n else ""


def judge(metrics: Mapping[str, Mapping[str, Any]], primary: str, *, tol: float, visibility: bool,
          visibility_fraction: float = VISIBILITY_FRACTION,
          silhouette_fraction: float = SILHOUETTE_FRACTION) -> tuple[bool, str]:
    """Whether the render agrees with its reference(s), and the rule applied, in words.

    ``visibility``: shadow rays were traced (classic shadows, or physical mode).
    """
    m = metrics[primary]
    if primary == "aov":
        if visibility:
            ok = finite(m) and _unexplained(m) <= visibility_fraction
            crit = (f"aov (visibility traced): no NaN/Inf and at most {visibility_fraction:.1%} of pixels over tol "
                    "(points on shadow boundaries and cone edges may flip visibility between float32 and float64)")
            crit += _explained_words(m)
        else:
            ok = finite(m) and m["max_scaled_error"] <= tol
            crit = "aov: max |render - reference| / max(1, |reference|) <= tol and no NaN/Inf"
    else:
        ok = finite(m) and _unexplained(m) <= silhouette_fraction
        crit = (f"analytic: no NaN/Inf and at most {silhouette_fraction:.0%} of pixels over tol "
                "(sub-pixel samples on silhouettes may hit different surfaces in float32 and float64)"
                + _explained_words(m))
    if primary != "analytic" and "analytic" in metrics:
        a = metrics["analytic"]
        ok = ok and finite(a) and _unexplained(a) <= silhouette_fraction
        crit += f"; analytic: at most {silhouette_fraction:.0%} of pixels over tol (silhouettes)" + _explained_words(a)
    return bool(ok), crit
