"""Student-t and binomial distributions without SciPy, for the statistical rule (docs/model.md §5) and the
arbiter (docs/arbiter.md): one home, so that a stage that needs a quantile does not import validation.

``t_cdf(t, nu) = 1 - I_{nu/(nu+t^2)}(nu/2, 1/2) / 2`` for t >= 0 (symmetric), ``t_quantile`` its inverse by
bisection, ``binomial_upper_bound`` an exact tail bound.

>>> round(t_quantile(0.975, 10), 4)
2.2281
>>> round(t_cdf(0.0, 3.0), 12)
0.5
>>> binomial_upper_bound(1000, 0.001, 0.01)
4
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["betainc_regularized", "t_cdf", "t_quantile", "binomial_upper_bound"]


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes 6.4)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 400):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def betainc_regularized(a: float, b: float, x: float) -> float:
    """I_x(a, b), the regularised incomplete beta function, for a, b > 0 and x in [0, 1]."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    front = math.exp(ln_front)
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, dof: float) -> float:
    """Student-t CDF: F(t) = 1 - I_{nu/(nu+t^2)}(nu/2, 1/2) / 2 for t >= 0, symmetric (normal for dof = inf)."""
    if math.isinf(dof):
        return 0.5 * math.erfc(-t / math.sqrt(2.0))
    tail = 0.5 * betainc_regularized(dof / 2.0, 0.5, dof / (dof + t * t))
    return 1.0 - tail if t >= 0 else tail


@lru_cache(maxsize=256)  # the check asks for the same few quantiles again and again
def t_quantile(p: float, dof: float) -> float:
    """The t_dof quantile: the t with t_cdf(t, dof) = p, by bisection (absolute accuracy 1e-12)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"quantile probability {p} must be in (0, 1)")
    if p < 0.5:
        return -t_quantile(1.0 - p, dof)
    lo, hi = 0.0, 1.0
    while t_cdf(hi, dof) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


def binomial_upper_bound(n: int, p: float, alpha: float) -> int:
    """The smallest k with P(Binomial(n, p) > k) <= alpha (exact, log-space sums of the pmf)."""
    if n <= 0 or p <= 0.0:
        return 0
    if p >= 1.0:
        return n
    mean, sd = n * p, math.sqrt(n * p * (1.0 - p))
    k_hi = int(min(n, math.ceil(mean + 40.0 * sd + 60.0)))  # the mass beyond is < 1e-300
    ks = np.arange(k_hi + 1, dtype=np.float64)
    lg = np.array([math.lgamma(k + 1.0) for k in range(k_hi + 1)]) + \
        np.array([math.lgamma(n - k + 1.0) for k in range(k_hi + 1)])
    logpmf = math.lgamma(n + 1.0) - lg + ks * math.log(p) + (n - ks) * math.log1p(-p)
    pmf = np.exp(logpmf - logpmf.max())
    total = pmf.sum()
    # tail[k] = P(X > k) (relative to the window, which holds all the mass that matters)
    tail = (total - np.cumsum(pmf)) / total
    ok = np.nonzero(tail <= alpha)[0]
    return int(ok[0]) if ok.size else n
