"""Error metrics between a render and its float64 reference image.

:func:`compare` returns a frozen :class:`Metrics`.  Images are (H, W, C)
arrays (or (H, W), one channel) of linear values; both must have the same
shape.  Definitions (d = render - reference, over the pixels where *both*
images are finite in every channel; non-finite pixels are counted apart):

- max_abs = max |d|, mean_abs = mean |d|, RMSE = sqrt(mean d^2), per channel
  and over all channels.
- PSNR = 10 log10(peak^2 / MSE) with peak = 1 (linear, unclamped values);
  +inf when MSE = 0.
- relMSE = mean(d^2 / (reference^2 + eps)), eps = :data:`REL_MSE_EPS` = 1e-2
  (the usual rendering choice: it keeps near-black reference pixels from
  dominating, yet is relative where the reference is bright).
- CIEDE2000 (3-channel images only): both images are clipped to [0, 1] as
  linear sRGB (Rec. 709 primaries, D65), converted with colour-science to
  XYZ (``colour.RGB_to_XYZ(rgb, RGB_COLOURSPACES['sRGB'],
  apply_cctf_decoding=False)``: the values are already linear) and to CIE
  Lab against the sRGB D65 white point, then
  ``colour.delta_E(Lab_render, Lab_ref, method='CIE 2000')``; the mean and
  the 99th percentile are reported.  Clipping: Lab of HDR values is not a
  display colour; over-range pixels are still caught by max_abs.
- FLIP (mean, LDR, linear input clipped to [0, 1], NaN set to 0): only when
  the ``flip_evaluator`` package (NVIDIA FLIP, PyPI ``flip-evaluator``) is
  importable; else None.
- nan_pixels / inf_pixels: pixels of the render with a NaN / an Inf (and no
  NaN) in any channel; reference_nonfinite_pixels likewise for the reference.
- worst pixel: the finite pixel with the largest max-channel |d|; its (x, y)
  (x = column, y = row from the top) and both values.
- fraction_over_tol: the fraction of all pixels whose max-channel |d| > tol,
  non-finite pixels counted as over.

:meth:`Metrics.passed`: max_abs <= tol and no NaN/Inf pixel in either image
(and at least one finite pixel).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Optional, Sequence

import numpy as np

from ..util import thirdparty
from ..util.errors import SceneError

#: relMSE's epsilon in the denominator (reference^2 + eps).
REL_MSE_EPS: float = 1e-2
#: compare()'s default tolerance on max |render - reference|.
DEFAULT_TOL: float = 1e-3


@dataclass(frozen=True)
class ErrorStats:
    """Error statistics of one channel (or all channels together)."""

    max_abs: float
    mean_abs: float
    rmse: float
    psnr: float
    rel_mse: float


@dataclass(frozen=True)
class Metrics:
    """Render-vs-reference metrics (module docstring for the definitions)."""

    width: int
    height: int
    channel_names: tuple[str, ...]
    overall: ErrorStats
    per_channel: tuple[ErrorStats, ...]
    delta_e2000_mean: Optional[float]
    delta_e2000_p99: Optional[float]
    flip_mean: Optional[float]
    nan_pixels: int
    inf_pixels: int
    reference_nonfinite_pixels: int
    worst_pixel: Optional[tuple[int, int]]
    worst_render: Optional[tuple[float, ...]]
    worst_reference: Optional[tuple[float, ...]]
    tol: float
    fraction_over_tol: float

    @property
    def max_abs(self) -> float:
        return self.overall.max_abs

    @property
    def rmse(self) -> float:
        return self.overall.rmse

    @property
    def psnr(self) -> float:
        return self.overall.psnr

    def passed(self, tol: Optional[float] = None) -> bool:
        """max_abs <= tol (default: the tol the metrics were computed with) and no NaN/Inf pixel."""
        tol = self.tol if tol is None else float(tol)
        return (self.nan_pixels == 0 and self.inf_pixels == 0 and self.reference_nonfinite_pixels == 0
                and math.isfinite(self.overall.max_abs) and self.overall.max_abs <= tol)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: the fields, the overall stats repeated at the top level, and ``passed``.

        Non-finite floats become None (PSNR None means +inf: identical images;
        max_abs None means no pixel was finite in both images).
        """
        def clean(v):
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            return v

        d = asdict(self)
        d.update(d["overall"])   # max_abs, mean_abs, rmse, psnr, rel_mse also at the top level
        d["per_channel"] = {name: s for name, s in zip(self.channel_names, d["per_channel"])}
        d["passed"] = self.passed()
        return clean(d)


