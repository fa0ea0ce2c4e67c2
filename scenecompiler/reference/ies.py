"""IES profiles in the float64 reference (docs/model.md §4.2 "IES"), written from the rule, not the plugin.

A light with an IES profile emits, towards the unit world direction w (from the light), its own L or C
times::

    ies(w) = I(180 - (180 - theta) / (1 + angleScale), phi) / (mean if normalize else 1)

- (x, y, z) = w in the light's frame (``IESShaping.frame``); theta = the angle between w and the
  light's -Z in degrees (the LM-63 vertical angle, 0 = along -Z); phi = atan2(y, x) in [0, 360) (the
  horizontal angle, 0 along +X, 90 along +Y).
- I: the candela table (``IESProfile.candela``), bilinear in (vertical, horizontal) between the
  file's angles; 0 outside the file's vertical range; the horizontal angle is folded by the file's
  symmetry: one angle (axial), 0..90 (quadrants: phi -> 360 - phi above 180, then 180 - phi above 90),
  0..180 (bilateral: 360 - phi above 180), 90..270 (bilateral about the 90-270 plane), 0..360; a
  range 0..h_last < 360 closes the circle from h_last to 360 with the values at 0.
- mean = (1 / 4 pi) * integral over the sphere of I (the file's angles, angleScale not applied),
  here by Gauss-Legendre on every cell of the interpolant (:func:`profile_mean`).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..ies import IESProfile, IESShaping
from ..model import Light

__all__ = ["ies_factor", "ies_toward", "profile_mean", "fold_horizontal", "candela_at"]


def fold_horizontal(p: IESProfile, phi: np.ndarray) -> np.ndarray:
    """phi (degrees, any range) -> the table's horizontal range by the profile's symmetry."""
    h = p.horizontal
    phi = np.mod(phi, 360.0)
    lo, hi = float(h[0]), float(h[-1])
    if h.size == 1:
        return np.full_like(phi, lo)
    if lo == 0.0 and hi == 90.0:
        phi = np.where(phi > 180.0, 360.0 - phi, phi)
        return np.where(phi > 90.0, 180.0 - phi, phi)
    if lo == 0.0 and hi == 180.0:
        return np.where(phi > 180.0, 360.0 - phi, phi)
    if lo == 90.0 and hi == 270.0:
        return np.where(phi < 90.0, 180.0 - phi, np.where(phi > 270.0, 540.0 - phi, phi))
    return phi


def _segment(angles: np.ndarray, x: np.ndarray, closing: bool):
    """(i, t, inside): x between angles[i] and angles[i+1] at fraction t (closing: a last segment from
    angles[-1] to 360 that ends at angles[0]'s row, index 0)."""
    a = angles
    n = a.size   # >= 2
    ext = np.append(a, 360.0) if closing else a
    i = np.clip(np.searchsorted(ext, x, side="right") - 1, 0, max(ext.size - 2, 0))
    x0, x1 = ext[i], ext[i + 1]
    t = np.clip((x - x0) / (x1 - x0), 0.0, 1.0)
    inside = (x >= ext[0]) & (x <= ext[-1])
    j = np.where(i + 1 >= n, 0, i + 1)
    return i, t, inside, j


def candela_at(p: IESProfile, vertical: np.ndarray, horizontal: np.ndarray) -> np.ndarray:
    """I at the angles (degrees; the horizontal angle folded here): bilinear, 0 outside the vertical range."""
    v = np.asarray(vertical, np.float64)
    phi = fold_horizontal(p, np.asarray(horizontal, np.float64))
    cd = p.candela
    V = p.vertical
    if V.size == 1:
        iv = np.zeros(v.shape, np.int64)
        jv, tv, vin = iv, np.zeros(v.shape), v == V[0]
    else:
        iv, tv, vin, jv = _segment(V, v, False)
    H = p.horizontal
    if H.size == 1:
        ih = jh = np.zeros(v.shape, np.int64)
        th = np.zeros(v.shape)
    else:
        closing = H[0] == 0.0 and H[-1] not in (90.0, 180.0, 360.0)
        ih, th, _hin, jh = _segment(H, phi, closing)
    c00, c01 = cd[ih, iv], cd[ih, jv]
    c10, c11 = cd[jh, iv], cd[jh, jv]
    val = (1 - th) * ((1 - tv) * c00 + tv * c01) + th * ((1 - tv) * c10 + tv * c11)
    return np.where(vin, val, 0.0)


@functools.lru_cache(maxsize=64)
def _mean_cached(p: IESProfile) -> float:
    return _mean(p)


def profile_mean(p: IESProfile) -> float:
    """(1 / 4 pi) * integral of I over the sphere: Gauss-Legendre (8 nodes) in theta on every vertical
    cell times sin(theta), and in phi on every piece where the folded interpolant is linear."""
    return _mean_cached(p)


def _mean(p: IESProfile) -> float:
    x, wq = np.polynomial.legendre.leggauss(8)
    V = p.vertical
    tb = np.unique(np.clip(np.concatenate([[0.0, 180.0], V]), 0.0, 180.0))
    H = p.horizontal
    pb = np.concatenate([[0.0, 360.0], H, 360.0 - H, 180.0 - H, 180.0 + H, 540.0 - H])
    pb = np.unique(pb[(pb >= 0.0) & (pb <= 360.0)])
    total = 0.0
    for t0, t1 in zip(tb[:-1], tb[1:]):
        th = 0.5 * (t1 - t0) * x + 0.5 * (t1 + t0)
        tw = 0.5 * (t1 - t0) * wq * np.sin(np.radians(th))
        for p0, p1 in zip(pb[:-1], pb[1:]):
            ph = 0.5 * (p1 - p0) * x + 0.5 * (p1 + p0)
            pw = 0.5 * (p1 - p0) * wq
            T, P = np.meshgrid(th, ph, indexing="ij")
            total += float(np.sum(candela_at(p, T, P) * (tw[:, None] * pw[None, :])))
    # degrees -> radians twice (d theta and d phi)
    return total * math.radians(1.0) ** 2 / (4.0 * math.pi)


def ies_factor(s: IESShaping, w: np.ndarray) -> np.ndarray:
    """ies(w) of the module docstring for unit world directions w (K, 3) leaving the light."""
    w = np.asarray(w, np.float64).reshape(-1, 3)
    R = np.asarray(s.frame, np.float64)
    loc = w @ R   # R's columns are the light's axes in world space
    x, y, z = loc[:, 0], loc[:, 1], loc[:, 2]
    theta = np.degrees(np.arctan2(np.hypot(x, y), -z))
    # UsdLux / hdEmbree (RenderMan's rule): the scale's origin is the vertical angle 180
    theta = 180.0 - (180.0 - theta) / (1.0 + s.angle_scale)
    phi = np.degrees(np.arctan2(y, x))
    val = candela_at(s.profile, theta, phi)
    if s.normalize:
        m = profile_mean(s.profile)
        val = val / m if m > 0.0 else np.zeros_like(val)
    return val


def ies_toward(light: Light, to_light: np.ndarray) -> np.ndarray:
    """ies of ``light`` for the unit directions ``to_light`` (K, 3) from lit points towards the light
    (the emission direction is their opposite); ones where the light has no profile."""
    to_light = np.asarray(to_light, np.float64).reshape(-1, 3)
    if light.ies is None:
        return np.ones(to_light.shape[0])
    return ies_factor(light.ies, -to_light)
