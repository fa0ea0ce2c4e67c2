"""The specular integral of an extended source on nodes that follow the Phong or Blinn lobe, and the
rule that chooses between it and the source's own nodes (docs/model.md §3, §4.2).

S = integral lobe(w) max(0, N.w) V(w) L(w) dw is evaluated twice in :mod:`.area`: on the source's
nodes (:mod:`.source_nodes`) and here on the lobe's (:func:`_lobe_specular`, the variable
t = cos^(n+1)(theta) about the lobe axis); :func:`_choose_specular` keeps the rule the other confirms,
else the one that follows the narrower feature (:func:`_source_is_narrower`).  :func:`_lobe` is
max(0, R(w).wo)^n (Phong) or max(0, N.H)^n (Blinn).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from . import emissive, quadrature
from .area_sources import Source
from .environment import environment_lookup
from .source_nodes import _to_frame
from .source_surfaces import camera_hits


#: Exponents from which a source's specular integral is also evaluated on the lobe's own nodes
#: (:func:`_lobe_specular`).
LOBE_NODES_MIN_EXPONENT = 4.0


def _radiance_along(s: Source, P: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(radiance (K, M, 3), distance (K, M)) that a ray from P (K, 3) along the unit w (K, M, 3) receives
    from ``s`` alone: 0 (and an infinite distance) where it misses the source or meets its back.

    dome: A + the texture's texel(w); cone: L within theta_max of the source's direction; surface sources:
    L on their emitting side (:func:`.source_surfaces.camera_hits`), times the ShapingAPI factor of the emission direction
    -w about the light's -Z (the rule of :func:`.area._integrals`)."""
    km = w.shape[:2]
    L = np.asarray(s.radiance, np.float64)
    if s.kind == "dome":
        rad = np.broadcast_to(L, km + (3,))
        if s.env is not None:
            rad = rad + environment_lookup(s.env, w)
        return np.array(rad), np.full(km, np.inf)
    if s.kind == "cone":
        inside = np.einsum("kmi,i->km", w, s.toward) >= math.cos(s.half_angle)
        return np.where(inside[..., None], L, 0.0), np.full(km, np.inf)
    o = np.broadcast_to(P[:, None, :], w.shape).reshape(-1, 3)
    if s.shape is not None:
        t, val = emissive.hits(s, o, w.reshape(-1, 3))
    else:   # camera_hits applies the ShapingAPI factor, the IES profile and the texture
        t, val = camera_hits([s], o, w.reshape(-1, 3), np.full(o.shape[0], np.inf))
    return val.reshape(km + (3,)), t.reshape(km)


def _lobe_specular(s: Source, P, N, wo, n, blinn, spec, order: int, occ: Callable, S_area: np.ndarray) -> np.ndarray:
    """S = integral lobe(w) max(0, N.w) V(w) L(w) dw (K, 3) of one source on nodes that follow the lobe.

    The source's own rule (its area, its cap, its cone, the hemisphere about N) puts its nodes where
    the source is, evenly; a narrow lobe (large n) falls between them: at n = 500, 80 degrees, the
    dome's orders 8 and 16 both found ~0 of a lobe worth 0.017, and a 4 x 4 m RectLight 2 m from a
    floor of n = 30000 gave 0.120 at order 16 for an image mean of 0.104 (so the difference of the
    two orders, the error estimate, did not bound the error).  Here the variable is the lobe's own,
    t = cos^(n+1)(theta) about the lobe axis (the substitution the BSDF's sampling makes,
    docs/model.md §3), so that integral cos^n(theta) g dw = integral g dt dphi / (n + 1) with t
    Gauss-Legendre, phi midpoint:

    - Phong: theta about R = 2 (N.wo) N - wo, lobe = max(0, R.w)^n, g = max(0, N.w) V L;
    - Blinn: theta of the half vector H about N, lobe = (N.H)^n, w = 2 (wo.H) H - wo,
      dw = 4 (wo.H) dH, g = 4 (wo.H) max(0, N.w) V L (0 where wo.H <= 0).

    L(w) is :func:`_radiance_along` (0 off the source: for a source smaller than the lobe this rule
    is the coarse one, and :func:`_choose_specular` keeps the source's rule there).  Points with
    n < ``LOBE_NODES_MIN_EXPONENT`` keep ``S_area`` (a wide lobe is smooth on the source's rule, and
    Phong's n = 0 lobe is 1 beyond R's hemisphere too)."""
    use = spec & (n >= LOBE_NODES_MIN_EXPONENT)
    if not use.any():
        return S_area
    u, wu = quadrature.gauss_legendre(order)
    phi = (np.arange(2 * order) + 0.5) * (math.pi / order)
    dphi = math.pi / order
    U, PH = np.meshgrid(u, phi, indexing="ij")
    U, PH, Wt = U.ravel(), PH.ravel(), np.outer(wu, np.full(2 * order, dphi)).ravel()
    idx = np.nonzero(use)[0]
    Pu, Nu, wou, nu, bl = P[idx], N[idx], wo[idx], n[idx], blinn[idx]
    ct = np.power(U[None, :], 1.0 / (nu[:, None] + 1.0))                # cos(theta) (K, M)
    st = np.sqrt(np.maximum(0.0, 1.0 - ct * ct))
    local = np.stack([st * np.cos(PH)[None], st * np.sin(PH)[None], ct], axis=-1)
    R = 2.0 * np.einsum("ki,ki->k", Nu, wou)[:, None] * Nu - wou
    axis = np.where(bl[:, None], Nu, R / np.maximum(np.linalg.norm(R, axis=-1, keepdims=True), 1e-300))
    d = _to_frame(local, axis)                                           # w (Phong) or H (Blinn)
    wgt = np.broadcast_to(Wt[None, :] / (nu[:, None] + 1.0), ct.shape)
    woh = np.einsum("kmi,ki->km", d, wou)
    w = np.where(bl[:, None, None], 2.0 * woh[..., None] * d - wou[:, None, :], d)
    wgt = np.where(bl[:, None], np.where(woh > 0, 4.0 * woh, 0.0) * wgt, wgt)
    cos_p = np.einsum("kmi,ki->km", w, Nu)
    cw = np.where(cos_p > 0, cos_p, 0.0) * wgt
    rad, dist = _radiance_along(s, Pu, w)
    V = np.ones(cw.shape)
    need = (cw > 0) & np.any(rad > 0, axis=-1)
    if need.any():
        k, m = np.nonzero(need)
        V[k, m] = np.where(occ(Pu[k], Nu[k], w[k, m], dist[k, m]), 0.0, 1.0)
    out = np.array(S_area, dtype=np.float64, copy=True)
    out[idx] = np.einsum("km,kmc->kc", cw * V, rad)
    return out


