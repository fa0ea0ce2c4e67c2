"""A bounding-volume hierarchy over a triangle mesh, for the float64 caster (:mod:`.caster`).

The caster's answer for a mesh is the Moller-Trumbore test of every (ray, triangle) pair; this module
only says which pairs can be skipped without changing that answer.  The triangles are sorted by the
Morton code of their centroids; :data:`LEAF` consecutive triangles form a leaf, :data:`BRANCH`
consecutive nodes a parent, up to a top level of at most :data:`BRANCH` nodes.  Every box holds its
triangles' boxes, each widened by 1e-9 of the triangle's extent and at least 8 ulps of its largest
coordinate (:func:`box_pads`); a ray's segment (t_min, t_max] is widened by 1e-9 relative, and the slab
test by the rounding of its own arithmetic (:func:`meets`), as in the caster's whole-mesh cull: a ray
whose exact test would hit a triangle passes every box above it.  Rays descend the tree a level at a
time as (ray, node) pairs (numpy arrays; no per-ray Python), and reach the triangle test only through leaves whose box
their segment meets; the closest hit is then chosen exactly as over all triangles (the least t, the
lowest face index among equal t).  The one difference from testing every pair: where det ~ 0 (a sliver
nearly parallel to the ray, e.g. at the poles of a sphere mesh, or a ray nearly in a triangle's
plane) rounding can make Moller-Trumbore report a hit far off the triangle (t = 8 on a ray passing 0.3
from it); the ray's segment misses that triangle's box, so the hierarchy drops the spurious hit,
which the caster reported before it.  Padding each triangle's box by its own size and coordinates,
and ordering the centroids by their ranks along each axis, keep one far point from making every
box hold the whole mesh.  Where boxes cannot prune (a stack of large overlapping triangles) the
pairs come in blocks of bounded size: the memory stays bounded, the time exceeds brute force's (10,000
stacked triangles, 2,000 rays: 9.7 s and 0.3 GB against 1.9 s).

Functions:

- :func:`mesh_bvh`: the hierarchy of a mesh (built once per mesh object, then reused);
- :func:`pair_blocks`, :func:`candidate_pairs`: the (ray, triangle) pairs whose boxes the rays'
  segments meet (in blocks of bounded size, or all at once);
- :func:`estimated_tests_per_ray`: the pair tests a ray costs, for the caster's budget;
- :func:`box_pads`, :func:`box_pad`, :func:`segment_range`, :func:`meets`: the padded slab test
  (also the caster's whole-mesh cull).
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Iterator, Optional

import numpy as np

__all__ = ["LEAF", "BRANCH", "MeshBVH", "mesh_bvh", "pair_blocks", "candidate_pairs", "estimated_tests_per_ray", "box_pads", "box_pad",
           "segment_range", "meets"]

#: Triangles per leaf and children per node: small leaves keep the triangle tests few; a branching of 8
#: keeps the levels (and the numpy passes over the pairs) few.
LEAF = 8
BRANCH = 8
_EPS = float(np.finfo(np.float64).eps)
#: (ray, node) pairs one pass may hold: rays go down the tree in groups small enough for this.
_MAX_PAIRS = 1_000_000


@dataclass(frozen=True)
class MeshBVH:
    """order: (F,) the face index of each sorted triangle; lo, hi: per level (0 = leaves) the (N, 3)
    padded boxes of its nodes; node i of level L+1 covers nodes i*BRANCH .. i*BRANCH + BRANCH - 1 of
    level L, leaf j the sorted triangles j*LEAF .. j*LEAF + LEAF - 1."""

    order: np.ndarray
    lo: tuple
    hi: tuple

    @property
    def faces(self) -> int:
        return int(self.order.shape[0])


def _morton(c: np.ndarray) -> np.ndarray:
    """30-bit Morton codes of points c (F, 3), 10 bits an axis over their ranks along it: the ranks
    keep each axis's order but not its scale, so one far outlier cannot crowd every other centroid into
    one cell (NaN centroids, of triangles that cannot be hit, rank last)."""
    f = c.shape[0]
    q = np.empty((f, 3), np.int64)
    for axis in range(3):
        rank = np.empty(f, np.int64)
        rank[np.argsort(c[:, axis], kind="stable")] = np.arange(f)
        q[:, axis] = rank * 1024 // max(f, 1)
    code = np.zeros(c.shape[0], np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code


def box_pads(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """How far boxes [lo, hi] ((..., 3)) are widened: 1e-9 of their extent, and at least 8 ulps of
    their largest coordinate (far from the origin 1e-9 of a small box's extent is below an ulp: the box
    would be the vertices' rounded bounds, and the slab test's own rounding could miss a hit on an
    edge); NaN for a NaN box."""
    with np.errstate(invalid="ignore"):
        return (1e-9 * np.max(hi - lo, axis=-1) + 8.0 * _EPS * np.max(np.maximum(np.abs(lo), np.abs(hi)), axis=-1)
                + 1e-300)


def box_pad(positions: np.ndarray) -> float:
    """:func:`box_pads` of the box of a mesh's finite points (the caster's whole-mesh cull)."""
    p = positions[np.isfinite(positions).all(axis=1)]    # a NaN or inf point must not poison the box
    if p.shape[0] == 0:
        return 1e-300
    return float(box_pads(p.min(axis=0), p.max(axis=0)))


def _reduce(lo: np.ndarray, hi: np.ndarray, group: int) -> tuple[np.ndarray, np.ndarray]:
    starts = np.arange(0, lo.shape[0], group)
    # fmin/fmax: a NaN corner (a triangle with a NaN point, which never hits) does not spread upward
    return np.fmin.reduceat(lo, starts, axis=0), np.fmax.reduceat(hi, starts, axis=0)


def _build(positions: np.ndarray, indices: np.ndarray) -> MeshBVH:
    tri = positions[indices]                                  # (F, 3 vertices, 3)
    order = np.argsort(_morton(tri.mean(axis=1)), kind="stable")
    tri = tri[order]
    lo, hi = np.fmin.reduce(tri, axis=1), np.fmax.reduce(tri, axis=1)
    # each triangle's own pad: an outlying point elsewhere in the mesh must not widen every box (a
    # mesh's extent of 1e9 m made every box hold the whole mesh)
    pad = box_pads(lo, hi)[:, None]
    lo, hi = _reduce(lo - pad, hi + pad, LEAF)
    los, his = [lo], [hi]
    while los[-1].shape[0] > BRANCH:
        lo, hi = _reduce(los[-1], his[-1], BRANCH)
        los.append(lo)
        his.append(hi)
    return MeshBVH(order, tuple(los), tuple(his))


# id(mesh) -> (weak reference to the mesh, its BVH): the model's meshes are immutable, so one build each
_CACHE: dict[int, tuple] = {}


def mesh_bvh(mesh) -> MeshBVH:
    """The hierarchy of ``mesh`` (a :class:`~scenecompiler.model.TriangleMesh` with at least one face)."""
    key = id(mesh)
    hit = _CACHE.get(key)
    if hit is not None and hit[0]() is mesh:
        return hit[1]
    bvh = _build(mesh.positions, mesh.indices)
    _CACHE[key] = (weakref.ref(mesh, lambda _r, key=key: _CACHE.pop(key, None)), bvh)
    return bvh


def segment_range(t_min: np.ndarray, t_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A segment's (t_min, t_max] widened by 1e-9 relative (at least 1e-9): the slab test's t range."""
    lo_t = t_min - 1e-9 * np.maximum(1.0, np.abs(t_min))
    with np.errstate(invalid="ignore"):
        hi_t = np.where(np.isfinite(t_max), t_max + 1e-9 * np.maximum(1.0, np.abs(t_max)), np.inf)
    return lo_t, hi_t


