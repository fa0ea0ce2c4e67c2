"""The statistical pass rule for Monte Carlo renders (docs/model.md §5); numpy only.

docs/model.md §5: "Monte Carlo renders are compared statistically: the difference must be
explained by the render's own noise (its per-pixel standard error), and a render with a bias as
small as 1% of the image mean must fail at the default sample count."

Input: a render made of K independent passes (``scenecompiler.mitsuba.passes.render_passes``):
per pixel and channel the mean m of the K pass values, its standard error
s = sqrt(var_unbiased(pass values) / K), and the K per-pass image means; a reference r with an
optional per-pixel error e (a 1-sigma quadrature error estimate; 0 for an exact reference).

Rule (a), per pixel: sigma = sqrt(s^2 + e^2), d = m - r.  With K passes, d / s is Student-t with
nu = K - 1 degrees of freedom (the pass values are means of many samples, so close to normal; e is
a known error, so using nu = K - 1 for sigma is conservative).  A pixel *exceeds* when

    |d| > max(t_crit * sigma, tau),    t_crit = t_nu quantile at 1 - pixel_alpha / 2,
                                       tau = atol * max(1, |r|)

(tau is the deterministic tolerance: it keeps float32 rounding from counting where sigma is
tiny, and is the whole test where sigma = 0: background, fully deterministic light).  Under the
null hypothesis (an unbiased render) a pixel with sigma > 0 exceeds with probability at most
pixel_alpha, independently of the other pixels (each pixel has its own samples), so the count X_c
of exceeding stochastic pixels of channel c is at most Binomial(n_c, pixel_alpha) -- if the pass
values were exactly normal.  They are not quite (a pass averages 16 samples of a skewed
estimator), and the t tails come out a little heavier: measured 1.016% for the nominal 1% on the
test scene (benchmarks/stat_false_failures.py, 400 seeds), 1.161% with a glossy ball added
(penumbrae, silhouettes, interreflections; ``--ball``, 40 seeds), and 3.4% on silhouette pixels
whose reference error is estimated as |ref(256 strata) - ref(64 strata)| (0.97% inside; a
perspective view of the floor's edges).  With a million pixels a binomial bound at exactly pixel_alpha would turn
that into certain failure, so the rule uses p_a = pixel_alpha * (1 + share_slack) (default slack
0.5: p_a = 1.5%) and allows k_c = the smallest k with P(Binomial(n_c, p_a) > k) <= alpha_test, plus
floor(deterministic_share * n_det) deterministic pixels (the float32/float64 visibility allowance
of docs/model.md §5).  A channel fails when its exceeding pixels (stochastic and deterministic)
number more than that.

Rule (b), image mean: per channel, M = mean(m), R = mean(r); the standard error of M is computed
from the K per-pass image means, se_M = sd(pass means, unbiased) / sqrt(K), which includes any
correlation between pixels; the reference's error of R is ``reference_mean_error`` when the caller
knows it (e.g. a reference that is itself a K-pass render: its own se_M), else mean(e) (quadrature
errors of neighbouring pixels share their sign: treated as fully correlated, the conservative
choice; for independent pixel errors it overstates se_R by sqrt(N) and costs power).
z_bias = (M - R) / sqrt(se_M^2 + se_R^2) is t_nu; the channel fails when
|z_bias| > t_nu quantile at 1 - alpha_test / 2 and |M - R| > bias_rtol * mean(|R|) (default 1e-4:
a floor for float32 rounding, 100x below the 1% promise).  An image mean without noise
(sqrt(se_M^2 + se_R^2) <= 2^-23 max(|M|, |R|), float32 rounding: every pass gave the same image)
is a deterministic value and fails only beyond max(bias_rtol * mean(|R|), tau) with rule (a)'s
tau = atol * max(1, |R|).

False alarms: the 2C tests (C channels, rules a and b) each run at alpha_test = false_alarm / (2C),
so by Bonferroni an unbiased render fails with probability at most ``false_alarm`` (default 1e-3).

Power (how the default sample count was chosen).  A bias b of the image mean is detected with
probability P(|T| > t_crit), T = (Z + delta) / S, delta = b / se, S^2 ~ chi^2_nu / nu
(:func:`detection_probability`).  With the defaults (K = 16 passes, nu = 15, alpha_test = 1e-3/6)
t_crit = 4.97 and 99% power needs delta >= 8.08 (:func:`min_detectable_delta`): a 1% bias fails
with probability >= 99% when se_M <= 0.01 * mean / 8.08 = 0.124% of the image mean.  For a render
of N pixels with spp samples each and a per-sample coefficient of variation cv (per-sample
standard deviation, root-mean-square over the pixels, over the image mean; pixels independent)
se_M / mean = cv / sqrt(N * spp).  The shipped scenes are 160 x 120 to 320 x 240 (N = 19200 to
76800); at K x spp = 16 x 16 = 256 samples per pixel, N * spp >= 4.9e6, so 1% is detected with 99%
probability up to cv = 2.75 at 160 x 120 (5.5 at 320 x 240).  The test scene (a floor under a point
light and a sphere area light, ``path``: the random choice between the two emitters dominates) has
cv = 1.27 (benchmarks/stat_false_failures.py): at 160 x 120 it detects a bias of 0.46%.  The
shipped scenes in physical mode under ``path`` at the default count detect 0.05% (default.usda) to
0.69% (bench/eight_lights.usda, 8 lights) (``stat_false_failures.py --shipped``).  Every
result carries its own ``min_detectable_bias`` and ``powered`` (the 1% promise holds for that
render), so a noisier or smaller render shows that it is underpowered rather than passing
silently; raise K or spp then (se_M falls as 1 / sqrt(K * spp)).

Why K = 16 passes and not fewer, bigger ones: t_crit and delta_min grow fast for few degrees of
freedom (K = 8: t_crit 7.27, delta_min 12.3; K = 16: 4.97, 8.08; K = 32: 4.28, 6.90; normal: 3.76,
6.09), and each pass must average enough samples for its pixel values to be close to normal (the
t statistic assumes it: at 16 spp per pass the measured share of |t| > t_crit is 1.016% for the
nominal 1%, 400 seeds); a pass costs one kernel launch (milliseconds), so K = 16 of 16 spp is the balance.

The Student-t and binomial functions are implemented here (scipy is not a dependency):
:func:`t_cdf` by the regularised incomplete beta function (continued fraction),
:func:`t_quantile` by bisection on it.
"""
from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import asdict, dataclass