def _source_is_narrower(omega_s: np.ndarray, N, wo, n, blinn) -> np.ndarray:
    """(K,) bool: the source subtends less solid angle from the points than the lobe spreads over.

    The source's, ``omega_s``: the sum of its rule's solid-angle weights (its emitting side, its cap, its
    cone; 2 pi for the dome), from :func:`.area._integrals`.  The lobe's: integral cos^n dw = 2 pi / (n + 1)
    about R (Phong); about N in the half vector for Blinn, 4 (wo.N) times that in w (dw = 4 (wo.H) dH
    near H = N)."""
    omega_l = 2.0 * math.pi / (n + 1.0) * np.where(blinn, 4.0 * np.maximum(np.einsum("ki,ki->k", N, wo), 0.0), 1.0)
    return omega_s < omega_l


def _choose_specular(S1, S2, L1, L2, source_narrower):
    """(S at order n, S at 2n) per point from the source's rule (S1, S2) and the lobe rule (L1, L2).

    Where the two agree within their own estimates, |S2 - L2| <= |S2 - S1| + |L2 - L1| in every
    channel, the rule of the smaller estimate; where they do not, one rule's nodes have missed the
    narrower of the two features, the lobe or the source, at both orders (so that its own estimate
    says nothing), and the rule that follows that feature is kept: the source's where the source is
    narrower (``source_narrower``, :func:`_source_is_narrower`), else the lobe's.  A lobe narrower
    than a RectLight escapes the light's nodes (n = 30000 under 4 x 4 m: 0.120 for 0.104); a
    DistantLight of 0.53 degrees escapes the nodes of an n = 50 lobe (both orders found 0)."""
    eS, eL = np.abs(S2 - S1), np.abs(L2 - L1)
    agree = np.all(np.abs(S2 - L2) <= eS + eL, axis=1)
    keep = np.where(agree, np.all(eS <= eL, axis=1), source_narrower)[:, None]
    return np.where(keep, S1, L1), np.where(keep, S2, L2)


def _lobe(w, N, wo, cos_p, n, blinn) -> np.ndarray:
    """(K, M) max(0, R(w).wo)^n (Phong) or max(0, N.H)^n (Blinn), clipped to [0, 1] before the power."""
    wn = np.einsum("ki,ki->k", N, wo)[:, None]
    base = 2.0 * cos_p * wn - np.einsum("kmi,ki->km", w, wo)
    if blinn.any():
        H = w + wo[:, None, :]
        hn = np.sqrt(np.einsum("kmi,kmi->km", H, H))
        nh = np.where(hn > 0, np.einsum("kmi,ki->km", H, N) / np.where(hn > 0, hn, 1.0), 0.0)
        base = np.where(blinn[:, None], nh, base)
    return np.power(np.clip(base, 0.0, 1.0), n[:, None])
