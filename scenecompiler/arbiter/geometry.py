"""The arbiter's own float64 ray caster (numpy only; docs/model.md §4, §6).

The surfaces a ray can meet: the scene's shapes (spheres, disks, parallelograms, triangle meshes)
and the emitting shapes of its area lights (rect, disk, sphere, cylinder side: opaque, black apart
from their emission, docs/model.md §6).  Every surface is tested against every ray (a bounding box
culls the rays that miss a mesh); nothing here is shared with the reference's caster.

Intersections (t > t_min, t <= t_max, the nearest kept):
- sphere |o + t d - c| = r: t = -b -/+ sqrt(b^2 - (|o - c|^2 - r^2)), b = (o - c).d;
- plane n.(o + t d - c) = 0, then the disk's |q - c| <= r or the parallelogram's |s|, |t| <= 1 in
  the half-edge basis (u, v);
- triangle (Moller-Trumbore), barycentrics interpolating the vertex normals where the mesh has them;
- cylinder side about its axis a: |(q - c) - ((q - c).a) a| = r with |(q - c).a| <= length / 2.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..model import Disk, Rectangle, Scene, Sphere, TriangleMesh

__all__ = ["Surface", "surfaces", "Hits", "first_hits", "blocked"]

#: rays x triangles per block of the mesh test (bounds the temporaries to some tens of MB)
_BLOCK = 1 << 20


@dataclass(frozen=True)
class Surface:
    """One surface: ``kind`` sphere / disk / rect / mesh / cylinder; ``shape``: its index in
    ``scene.shapes`` (or -1), ``light``: its index in ``scene.lights`` (or -1)."""

    kind: str
    shape: int
    light: int
    center: np.ndarray
    radius: float = 0.0
    normal: Optional[np.ndarray] = None
    u: Optional[np.ndarray] = None
    v: Optional[np.ndarray] = None
    axis: Optional[np.ndarray] = None
    length: float = 0.0
    mesh: Optional[TriangleMesh] = None


def surfaces(scene: Scene) -> list[Surface]:
    """Every surface of ``scene``: its shapes, then its area lights' shapes."""
    out: list[Surface] = []
    for i, s in enumerate(scene.shapes):
        if isinstance(s, Sphere):
            out.append(Surface("sphere", i, -1, np.asarray(s.center, float), radius=float(s.radius)))
        elif isinstance(s, Disk):
            n = np.asarray(s.normal, float)
            out.append(Surface("disk", i, -1, np.asarray(s.center, float), radius=float(s.radius),
                               normal=n / np.linalg.norm(n)))
        elif isinstance(s, Rectangle):
            u, v = np.asarray(s.u, float), np.asarray(s.v, float)
            n = np.cross(u, v)
            out.append(Surface("rect", i, -1, np.asarray(s.center, float), normal=n / np.linalg.norm(n), u=u, v=v))
        elif isinstance(s, TriangleMesh):
            out.append(Surface("mesh", i, -1, np.zeros(3), mesh=s))
    for j, light in enumerate(scene.lights):
        a = light.area
        if a is None:
            continue
        m = np.asarray(a.to_world, float)
        c, x, y, z = m[:3, 3], m[:3, 0], m[:3, 1], m[:3, 2]
        if a.kind == "sphere":
            out.append(Surface("sphere", -1, j, c, radius=float(a.radius)))
        elif a.kind == "disk":
            out.append(Surface("disk", -1, j, c, radius=float(a.radius), normal=z / np.linalg.norm(z)))
        elif a.kind == "rect":
            out.append(Surface("rect", -1, j, c, normal=z / np.linalg.norm(z), u=x / np.linalg.norm(x) * a.width / 2,
                               v=y / np.linalg.norm(y) * a.height / 2))
        elif a.kind == "cylinder":
            out.append(Surface("cylinder", -1, j, c, radius=float(a.radius), axis=x / np.linalg.norm(x),
                               length=float(a.length)))
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _sphere_t(s: Surface, o, d, lo, hi):
    oc = o - s.center
    b = _dot(oc, d)
    disc = b * b - (_dot(oc, oc) - s.radius ** 2)
    sq = np.sqrt(np.maximum(disc, 0.0))
    t = np.where((disc >= 0) & (-b - sq > lo), -b - sq, -b + sq)
    return np.where((disc >= 0) & (t > lo) & (t <= hi), t, np.inf)


