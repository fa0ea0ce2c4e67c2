"""A bounding-volume hierarchy over a triangle mesh, for the float64 caster (:mod:`.caster`).

The caster's answer for a mesh is the Moller-Trumbore test of every (ray, triangle) pair; this module
only says which pairs can be skipped without changing that answer.  The triangles are sorted by the
Morton code of their centroids; :data:`LEAF` consecutive triangles form a leaf, :data:`BRANCH`
consecutive nodes a parent, up to a top level of at most :data:`BRANCH` nodes.  Every box holds its
triangles' vertices and is widened by 1e-9 of the mesh's extent (plus 1e-300), and a ray's segment
(t_min, t_max] by 1e-9 relative, as the caster's whole-mesh cull does: a ray whose exact test would
hit a triangle passes every box above it.  Rays descend the tree a level at a time as (ray, node)
pairs (numpy arrays; no per-ray Python), and reach the triangle test only through leaves whose box
their segment meets; the closest hit is then chosen exactly as over all triangles (the least t, the
lowest face index among equal t).  The one difference from testing every pair: for a sliver nearly
parallel to the ray (det ~ 0, e.g. at the poles of a sphere mesh) rounding can make Moller-Trumbore
report a hit far from the triangle (t = 8 on a ray passing 0.3 from it); the ray's segment misses
that triangle's box, so the hierarchy drops the spurious hit, which the caster reported before it.

Functions:

- :func:`mesh_bvh`: the hierarchy of a mesh (built once per mesh object, then reused);
- :func:`candidate_pairs`: the (ray, triangle) pairs whose boxes the rays' segments meet;
- :func:`estimated_tests_per_ray`: the pair tests a ray costs, for the caster's budget;
- :func:`segment_range`, :func:`meets`: the padded slab test (also the caster's whole-mesh cull).
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["LEAF", "BRANCH", "MeshBVH", "mesh_bvh", "candidate_pairs", "estimated_tests_per_ray", "segment_range",
           "meets"]

#: Triangles per leaf and children per node: small leaves keep the triangle tests few; a branching of 8
#: keeps the levels (and the numpy passes over the pairs) few.
LEAF = 8
BRANCH = 8
#: (ray, node) pairs one pass may hold: rays go down the tree in groups small enough for this.
_MAX_PAIRS = 4_000_000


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
    """30-bit Morton codes of points c (F, 3), 10 bits an axis over their bounding box."""
    lo, hi = c.min(axis=0), c.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(((c - lo) / span * 1023.0).astype(np.int64), 0, 1023)
    code = np.zeros(c.shape[0], np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code


def _reduce(lo: np.ndarray, hi: np.ndarray, group: int) -> tuple[np.ndarray, np.ndarray]:
    starts = np.arange(0, lo.shape[0], group)
    return np.minimum.reduceat(lo, starts, axis=0), np.maximum.reduceat(hi, starts, axis=0)


def _build(positions: np.ndarray, indices: np.ndarray) -> MeshBVH:
    tri = positions[indices]                                  # (F, 3 vertices, 3)
    order = np.argsort(_morton(tri.mean(axis=1)), kind="stable")
    tri = tri[order]
    extent = positions.max(axis=0) - positions.min(axis=0)
    pad = 1e-9 * float(np.max(extent)) + 1e-300
    lo, hi = _reduce(tri.min(axis=1) - pad, tri.max(axis=1) + pad, LEAF)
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
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (lo - o) * inv
        t1 = (hi - o) * inv
    tn = np.minimum(t0, t1)
    tf = np.maximum(t0, t1)
    # d_i = 0: inside the slab for every t (origin within it) or never
    inside = (o >= lo) & (o <= hi)
    flat = d == 0
    tn = np.where(flat, np.where(inside, -np.inf, np.inf), tn)
    tf = np.where(flat, np.where(inside, np.inf, -np.inf), tf)
    enter = np.max(tn, axis=1)
    leave = np.min(tf, axis=1)
    return (enter <= leave) & (leave >= lo_t) & (enter <= hi_t)


def candidate_pairs(bvh: MeshBVH, o: np.ndarray, d: np.ndarray, t_min: np.ndarray, t_max: np.ndarray,
                    counts: Optional[dict] = None) -> tuple[np.ndarray, np.ndarray]:
    """(ray index, face index) arrays: every pair whose leaf box (and every box above it) the ray's
    segment (t_min, t_max] meets, the faces as the mesh numbers them; each ray's pairs together.
    ``counts``: adds the box tests done ('boxes') and the pairs returned ('triangles')."""
    k = o.shape[0]
    lo_t, hi_t = segment_range(t_min, t_max)
    top = bvh.lo[-1].shape[0]
    # rays per group: the top level's pairs, and a few levels of growth, stay within _MAX_PAIRS
    group = max(1, _MAX_PAIRS // (top * BRANCH * 4))
    rays_out, faces_out = [], []
    for a in range(0, k, group):
        b = min(k, a + group)
        r = np.repeat(np.arange(a, b), top)
        n = np.tile(np.arange(top), b - a)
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
        r = np.repeat(r, LEAF)
        f = (n[:, None] * LEAF + np.arange(LEAF)).ravel()
        real = f < bvh.faces
        if counts is not None:
            counts["triangles"] = counts.get("triangles", 0) + int(real.sum())
        rays_out.append(r[real])
        faces_out.append(bvh.order[f[real]])
    if not rays_out:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(rays_out), np.concatenate(faces_out)


def estimated_tests_per_ray(faces: int) -> int:
    """The box and triangle tests a ray typically costs in a mesh of ``faces`` triangles, for the
    caster's budget: 16 leaves' triangles and 8 boxes a child per level.  Measured (2,000 rays each,
    boxes + triangles a ray): closed spheres of 2e3, 4e4 and 2e5 triangles 60-170, 110-340 and
    160-420 (rays through the whole sphere cost the most: no pruning by the nearest hit so far),
    flat grids of 2e4 and 2e5 50-90 and 60-160; a soup of large overlapping triangles costs far more
    (240-5,100), which the estimate does not bound."""
    if faces <= LEAF:
        return faces
    depth = max(1, math.ceil(math.log(faces / LEAF, BRANCH)))
    return 16 * LEAF + 8 * BRANCH * depth
