"""Emitter samples of a mesh with shading normals, with the density of its geometry (docs/model.md §4.2, §6).

Mitsuba's mesh samples a point uniformly by area (density 1/A) and converts it to solid angle with
the cosine of the point's *shading* normal, ``dist^2 / (A |n_s.d|)``, where the solid angle a piece
of surface covers is set by its *geometric* normal: the true density of the sample is
``dist^2 / (A |n_g.d|)``.  An emitter weighting its samples by Mitsuba's density estimates the
integral of L f cos |n_s.d| / |n_g.d| (a floor under a fan mesh whose authored constant normal
is far from its faces' came out 5x too dark).

:class:`MeshSampler` samples the same way (a face by area, a point uniformly on it) and keeps the
face, so that the weight is ``L |n_g.d| / (dist^2 p_A)`` with p_A the area density actually
used.  The ``pdf`` it reports, the one multiple importance sampling compares with the BSDF's, stays
Mitsuba's ``dist^2 / (A |n_s.d|)``: a hit found by a BSDF-sampled ray gets exactly that from the
shape's ``pdf_direction`` (its record carries the shading normal), and MIS weights are unbiased
for any density as long as both strategies use the same one; only the sample's own weight must
divide by the density it was drawn with.

The tables are built from the shape's buffers the first time the emitter samples it; a mesh whose
vertices are changed afterwards (``mi.traverse`` and ``params.update()``) keeps sampling its first
positions, so differentiable pipelines that move an emissive mesh with vertex normals should reload
the scene.
"""
from __future__ import annotations

import math
from typing import Optional

import drjit as dr
import mitsuba as mi
import numpy as np

__all__ = ["MeshSampler", "mesh_sampler", "mis_density"]


class MeshSampler:
    """Area sampling of a mesh's triangles with each face's geometric normal at hand.

    Built from the shape's own buffers (world space, as Mitsuba stores them): ``faces`` (3 indices per
    face), ``vertex_positions`` and ``vertex_normals`` (3 floats per vertex).
    """

    def __init__(self, positions: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> None:
        p = positions.reshape(-1, 3).astype(np.float64)
        f = faces.reshape(-1, 3).astype(np.int64)
        area = 0.5 * np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)
        total = float(area.sum())
        if not (total > 0.0 and np.isfinite(total)):
            # no area (collinear points): every sample has density 0, a zero weight, and lights nothing
            area, total = np.zeros_like(area), math.inf
        cdf = np.cumsum(area) / total if math.isfinite(total) else np.linspace(1.0, 1.0, area.size)
        cdf[-1] = 1.0
        self.faces_count = int(f.shape[0])
        self.inv_area = 1.0 / total
        if not dr.is_jit_v(mi.Float):
            # scalar variants call the emitter per ray with Python floats: numpy tables instead
            self._np = (cdf, area / total, f, p, normals.reshape(-1, 3).astype(np.float64))
            return
        self._cdf = mi.Float(cdf.astype(np.float32))
        self._pmf = mi.Float((area / total).astype(np.float32))
        self._faces = mi.UInt32(f.astype(np.uint32).ravel())
        self._p = mi.Float(p.astype(np.float32).ravel())
        self._n = mi.Float(normals.reshape(-1).astype(np.float32))

    def _face(self, u):
        """(face index, u rescaled to [0, 1) within the face's interval) for u uniform in [0, 1)."""
        cdf = self._cdf
        i = dr.binary_search(0, self.faces_count - 1, lambda k: dr.gather(mi.Float, cdf, k) <= u)
        lo = dr.select(i > 0, dr.gather(mi.Float, cdf, dr.maximum(i, 1) - 1), 0.0)
        pmf = dr.gather(mi.Float, self._pmf, i)
        return i, dr.clip((u - lo) / dr.select(pmf > 0.0, pmf, 1.0), 0.0, dr.one_minus_epsilon(mi.Float)), pmf

    def sample(self, sample: mi.Point2f):
        """(p, shading normal n_s, geometric normal n_g, area density p_A) of a point drawn by area."""
        if not dr.is_jit_v(mi.Float):
            return self._sample_scalar(sample)
        i, u, pmf = self._face(sample.x)
        idx = dr.gather(mi.Vector3u, self._faces, i)
        p0, p1, p2 = (dr.gather(mi.Point3f, self._p, j) for j in (idx.x, idx.y, idx.z))
        n0, n1, n2 = (dr.gather(mi.Normal3f, self._n, j) for j in (idx.x, idx.y, idx.z))
        b = mi.warp.square_to_uniform_triangle(mi.Point2f(u, sample.y))
        w0 = 1.0 - b.x - b.y
        p = p0 * w0 + p1 * b.x + p2 * b.y
        c = dr.cross(p1 - p0, p2 - p0)
        two_area = dr.norm(c)
        n_g = c / dr.select(two_area > 0.0, two_area, 1.0)
        n_s = dr.normalize(n0 * w0 + n1 * b.x + n2 * b.y)
        p_area = pmf * 2.0 / dr.select(two_area > 0.0, two_area, 1.0)
        return p, n_s, n_g, dr.select(two_area > 0.0, p_area, 0.0)

    def _sample_scalar(self, sample: mi.Point2f):
        """:meth:`sample` for one sample (scalar variants), the same steps in numpy."""
        cdf, pmf, f, p, n = self._np
        i = min(int(np.searchsorted(cdf, float(sample.x), side="right")), self.faces_count - 1)
        lo = cdf[i - 1] if i > 0 else 0.0
        u = min(max((float(sample.x) - lo) / pmf[i], 0.0), 1.0 - 2.0 ** -24) if pmf[i] > 0 else 0.0
        b = mi.warp.square_to_uniform_triangle(mi.Point2f(u, float(sample.y)))
        w = np.array([1.0 - b.x - b.y, b.x, b.y])
        tri, nrm = p[f[i]], n[f[i]]
        c = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        two_area = float(np.linalg.norm(c))
        if not two_area > 0.0:
            return mi.Point3f(0.0), mi.Normal3f(0.0, 0.0, 1.0), mi.Normal3f(0.0, 0.0, 1.0), 0.0
        ns = w @ nrm
        ns = ns / (np.linalg.norm(ns) or 1.0)
        return (mi.Point3f(*(w @ tri)), mi.Normal3f(*ns), mi.Normal3f(*(c / two_area)),
                float(pmf[i] * 2.0 / two_area))


def mesh_sampler(shape) -> Optional[MeshSampler]:
    """A :class:`MeshSampler` for ``shape`` when it is a mesh with vertex normals (Mitsuba's own
    sampling is right for face normals), else None."""
    if not shape.is_mesh():
        return None
    params = mi.traverse(shape)
    keys = set(params.keys())
    if "vertex_normals" not in keys or dr.width(params["vertex_normals"]) == 0:
        return None
    return MeshSampler(np.array(params["vertex_positions"]), np.array(params["faces"]),
                       np.array(params["vertex_normals"]))


def mis_density(ds: mi.DirectionSample3f, mesh: MeshSampler):
    """The density multiple importance sampling gives an emitter sample of a mesh with shading normals,
    in sample_direction and pdf_direction alike: ``dist^2 / A``, the solid-angle density of a point
    drawn by area with the cosine left out (module docstring)."""
    return ds.dist * ds.dist * mesh.inv_area
