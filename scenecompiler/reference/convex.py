"""Closed convex polyhedra among a scene's triangle meshes (float64, numpy only).

A closed, consistently wound, convex polyhedron lets two rules of the reference take a short cut that
changes no answer (docs/model.md §6):

- it occludes a constant dome exactly as the faces turned toward the point do (:mod:`.dome_fast`);
- as an emitter, a node on one of its faces is seen from a point outside or on the body only where
  the point lies in front of that face's plane, and then the segment between them meets the body at
  the node alone (the body lies behind every face's plane), so its own shadow rays can be left out
  (:mod:`.emissive`, :func:`.area.direct`).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

#: Relative tolerance of "on or behind a face's plane" (float64 vertex positions).
_TOL = 1e-6
_BLOCK = 1 << 22


def outward_normals(tris: np.ndarray) -> Optional[np.ndarray]:
    """The outward unit normals (T, 3) of triangles (T, 3, 3) forming a closed, consistently wound,
    convex polyhedron, else None.  Closed and consistent: every directed edge (between vertices equal to
    rounding) has its reverse in another triangle exactly once; convex: every vertex lies on or behind
    every face's plane.  A polyhedron wound inward gets its normals negated.

    >>> cube = np.array([[[0, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [1, 0, 0]],
    ...                  [[0, 0, 1], [1, 0, 1], [1, 1, 1]], [[0, 0, 1], [1, 1, 1], [0, 1, 1]],
    ...                  [[0, 0, 0], [1, 0, 0], [1, 0, 1]], [[0, 0, 0], [1, 0, 1], [0, 0, 1]],
    ...                  [[0, 1, 0], [0, 1, 1], [1, 1, 1]], [[0, 1, 0], [1, 1, 1], [1, 1, 0]],
    ...                  [[0, 0, 0], [0, 0, 1], [0, 1, 1]], [[0, 0, 0], [0, 1, 1], [0, 1, 0]],
    ...                  [[1, 0, 0], [1, 1, 0], [1, 1, 1]], [[1, 0, 0], [1, 1, 1], [1, 0, 1]]], float)
    >>> outward_normals(cube)[0].tolist(), outward_normals(cube[:-1]) is None
    ([0.0, 0.0, -1.0], True)
    """
    tris = np.asarray(tris, np.float64)
    if tris.ndim != 3 or tris.shape[0] < 4:
        return None
    pts = tris.reshape(-1, 3)
    ext = float(np.max(np.abs(pts - pts.mean(axis=0)))) + 1e-300
    key, vid = np.unique(np.round((pts - pts.min(axis=0)) / (ext * 1e-9)), axis=0, return_inverse=True)
    vid = vid.reshape(-1, 3)
    edges = np.concatenate([vid[:, [0, 1]], vid[:, [1, 2]], vid[:, [2, 0]]])
    if np.any(edges[:, 0] == edges[:, 1]):
        return None                                           # a degenerate triangle
    fwd = {tuple(e) for e in edges.tolist()}
    if len(fwd) != len(edges) or any((b, a) not in fwd for a, b in fwd):
        return None
    cr = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ln = np.linalg.norm(cr, axis=1)
    if not np.all(ln > 0):
        return None
    n = cr / ln[:, None]
    first = np.zeros(len(key), np.int64)
    first[vid.ravel()[::-1]] = np.arange(pts.shape[0])[::-1]
    verts = pts[first]                                        # one position per distinct vertex
    tol = _TOL * ext
    above = below = False
    step = max(1, _BLOCK // max(1, verts.shape[0]))
    for t0 in range(0, n.shape[0], step):
        h = np.einsum("tj,vtj->vt", n[t0:t0 + step], verts[:, None, :] - tris[None, t0:t0 + step, 0])
        above |= bool(np.any(h > tol))
        below |= bool(np.any(h < -tol))
        if above and below:
            return None
    if not above:
        return n
    return -n
