"""IES (LM-63 type C) profiles in the emitters: a candela table looked up on the device (docs/model.md §4.2).

An emitter given ``ies_vertical`` multiplies its emission towards the unit world direction w (leaving
the light) by::

    ies(w) = I(180 - (180 - theta) / (1 + angle_scale), phi) * (1 / mean if normalize else 1)

with (x, y, z) = w in the light's frame, theta = atan2(sqrt(x^2 + y^2), -z) (degrees from the
light's -Z: the LM-63 vertical angle) and phi = atan2(y, x) in [0, 360) (the horizontal angle from
+X towards +Y).  I is bilinear in (vertical, horizontal) between the table's angles, 0 outside its
vertical range; the horizontal angle is folded by the table's symmetry (one angle: axial; 0..90:
quadrants; 0..180: bilateral; 90..270: bilateral about the 90-270 plane; otherwise 0..360, a last
angle below 360 joined to the values at 0).  mean = (1 / 4 pi) * the integral of I over the sphere,
in closed form from the table (:func:`table_mean`: I is linear in phi and in theta on each cell, and
the integral of (a + b theta) sin(theta) is elementary).

Parameters (strings of numbers separated by commas or blanks, so that XML can carry them):
``ies_vertical`` (V angles, ascending), ``ies_horizontal`` (H angles), ``ies_candela`` (H x V values,
row h = horizontal angle h), ``ies_frame`` (9 numbers: the light's rotation, light -> world, by rows),
``ies_angle_scale`` (float > -1, default 0), ``ies_normalize`` (bool, default false).
"""
from __future__ import annotations

import math
import re
from typing import Optional

import drjit as dr
import mitsuba as mi
import numpy as np

from .light_params import bool_param

__all__ = ["IESTable", "ies_table", "table_mean", "fold_kind"]

_SPLIT = re.compile(r"[\s,]+")
_DEG = 180.0 / math.pi


def _numbers(plugin: str, props, name: str) -> np.ndarray:
    if name not in props:
        raise ValueError(f"{plugin}: an IES table needs '{name}'")
    try:
        vals = [float(t) for t in _SPLIT.split(str(props[name]).strip()) if t]
    except ValueError:
        raise ValueError(f"{plugin}: '{name}' must be numbers separated by commas or blanks") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{plugin}: '{name}' must hold finite numbers")
    return np.array(vals, np.float64)


def fold_kind(h: np.ndarray) -> str:
    """'axial', 'quadrant', 'bilateral', 'bilateral90' (90..270) or 'full' for the horizontal angles h."""
    if h.size == 1:
        return "axial"
    lo, hi = float(h[0]), float(h[-1])
    if lo == 0.0 and hi == 90.0:
        return "quadrant"
    if lo == 0.0 and hi == 180.0:
        return "bilateral"
    if lo == 90.0 and hi == 270.0:
        return "bilateral90"
    return "full"


def _linear_sin_integral(a: np.ndarray, b: np.ndarray, ga: np.ndarray, gb: np.ndarray) -> np.ndarray:
    """The integral over [a, b] (radians) of g(theta) sin(theta), g linear from ga to gb."""
    return ga * (np.cos(a) - np.cos(b)) + (gb - ga) / (b - a) * (np.sin(b) - np.sin(a) - (b - a) * np.cos(b))


def table_mean(v: np.ndarray, h: np.ndarray, cd: np.ndarray) -> float:
    """(1 / 4 pi) * the integral over the sphere of the interpolated table (module docstring)."""
    kind = fold_kind(h)
    if kind == "axial":
        rows, widths = cd[:1], np.array([2.0 * math.pi])
    else:
        hh, c = h, cd
        if kind == "full" and h[-1] < 360.0:
            hh, c = np.append(h, 360.0), np.vstack([cd, cd[:1]])
        mult = {"quadrant": 4.0, "bilateral": 2.0, "bilateral90": 2.0, "full": 1.0}[kind]
        rows = 0.5 * (c[:-1] + c[1:])   # the mean over phi of a linear piece
        widths = np.radians(np.diff(hh)) * mult
    g = widths @ rows   # the phi integral as a function of the vertical angle, at the table's angles
    if v.size == 1:
        return 0.0
    a, b = np.radians(v[:-1]), np.radians(v[1:])
    return float(np.sum(_linear_sin_integral(a, b, g[:-1], g[1:])) / (4.0 * math.pi))


def _gather(table, i):
    """table[i]: a gather from a device array (JIT variants) or a list index (scalar variants)."""
    return dr.gather(mi.Float, table, i) if dr.is_jit_v(mi.Float) else table[int(i)]


