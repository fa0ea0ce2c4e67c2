"""IESNA LM-63 photometric type B tables -> the type C grid the lookups use (docs/ies.md "Type B").

Input reading, like :mod:`scenecompiler.ies`: it holds no lighting rule.  The conversion is the one
UsdLux's reference renderer applies (OpenUSD hdEmbree, ``pxrIES/ies.cpp``, ``IESFile::process_type_b``,
from Blender Cycles' ``util/ies.cpp``), so that a type B profile lights a scene as hdEmbree lights it:

1. Transpose: the file's vertical angles become the type C horizontal angles and its horizontal
   angles the type C vertical angles, ``candela_C[hC][vC] = candela_B[h = vC][v = hC]``.  The type B
   polar axis thus lies along the light's -Z (type C vertical 0); hdEmbree does not rotate it to the
   standard's horizontal axis ("users can just rotate the light").
2. On each axis: angles starting at 0 (|a0| < 1e-4, Cycles' ``angle_close``) are one half of a
   symmetric range and are mirrored, ``a -> 90 - a`` (reversed, without the 0) then ``90 + a``;
   any other range is shifted by +90.  Both map -90..90 to 0..180.
3. hdEmbree's lookup (``PxrIESFile::eval``) is 0 where the horizontal angle lies outside
   [first, last) of the converted grid; type B describes the half-space in front of the luminaire, and
   the converted grid spans at most 0..180.  The grid is therefore closed to 0..360 with rows of 0 cd
   placed :data:`EDGE` degrees outside its first and last angles, which the consumers' "0..360, no
   symmetry" table reads as that 0 (within EDGE degrees of the edge, bilinear to 0).

Both grids: angles in degrees, ascending; candela (H, V), row h = horizontal angle h.
"""
from __future__ import annotations

import numpy as np

__all__ = ["type_b_to_c", "check_type_b", "EDGE"]

#: Width (degrees) of the ramp to 0 cd outside a converted grid's horizontal range (hdEmbree: a step).
#: Wide enough for the float32 lookup (ulp(180) = 1.5e-5 degrees), narrow enough that the light in the
#: ramp is below 1e-5 of a uniform profile's (EDGE / 360 of the circle).
EDGE = 1e-3
_CLOSE = 1e-4   # Cycles' angle_close tolerance (degrees)


def check_type_b(vertical: np.ndarray, horizontal: np.ndarray) -> str:
    """'' when a type B file's angles can be converted, else the reason (one line).

    LM-63 type B angles lie in [-90, 90]; with one angle on an axis hdEmbree's grid has no cell (its
    lookup is 0 everywhere), so two are required."""
    for name, a in (("vertical", vertical), ("horizontal", horizontal)):
        if a.size < 2:
            return (f"a type B file needs at least 2 {name} angles, got {a.size} "
                    "(with one the converted table has no cell)")
        if a[0] < -90.0 or a[-1] > 90.0:
            return f"type B {name} angles must lie in [-90, 90] degrees, got {a[0]:g}..{a[-1]:g}"
    return ""


def _axis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(new angles, source index of each) for one axis of process_type_b."""
    if abs(a[0]) < _CLOSE:
        idx = np.concatenate([np.arange(a.size - 1, 0, -1), np.arange(a.size)])
        ang = np.concatenate([90.0 - a[:0:-1], 90.0 + a])
        return ang, idx
    return a + 90.0, np.arange(a.size)


def type_b_to_c(vertical: np.ndarray, horizontal: np.ndarray,
                candela: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertical_C, horizontal_C, candela_C) from a type B file's angles and (H, V) candela table.

    hC, ih = mirror-or-shift(vertical_B); vC, iv = mirror-or-shift(horizontal_B);
    candela_C[i, j] = candela_B[iv[j], ih[i]]; then rows of 0 at hC[0] - EDGE and 0 (if hC[0] > 0)
    and at hC[-1] + EDGE and 360, so that the table spans 0..360 (module docstring)."""
    v_b = np.asarray(vertical, np.float64)
    h_b = np.asarray(horizontal, np.float64)
    cd = np.asarray(candela, np.float64)
    h_c, ih = _axis(v_b)
    v_c, iv = _axis(h_b)
    table = cd.T[ih][:, iv]
    zero = np.zeros((1, v_c.size))
    rows, angs = [table], [h_c]
    if h_c[0] > 0.0:
        lead = [0.0] + ([h_c[0] - EDGE] if h_c[0] - EDGE > 0.0 else [])
        rows.insert(0, np.repeat(zero, len(lead), axis=0))
        angs.insert(0, np.array(lead))
    tail = [h_c[-1] + EDGE, 360.0]
    rows.append(np.repeat(zero, 2, axis=0))
    angs.append(np.array(tail))
    return v_c, np.concatenate(angs), np.concatenate(rows, axis=0)
