"""The extended sources' own surfaces in the physical reference (docs/model.md §4.2): occluders and
what camera rays see.

A rect, disk or sphere light is an opaque black shape of the scene (:func:`proxy_shape`; Mitsuba
renders an area light as an opaque black shape that emits), a cylinder light its side (no end caps,
:func:`_cylinder_t`: the first root t of |(o + t d - c) x a|^2 = r^2 with |(o + t d - c).a| <= length / 2).
:func:`blocker` traces shadow rays against them; :func:`camera_hits` gives what a camera ray sees:
L on the emitting side times the ShapingAPI factor and the IES profile of the emission direction
(docs/model.md §2), times the texel of a textured rect, and 0 on the other side.
"""
from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import numpy as np

from ..model import Disk, Material, Rectangle, Sphere
from .area_sources import Source
from .caster import intersect, occluded
from .factors import spot_factor
from .ies import ies_toward
from .light_texture import rect_texture_at

_BLACK = Material(name="__area_light__", ka=(0.0, 0.0, 0.0), kd=(0.0, 0.0, 0.0))


def proxy_shape(s: Source):
    """The model shape of a surface source (rect, disk, sphere), or None (cylinder, cone, dome, and an
    emissive shape: the scene's caster traces that shape itself)."""
    if s.shape is not None:
        return None
    if s.kind == "rect":
        return Rectangle(s.prim_path, tuple(s.center), tuple(s.axis(0) * s.width / 2.0),
                         tuple(s.axis(1) * s.height / 2.0), _BLACK)
    if s.kind == "disk":
        return Disk(s.prim_path, tuple(s.center), tuple(s.axis(2)), s.radius, _BLACK)
    if s.kind == "sphere":
        return Sphere(s.prim_path, tuple(s.center), s.radius, _BLACK)
    return None


def _cylinder_t(s: Source, o: np.ndarray, d: np.ndarray, tmin, tmax) -> tuple[np.ndarray, np.ndarray]:
    """First hit t (K,) of rays with a cylinder source's side (inf for a miss) and its outward normal."""
    c, a = s.center, s.axis(0)
    oc = o - c
    oa, da = oc @ a, d @ a
    op, dp = oc - oa[:, None] * a, d - da[:, None] * a
    A = np.einsum("ij,ij->i", dp, dp)
    B = 2.0 * np.einsum("ij,ij->i", op, dp)
    C = np.einsum("ij,ij->i", op, op) - s.radius ** 2
    disc = B * B - 4.0 * A * C
    ok = (disc >= 0) & (A > 0)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    Ae = np.where(A > 0, A, 1.0)
    best = np.full(o.shape[0], np.inf)
    for t in ((-B - sq) / (2.0 * Ae), (-B + sq) / (2.0 * Ae)):
        x = oa + t * da
        good = ok & (t > tmin) & (t <= tmax) & (np.abs(x) <= s.length / 2.0) & (t < best)
        best = np.where(good, t, best)
    hitp = oc + np.where(np.isfinite(best), best, 0.0)[:, None] * d
    nrm = hitp - (hitp @ a)[:, None] * a
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=-1, keepdims=True), 1e-300)
    return best, nrm


def blocker(srcs: Sequence[Source], exclude: Optional[str] = None) -> Optional[Callable]:
    """occluded(o, d, tmin, tmax) -> (K,) bool for the sources' own surfaces (but ``exclude``), or None."""
    shapes = [p for s in srcs if s.prim_path != exclude for p in [proxy_shape(s)] if p is not None]
    cyl = [s for s in srcs if s.kind == "cylinder" and s.prim_path != exclude]
    if not shapes and not cyl:
        return None

    def blocked(o, d, tmin, tmax) -> np.ndarray:
        o = np.asarray(o, np.float64).reshape(-1, 3)
        d = np.asarray(d, np.float64).reshape(-1, 3)
        k = o.shape[0]
        lo = np.broadcast_to(np.asarray(tmin, np.float64), (k,))
        hi = np.broadcast_to(np.asarray(tmax, np.float64), (k,))
        out = occluded(shapes, o, d, t_min=lo, t_max=hi) if shapes else np.zeros(k, bool)
        for s in cyl:
            out |= np.isfinite(_cylinder_t(s, o, d, lo, hi)[0])
        return out
    return blocked


def camera_hits(srcs: Sequence[Source], o: np.ndarray, d: np.ndarray, t_max: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Camera rays against the surface sources: (t (K,), radiance seen (K, 3)); t = inf for a miss.

    The emitting side shows L (rect, disk: the side the light's -Z points to; sphere and cylinder:
    outside) times the ShapingAPI factor of the emission direction -d about the light's -Z
    (docs/model.md §2), the other side 0 (a black, opaque shape, as Mitsuba renders it).  The two
    sources of one tinted light (:func:`.factors.tint_split`, the same prim and surface) add up."""
    o = np.asarray(o, np.float64).reshape(-1, 3)
    d = np.asarray(d, np.float64).reshape(-1, 3)
    k = o.shape[0]
    best_t = np.full(k, np.inf)
    val = np.zeros((k, 3))
    tmax = np.broadcast_to(np.asarray(t_max, np.float64), (k,))
    prev = None
    for s in srcs:
        L = np.asarray(s.radiance, np.float64)
        if s.kind == "cylinder":
            t, nrm = _cylinder_t(s, o, d, 0.0, tmax)
            front = np.einsum("ij,ij->i", d, nrm) < 0
        else:
            shp = proxy_shape(s)
            if shp is None:
                continue
            h = intersect([shp], o, d, t_min=0.0, t_max=tmax)
            t = h.t
            if s.kind == "sphere":
                front = np.einsum("ij,ij->i", d, h.geometric_normal) < 0
            else:  # emits along the light's -Z: seen from the side -Z points to, the ray runs along +Z
                front = d @ s.axis(2) > 0
        Lk = L
        if s.texture is not None:   # docs/model.md §4.2: L times the texel at the hit
            hit = np.isfinite(t)
            Lk = np.zeros((k, 3))
            Lk[hit] = L * rect_texture_at(s.texture, s.frame, s.width, s.height, o[hit] + t[hit, None] * d[hit])
        seen = np.where(front[:, None], Lk, 0.0)
        if s.shaped:
            seen = seen * (spot_factor(s.shaping, d) * ies_toward(s.shaping, d))[:, None]
        if prev is not None and prev == s.prim_path:
            val = np.where(((t == best_t) & np.isfinite(t))[:, None], val + seen, val)
        closer = t < best_t
        best_t = np.where(closer, t, best_t)
        val = np.where(closer[:, None], seen, val)
        prev = s.prim_path
    return best_t, val


def _proxies(srcs: Sequence[Source], exclude: str) -> list:
    """The other sources' surfaces as occluders for :mod:`.dome_fast` (a cylinder as its bounding sphere)."""
    out = [p for s in srcs if s.prim_path != exclude for p in [proxy_shape(s)] if p is not None]
    return out + [(s.center, math.hypot(s.radius, s.length / 2.0)) for s in srcs
                  if s.kind == "cylinder" and s.prim_path != exclude]