class IESTable:
    """A type C candela table and its lookup :meth:`eval` (module docstring)."""

    def __init__(self, plugin: str, props) -> None:
        v = _numbers(plugin, props, "ies_vertical")
        h = _numbers(plugin, props, "ies_horizontal")
        cd = _numbers(plugin, props, "ies_candela")
        if cd.size != v.size * h.size:
            raise ValueError(f"{plugin}: 'ies_candela' needs {v.size} x {h.size} values, got {cd.size}")
        for name, a in (("ies_vertical", v), ("ies_horizontal", h)):
            if a.size > 1 and not np.all(np.diff(a) > 0):
                raise ValueError(f"{plugin}: '{name}' must be strictly ascending")
        frame = _numbers(plugin, props, "ies_frame") if "ies_frame" in props else np.eye(3).ravel()
        if frame.size != 9:
            raise ValueError(f"{plugin}: 'ies_frame' needs 9 numbers (a 3x3 rotation by rows)")
        self.angle_scale = float(props["ies_angle_scale"]) if "ies_angle_scale" in props else 0.0
        if not (self.angle_scale > -1.0 and math.isfinite(self.angle_scale)):
            raise ValueError(f"{plugin}: 'ies_angle_scale' must be > -1 (got {self.angle_scale})")
        self.normalize = bool_param(plugin, props, "ies_normalize", False)
        cd = cd.reshape(h.size, v.size)
        self.kind = fold_kind(h)
        self.mean = table_mean(v, h, cd)
        scale = (1.0 / self.mean if self.mean > 0.0 else 0.0) if self.normalize else 1.0
        hh, c = h, cd
        if self.kind == "full" and h[-1] < 360.0:
            hh, c = np.append(h, 360.0), np.vstack([cd, cd[:1]])
        self.v, self.h, self.nv, self.nh = v, hh, v.size, hh.size
        self.v_range = (float(v[0]), float(v[-1]))
        R = frame.reshape(3, 3)
        self.axes = tuple(tuple(float(x) for x in R[:, k]) for k in range(3))   # the light's X, Y, Z in world
        # JIT: device arrays read by gathers; scalar variants: Python floats read by index
        arr = mi.Float if dr.is_jit_v(mi.Float) else (lambda a: [float(x) for x in a])
        self.m_v, self.m_h = arr(v), arr(hh)
        self.m_cd = arr((c * scale).ravel())

    def _fold(self, phi):
        k = self.kind
        if k == "quadrant":
            phi = dr.select(phi > 180.0, 360.0 - phi, phi)
            return dr.select(phi > 90.0, 180.0 - phi, phi)
        if k == "bilateral":
            return dr.select(phi > 180.0, 360.0 - phi, phi)
        if k == "bilateral90":
            return dr.select(phi < 90.0, 180.0 - phi, dr.select(phi > 270.0, 540.0 - phi, phi))
        return phi

    @staticmethod
    def _interval(table, n: int, x):
        """(i, t): the largest i in [0, n - 2] with table[i] <= x (0 below), and x's fraction in
        [table[i], table[i + 1]] clamped to [0, 1]; an unrolled binary search."""
        i = dr.zeros(mi.UInt32, dr.width(x)) if dr.is_jit_v(mi.Float) else 0
        step = 1 << max(n - 2, 0).bit_length() >> 1 if n > 2 else 0
        while step:
            cand = i + step
            ok = (cand <= n - 2) & (_gather(table, dr.minimum(cand, n - 1)) <= x)
            i = dr.select(ok, cand, i)
            step >>= 1
        x0 = _gather(table, i)
        x1 = _gather(table, i + 1)
        return i, dr.clip((x - x0) / (x1 - x0), 0.0, 1.0)

    def eval(self, w):
        """ies(w) for the unit world direction(s) w leaving the light (module docstring)."""
        X, Y, Z = (mi.Vector3f(*a) for a in self.axes)
        x, y, z = dr.dot(w, X), dr.dot(w, Y), dr.dot(w, Z)
        theta = dr.atan2(dr.sqrt(x * x + y * y), -z) * _DEG
        if self.angle_scale != 0.0:
            # the scale's origin is the vertical angle 180 (UsdLux, hdEmbree, RenderMan)
            theta = 180.0 - (180.0 - theta) * (1.0 / (1.0 + self.angle_scale))
        inside = (theta >= self.v_range[0]) & (theta <= self.v_range[1])
        if self.nv == 1:
            iv, tv = (dr.zeros(mi.UInt32, dr.width(theta)) if dr.is_jit_v(mi.Float) else 0), mi.Float(0.0)
            jv = iv
        else:
            iv, tv = self._interval(self.m_v, self.nv, theta)
            jv = iv + 1
        if self.nh == 1:
            ih = jh = iv * 0
            th = mi.Float(0.0)
        else:
            phi = dr.atan2(y, x) * _DEG
            phi = self._fold(dr.select(phi < 0.0, phi + 360.0, phi))
            ih, th = self._interval(self.m_h, self.nh, phi)
            jh = ih + 1
        nv = self.nv
        c00 = _gather(self.m_cd, ih * nv + iv)
        c01 = _gather(self.m_cd, ih * nv + jv)
        c10 = _gather(self.m_cd, jh * nv + iv)
        c11 = _gather(self.m_cd, jh * nv + jv)
        val = dr.lerp(dr.lerp(c00, c01, tv), dr.lerp(c10, c11, tv), th)
        return dr.select(inside, val, 0.0)


def ies_table(plugin: str, props) -> Optional[IESTable]:
    """The emitter's IES table, or None when ``props`` has no ``ies_vertical``."""
    return IESTable(plugin, props) if "ies_vertical" in props else None
