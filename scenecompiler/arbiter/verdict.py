"""Which side the arbiter sides with, pixel by pixel and overall (docs/arbiter.md).

For a chosen pixel and its disputed channel (the one of largest |render - reference| / max(1, |reference|))
with the arbiter's mean a and standard error s_a over n samples:

    z_render    = (render - a)    / sqrt(s_a^2 + s_render^2 + f^2)
    z_reference = (reference - a) / sqrt(s_a^2 + e_ref^2 + f^2),   f = (tol / 4) max(1, |a|)

s_a is at least 3 / n times the larger of the sampled part's mean and |render - reference| (the rule of
three: an event none of the n samples met, an occluder or a lit sliver, may have a probability up to
3 / n), and a pixel is decided only after ``min_samples`` (1024) samples (a heavy-tailed estimate,
a glossy lobe's, reads low with a small variance at first).  s_render is the Monte Carlo
render's own standard error (0 for the deterministic part), e_ref the
reference's quadrature error estimate, f a floor for float32 rounding (a quarter of the deterministic
tolerance, at least 2^-24).  A non-finite render or reference value disagrees (z = inf).
A side *agrees* when |z| < ``z_agree`` (3) and *disagrees* when |z| > z_crit: for the
reference and a deterministic render the normal quantile at 1 - alpha / (2 P) (P pixels, alpha
1e-3, at least 5); for a Monte Carlo render's pixel the Student-t quantile (nu = K - 1) at
1 - alpha / (2 * 3 * pixels of the image), since its pixels were chosen for their large
differences, noise included (without that, the largest of many noisy pixels would always read as
the renderer's error).

Verdict: ``renderer`` (the render disagrees, the reference agrees), ``reference`` (the other way),
``neither`` (both disagree), ``agree`` (both agree), else ``undecided``.  Undecided pixels (and
agreeing ones) are sampled again, twice as many samples each round, until they are decided, until
more samples cannot change them (s_a below a tenth of the other terms, a quarter for an agreement),
or the budget (samples per pixel, seconds) runs out; a first round of 16 samples measures what a
sample costs, so that no round overruns the seconds.  Overall: the verdict of more than half of the
decided pixels (renderer, reference, neither); with none decided, ``agree`` where more than half of
the estimated pixels agree; else ``undecided``.  A scene with a feature the arbiter does not model
(:mod:`.coverage`) is ``undecided`` without an estimate (no pixel blames a side), with a note naming
the feature.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..model import Scene
from ..util.distributions import t_quantile
from .coverage import unmodelled_notes
from .estimate import prepare, sample

__all__ = ["ArbiterResult", "arbitrate", "choose_pixels", "VERDICT_WORDS"]

VERDICT_WORDS = {"renderer": "the renderer is wrong here", "reference": "the reference is wrong here",
                 "neither": "neither side matches the arbiter here",
                 "agree": "render and reference both agree with the arbiter here",
                 "undecided": "undecided at this sample count"}
#: samples a pixel of the first round, which measures the time a sample takes
_PROBE = 16
#: samples a pixel per call of :func:`.estimate.sample`
_CHUNK = 2048
#: normal-like dof for the reference's and a deterministic render's z
_LARGE_DOF = 1e6


#: The note of an arbiter that cannot side with either: every disputed gap is under its floor.
BELOW_RESOLUTION = "below the arbiter's resolution"


@dataclass(frozen=True)
class ArbiterResult:
    """The arbiter's finding: ``verdict`` overall, ``pixels`` one dict each (x, y, channel, render,
    reference, arbiter, arbiter_se, samples, z_render, z_reference, verdict), ``counts`` by verdict."""

    verdict: str
    pixels: tuple
    counts: dict
    z_agree: float
    z_crit_render: float
    z_crit_reference: float
    seconds: float
    samples: int
    notes: tuple = field(default_factory=tuple)

    @property
    def words(self) -> str:
        if self.verdict == "undecided" and any(n.startswith(BELOW_RESOLUTION) for n in self.notes):
            return "undecided: the disputed gaps are below its resolution"
        return VERDICT_WORDS.get(self.verdict, self.verdict)

    def summary(self) -> str:
        c = ", ".join(f"{k} {v}" for k, v in self.counts.items() if v)
        return (f"arbiter (independent float64 Monte Carlo, docs/arbiter.md): {self.words} "
                f"({len(self.pixels)} pixels: {c or 'none'}; up to {self.samples} samples a pixel)"
                + "".join(f"; {n}" for n in self.notes if n.startswith(("the arbiter does not model",
                                                                       BELOW_RESOLUTION))))

    def to_dict(self) -> dict:
        return {"verdict": self.verdict, "words": self.words, "counts": dict(self.counts),
                "z_agree": self.z_agree, "z_crit_render": self.z_crit_render,
                "z_crit_reference": self.z_crit_reference, "seconds": self.seconds, "samples": self.samples,
                "pixels": [dict(p) for p in self.pixels], "notes": list(self.notes)}


def choose_pixels(score: np.ndarray, max_pixels: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the ``max_pixels`` pixels of largest ``score`` (H, W), those above 1 (flagged)
    first; every pixel with a positive score is eligible."""
    flat = np.nan_to_num(np.asarray(score, float), nan=np.inf).reshape(-1)
    order = np.argsort(-flat, kind="stable")
    order = order[flat[order] > 0][:max_pixels]
    return np.unravel_index(order, score.shape)


