"""A fully analytic float64 ray caster for the scene model's shapes.

Every ray is tested against every sphere, disk and rectangle (vectorised numpy); triangle meshes go
through a bounding-volume hierarchy (:mod:`.mesh_bvh`) that only skips (ray, triangle) pairs whose
padded boxes the ray's segment misses, so the Moller-Trumbore tests that remain give the answer of
testing every triangle.  :func:`occluded` (shadow rays) first culls by bounding boxes: a shape's exact
test runs only on the rays whose segment's box meets the shape's (padded; the same answer).  A call
whose estimated work exceeds ``max_tests`` (default :data:`DEFAULT_MAX_TESTS`) is refused
(``SceneError``, :func:`triangle_budget_check`).

Per shape (all intersected from both sides, as Mitsuba does):
- Sphere(c, r): the smallest root t of |o + t d - c| = r in (t_min, t_max];
  geometric = shading normal = (p - c) / r (outward).
- Disk(c, n, r): the plane (p - c).n = 0 with |p - c| <= r; normal n.
- Rectangle(c, u, v): c + s u + t v, |s|, |t| <= 1 (the parallelogram's 2x2
  system is solved, u and v need not be orthogonal); normal normalize(u x v).
- TriangleMesh: Moller-Trumbore, barycentrics inclusive of the edges;
  geometric normal normalize((p1 - p0) x (p2 - p0)); shading normal the
  barycentric interpolation of the vertex normals, normalised (the geometric
  normal when ``normals`` is None or the interpolation vanishes); texture
  coordinates the barycentric interpolation of ``texcoords`` (when present).

A hit counts for t in (t_min, t_max]; misses have t = inf, NaN position and
normals, shape_index = material_index = -1.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..model import Disk, Material, Rectangle, Scene, Shape, Sphere, TriangleMesh
from .mesh_bvh import box_pad, estimated_tests_per_ray, meets, mesh_bvh, pair_blocks, segment_range

#: The most ray-triangle and box tests (estimated) one :func:`intersect` call may do (about a minute of
#: numpy on one core).
DEFAULT_MAX_TESTS: int = 200_000_000

#: a shadow ray's second form (from p + eps*L) counts hits nearer than this many eps as its own
#: surface (the two-ray rule of :mod:`.shading`, used for every light: :mod:`.area` too)
SELF_HIT_EPS = 10.0


@dataclass(frozen=True)
class Hits:
    """The first hit of each ray (arrays over K rays).

    t (K,), position (K, 3), geometric_normal (K, 3), shading_normal (K, 3),
    shape_index (K,) int64 into the shape sequence, material_index (K,) int64
    into ``scene.materials`` (-1 where the caller gave no scene); uv (K, 2) the
    texture coordinates at mesh hits with texcoords (NaN elsewhere), or None
    when no shape has texcoords.
    """

    t: np.ndarray
    position: np.ndarray
    geometric_normal: np.ndarray
    shading_normal: np.ndarray
    shape_index: np.ndarray
    material_index: np.ndarray
    uv: Optional[np.ndarray] = None

    @property
    def hit(self) -> np.ndarray:
        return self.shape_index >= 0


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def _sphere_roots(s: Sphere, o, d, dd=None):
    """(t0, t1, disc): the two roots t0 <= t1 of the sphere's quadratic (NaN where the line misses:
    disc < 0) for :func:`_sphere_t`; ``dd``: d.d if known.  o, d (K, 3); :func:`_sphere_hit` takes the
    rays by component (:func:`_sphere_roots_t`)."""
    return _sphere_roots_t(s, o.T, d.T, dd)


def dot_t(a, b):
    """Row-wise dot products of vectors stored by component, a and b (3, K): (K,), in one order of the
    sums for every caller (the caster's tests and the physical shading loop of :mod:`.shading`).

    An operation between a (K, 3) array and a (3,) or (K, 1) one runs numpy's inner loop over the 3
    elements of each row, ~10x slower than over the K elements of a component."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


def _sphere_roots_t(s: Sphere, oT, dT, dd=None):
    """:func:`_sphere_roots` with the rays by component, oT and dT (3, K) (any strides): numpy's loops
    then run over the K rays of a component, not over the 3 components of each ray."""
    c = np.asarray(s.center, np.float64)[:, None]
    r = float(s.radius)
    if not r > 0:
        raise SceneError(f"sphere radius {r} is not positive", prim=s.prim_path)
    oc = oT - c
    if dd is None:
        dd = dot_t(dT, dT)
    b = dot_t(oc, dT)
    b /= dd
    # Distance^2 from the centre to the ray's line, computed from the foot of
    # the perpendicular: far more accurate than b^2 - c for distant spheres.
    foot = np.multiply(b, dT)
    np.subtract(oc, foot, out=foot)
    disc = dot_t(foot, foot)
    np.subtract(r * r, disc, out=disc)
    disc /= dd
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(disc)
    t0 = np.negative(b)
    t1 = t0 + sq
    t0 -= sq
    return t0, t1, disc


def _sphere_t(s: Sphere, o, d, t_min, t_max) -> np.ndarray:
    """The sphere's hit distances t (K,), inf for a miss (the nearer root in (t_min, t_max], else the farther)."""
    t0, t1, disc = _sphere_roots(s, o, d)
    ok = disc >= 0
    t = np.where((t1 > t_min) & (t1 <= t_max) & ok, t1, np.inf)
    return np.where((t0 > t_min) & (t0 <= t_max) & ok, t0, t)


def _sphere_hit(s: Sphere, oT, dT, t_min, t_max, dd=None) -> np.ndarray:
    """(K,) bool: ``np.isfinite(_sphere_t(...))`` from the same roots (NaN roots fail the comparisons as
    disc < 0 does; an overflowed root, inf, is not a hit there: t_max is capped at the largest float).
    The rays by component: oT, dT (3, K)."""
    t0, t1, _ = _sphere_roots_t(s, oT, dT, dd)
    hi = np.minimum(t_max, _FLOAT_MAX)
    hit = (t0 > t_min) & (t0 <= hi)
    hit |= (t1 > t_min) & (t1 <= hi)
    return hit


_FLOAT_MAX = float(np.finfo(np.float64).max)


def _sphere(s: Sphere, o, d, t_min, t_max):
    t = _sphere_t(s, o, d, t_min, t_max)
    c = np.asarray(s.center, np.float64)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    n = (p - c) / float(s.radius)
    return t, p, n, n


def _plane_t(center, normal, o, d, t_min, t_max):
    """Hit distances with the plane (K,) (inf: none in range) and the indices of the finite ones."""
    denom = d @ normal
    with np.errstate(invalid="ignore", divide="ignore"):
        t = ((center - o) @ normal) / denom
    t = np.where((denom != 0) & (t > t_min) & (t <= t_max), t, np.inf)
    return t, np.nonzero(np.isfinite(t))[0]


def _disk_t(s: Disk, o, d, t_min, t_max):
    """(t, unit normal): the disk's hit distances (inf for a miss)."""
    n = np.asarray(s.normal, np.float64)
    nn = np.linalg.norm(n)
    if not (nn > 0 and s.radius > 0):
        raise SceneError("disk needs a non-zero normal and a positive radius", prim=s.prim_path)
    n = n / nn
    c = np.asarray(s.center, np.float64)
    t, idx = _plane_t(c, n, o, d, t_min, t_max)
    # The inside test only where the plane is hit in range (for shadow rays: rarely).
    ti = t[idx]
    q = (o[idx] + ti[:, None] * d[idx]) - c
    inside = np.einsum("ij,ij->i", q, q) <= s.radius * s.radius
    t[idx] = np.where(inside, ti, np.inf)
    return t, n


def _rect_t(s: Rectangle, o, d, t_min, t_max):
    """(t, unit normal): the rectangle's hit distances (inf for a miss)."""
    u = np.asarray(s.u, np.float64)
    v = np.asarray(s.v, np.float64)
    n = np.cross(u, v)
    nn = np.linalg.norm(n)
    if not nn > 0:
        raise SceneError("rectangle half-edges u and v are parallel or zero", prim=s.prim_path)
    n = n / nn
    c = np.asarray(s.center, np.float64)
    t, idx = _plane_t(c, n, o, d, t_min, t_max)
    ti = t[idx]
    q = (o[idx] + ti[:, None] * d[idx]) - c
    # The 2x2 Gram system [[uu, uv], [uv, vv]] (s, t) = (q.u, q.v), solved by Cramer's rule (one
    # determinant for all rays; the Gram matrix is positive definite since u x v != 0).
    uu, uv, vv = float(u @ u), float(u @ v), float(v @ v)
    det = uu * vv - uv * uv
    qu, qv = q @ u, q @ v
    st_s = (vv * qu - uv * qv) / det
    st_t = (uu * qv - uv * qu) / det
    inside = (np.abs(st_s) <= 1.0) & (np.abs(st_t) <= 1.0)
    t[idx] = np.where(inside, ti, np.inf)
    return t, n


def _flat_hits(t, n, o, d):
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    nrm = np.broadcast_to(n, p.shape)
    return t, p, nrm, nrm


def _disk(s: Disk, o, d, t_min, t_max):
    return _flat_hits(*_disk_t(s, o, d, t_min, t_max), o, d)


def _rectangle(s: Rectangle, o, d, t_min, t_max):
    return _flat_hits(*_rect_t(s, o, d, t_min, t_max), o, d)


def _moller_trumbore(o, d, v0, e1, e2, t_min, t_max):
    """(t, u, v) of rays o + t d against triangles v0 + u e1 + v e2, pair by pair ((P, 3) / (P,)
    arrays); t = inf where the pair misses (u, v >= 0, u + v <= 1 inclusive, t in (t_min, t_max])."""
    pvec = np.cross(d, e2)
    det = np.einsum("pi,pi->p", pvec, e1)
    good = det != 0
    inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
    tvec = o - v0
    uu = np.einsum("pi,pi->p", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    vv = np.einsum("pi,pi->p", d, qvec) * inv
    tt = np.einsum("pi,pi->p", qvec, e2) * inv
    ok = good & (uu >= 0) & (vv >= 0) & (uu + vv <= 1) & (tt > t_min) & (tt <= t_max)
    return np.where(ok, tt, np.inf), uu, vv


#: Meshes of at most this many faces are tested face by face against every ray (no BVH).
SMALL_MESH_FACES = 4


def _mesh(s: TriangleMesh, o, d, t_min, t_max):
    pos, idx = s.positions, s.indices
    k = o.shape[0]
    f = idx.shape[0]
    best_t = np.full(k, np.inf)
    best_f = np.full(k, -1, np.int64)
    best_u = np.zeros(k)
    best_v = np.zeros(k)
    if f == 0 or k == 0:
        uv0 = None if s.texcoords is None else np.full((k, 2), np.nan)
        return best_t, np.full((k, 3), np.nan), np.full((k, 3), np.nan), np.full((k, 3), np.nan), uv0
    if idx.min() < 0 or idx.max() >= pos.shape[0]:
        raise SceneError(f"mesh face indices reach outside its {pos.shape[0]} points", prim=s.prim_path)
    v0, v1, v2 = pos[idx[:, 0]], pos[idx[:, 1]], pos[idx[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    tmin, tmax = np.broadcast_to(t_min, (k,)), np.broadcast_to(t_max, (k,))
    # only the pairs whose boxes the segments meet (mesh_bvh): the same answer as every pair; in blocks
    # of bounded size, a ray's pairs all in one block
    if f <= SMALL_MESH_FACES:
        # every ray against each face in turn: the same pairs' arithmetic as below, without the BVH's
        # bookkeeping (most of a two-triangle floor's cost); a later face wins only when strictly closer,
        # so equal t keeps the lowest face index, as below
        for fi in range(f):
            tt, uu, vv = _moller_trumbore(o, d, *(np.broadcast_to(x[fi], (k, 3)) for x in (v0, e1, e2)), tmin, tmax)
            closer = tt < best_t
            best_t = np.where(closer, tt, best_t)
            best_f = np.where(closer, fi, best_f)
            best_u = np.where(closer, uu, best_u)
            best_v = np.where(closer, vv, best_v)
    for rr, ff in ([] if f <= SMALL_MESH_FACES else pair_blocks(mesh_bvh(s), o, d, tmin, tmax)):
        tt, uu, vv = _moller_trumbore(o[rr], d[rr], v0[ff], e1[ff], e2[ff], tmin[rr], tmax[rr])
        hit = np.isfinite(tt)
        rr, ff, tt, uu, vv = rr[hit], ff[hit], tt[hit], uu[hit], vv[hit]
        # the closest hit per ray, the lowest face index among equal t (as an argmin over all faces)
        first = np.lexsort((ff, tt, rr))
        rr, ff, tt, uu, vv = rr[first], ff[first], tt[first], uu[first], vv[first]
        lead = np.ones(rr.shape[0], bool)
        lead[1:] = rr[1:] != rr[:-1]
        j = rr[lead]
        best_t[j], best_f[j], best_u[j], best_v[j] = tt[lead], ff[lead], uu[lead], vv[lead]
    hit = best_f >= 0
    fi = np.where(hit, best_f, 0)
    p = o + np.where(hit, best_t, 0.0)[:, None] * d
    ng = _normalize(np.cross(e1[fi], e2[fi]))
    if s.normals is not None:
        nv = s.normals
        w0 = 1.0 - best_u - best_v
        ns = (w0[:, None] * nv[idx[fi, 0]] + best_u[:, None] * nv[idx[fi, 1]] + best_v[:, None] * nv[idx[fi, 2]])
        ln = np.linalg.norm(ns, axis=-1, keepdims=True)
        ns = np.where(ln > 0, ns / np.where(ln > 0, ln, 1.0), ng)
    else:
        ns = ng
    uv = None
    if s.texcoords is not None:
        tc = s.texcoords
        w0 = 1.0 - best_u - best_v
        uv = w0[:, None] * tc[idx[fi, 0]] + best_u[:, None] * tc[idx[fi, 1]] + best_v[:, None] * tc[idx[fi, 2]]
        uv[~hit] = np.nan
    return best_t, p, ng, ns, uv


def triangle_budget_check(shapes: Sequence[Shape], ray_count: int, max_tests: int = DEFAULT_MAX_TESTS) -> None:
    """Raise SceneError if ``ray_count`` rays would cost more than ``max_tests`` ray-triangle and box
    tests: per mesh :func:`.mesh_bvh.estimated_tests_per_ray` (an estimate of the hierarchy's work)."""
    meshes = [s for s in shapes if isinstance(s, TriangleMesh) and s.triangle_count]
    per_ray = sum(estimated_tests_per_ray(s.triangle_count) for s in meshes)
    if per_ray and ray_count * per_ray > max_tests:
        big = max(meshes, key=lambda s: s.triangle_count)
        tris = sum(s.triangle_count for s in meshes)
        raise SceneError(
            f"reference caster: {ray_count} rays through {len(meshes)} meshes of {tris} triangles, about "
            f"{ray_count * per_ray:.3g} ray-triangle and box tests, exceed its budget of {max_tests:.3g}; "
            "use a smaller image, fewer spp or a coarser mesh", prim=big.prim_path)


def intersect(shapes: Sequence[Shape], origins: np.ndarray, directions: np.ndarray, *,
              t_min=0.0, t_max=np.inf, materials: Optional[Sequence[Material]] = None,
              max_tests: int = DEFAULT_MAX_TESTS) -> Hits:
    """First hits of rays ``origins`` + t ``directions`` (K, 3) with ``shapes``.

    t_min / t_max: scalars or (K,) arrays; a hit needs t_min < t <= t_max.
    materials: the table ``material_index`` refers to (default: none, -1).
    """
    o = np.ascontiguousarray(np.asarray(origins, np.float64).reshape(-1, 3))
    d = np.ascontiguousarray(np.asarray(directions, np.float64).reshape(-1, 3))
    k = o.shape[0]
    tmin = np.broadcast_to(np.asarray(t_min, np.float64), (k,))
    tmax = np.broadcast_to(np.asarray(t_max, np.float64), (k,))
    triangle_budget_check(shapes, k, max_tests)
    best_t = np.full(k, np.inf)
    best_p = np.full((k, 3), np.nan)
    best_ng = np.full((k, 3), np.nan)
    best_ns = np.full((k, 3), np.nan)
    best_s = np.full(k, -1, np.int64)
    any_uv = any(isinstance(s, TriangleMesh) and s.texcoords is not None for s in shapes)
    best_uv = np.full((k, 2), np.nan) if any_uv else None
    for i, s in enumerate(shapes):
        uv = None
        if isinstance(s, Sphere):
            t, p, ng, ns = _sphere(s, o, d, tmin, tmax)
        elif isinstance(s, Disk):
            t, p, ng, ns = _disk(s, o, d, tmin, tmax)
        elif isinstance(s, Rectangle):
            t, p, ng, ns = _rectangle(s, o, d, tmin, tmax)
        elif isinstance(s, TriangleMesh):
            t, p, ng, ns, uv = _mesh(s, o, d, tmin, tmax)
        else:
            raise SceneError(f"reference caster: unsupported shape type {type(s).__name__}",
                             prim=getattr(s, "prim_path", None))
        closer = t < best_t
        if best_uv is not None:
            np.copyto(best_uv, np.nan if uv is None else uv, where=closer[:, None])
        c3 = closer[:, None]
        # In place (no new (K, 3) arrays per shape); the same values as np.where(closer, new, best).
        np.copyto(best_t, t, where=closer)
        np.copyto(best_p, p, where=c3)
        np.copyto(best_ng, ng, where=c3)
        np.copyto(best_ns, ns, where=c3)
        best_s[closer] = i
    mat = np.full(k, -1, np.int64)
    if materials is not None and len(shapes):
        table = list(materials)
        shape_mat = np.array([table.index(s.material) for s in shapes], np.int64)
        mat = np.where(best_s >= 0, shape_mat[np.maximum(best_s, 0)], -1)
    return Hits(best_t, best_p, best_ng, best_ns, best_s, mat, best_uv)


def cast(scene: Scene, origins: np.ndarray, directions: np.ndarray, *, t_min=0.0, t_max=np.inf,
         max_tests: int = DEFAULT_MAX_TESTS) -> Hits:
    """:func:`intersect` against ``scene.shapes``, material_index into ``scene.materials``."""
    return intersect(scene.shapes, origins, directions, t_min=t_min, t_max=t_max,
                     materials=scene.materials, max_tests=max_tests)


def occluded(shapes: Sequence[Shape], origins: np.ndarray, directions: np.ndarray, *, t_min=0.0,
             t_max=np.inf, max_tests: int = DEFAULT_MAX_TESTS, masks: Optional[dict] = None) -> np.ndarray:
    """(K,) bool: whether anything lies on each segment t in (t_min, t_max].

    The same per-shape tests as :func:`intersect` (so the same answer), but
    any hit will do: no closest-hit bookkeeping, no hit points or normals
    (sphere), and rays already blocked are not tested against later shapes.
    A cull first (:class:`_SegmentBoxes`): a shape's exact test runs only on the rays whose segment's
    bounding box meets the shape's (both padded, :data:`CULL_PAD`), so many rays against a few shapes
    (shadow rays) cost a few comparisons per ray and shape; the answer is the exact tests'.
    ``masks``: {shape index: (K,) bool}, the caller's own cull for those shapes, used instead of the
    boxes: it must keep every ray the exact test would find blocked by that shape (then the answer is
    the same; :func:`.shading._sphere_cone_masks`).
    """
    o = np.asarray(origins, np.float64).reshape(-1, 3)
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    # spheres test the rays by component (3, K): free when the caller's arrays are stored that way; the
    # segment boxes take them by ray (made when needed), the other shapes' gathers either layout
    oT, dT = np.ascontiguousarray(o.T), np.ascontiguousarray(d.T)
    if not masks or len(masks) < len(shapes):
        o, d = np.ascontiguousarray(o), np.ascontiguousarray(d)
    k = o.shape[0]
    tmin = np.broadcast_to(np.asarray(t_min, np.float64), (k,))
    tmax = np.broadcast_to(np.asarray(t_max, np.float64), (k,))
    triangle_budget_check(shapes, k, max_tests)
    blocked = np.zeros(k, bool)
    if k == 0 or not shapes:
        for s in shapes:
            _shape_box(s)   # the same errors for a bad shape
        return blocked
    masks = masks or {}
    boxes = _SegmentBoxes(o, d, tmin, tmax) if len(masks) < len(shapes) else None
    for j, s in enumerate(shapes):
        lo_s, hi_s, rel = _shape_box(s)
        if j in masks:
            idx = np.flatnonzero(masks[j] & ~blocked)
        else:
            idx = boxes.candidates(lo_s, hi_s, rel, blocked)
        if idx.size == 0:
            continue
        lo, hi = tmin[idx], tmax[idx]
        if isinstance(s, Sphere):
            hit = _sphere_hit(s, np.take(oT, idx, axis=1), np.take(dT, idx, axis=1), lo, hi)
            blocked[idx[hit]] = True
            continue
        oo, dd = np.take(o, idx, axis=0), np.take(d, idx, axis=0)
        if isinstance(s, Disk):
            t = _disk_t(s, oo, dd, lo, hi)[0]
        elif isinstance(s, Rectangle):
            t = _rect_t(s, oo, dd, lo, hi)[0]
        else:  # TriangleMesh (_shape_box refused every other type)
            t = np.full(oo.shape[0], np.inf)
            near = _bbox_candidates(s, oo, dd, lo, hi)
            if near.all():
                t = _mesh(s, oo, dd, lo, hi)[0]
            elif near.any():
                t[near] = _mesh(s, oo[near], dd[near], lo[near], hi[near])[0]
        blocked[idx[np.isfinite(t)]] = True
    return blocked


#: The cull's padding (:class:`_SegmentBoxes`), relative to the magnitudes involved: for spheres (a grazing
#: hit's distance is the sqrt of a rounded discriminant: ~1e-8 relative), and for the flat shapes and meshes
#: (as :func:`_bbox_candidates`: a disk's or rectangle's inside test is on the computed hit point itself).
CULL_PAD = 1e-6
CULL_PAD_FLAT = 1e-9


def _shape_box(s: Shape) -> tuple[np.ndarray, np.ndarray, float]:
    """(lo, hi, relative pad): a box holding the shape (sphere c +- r, disk c +- r, rectangle
    c +- (|u| + |v|), mesh the points' bounds); raises the exact tests' SceneError for a bad shape."""
    if isinstance(s, Sphere):
        r = float(s.radius)
        if not r > 0:
            raise SceneError(f"sphere radius {r} is not positive", prim=s.prim_path)
        c = np.asarray(s.center, np.float64)
        return c - r, c + r, CULL_PAD
    if isinstance(s, Disk):
        if not (np.linalg.norm(np.asarray(s.normal, np.float64)) > 0 and s.radius > 0):
            raise SceneError("disk needs a non-zero normal and a positive radius", prim=s.prim_path)
        c, r = np.asarray(s.center, np.float64), float(s.radius)
        return c - r, c + r, CULL_PAD_FLAT
    if isinstance(s, Rectangle):
        u, v = np.asarray(s.u, np.float64), np.asarray(s.v, np.float64)
        if not np.linalg.norm(np.cross(u, v)) > 0:
            raise SceneError("rectangle half-edges u and v are parallel or zero", prim=s.prim_path)
        c, e = np.asarray(s.center, np.float64), np.abs(u) + np.abs(v)
        return c - e, c + e, CULL_PAD_FLAT
    if isinstance(s, TriangleMesh):
        if len(s.positions) == 0 or s.indices.shape[0] == 0:
            return np.full(3, np.inf), np.full(3, -np.inf), 0.0   # nothing to hit: an empty box
        if s.indices.min() < 0 or s.indices.max() >= s.positions.shape[0]:
            raise SceneError(f"mesh face indices reach outside its {s.positions.shape[0]} points",
                             prim=s.prim_path)
        # fmin/fmax: a NaN point (which no hit can use) must not make the box NaN and cull every ray
        return (np.fmin.reduce(s.positions, axis=0).astype(np.float64),
                np.fmax.reduce(s.positions, axis=0).astype(np.float64), CULL_PAD_FLAT)
    raise SceneError(f"reference caster: unsupported shape type {type(s).__name__}",
                     prim=getattr(s, "prim_path", None))


class _SegmentBoxes:
    """Per ray, the bounding box of its segment o + t d, t in [t_min, t_max] (an infinite t gives an
    infinite side, none where d's component is 0), per axis as contiguous (K,) arrays.

    Why the cull never drops a ray the exact test would hit: a reported hit has t in (t_min, t_max],
    so the exact point o + t d lies in the exact segment box; the computed box differs from it by a
    few ulps of the largest finite |o|, |o + t d| of the batch (``scale``), and the exact point lies
    within ~1e-8 (r + |o - c|) of a sphere (a grazing hit's sqrt of a rounded discriminant), within a
    few ulps of a disk or rectangle (their inside test is on the computed point).  The boxes are compared
    padded by CULL_PAD (1e-6, spheres) or CULL_PAD_FLAT (1e-9: flat shapes, and meshes, whose grazing hits
    the slab test :func:`_bbox_candidates` bounds the same way) x (the shape's largest |coordinate| +
    scale).  Rays with a NaN never hit (the exact tests' comparisons fail too) and are dropped."""

    def __init__(self, o: np.ndarray, d: np.ndarray, t_min: np.ndarray, t_max: np.ndarray) -> None:
        self.lo: list[np.ndarray] = []
        self.hi: list[np.ndarray] = []
        infinite = [not np.all(np.isfinite(t)) for t in (t_min, t_max)]
        oT, dT = np.ascontiguousarray(o.T), np.ascontiguousarray(d.T)   # per axis contiguous: faster passes
        for a in range(3):
            oa, da = oT[a], dT[a]
            ends = []
            for t, inf in zip((t_min, t_max), infinite):
                with np.errstate(invalid="ignore", over="ignore"):
                    p = oa + t * da
                if inf:
                    p = np.where(da == 0, oa, p)   # inf * 0: the coordinate stays o's
                ends.append(p)
            self.lo.append(np.minimum(ends[0], ends[1]))
            self.hi.append(np.maximum(ends[0], ends[1]))
        # the largest |coordinate| of the origins and the segments' ends: max(-min, max) when all are
        # finite (the usual case: one reduction each), else over the finite ones
        with np.errstate(invalid="ignore"):
            scale = max(float(-oT.min()), float(oT.max()), *(float(-x.min()) for x in self.lo),
                        *(float(x.max()) for x in self.hi))
        if not np.isfinite(scale):
            scale = 0.0
            for x in (o, *self.lo, *self.hi):
                scale = max(scale, float(np.max(np.abs(x), initial=0.0, where=np.isfinite(x))))
        self.scale = scale

    def candidates(self, lo_s: np.ndarray, hi_s: np.ndarray, rel: float, blocked: np.ndarray) -> np.ndarray:
        """Indices of the rays not yet ``blocked`` whose box meets [lo_s, hi_s] (padded by ``rel`` x scale)."""
        if not np.all(lo_s <= hi_s):
            return np.zeros(0, np.int64)
        pad = rel * (float(np.max(np.abs(np.concatenate([lo_s, hi_s])))) + self.scale)
        m = ~blocked
        for a in range(3):
            m &= self.lo[a] <= hi_s[a] + pad
            m &= self.hi[a] >= lo_s[a] - pad
        return np.flatnonzero(m)


def _bbox_candidates(s: TriangleMesh, o: np.ndarray, d: np.ndarray, t_min: np.ndarray, t_max: np.ndarray
                     ) -> np.ndarray:
    """(K,) bool: rays whose segment (t_min, t_max] may meet the mesh's bounding box (slab test).

    A cull before Moller-Trumbore (shadow rays from a floor never meet the floor's flat box): the box
    is widened as the hierarchy's are (:func:`.mesh_bvh.box_pad`) and the t range by 1e-9 relative, so a ray that the
    exact test would hit is never culled; the answer is the exact test's."""
    if len(s.positions) == 0:
        return np.zeros(o.shape[0], bool)
    pad = box_pad(s.positions)
    return meets(np.fmin.reduce(s.positions, axis=0) - pad, np.fmax.reduce(s.positions, axis=0) + pad, o, d,
                 *segment_range(t_min, t_max))


def scene_scale(scene: Scene) -> float:
    """A length for relative epsilons: max(1, the scene's extent in metres)."""
    pts = [np.asarray(scene.camera.position, np.float64)]
    for s in scene.shapes:
        if isinstance(s, Sphere):
            pts += [np.asarray(s.center) - s.radius, np.asarray(s.center) + s.radius]
        elif isinstance(s, Disk):
            pts += [np.asarray(s.center) - s.radius, np.asarray(s.center) + s.radius]
        elif isinstance(s, Rectangle):
            c, u, v = (np.asarray(x, np.float64) for x in (s.center, s.u, s.v))
            pts += [c + u + v, c - u - v, c + u - v, c - u + v]
        elif isinstance(s, TriangleMesh) and len(s.positions):
            pts += [s.positions.min(axis=0), s.positions.max(axis=0)]
    for l in scene.lights:
        if l.kind != "directional":
            pts.append(np.asarray(l.position, np.float64))
    a = np.array(pts, np.float64)
    a = a[np.all(np.isfinite(a), axis=1)]
    ext = float(np.max(a.max(axis=0) - a.min(axis=0))) if len(a) else 0.0
    return max(1.0, ext)
