"""The arbiter's own IES lookup (docs/model.md §4.2 "IES", docs/ies.md), float64, from the parsed table
of :mod:`scenecompiler.ies` (input data; the lookups of the render and the reference are not used).

With (x, y, z) = R^T w the emission direction w in the light's frame R (``IESShaping.frame``):

    theta = atan2(sqrt(x^2 + y^2), -z),  phi = atan2(y, x) mod 360   (degrees)
    theta' = 180 - (180 - theta) / (1 + angleScale)
    factor = I(theta', fold(phi)) / (mean if normalize else 1)

I bilinear in the file's (vertical, horizontal) angles, 0 outside its vertical range; fold by the
horizontal range: one angle (axial), 0-90 (quadrants), 0-180 (bilateral), 90-270 (bilateral about
the 90-270 plane), else as is, a range 0..h < 360 closed from h to 360 by the values at 0.
mean = (1 / 4 pi) int I dOmega (angleScale not applied), by Gauss-Legendre on every cell between
the unfolded knots (I is linear in phi on each, so 4 nodes are exact there; 8 in theta).
"""
from __future__ import annotations

import math

import numpy as np

from ..ies import IESShaping

__all__ = ["ies_factor", "ies_mean"]

_MEANS: dict[int, float] = {}


def _fold(h: np.ndarray, phi: np.ndarray) -> np.ndarray:
    if h[0] == 0 and h[-1] == 90:
        p = np.where(phi > 180, 360 - phi, phi)
        return np.where(p > 90, 180 - p, p)
    if h[0] == 0 and h[-1] == 180:
        return np.where(phi > 180, 360 - phi, phi)
    if h[0] == 90 and h[-1] == 270:
        return np.where(phi < 90, 180 - phi, np.where(phi > 270, 540 - phi, phi))
    return phi


def _table(s: IESShaping) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertical, horizontal, candela (H, V)), a range 0..h < 360 closed at 360 by the column at 0."""
    p = s.profile
    v, h, c = (np.asarray(a, float) for a in (p.vertical, p.horizontal, p.candela))
    if h.size > 1 and h[0] == 0 and h[-1] not in (90, 180) and h[-1] < 360:
        h, c = np.append(h, 360.0), np.vstack([c, c[:1]])
    return v, h, c


def _interp(v: np.ndarray, h: np.ndarray, c: np.ndarray, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Bilinear I(theta, phi) (degrees; phi already folded), 0 outside the vertical range."""
    inside = (theta >= v[0]) & (theta <= v[-1])
    if v.size == 1:
        i0 = i1 = np.zeros(theta.shape, np.int64)
        ft = np.zeros_like(theta)
    else:
        i0 = np.clip(np.searchsorted(v, theta, side="right") - 1, 0, v.size - 2)
        i1 = i0 + 1
        ft = np.clip((theta - v[i0]) / (v[i1] - v[i0]), 0.0, 1.0)
    if h.size == 1:
        val = (1 - ft) * c[0, i0] + ft * c[0, i1]
    else:
        j0 = np.clip(np.searchsorted(h, phi, side="right") - 1, 0, h.size - 2)
        j1 = j0 + 1
        fp = np.clip((phi - h[j0]) / (h[j1] - h[j0]), 0.0, 1.0)
        val = ((1 - fp) * ((1 - ft) * c[j0, i0] + ft * c[j0, i1]) + fp * ((1 - ft) * c[j1, i0] + ft * c[j1, i1]))
    return np.where(inside, val, 0.0)


def ies_mean(s: IESShaping) -> float:
    """(1 / 4 pi) int I dOmega over the sphere (module docstring)."""
    key = id(s.profile)
    if key not in _MEANS:
        v, h, c = _table(s)
        xt, wt = np.polynomial.legendre.leggauss(8)
        xp, wp = np.polynomial.legendre.leggauss(4)
        kt = np.unique(np.concatenate([[0.0, 180.0], np.clip(v, 0, 180)]))
        kp = np.unique(np.concatenate([[0.0, 360.0], np.mod(np.concatenate([h, -h, 180 - h, 180 + h]), 360.0)]))
        ta, tb = kt[:-1, None], kt[1:, None]
        th = (0.5 * (ta + tb) + 0.5 * (tb - ta) * xt).ravel()
        tw = (0.5 * (tb - ta) * wt).ravel() * math.pi / 180
        pa, pb = kp[:-1, None], kp[1:, None]
        ph = (0.5 * (pa + pb) + 0.5 * (pb - pa) * xp).ravel()
        pw = (0.5 * (pb - pa) * wp).ravel() * math.pi / 180
        T, P = np.meshgrid(th, ph, indexing="ij")
        val = _interp(v, h, c, T, _fold(h, P)) * np.sin(np.radians(T))
        _MEANS[key] = float(tw @ val @ pw) / (4 * math.pi)
    return _MEANS[key]


def ies_factor(s: IESShaping, w: np.ndarray) -> np.ndarray:
    """(...,) the profile's factor for world emission directions w (..., 3) (module docstring)."""
    v, h, c = _table(s)
    loc = np.asarray(w, float) @ np.asarray(s.frame, float)
    x, y, z = loc[..., 0], loc[..., 1], loc[..., 2]
    theta = np.degrees(np.arctan2(np.hypot(x, y), -z))
    phi = np.mod(np.degrees(np.arctan2(y, x)), 360.0)
    theta = 180.0 - (180.0 - theta) / (1.0 + float(s.angle_scale))
    out = _interp(v, h, c, theta, _fold(h, phi))
    return out / ies_mean(s) if s.normalize else out