import numpy as np

from ..mitsuba.passes import DEFAULT_PASSES, DEFAULT_SPP_PER_PASS  # noqa: F401  (the rule's K and spp)
from ..util.distributions import betainc_regularized, binomial_upper_bound, t_cdf, t_quantile  # noqa: F401

#: Probability that an unbiased render fails the whole check (Bonferroni over rules and channels).
DEFAULT_FALSE_ALARM = 1e-3
#: Two-sided per-pixel tail probability: the share of pixels expected beyond t_crit under noise alone.
DEFAULT_PIXEL_ALPHA = 0.01
#: Relative allowance over pixel_alpha for the pass values' departure from normality (rule (a)).
DEFAULT_SHARE_SLACK = 0.5
#: Deterministic tolerance tau = atol * max(1, |r|), as for deterministic renders (docs/model.md §5).
DEFAULT_ATOL = 1e-4
#: float32's relative rounding (2^-23): standard errors of image means below it of the means are no noise.
_FLOAT32_EPS = 2.0 ** -23
#: Share of deterministic pixels allowed over tau (float32/float64 visibility, docs/model.md §5).
DEFAULT_DETERMINISTIC_SHARE = 1e-3
#: Image-mean biases below this share of the image mean never fail (float32 rounding; 100x below 1%).
DEFAULT_BIAS_RTOL = 1e-4
#: The bias (relative to the image mean) a default render must detect (docs/model.md §5), and with what power.
TARGET_BIAS = 0.01
TARGET_POWER = 0.99


def _normal_cdf(x: np.ndarray) -> np.ndarray:
    return 0.5 * np.vectorize(math.erfc)(-np.asarray(x, np.float64) / math.sqrt(2.0))


def detection_probability(delta: float, dof: float, t_crit: float) -> float:
    """P(|T| > t_crit) for T = (Z + delta) / S, Z normal, S^2 ~ chi^2_dof / dof: the power of the
    two-sided t test against a bias of ``delta`` standard errors (noncentral t, by quadrature over S)."""
    if math.isinf(dof):
        return float(_normal_cdf(delta - t_crit) + _normal_cdf(-delta - t_crit))
    # chi^2_dof density on a fine grid of u = S^2 * dof (trapezoid rule; 4000 points cover > 1 - 1e-12)
    u = np.linspace(1e-9, dof + 40.0 * math.sqrt(2.0 * dof) + 40.0, 4000)
    logf = (dof / 2.0 - 1.0) * np.log(u) - u / 2.0 - (dof / 2.0) * math.log(2.0) - math.lgamma(dof / 2.0)
    f = np.exp(logf)
    s = np.sqrt(u / dof)
    g = _normal_cdf(delta - t_crit * s) + _normal_cdf(-delta - t_crit * s)
    return float(np.trapezoid(g * f, u) / np.trapezoid(f, u))