def _plane_t(s: Surface, o, d, lo, hi):
    dn = d @ s.normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((s.center - o) @ s.normal) / dn
    t = np.where((dn != 0) & (t > lo) & (t <= hi), t, np.inf)
    q = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d - s.center
    if s.kind == "disk":
        inside = _dot(q, q) <= s.radius ** 2
    else:
        a = q @ s.u / _dot(s.u, s.u)
        b = q @ s.v / _dot(s.v, s.v)
        inside = (np.abs(a) <= 1.0) & (np.abs(b) <= 1.0)
    return np.where(inside, t, np.inf)


def _cylinder_t(s: Surface, o, d, lo, hi):
    oc = o - s.center
    oa, da = oc @ s.axis, d @ s.axis
    op, dp = oc - oa[:, None] * s.axis, d - da[:, None] * s.axis
    A, B, C = _dot(dp, dp), 2.0 * _dot(op, dp), _dot(op, op) - s.radius ** 2
    disc = B * B - 4 * A * C
    ok = (disc >= 0) & (A > 0)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    Ae = np.where(A > 0, A, 1.0)
    best = np.full(o.shape[0], np.inf)
    for t in ((-B + sq) / (2 * Ae), (-B - sq) / (2 * Ae)):   # the nearer root last, so it wins
        good = ok & (t > lo) & (t <= hi) & (np.abs(oa + t * da) <= s.length / 2)
        best = np.where(good & (t < best), t, best)
    return best


def _mesh_t(s: Surface, o, d, lo, hi):
    """(t, triangle index, barycentric u, v) of the nearest triangle hit per ray."""
    m = s.mesh
    P, F = m.positions, m.indices
    k = o.shape[0]
    best = np.full(k, np.inf)
    tri = np.full(k, -1, np.int64)
    bu = np.zeros(k)
    bv = np.zeros(k)
    if F.shape[0] == 0:
        return best, tri, bu, bv
    lo_b, hi_b = P.min(axis=0), P.max(axis=0)
    pad = 1e-9 * (1.0 + np.abs(P).max())
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = (lo_b - pad - o) * inv, (hi_b + pad - o) * inv
    tn = np.nanmax(np.minimum(t1, t2), axis=1)
    tf = np.nanmin(np.maximum(t1, t2), axis=1)
    rays = np.nonzero((tn <= tf) & (tf > lo) & (tn <= hi))[0]
    if rays.size == 0:
        return best, tri, bu, bv
    v0, e1, e2 = P[F[:, 0]], P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]
    step = max(1, _BLOCK // F.shape[0])
    for a in range(0, rays.size, step):
        r = rays[a:a + step]
        O, D = o[r][:, None, :], d[r][:, None, :]
        pv = np.cross(D, e2[None])
        det = _dot(pv, e1[None])
        with np.errstate(divide="ignore", invalid="ignore"):
            idet = 1.0 / det
            tv = O - v0[None]
            u = _dot(tv, pv) * idet
            qv = np.cross(tv, e1[None])
            v = _dot(D, qv) * idet
            t = _dot(qv, e2[None]) * idet
        ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > lo[r, None]) & (t <= hi[r, None])
        t = np.where(ok, t, np.inf)
        j = np.argmin(t, axis=1)
        tt = t[np.arange(r.size), j]
        better = tt < best[r]
        rr = r[better]
        best[rr], tri[rr] = tt[better], j[better]
        bu[rr], bv[rr] = u[np.arange(r.size), j][better], v[np.arange(r.size), j][better]
    return best, tri, bu, bv


@dataclass
class Hits:
    """Nearest hits of K rays: ``t`` (inf: none), ``surface`` (index into the surface list, -1: none),
    ``position``, ``ng`` (unit geometric normal: the sphere's and cylinder's outward normal, a disk's
    or parallelogram's normal, a triangle's (e1 x e2)), ``ns`` (unit shading normal: the interpolated
    vertex normals of a mesh that has them, else ``ng``)."""

    t: np.ndarray
    surface: np.ndarray
    position: np.ndarray
    ng: np.ndarray
    ns: np.ndarray


