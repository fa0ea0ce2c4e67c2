"""The emitting side of a mesh emitter with shading normals (float64, numpy only).

docs/model.md §6 "Emissive materials": a one-sided surface emits e from its front, the side its
shading normal N points to (the same N that decides which side the camera sees emitting, and that
§2 lights); where the mesh has authored or smooth normals, N at a point y of a triangle is the
barycentric interpolation of the triangle's vertex normals.  A point y emits toward a point P where
N(y).(P - y) > 0; the solid angle it covers from P is the geometric one, cos_g dA / d^2 with the
triangle's own normal.

- :func:`flat_normals` -- per triangle, the constant shading normal where its three vertex normals
  agree (an authored constant or uniform normal), else NaN.
- :func:`clipped_polygon` -- E/L at points P (K, 3) with unit normals N of a triangle (3, 3) whose
  emitting part for each P is the half-plane n.(y - P) < 0 of a constant shading normal n: Lambert's
  formula (:func:`scenecompiler.reference.irradiance.polygon`) on the triangle clipped first by
  that plane through P, then by P's horizon (both Sutherland-Hodgman against a plane through P).
"""
from __future__ import annotations

import numpy as np

from . import irradiance

__all__ = ["flat_normals", "clipped_polygon", "foot_normals"]

#: Largest difference of unit vertex normals within which a triangle's shading normal is constant.
FLAT_TOL = 1e-9


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def flat_normals(tri_normals: np.ndarray) -> np.ndarray:
    """(T, 3): the triangles' constant unit shading normal (the mean of their vertex normals) where the
    three agree within :data:`FLAT_TOL`, NaN where they vary across the triangle."""
    n = tri_normals / np.maximum(np.linalg.norm(tri_normals, axis=-1, keepdims=True), 1e-300)
    flat = np.max(np.linalg.norm(n - n[:, :1], axis=-1), axis=1) <= FLAT_TOL
    m = n.mean(axis=1)
    m /= np.maximum(np.linalg.norm(m, axis=-1, keepdims=True), 1e-300)
    return np.where(flat[:, None], m, np.nan)


def _clip(rel: np.ndarray, count: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polygons (K, m, 3) (relative to P, the first ``count`` vertices valid) clipped to the half-space
    rel.normal > 0 of a plane through P: (K, 2m, 3), counts."""
    k, m = rel.shape[:2]
    h = _dot(rel, normal[:, None, :])
    idx = np.arange(m)[None, :]
    valid = idx < count[:, None]
    above = (h > 0.0) & valid
    nxt = np.where(idx + 1 < count[:, None], idx + 1, 0)
    b = np.take_along_axis(rel, nxt[:, :, None], axis=1)
    hb = np.take_along_axis(h, nxt, axis=1)
    ab = np.take_along_axis(above, nxt, axis=1)
    slots = np.zeros((k, 2 * m, 3))
    keep = np.zeros((k, 2 * m), bool)
    slots[:, 0::2] = rel
    keep[:, 0::2] = above
    cross = valid & (above != ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(cross, h / np.where(cross, h - hb, 1.0), 0.0)
    c = rel + (b - rel) * t[..., None]
    c = c - normal[:, None, :] * _dot(c, normal[:, None, :])[..., None]   # exactly on the plane
    slots[:, 1::2] = c
    keep[:, 1::2] = cross
    order = np.argsort(~keep, axis=1, kind="stable")
    return np.take_along_axis(slots, order[:, :, None], axis=1), keep.sum(axis=1)


def clipped_polygon(P: np.ndarray, N: np.ndarray, tri: np.ndarray, n: np.ndarray) -> np.ndarray:
    """E/L (K,) at points P (K, 3), unit normals N (K, 3), of the part of triangle ``tri`` (3, 3) whose
    constant shading normal ``n`` ((3,), or (K, 3): one per point) faces P (module docstring)."""
    k = P.shape[0]
    rel = np.broadcast_to(tri[None, :, :], (k, 3, 3)) - P[:, None, :]
    count = np.full(k, 3)
    rel, count = _clip(rel, count, np.broadcast_to(-np.asarray(n, np.float64), (k, 3)))
    rel, count = _clip(rel, count, N)
    return irradiance.lambert_sum(rel, count, N)


def foot_normals(P: np.ndarray, tri: np.ndarray, tri_normals: np.ndarray) -> np.ndarray:
    """(K, 3) the shading normal of triangle ``tri`` (3, 3; vertex normals ``tri_normals`` (3, 3)) at the
    foot of each point P (K, 3): its projection on the triangle's plane, barycentrics clipped at 0 and
    renormalised (a point of the triangle near P's nearest; any smooth choice serves, see
    :func:`scenecompiler.reference.emissive.mesh_closed_form`)."""
    e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
    g = np.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
    rel = P - tri[0]
    uv = np.linalg.solve(g, np.stack([rel @ e1, rel @ e2]))          # (2, K)
    b = np.maximum(np.stack([1.0 - uv[0] - uv[1], uv[0], uv[1]], axis=1), 0.0)
    b /= np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
    n = b @ tri_normals
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
