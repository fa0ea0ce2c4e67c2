"""A delta light seen from surface points (docs/model.md §2, §7): the unit vector L toward it and its
distance d (the d = 0 rule: d < D_ZERO counts as 0 and L := N), the attenuation att(d, r) of the classic
model, the points a spot light's cone may reach, and the product with 0 * inf := 0.

att(d, r) per light.attenuation: none 1; linear max(0, 1-d/r); quadratic max(0, 1-d^2/r^2); smooth
max(0, 1-d^2/r^2)^2; gaussian exp(-d^2/r^2); gl 1/(kc + kl d + kq d^2); inverse_square 1/d^2, with
d_eff = max(d, 1e-12) where d = 0 would divide by zero (docs/model.md §7)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..util.errors import SceneError
from ..model import ATTENUATION_MODES, Light
from .caster import dot_t
from .constants import D_ZERO
from .factors import spot_cutoff_cosine, unit


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def attenuation(light: Light, d: np.ndarray) -> np.ndarray:
    """att(d, r) of docs/model.md §2 for ``light`` at distances ``d`` (K,); see :mod:`.shading`'s docstring for d = 0."""
    d = np.asarray(d, np.float64)
    # hard case: light at the shading point: d < 1e-12 m counts as 0 (docs/model.md §7)
    d = np.where(d < D_ZERO, 0.0, d)
    mode = light.attenuation
    if light.kind == "directional" or mode == "none":
        return np.ones_like(d)
    if mode not in ATTENUATION_MODES:
        raise SceneError(f"unknown attenuation mode {mode!r}", prim=light.prim_path, attribute="phong:attenuation")
    r = float(light.radius)
    if mode in ("linear", "quadratic", "smooth", "gaussian") and not r > 0:
        raise SceneError(f"attenuation radius {r} must be > 0", prim=light.prim_path,
                         attribute="phong:attenuationRadius")
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        if mode == "linear":
            return np.maximum(0.0, 1.0 - d / r)
        if mode == "quadratic":
            return np.maximum(0.0, 1.0 - d * d / (r * r))
        if mode == "smooth":
            return np.maximum(0.0, 1.0 - d * d / (r * r)) ** 2
        if mode == "gaussian":
            return np.exp(-d * d / (r * r))
        if mode == "gl":
            kc, kl, kq = (float(x) for x in light.gl_attenuation)
            den = kc + kl * d + kq * d * d
            # hard case: gl with kc = 0 at d = 0: a zero denominator uses d_eff = 1e-12
            den_eff = kc + kl * D_ZERO + kq * D_ZERO * D_ZERO
            return 1.0 / np.where(den == 0, den_eff, den)
        # inverse_square; hard case: d = 0 uses d_eff = max(d, 1e-12)
        de = np.maximum(d, D_ZERO)
        return 1.0 / (de * de)


def _light_geometry(light: Light, P: np.ndarray, N: np.ndarray):
    """(L (K,3), d (K,) or None): unit vectors toward the light and distances (d = 0 rule: L := N)."""
    if light.kind == "directional":
        L = np.broadcast_to(-unit(light.direction, "directional light direction", light), P.shape).copy()
        return L, None
    if light.kind not in ("point", "spot"):
        raise SceneError(f"unknown light kind {light.kind!r}", prim=light.prim_path)
    v = np.asarray(light.position, np.float64) - P
    d = np.sqrt(np.einsum("ij,ij->i", v, v))
    zero = d < D_ZERO  # hard case: the light at the shading point (docs/model.md §7): L := N
    if not zero.any():
        return v / d[:, None], d
    L = np.where(zero[:, None], N, v / np.where(zero, 1.0, d)[:, None])
    return L, np.where(zero, 0.0, d)


def _light_geometry_t(light: Light, PT: np.ndarray, NT: np.ndarray):
    """:func:`_light_geometry` with vectors by component: (L (3, K), d (K,) or None) for PT, NT (3, K)."""
    if light.kind == "directional":
        L = np.broadcast_to(-unit(light.direction, "directional light direction", light)[:, None], PT.shape)
        return L, None
    if light.kind not in ("point", "spot"):
        raise SceneError(f"unknown light kind {light.kind!r}", prim=light.prim_path)
    v = np.asarray(light.position, np.float64)[:, None] - PT
    d = np.sqrt(dot_t(v, v))
    zero = d < D_ZERO  # hard case: the light at the shading point (docs/model.md §7): L := N
    if not zero.any():
        v /= d
        return v, d
    L = np.where(zero, NT, v / np.where(zero, 1.0, d))
    return L, np.where(zero, 0.0, d)


#: a point whose cosine to a spot light's axis is this far below the cutoff's is outside the cone
#: whatever the rounding (:func:`_spot_cone_points`; a cosine's rounding error is ~1e-16)
_CONE_MARGIN = 1e-9


def _spot_cone_points(light: Light, P: np.ndarray) -> Optional[np.ndarray]:
    """The indices of the points where a spot light's factor may be non-zero (None: most or all).

    spot = 0 where c = -L.A_s < cos(theta_c) (:func:`.factors.spot_factor`); here c is estimated as
    -(v.A_s)/|v| (v = position - p) and a point is left out only where that lies _CONE_MARGIN below the
    cutoff cosine, so the left-out points have spot = 0 there too; points within 2e-12 m of the light
    (the d = 0 rule: L := N) are always kept.  The caller evaluates the light at the kept points only,
    which gives the same values (per-point arithmetic) and adds the same exact 0 elsewhere."""
    cos_c = spot_cutoff_cosine(light)
    if cos_c is None:
        return None
    axis = unit(light.direction, "spot direction", light)
    v = np.asarray(light.position, np.float64)[:, None] - P.T   # by component (dot_t)
    vv = dot_t(v, v)
    keep = -dot_t(v, axis[:, None]) >= (cos_c - _CONE_MARGIN) * np.sqrt(vv)
    keep |= vv < (2.0 * D_ZERO) ** 2
    idx = np.flatnonzero(keep)
    return None if idx.size > 0.5 * P.shape[0] else idx


def _safe_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a * b with 0 * inf := 0 (the d = 0 rule)."""
    with np.errstate(invalid="ignore"):
        return np.where((a == 0) | (b == 0), 0.0, a * b)