def _decide(zr: np.ndarray, zf: np.ndarray, z_agree: float, zc_r: np.ndarray, zc_f: float) -> np.ndarray:
    out = np.full(zr.shape, "undecided", dtype=object)
    ar, af = np.abs(zr) < z_agree, np.abs(zf) < z_agree
    dr, df = np.abs(zr) > zc_r, np.abs(zf) > zc_f
    out[dr & af] = "renderer"
    out[df & ar] = "reference"
    out[dr & df] = "neither"
    out[ar & af] = "agree"
    return out


def arbitrate(scene: Scene, render: np.ndarray, reference: np.ndarray, score: np.ndarray, *, tol: float,
              render_se: Optional[np.ndarray] = None, reference_error: Optional[np.ndarray] = None,
              render_passes: Optional[int] = None, max_pixels: int = 64, first_samples: int = 256,
              min_samples: int = 1024,
              max_samples: int = 1 << 16, seconds: float = 20.0, seed: int = 0, z_agree: float = 3.0,
              alpha: float = 1e-3) -> ArbiterResult:
    """Estimate the disputed pixels of ``scene`` (module docstring) and side with render or reference.

    render, reference, render_se, reference_error: (H, W, 3) images of the validated quantity;
    score: (H, W) how disputed each pixel is (> 1: flagged by the pass rule); render_passes: K of a
    Monte Carlo render (its pixels' z uses Student-t with K - 1 dof), None for a deterministic one."""
    t0 = time.perf_counter()
    H, W = score.shape
    rows, cols = choose_pixels(score, max_pixels)
    P = rows.size
    zeros = np.zeros((H, W, 3))
    rs = zeros if render_se is None else np.asarray(render_se, float)
    re = zeros if reference_error is None else np.asarray(reference_error, float)
    if P == 0:
        return ArbiterResult("undecided", (), {"undecided": 0}, z_agree, math.inf, math.inf,
                             time.perf_counter() - t0, 0, ("no disputed pixel",))
    missing = unmodelled_notes(scene)
    if missing:   # its estimate would leave part of the light out: a disagreement may be its own omission
        counts = {k: 0 for k in ("renderer", "reference", "neither", "agree", "undecided", "not estimated")}
        counts["undecided"] = P
        return ArbiterResult("undecided", (), counts, z_agree, math.inf, math.inf, time.perf_counter() - t0, 0,
                             tuple(missing))
    R = np.asarray(render, float)[rows, cols]
    F = np.asarray(reference, float)[rows, cols]
    ch = np.argmax(np.abs(R - F) / np.maximum(1.0, np.abs(F)), axis=1)
    pick = np.arange(P), ch
    r, f, sr, ef = R[pick], F[pick], rs[rows, cols][pick], re[rows, cols][pick]
    zc_f = max(5.0, t_quantile(1 - alpha / (2 * P), _LARGE_DOF))
    zc_mc = t_quantile(1 - alpha / (2 * 3 * H * W), render_passes - 1) if render_passes and render_passes > 1 \
        else zc_f
    zc_r = np.where(sr > 0, max(zc_mc, zc_f), zc_f)
    rng = np.random.default_rng(seed)
    px = prepare(scene, rows, cols)
    s1, s2 = np.zeros((P, 3)), np.zeros((P, 3))
    n = np.zeros(P, np.int64)
    floor = max(tol, 2.0 ** -22) / 4.0   # tol 0 still leaves float32's rounding
    sampled = px.supported & px.shaded   # the pixels with a sampled part (the others are exact)

    def stats():
        mean = px.exact + np.where(n[:, None] > 0, s1 / np.maximum(n, 1)[:, None], 0.0)
        var = np.where(n[:, None] > 1, (s2 - s1 * s1 / np.maximum(n, 1)[:, None]) / np.maximum(n - 1, 1)[:, None], 0.0)
        se = np.sqrt(np.maximum(var, 0.0) / np.maximum(n, 1)[:, None])
        a, sa = mean[pick], se[pick]
        if px.stochastic:
            # the rule of three: an event none of n samples met (an occluder, a lit sliver) may have a
            # probability up to 3 / n, and weigh as much as the sampled part or the disputed gap
            part = np.abs(s1[pick] / np.maximum(n, 1))
            sa = np.where(sampled, np.maximum(sa, 3.0 / np.maximum(n, 1) * np.maximum(part, np.abs(r - f))), sa)
        fl = floor * np.maximum(1.0, np.abs(a))
        with np.errstate(invalid="ignore"):   # a non-finite value disagrees with any estimate
            zr = np.where(np.isfinite(r), (r - a) / np.sqrt(sa ** 2 + sr ** 2 + fl ** 2), np.inf)
            zf = np.where(np.isfinite(f), (f - a) / np.sqrt(sa ** 2 + ef ** 2 + fl ** 2), np.inf)
        return a, sa, fl, zr, zf

    batch = first_samples
    notes: list[str] = []
    rate = None   # seconds per pixel and sample, measured
    while px.stochastic:
        a, sa, fl, zr, zf = stats()
        v = _decide(zr, zf, z_agree, zc_r, zc_f)
        v[sampled & (n < min_samples)] = "undecided"
        other = np.minimum(np.sqrt(sr ** 2 + fl ** 2), np.sqrt(ef ** 2 + fl ** 2))
        # an agreement too may turn into a disagreement while s_a dominates: sample until it does not
        open_ = ((v == "undecided") & (sa > 0.1 * other)) | ((v == "agree") & (sa > 0.25 * other))
        want = sampled & ((n == 0) | open_) & (n + batch <= max_samples)
        if not want.any():
            break
        idx = np.nonzero(want)[0]
        left = seconds - (time.perf_counter() - t0)
        # the first round is a probe of _PROBE samples: its time per sample bounds the later rounds' size
        m = _PROBE if rate is None else min(batch, int(left / max(rate * idx.size, 1e-12)))
        if m < _PROBE:
            notes.append(f"time budget ({seconds:g} s) spent")
            break
        t1 = time.perf_counter()
        sub = _subset(px, idx)
        for k in range(0, m, _CHUNK):   # bounded temporaries: (pixels, _CHUNK, 3) arrays
            a1, a2 = sample(scene, sub, min(_CHUNK, m - k), rng)
            s1[idx] += a1
            s2[idx] += a2
        rate = (time.perf_counter() - t1) / (m * idx.size)
        n[idx] += m
        if m == batch:
            batch *= 2
    a, sa, fl, zr, zf = stats()
    v = _decide(zr, zf, z_agree, zc_r, zc_f)
    if px.stochastic:
        v[sampled & (n < min_samples)] = "undecided"
    v[~px.supported] = "not estimated"
    if (~px.supported).any():
        notes.append("textured materials are not estimated by the arbiter")
    pixels = tuple({"x": int(cols[i]), "y": int(rows[i]), "channel": int(ch[i]), "render": float(r[i]),
                    "reference": float(f[i]), "arbiter": float(a[i]), "arbiter_se": float(sa[i]),
                    "render_se": float(sr[i]), "reference_error": float(ef[i]), "samples": int(n[i]),
                    "z_render": float(zr[i]), "z_reference": float(zf[i]), "verdict": str(v[i])} for i in range(P))
    counts = {k: int(np.count_nonzero(v == k)) for k in ("renderer", "reference", "neither", "agree", "undecided",
                                                          "not estimated")}
    decided = counts["renderer"] + counts["reference"] + counts["neither"]
    best = max(("renderer", "reference", "neither"), key=lambda k: counts[k])
    overall = best if decided and counts[best] * 2 > decided else "undecided"
    if not decided and counts["agree"] * 2 > int(px.supported.sum()):
        overall = "agree"
    gap = np.abs(r - f)[px.supported]
    if overall == "undecided" and gap.size and np.all(gap <= fl[px.supported]):
        # the rule's floor: float32's rounding (and tol) leaves such gaps to neither side
        notes.append(f"{BELOW_RESOLUTION} (the disputed gaps, at most {float(np.max(gap)):.3g}, are under "
                     f"max(tol, 2^-22) / 4 = {floor:.3g} per unit of value): it sides with neither")
    return ArbiterResult(overall, pixels, counts, z_agree, float(np.max(zc_r)), float(zc_f),
                         time.perf_counter() - t0, int(n.max()), tuple(notes))


def _subset(px, idx: np.ndarray):
    """The pixels ``idx`` of ``px`` (a :class:`.estimate.Pixels`)."""
    from dataclasses import replace
    return replace(px, rows=px.rows[idx], cols=px.cols[idx], exact=px.exact[idx], supported=px.supported[idx],
                   shaded=px.shaded[idx], position=px.position[idx], ng=px.ng[idx], normal=px.normal[idx],
                   wo=px.wo[idx], shape=px.shape[idx])