def _as(o, d, t_min, t_max):
    o = np.asarray(o, float).reshape(-1, 3)
    d = np.asarray(d, float).reshape(-1, 3)
    k = o.shape[0]
    return o, d, np.broadcast_to(np.asarray(t_min, float), (k,)), np.broadcast_to(np.asarray(t_max, float), (k,))


def first_hits(surfs: list[Surface], o, d, t_min=0.0, t_max=np.inf) -> Hits:
    """The nearest hit of each ray o + t d (d unit) among ``surfs``."""
    o, d, lo, hi = _as(o, d, t_min, t_max)
    k = o.shape[0]
    best = np.full(k, np.inf)
    which = np.full(k, -1, np.int64)
    ng = np.zeros((k, 3))
    ns = np.zeros((k, 3))
    for i, s in enumerate(surfs):
        if s.kind == "mesh":
            t, tri, u, v = _mesh_t(s, o, d, lo, np.minimum(hi, best))
        else:
            t = {"sphere": _sphere_t, "disk": _plane_t, "rect": _plane_t, "cylinder": _cylinder_t}[s.kind](
                s, o, d, lo, np.minimum(hi, best))
        near = t < best
        if not near.any():
            continue
        best, which[near] = np.where(near, t, best), i
        q = o[near] + t[near, None] * d[near]
        if s.kind == "sphere":
            g = (q - s.center) / s.radius
            sh = g
        elif s.kind in ("disk", "rect"):
            g = np.broadcast_to(s.normal, q.shape)
            sh = g
        elif s.kind == "cylinder":
            g = (q - s.center) - ((q - s.center) @ s.axis)[:, None] * s.axis
            g = g / np.linalg.norm(g, axis=1, keepdims=True)
            sh = g
        else:
            m = s.mesh
            f = m.indices[tri[near]]
            p0, p1, p2 = m.positions[f[:, 0]], m.positions[f[:, 1]], m.positions[f[:, 2]]
            g = np.cross(p1 - p0, p2 - p0)
            g = g / np.linalg.norm(g, axis=1, keepdims=True)
            sh = g
            if m.normals is not None:
                uu, vv = u[near, None], v[near, None]
                sh = (1 - uu - vv) * m.normals[f[:, 0]] + uu * m.normals[f[:, 1]] + vv * m.normals[f[:, 2]]
                ln = np.linalg.norm(sh, axis=1, keepdims=True)
                sh = np.where(ln > 0, sh / np.where(ln > 0, ln, 1.0), g)
        ng[near], ns[near] = g, sh
    pos = o + np.where(np.isfinite(best), best, 0.0)[:, None] * d
    return Hits(best, which, pos, ng, ns)


def blocked(surfs: list[Surface], o, d, t_min, t_max, skip_light: Optional[np.ndarray] = None,
            skip_shape: int = -1, occluders: Optional[frozenset] = None) -> np.ndarray:
    """(K,) whether anything among ``surfs`` lies on o + t d, t in (t_min, t_max]; ``skip_light``
    (K,) the light index whose own surface a ray ignores (the light it is aimed at), or None;
    ``skip_shape`` a shape the rays ignore (a convex or planar emitter aimed at: it cannot hide its
    own sampled point, and a grazing ray offset from the receiver would meet its rim), -1 none;
    ``occluders`` the only shapes that block (a shadow link, docs/model.md §4.2; the lights' own
    surfaces always block), None every shape."""
    o, d, lo, hi = _as(o, d, t_min, t_max)
    out = np.zeros(o.shape[0], bool)
    for s in surfs:
        if s.shape >= 0 and (s.shape == skip_shape or (occluders is not None and s.shape not in occluders)):
            continue
        if s.kind == "mesh":
            t = _mesh_t(s, o, d, lo, hi)[0]
        else:
            t = {"sphere": _sphere_t, "disk": _plane_t, "rect": _plane_t, "cylinder": _cylinder_t}[s.kind](
                s, o, d, lo, hi)
        hit = np.isfinite(t)
        if skip_light is not None and s.light >= 0:
            hit &= skip_light != s.light
        out |= hit
    return out
