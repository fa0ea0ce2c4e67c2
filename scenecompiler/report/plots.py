"""Figures for reports (matplotlib, Agg backend, PNG bytes).

- :func:`image_png` -- a linear RGB image as sRGB PNG bytes.
- :func:`error_map_png` -- per-pixel signed error (mean over channels) with a diverging colour bar.
- :func:`loglog_png` -- error against time curves, log-log.
- :func:`lines_png`, :func:`param_plot_png` -- a metric against a parameter (sweeps).
"""
from __future__ import annotations

import io
from typing import Mapping, Sequence

import numpy as np

from ..mitsuba.render import srgb_encode


def _plt():
    # matplotlib is imported on first use: it costs ~0.5 s, and the Agg backend must be chosen first
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _fig_png(fig) -> bytes:
    """PNG bytes of a finished figure (tight layout), which is then closed."""
    plt = _plt()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def image_png(linear: np.ndarray) -> bytes:
    """sRGB-encoded 8-bit PNG of a linear (H, W, 3) image (clipped to [0, 1])."""
    plt = _plt()
    enc = srgb_encode(np.asarray(linear, dtype=np.float64))
    buf = io.BytesIO()
    plt.imsave(buf, enc, format="png")
    return buf.getvalue()


def _signed_error(render: np.ndarray, reference: np.ndarray, scaled: bool) -> np.ndarray:
    """(H, W) channel mean of render - reference, each channel divided by max(1, |reference|) when
    ``scaled`` (the tolerance's scale, docs/model.md §5); non-finite values capped at +-1e30."""
    r, ref = np.asarray(render, np.float64), np.asarray(reference, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        d = r - ref
        if scaled:
            d = d / np.maximum(1.0, np.abs(ref))
    return np.nan_to_num(d, nan=0.0, posinf=1e30, neginf=-1e30).mean(axis=-1)


def error_map_png(render: np.ndarray, reference: np.ndarray, title: str = "render - reference",
                  lim: float | None = None, scaled: bool = False) -> bytes:
    """Signed error heat map (channel mean of render - reference), symmetric colour scale, colour bar.

    ``lim``: the fixed scale -lim .. +lim (a validation passes its tolerance, so a PASS far inside it is
    white, never a self-scaled saturated floor); None: scaled to the largest error (Monte Carlo maps).
    ``scaled``: each channel's difference divided by max(1, |reference|), the scale the tolerance is
    on (docs/model.md §5), so an unclamped image is not red where it agrees to 1e-7 relative."""
    plt = _plt()
    err = _signed_error(render, reference, scaled)
    lim = (float(np.max(np.abs(err))) or 1e-12) if lim is None or not lim > 0 else float(lim)
    h, w = err.shape
    fig, ax = plt.subplots(figsize=(4.2, 4.2 * h / w + 0.3), dpi=100)
    im = ax.imshow(err, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([]); ax.set_yticks([])
    cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    cb.ax.tick_params(labelsize=7)
    cb.formatter.set_powerlimits((-2, 2))
    return _fig_png(fig)


def loglog_png(series: Mapping[str, tuple[Sequence[float], Sequence[float]]], xlabel: str, ylabel: str,
               title: str = "") -> bytes:
    """One line per series name: (x values, y values) on log-log axes (non-positive values dropped)."""
    clean = {}
    for name, (x, y) in series.items():
        x = np.asarray(x, float); y = np.asarray(y, float)
        ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
        if ok.any():
            clean[name] = (x[ok], y[ok])
    return lines_png(clean, xlabel, ylabel, title, logx=True, logy=True)


def lines_png(series: Mapping[str, tuple[Sequence[float], Sequence[float]]], xlabel: str, ylabel: str,
              title: str = "", logx: bool = False, logy: bool = False) -> bytes:
    """Metric against a parameter, with optional log axes."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2), dpi=100)
    for name, (x, y) in series.items():
        ax.plot(x, y, marker="o", ms=3, label=name)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel); ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if series:
        ax.legend(fontsize=7)
    return _fig_png(fig)


def param_plot_png(series: Mapping[str, tuple[Sequence[float], Sequence[float]]], xlabel: str, ylabel: str,
                   title: str = "", logx: bool = False, logy: bool = False,
                   xticklabels: Sequence[str] | None = None) -> bytes:
    """A metric against a swept parameter: one line per series; non-finite y values are left out.

    ``xticklabels``: for a categorical parameter (bool, token, colour) the x values are
    0..k-1 and these label them.  Log axes leave out values <= 0.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.2, 3.6), dpi=100)
    n = 0
    for name, (x, y) in series.items():
        x = np.asarray(x, float); y = np.asarray(y, float)
        ok = np.isfinite(x) & np.isfinite(y)
        if logx:
            ok &= x > 0
        if logy:
            ok &= y > 0
        if ok.any():
            ax.plot(x[ok], y[ok], marker="o", ms=3, label=name)
            n += 1
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    if xticklabels is not None:
        ax.set_xticks(range(len(xticklabels)))
        ax.set_xticklabels(xticklabels, fontsize=7, rotation=30 if max(map(len, xticklabels), default=0) > 6 else 0)
    ax.set_xlabel(xlabel, fontsize=8); ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    if 1 < n <= 12:
        ax.legend(fontsize=6)
    return _fig_png(fig)


def error_png_plain(render: np.ndarray, reference: np.ndarray, lim: float | None = None,
                    scaled: bool = False) -> tuple[bytes, float]:
    """The signed error map of :func:`error_map_png` as a bare colour-mapped PNG (no axes, no colour bar).

    One pixel per pixel, RdBu_r on [-lim, lim]; returns (PNG bytes, lim) so a page
    can state the scale.  About 50x cheaper than the figure: for sweeps of many points.  ``lim`` and
    ``scaled``: as in :func:`error_map_png`.
    """
    plt = _plt()
    err = _signed_error(render, reference, scaled)
    lim = (float(np.max(np.abs(err))) or 1e-12) if lim is None or not lim > 0 else float(lim)
    buf = io.BytesIO()
    plt.imsave(buf, err, cmap="RdBu_r", vmin=-lim, vmax=lim, format="png")
    return buf.getvalue(), lim