def meets(lo, hi, o, d, lo_t, hi_t) -> np.ndarray:
    """(P,) bool: the segments (lo_t, hi_t] of rays o + t d meet the boxes [lo, hi] (the slab test;
    (P, 3) or (3,) boxes, (P, 3) rays, (P,) ranges from :func:`segment_range`)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = 1.0 / d
        t0 = (lo - o) * inv
        t1 = (hi - o) * inv
        # the rounding of bound - o, of 1/d and of the product, widened: it is relative to |o| and
        # |bound|, so it dwarfs the box's padding for a ray from far away (3e7 m onto a 1 m triangle)
        flat = ~np.isfinite(inv)
        slack = np.where(flat, 0.0, 8.0 * _EPS * (np.abs(o) + np.maximum(np.abs(lo), np.abs(hi))) * np.abs(inv))
    tn = np.minimum(t0, t1) - slack
    tf = np.maximum(t0, t1) + slack
    # d_i = 0, or so small that 1/d_i overflows (a subnormal: 0 * inf would be NaN): inside the slab
    # for every t (origin within it) or never
    inside = (o >= lo) & (o <= hi)
    tn = np.where(flat, np.where(inside, -np.inf, np.inf), tn)
    tf = np.where(flat, np.where(inside, np.inf, -np.inf), tf)
    enter = np.max(tn, axis=1)
    leave = np.min(tf, axis=1)
    return (enter <= leave) & (leave >= lo_t) & (enter <= hi_t)


def pair_blocks(bvh: MeshBVH, o: np.ndarray, d: np.ndarray, t_min: np.ndarray, t_max: np.ndarray,
                counts: Optional[dict] = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Blocks of (ray index, face index) arrays: every pair whose leaf box (and every box above it) the
    ray's segment (t_min, t_max] meets, the faces as the mesh numbers them.  A ray's pairs are all in
    one block; a block holds at most about :data:`_MAX_PAIRS` pairs (rays are split into smaller groups
    where the boxes prune little), unless one ray alone has more.
    ``counts``: adds the box tests done ('boxes') and the pairs returned ('triangles')."""
    lo_t, hi_t = segment_range(t_min, t_max)
    top = bvh.lo[-1].shape[0]
    group = max(1, _MAX_PAIRS // (top * BRANCH))
    stack = [np.arange(a, min(o.shape[0], a + group)) for a in range(0, o.shape[0], group)][::-1]
    while stack:
        rays = stack.pop()
        r = np.repeat(rays, top)
        n = np.tile(np.arange(top), rays.size)
        for level in range(len(bvh.lo) - 1, -1, -1):
            if level < len(bvh.lo) - 1:
                r = np.repeat(r, BRANCH)
                n = (n[:, None] * BRANCH + np.arange(BRANCH)).ravel()
                real = n < bvh.lo[level].shape[0]
                r, n = r[real], n[real]
            if counts is not None:
                counts["boxes"] = counts.get("boxes", 0) + int(r.size)
            keep = meets(bvh.lo[level][n], bvh.hi[level][n], o[r], d[r], lo_t[r], hi_t[r])
            r, n = r[keep], n[keep]
            if r.size * (BRANCH if level else LEAF) > _MAX_PAIRS and rays.size > 1:
                break                 # the next level would hold too many pairs: halve the rays
        else:
            r = np.repeat(r, LEAF)
            f = (n[:, None] * LEAF + np.arange(LEAF)).ravel()
            real = f < bvh.faces
            if counts is not None:
                counts["triangles"] = counts.get("triangles", 0) + int(real.sum())
            yield r[real], bvh.order[f[real]]
            continue
        half = rays.size // 2
        stack += [rays[half:], rays[:half]]


def candidate_pairs(bvh: MeshBVH, o: np.ndarray, d: np.ndarray, t_min: np.ndarray, t_max: np.ndarray,
                    counts: Optional[dict] = None) -> tuple[np.ndarray, np.ndarray]:
    """All of :func:`pair_blocks`, joined: (ray index, face index) arrays."""
    blocks = list(pair_blocks(bvh, o, d, t_min, t_max, counts))
    if not blocks:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate([x for x, _ in blocks]), np.concatenate([y for _, y in blocks])


def estimated_tests_per_ray(faces: int) -> int:
    """The box and triangle tests a ray typically costs in a mesh of ``faces`` triangles, for the
    caster's budget: 16 leaves' triangles and 8 boxes a child per level.  Measured (2,000 rays each,
    boxes + triangles a ray): closed spheres of 2e3, 4e4 and 2e5 triangles 70-190, 110-360 and
    160-420 (rays through the whole sphere cost the most: no pruning by the nearest hit so far),
    flat grids of 2e4 and 2e5 40-90 and 60-160; a soup of large overlapping triangles costs far more
    (290-8,600), which the estimate does not bound."""
    if faces <= LEAF:
        return faces
    depth = max(1, math.ceil(math.log(faces / LEAF, BRANCH)))
    return 16 * LEAF + 8 * BRANCH * depth