@lru_cache(maxsize=256)
def min_detectable_delta(dof: float, t_crit: float, power: float = TARGET_POWER) -> float:
    """The smallest bias, in standard errors, that the t test detects with probability ``power``."""
    lo, hi = 0.0, t_crit + 10.0
    while detection_probability(hi, dof, t_crit) < power:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if detection_probability(mid, dof, t_crit) < power:
            lo = mid
        else:
            hi = mid
    return hi


def min_detectable_bias(rel_stderr: float, passes: int = DEFAULT_PASSES, false_alarm: float = DEFAULT_FALSE_ALARM,
                        channels: int = 3, power: float = TARGET_POWER) -> float:
    """The image-mean bias (relative, like ``rel_stderr`` = se_M / image mean) rule (b) detects with
    probability ``power``: delta_min(nu = K - 1, t_crit) * rel_stderr."""
    dof = passes - 1
    t_crit = t_quantile(1.0 - false_alarm / (2 * channels) / 2.0, dof)
    return min_detectable_delta(dof, t_crit, power) * rel_stderr


# ---------------------------------------------------------------- the check

@dataclass(frozen=True)
class StatResult:
    """The outcome of :func:`statistical_check` (docs/model.md §5); JSON-ready by :meth:`to_dict`.

    Per-channel tuples are in channel order.  ``exceed_share`` = exceeding stochastic pixels /
    stochastic pixels; ``expected_share`` = pixel_alpha, the share noise alone gives;
    ``allowed_share`` = the binomial bound k_c / n_c used (at pixel_alpha * (1 + share_slack)).
    ``bias`` = M - R (absolute),
    ``bias_rel`` = bias / mean(reference over all channels), ``bias_stderr`` = sqrt(se_M^2 + se_R^2),
    ``bias_z`` = bias / bias_stderr (0 where both are 0).  ``min_detectable_bias``: the smallest
    image-mean bias (relative to the image mean) this render detects with 99% probability;
    ``powered``: it is <= 1% (the promise of docs/model.md §5 holds for this render).
    ``worst``: the pixel with the largest |d| / max(t_crit * sigma, tau).
    """

    status: str                      # 'pass' or 'fail'
    reasons: tuple[str, ...]
    passes: int
    dof: int
    pixel_alpha: float
    share_slack: float
    false_alarm: float
    alpha_test: float
    pixel_t_crit: float
    bias_t_crit: float
    stochastic_pixels: tuple[int, ...]
    deterministic_pixels: tuple[int, ...]
    exceed_count: tuple[int, ...]
    deterministic_mismatches: tuple[int, ...]
    allowed_count: tuple[int, ...]
    exceed_share: tuple[float, ...]
    expected_share: float
    allowed_share: tuple[float, ...]
    image_mean: tuple[float, ...]
    reference_mean: tuple[float, ...]
    bias: tuple[float, ...]
    bias_rel: tuple[float, ...]
    bias_stderr: tuple[float, ...]
    bias_z: tuple[float, ...]
    min_detectable_bias: float
    powered: bool
    atol: float
    worst: dict

    @property
    def passed(self) -> bool:
        return self.status == "pass"

    def to_dict(self) -> dict:
        """Plain lists and floats; non-finite floats become None (strict JSON)."""
        def clean(v):
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return v
        return clean(asdict(self))


def _as_image(a, name: str) -> np.ndarray:
    x = np.asarray(a, dtype=np.float64)
    if x.ndim == 2:
        x = x[..., None]
    if x.ndim != 3:
        raise ValueError(f"{name} must be (H, W) or (H, W, C), got shape {x.shape}")
    return x


def pixel_z(mean, stderr, reference, reference_error=None, *, t_crit: float, atol: float = DEFAULT_ATOL) -> np.ndarray:
    """The per-pixel statistic of rule (a) (docs/model.md §5): (H, W, C) float64

        z = |m - r| / max(sigma, tau / t_crit),   sigma = sqrt(s^2 + e^2),   tau = atol * max(1, |r|)

    i.e. |d| / sigma wherever t_crit * sigma >= tau (every pixel the noise speaks for), and the
    deterministic tolerance measured in the same unit where sigma is smaller, so that a pixel
    exceeds rule (a) exactly when z > t_crit (``t_crit``: :attr:`StatResult.pixel_t_crit`).
    A non-finite render value gives z = inf; d = 0 gives z = 0 (also where sigma = tau = 0).
    """
    m = _as_image(mean, "mean")
    s = _as_image(stderr, "stderr")
    r = _as_image(reference, "reference")
    e = np.zeros_like(r) if reference_error is None else _as_image(reference_error, "reference_error")
    d = np.where(np.isfinite(m), m - r, np.inf)
    floor = np.maximum(np.sqrt(s * s + e * e), atol * np.maximum(1.0, np.abs(r)) / t_crit)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d == 0, 0.0, np.abs(d) / floor)


