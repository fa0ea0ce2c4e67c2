"""Closed forms of unoccluded irradiance per unit radiance (float64, numpy only).

Each function returns E / L = integral over the source's solid angle (clipped at the horizon of
the shading normal N) of max(0, N.w) dw, for a source of constant radiance L.  The physical
reference (:mod:`.area`) uses them as control variates: where nothing occludes the source they
are the whole diffuse answer, and quadrature only integrates the shadowed part (docs/model.md §3).

- :func:`polygon` -- Lambert's formula for a planar polygon (a RectLight), with the polygon
  first clipped to the upper half-space of N (Sutherland-Hodgman against one plane):
  E/L = 1/2 |sum_k theta_k (Gamma_k . N)|, theta_k the angle between the unit vectors to
  consecutive vertices, Gamma_k the unit normal of the plane through p and that edge.
- :func:`cone` -- a cone of directions of half-angle alpha <= 90 degrees whose axis makes the angle
  beta with N (a SphereLight seen from outside: sin(alpha) = r/d; a DistantLight with angle):
  every horizon case (Snyder 1996, "Area light sources for real-time graphics"):
    beta <= 90 - alpha:  pi sin^2(alpha) cos(beta)                          (wholly above)
                         (this case, not the next, at alpha = 90, beta = 0: the hemisphere, pi)
    beta >= 90 + alpha:  0                                                  (wholly below)
    otherwise, x = cot(alpha), y = -x cot(beta):
        (cos(beta) acos(y) - x sin(beta) sqrt(1 - y^2)) sin^2(alpha) + atan(sin(beta) sqrt(1 - y^2) / x)
  and for alpha > 90 degrees the complement: E(alpha, beta) = pi - E(180 - alpha, 180 - beta).
- A constant dome over an unoccluded point: E/L = pi (no function needed).
"""
from __future__ import annotations

import numpy as np

__all__ = ["polygon", "cone"]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def polygon(points: np.ndarray, normals: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """E/L of a convex planar polygon at points (K, 3) with unit normals (K, 3); vertices (V, 3)
    in order (either winding).  Both sides of the polygon count: the caller masks a one-sided
    emitter.  Returns (K,)."""
    P = np.asarray(points, np.float64).reshape(-1, 3)
    N = np.asarray(normals, np.float64).reshape(-1, 3)
    V = np.asarray(vertices, np.float64).reshape(-1, 3)
    nv = V.shape[0]
    rel = V[None, :, :] - P[:, None, :]                     # (K, V, 3)
    h = _dot(rel, N[:, None, :])                            # heights above the horizon plane
    above = h > 0.0
    # Sutherland-Hodgman against the plane h = 0: each edge a -> b emits a (if above) and the
    # crossing point (if a and b are on different sides): at most 2 slots per edge.
    k = P.shape[0]
    slots = np.zeros((k, 2 * nv, 3))
    keep = np.zeros((k, 2 * nv), bool)
    for i in range(nv):
        j = (i + 1) % nv
        a, b, ha, hb = rel[:, i], rel[:, j], h[:, i], h[:, j]
        slots[:, 2 * i] = a
        keep[:, 2 * i] = above[:, i]
        cross = above[:, i] != above[:, j]
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(cross, ha / np.where(cross, ha - hb, 1.0), 0.0)
        c = a + (b - a) * t[:, None]
        c = c - N * _dot(c, N)[:, None]                     # exactly on the horizon (rounding)
        slots[:, 2 * i + 1] = c
        keep[:, 2 * i + 1] = cross
    order = np.argsort(~keep, axis=1, kind="stable")        # the kept slots first, in order
    slots = np.take_along_axis(slots, order[:, :, None], axis=1)
    return lambert_sum(slots, keep.sum(axis=1), N)


def lambert_sum(rel: np.ndarray, count: np.ndarray, N: np.ndarray) -> np.ndarray:
    """E/L = 1/2 |sum_k theta_k (Gamma_k . N)| (K,) of polygons (K, m, 3) relative to the points, the
    first ``count`` (K,) vertices of each in order (fewer than 3: 0), at unit normals N (K, 3)."""
    m = rel.shape[1]
    idx = np.arange(m)[None, :]
    nxt = np.where(idx + 1 < count[:, None], idx + 1, 0)
    u = rel / np.maximum(np.linalg.norm(rel, axis=-1, keepdims=True), 1e-300)
    un = np.take_along_axis(u, nxt[:, :, None], axis=1)
    cr = np.cross(u, un)
    sn = np.linalg.norm(cr, axis=-1)
    theta = np.arctan2(sn, _dot(u, un))
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(sn > 0, _dot(cr, N[:, None, :]) / np.where(sn > 0, sn, 1.0), 0.0)
    valid = (idx < count[:, None]) & (count[:, None] >= 3)
    return 0.5 * np.abs(np.sum(np.where(valid, theta * g, 0.0), axis=1))


def _cone_upto_90(cos_beta: np.ndarray, sin2_alpha: np.ndarray) -> np.ndarray:
    cb = np.clip(cos_beta, -1.0, 1.0)
    s2 = np.clip(sin2_alpha, 0.0, 1.0)
    sb = np.sqrt(np.maximum(0.0, 1.0 - cb * cb))
    # >=: at alpha = 90 degrees and beta = 0 (a hemisphere of directions about N) the partial case's
    # atan term is atan2(0, 0) = 0 where its limit is pi/2 (half the answer); the whole case is exact
    # on its boundary beta = 90 - alpha, and at beta = 90 + alpha it gives 0 as it should.
    whole = cb * cb >= s2
    out = np.where(whole, np.pi * s2 * np.maximum(cb, 0.0), 0.0)
    part = ~whole & (s2 > 0)
    if np.any(part):
        cbp, sbp, s2p = cb[part], sb[part], s2[part]
        x = np.sqrt(np.maximum(1.0 / s2p - 1.0, 0.0))      # cot(alpha)
        with np.errstate(invalid="ignore", divide="ignore"):
            y = np.where(sbp > 0, -x * cbp / np.where(sbp > 0, sbp, 1.0), 0.0)
        y = np.clip(y, -1.0, 1.0)
        q = sbp * np.sqrt(1.0 - y * y)
        with np.errstate(invalid="ignore", divide="ignore"):
            at = np.where(x > 0, np.arctan2(q, x), np.pi / 2 * (q > 0))
        out[part] = np.maximum(0.0, (cbp * np.arccos(y) - x * q) * s2p + at)
    return out


def cone(cos_beta: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """E/L of a cone of directions of half-angle ``alpha`` (radians, in [0, pi]) whose axis has the
    cosine ``cos_beta`` with N, every horizon case (module docstring).  Broadcasts; returns float64."""
    cb = np.asarray(cos_beta, np.float64)
    a = np.broadcast_to(np.asarray(alpha, np.float64), cb.shape)
    s2 = np.sin(a) ** 2
    wide = a > np.pi / 2
    out = _cone_upto_90(cb, s2)
    if np.any(wide):
        out = np.where(wide, np.pi - _cone_upto_90(-cb, s2), out)
    return out
