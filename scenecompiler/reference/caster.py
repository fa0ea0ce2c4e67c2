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

The camera rays and the shadow rays (docs/model.md §2, §7) of the reference go through here; the
per-shape tests are :mod:`.ray_shapes` (sphere, disk, rectangle) and :mod:`.ray_mesh` (triangle
meshes), the shadow rays' cull :mod:`.shadow_cull`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..model import Disk, Material, Rectangle, Scene, Shape, Sphere, TriangleMesh
from .mesh_bvh import estimated_tests_per_ray
from .ray_mesh import _mesh
from .ray_shapes import _disk, _disk_t, _rect_t, _rectangle, _sphere, _sphere_hit
# dot_t and the cull's pads: :mod:`.shading` imports them from here
from .ray_shapes import dot_t  # noqa: F401
from .shadow_cull import CULL_PAD, CULL_PAD_FLAT, _bbox_candidates, _SegmentBoxes, _shape_box  # noqa: F401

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