def statistical_check(mean, stderr, reference, reference_error=None, *, passes: int,
                      pass_image_means=None, reference_mean_error=None, pixel_alpha: float = DEFAULT_PIXEL_ALPHA,
                      false_alarm: float = DEFAULT_FALSE_ALARM, atol: float = DEFAULT_ATOL,
                      deterministic_share: float = DEFAULT_DETERMINISTIC_SHARE,
                      bias_rtol: float = DEFAULT_BIAS_RTOL, share_slack: float = DEFAULT_SHARE_SLACK) -> StatResult:
    """Is ``mean`` (K-pass Monte Carlo render) explained by its noise around ``reference``? (docs/model.md §5)

    mean, stderr: (H, W, C) per-pixel mean of the K pass values and its standard error
    sqrt(var_unbiased / K); reference, reference_error: (H, W, C) (error None: an exact reference).
    passes: K (nu = K - 1 degrees of freedom).  pass_image_means: (K, C) image mean of each pass
    (None: se_M = sqrt(sum stderr^2) / N, exact when pixels are independent, as Mitsuba's samplers
    make them).  reference_mean_error: (C,) standard error of the reference's image mean (None:
    mean(reference_error), errors fully correlated).  Rules (a) and (b) and their thresholds are
    in the module docstring.
    """
    m = _as_image(mean, "mean")
    s = _as_image(stderr, "stderr")
    r = _as_image(reference, "reference")
    e = np.zeros_like(r) if reference_error is None else _as_image(reference_error, "reference_error")
    if not (m.shape == s.shape == r.shape == e.shape):
        raise ValueError(f"shapes differ: mean {m.shape}, stderr {s.shape}, reference {r.shape}, "
                         f"reference_error {e.shape}")
    if passes < 2:
        raise ValueError("a statistical check needs at least 2 passes (the standard error comes from them)")
    if np.any(s < 0) or np.any(e < 0):
        raise ValueError("standard errors must be >= 0")
    h, w, nch = m.shape
    dof = passes - 1
    alpha_test = false_alarm / (2 * nch)
    t_pix = t_quantile(1.0 - pixel_alpha / 2.0, dof)
    t_bias = t_quantile(1.0 - alpha_test / 2.0, dof)
    reasons: list[str] = []

    finite = np.isfinite(m)
    d = np.where(finite, m - r, np.inf)
    sigma = np.sqrt(s * s + e * e)
    # excess = |d| / max(t_crit * sigma, tau): the viewer's z (pixel_z) over t_crit; > 1: the pixel exceeds
    excess = pixel_z(m, s, r, e, t_crit=t_pix, atol=atol) / t_pix
    exceeds = excess > 1.0
    stoch = sigma > 0
    n_st = stoch.reshape(-1, nch).sum(axis=0)
    n_det = (~stoch).reshape(-1, nch).sum(axis=0)
    x_st = (exceeds & stoch).reshape(-1, nch).sum(axis=0)
    x_det = (exceeds & ~stoch).reshape(-1, nch).sum(axis=0)
    p_allowed = min(1.0, pixel_alpha * (1.0 + share_slack))
    allowed = [binomial_upper_bound(int(n_st[c]), p_allowed, alpha_test)
               + int(math.floor(deterministic_share * int(n_det[c]))) for c in range(nch)]
    nonfinite = int((~finite).sum())
    if nonfinite:
        reasons.append(f"{nonfinite} NaN/Inf value(s) in the render")
    for c in range(nch):
        if x_st[c] + x_det[c] > allowed[c]:
            reasons.append(f"channel {c}: {int(x_st[c] + x_det[c])} pixels beyond max(t_crit*sigma, tol) "
                           f"({int(x_st[c])} of {int(n_st[c])} stochastic, {int(x_det[c])} of {int(n_det[c])} "
                           f"deterministic); noise explains at most {allowed[c]} (docs/model.md §5)")

    # rule (b): the image mean
    mm = np.where(finite, m, 0.0).reshape(-1, nch).mean(axis=0)
    rm = r.reshape(-1, nch).mean(axis=0)
    if pass_image_means is not None:
        pm = np.asarray(pass_image_means, np.float64).reshape(passes, nch)
        se_m = pm.std(axis=0, ddof=1) / math.sqrt(passes)
    else:
        se_m = np.sqrt((s * s).reshape(-1, nch).sum(axis=0)) / (h * w)
    if reference_mean_error is not None:
        se_r = np.broadcast_to(np.asarray(reference_mean_error, np.float64), (nch,))
        if np.any(se_r < 0):
            raise ValueError("reference_mean_error must be >= 0")
    else:
        se_r = e.reshape(-1, nch).mean(axis=0)
    se_b = np.sqrt(se_m ** 2 + se_r ** 2)
    bias = mm - rm
    overall = float(np.mean(np.abs(rm)))
    # A floor far below the 1% promise: float32 accumulation alone moves an image mean by ~1e-6 of it.
    bias_tol = bias_rtol * overall
    # Without noise (se_M and se_R within float32 rounding of the means: every pass gave the same
    # image) the image mean is a deterministic value, held to rule (a)'s tau: an image of ~1e-25
    # (rounding residue of light that reaches nothing) otherwise failed on a bias of 6e-25 that
    # every pixel's tolerance allows.
    noiseless = se_b <= _FLOAT32_EPS * np.maximum(np.abs(mm), np.abs(rm))
    noiseless_tol = np.maximum(bias_tol, atol * np.maximum(1.0, np.abs(rm)))
    with np.errstate(divide="ignore", invalid="ignore"):
        bias_z = np.where(~noiseless, bias / np.where(noiseless, 1.0, se_b),
                          np.where(np.abs(bias) > noiseless_tol, np.inf, 0.0))
        bias_rel = bias / overall if overall > 0 else np.where(bias == 0, 0.0, np.inf)
    for c in range(nch):
        if abs(bias_z[c]) > t_bias and abs(bias[c]) > bias_tol:
            rel = f"{100 * bias_rel[c]:+.3g}% of the image mean" if overall > 0 else "the reference's image mean is 0"
            reasons.append(f"channel {c}: image-mean bias {bias[c]:.4g} ({rel}) "
                           f"is {abs(bias_z[c]):.3g} standard errors, over {t_bias:.3g} (docs/model.md §5)")
    delta_min = min_detectable_delta(dof, t_bias)
    mdb = float(delta_min * se_b.max() / overall) if overall > 0 else math.inf
    powered = bool(mdb <= TARGET_BIAS)

    flat = np.where(np.isfinite(excess), excess, np.finfo(np.float64).max).reshape(-1)
    i = int(np.argmax(flat))
    y, x, c = np.unravel_index(i, m.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        zw = float(d[y, x, c] / sigma[y, x, c]) if sigma[y, x, c] > 0 else (0.0 if d[y, x, c] == 0 else math.inf)
    worst = {"y": int(y), "x": int(x), "channel": int(c), "render": float(m[y, x, c]),
             "reference": float(r[y, x, c]), "stderr": float(s[y, x, c]), "reference_error": float(e[y, x, c]),
             "z": zw, "excess": float(excess[y, x, c])}
    with np.errstate(divide="ignore", invalid="ignore"):
        share = tuple(float(x_st[c] / n_st[c]) if n_st[c] else 0.0 for c in range(nch))
        allowed_share = tuple(float(allowed[c] / n_st[c]) if n_st[c] else 0.0 for c in range(nch))
    return StatResult(
        status="fail" if reasons else "pass", reasons=tuple(reasons), passes=int(passes), dof=int(dof),
        pixel_alpha=float(pixel_alpha), share_slack=float(share_slack), false_alarm=float(false_alarm),
        alpha_test=float(alpha_test), pixel_t_crit=float(t_pix), bias_t_crit=float(t_bias),
        stochastic_pixels=tuple(int(v) for v in n_st), deterministic_pixels=tuple(int(v) for v in n_det),
        exceed_count=tuple(int(v) for v in x_st), deterministic_mismatches=tuple(int(v) for v in x_det),
        allowed_count=tuple(int(v) for v in allowed), exceed_share=share, expected_share=float(pixel_alpha),
        allowed_share=allowed_share, image_mean=tuple(float(v) for v in mm), reference_mean=tuple(float(v) for v in rm),
        bias=tuple(float(v) for v in bias), bias_rel=tuple(float(v) for v in np.broadcast_to(bias_rel, (nch,))),
        bias_stderr=tuple(float(v) for v in se_b), bias_z=tuple(float(v) for v in bias_z),
        min_detectable_bias=mdb, powered=powered, atol=float(atol), worst=worst)