def _stats(d: np.ndarray, ref: np.ndarray) -> ErrorStats:
    """ErrorStats of differences d and reference values ref (1-D, finite)."""
    if d.size == 0:
        nan = float("nan")
        return ErrorStats(nan, nan, nan, nan, nan)
    a = np.abs(d)
    mse = float(np.mean(d * d))
    psnr = float("inf") if mse == 0 else 10.0 * math.log10(1.0 / mse)
    return ErrorStats(max_abs=float(a.max()), mean_abs=float(a.mean()), rmse=math.sqrt(mse), psnr=psnr,
                      rel_mse=float(np.mean(d * d / (ref * ref + REL_MSE_EPS))))


def _delta_e2000(render: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    colour = thirdparty.colour()

    cs = colour.RGB_COLOURSPACES["sRGB"]

    def lab(x):
        xyz = colour.RGB_to_XYZ(np.clip(x, 0.0, 1.0), cs, apply_cctf_decoding=False)
        return colour.XYZ_to_Lab(xyz, cs.whitepoint)

    de = np.asarray(colour.delta_E(lab(render), lab(reference), method="CIE 2000"), np.float64)
    return float(de.mean()), float(np.percentile(de, 99))


def _flip(render: np.ndarray, reference: np.ndarray) -> Optional[float]:
    try:
        import flip_evaluator
    except ImportError:
        return None
    try:
        def prep(x):
            x = np.nan_to_num(x, nan=0.0, posinf=1.0, neginf=0.0)
            return np.ascontiguousarray(np.clip(x, 0.0, 1.0), dtype=np.float32)

        _, mean, _ = flip_evaluator.evaluate(prep(reference), prep(render), "LDR", inputsRGB=False,
                                             applyMagma=False, computeMeanError=True)
        return float(mean)
    except Exception:  # FLIP is optional: a failure there must not fail the comparison
        return None


def compare(render: np.ndarray, reference: np.ndarray, *, tol: float = DEFAULT_TOL,
            channel_names: Optional[Sequence[str]] = None, flip: bool = True) -> Metrics:
    """Metrics of ``render`` against ``reference`` (same shape, (H, W, C) or (H, W)).

    tol: the threshold for ``fraction_over_tol`` and the default of
    :meth:`Metrics.passed`.  channel_names: default R, G, B for 3 channels,
    else c0, c1, ...  flip: compute FLIP when its package is installed.
    """
    r = np.asarray(render, np.float64)
    f = np.asarray(reference, np.float64)
    if r.ndim == 2:
        r = r[..., None]
    if f.ndim == 2:
        f = f[..., None]
    if r.shape != f.shape or r.ndim != 3:
        raise SceneError(f"render shape {np.shape(render)} and reference shape {np.shape(reference)} differ "
                         "(both must be (H, W, C) or (H, W))")
    h, w, c = r.shape
    if channel_names is None:
        channel_names = ("R", "G", "B") if c == 3 else tuple(f"c{i}" for i in range(c))
    channel_names = tuple(channel_names)
    if len(channel_names) != c:
        raise SceneError(f"{len(channel_names)} channel names for {c} channels")

    nan_px = np.isnan(r).any(axis=-1)
    inf_px = np.isinf(r).any(axis=-1) & ~nan_px
    ref_bad = ~np.isfinite(f).all(axis=-1)
    good = ~(nan_px | inf_px | ref_bad)

    d = r - f
    dg, fg = d[good], f[good]                      # (P, C)
    overall = _stats(dg.ravel(), fg.ravel())
    per = tuple(_stats(dg[:, i], fg[:, i]) for i in range(c))

    pix_err = np.where(good, np.abs(np.where(good[..., None], d, 0.0)).max(axis=-1), np.inf)
    fraction = float(np.mean(pix_err > tol)) if pix_err.size else 0.0
    worst = worst_r = worst_f = None
    if good.any():
        y, x = np.unravel_index(int(np.argmax(np.where(good, pix_err, -1.0))), good.shape)
        worst = (int(x), int(y))
        worst_r = tuple(float(v) for v in r[y, x])
        worst_f = tuple(float(v) for v in f[y, x])

    de_mean = de_p99 = None
    flip_mean = None
    if c == 3 and good.any():
        rr = np.where(good[..., None], r, 0.0)
        ff = np.where(good[..., None], f, 0.0)
        de = _delta_e2000(rr[good], ff[good])
        de_mean, de_p99 = de
        if flip:
            flip_mean = _flip(r, f)

    return Metrics(width=w, height=h, channel_names=channel_names, overall=overall, per_channel=per,
                   delta_e2000_mean=de_mean, delta_e2000_p99=de_p99, flip_mean=flip_mean,
                   nan_pixels=int(nan_px.sum()), inf_pixels=int(inf_px.sum()),
                   reference_nonfinite_pixels=int(ref_bad.sum()), worst_pixel=worst, worst_render=worst_r,
                   worst_reference=worst_f, tol=float(tol), fraction_over_tol=fraction)
