"""The bounding-box cull of the reference caster's shadow rays (:func:`.caster.occluded`; the shadows of
docs/model.md §2, the reference's shadow rays of docs/model.md §7).

A shape's exact test runs only on the rays whose segment's box meets the shape's box: sphere c +- r,
disk c +- r, rectangle c +- (|u| + |v|), mesh the points' bounds (:func:`_shape_box`), both padded by
:data:`CULL_PAD` or :data:`CULL_PAD_FLAT` times the magnitudes involved (:class:`_SegmentBoxes`), and a
mesh's own slab test (:func:`_bbox_candidates`); the pads are far above the rounding of a hit, so the
cull drops no ray the exact test would find blocked.
"""
from __future__ import annotations

import numpy as np

from ..util.errors import SceneError
from ..model import Disk, Rectangle, Shape, Sphere, TriangleMesh
from .mesh_bvh import box_pad, meets, segment_range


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
