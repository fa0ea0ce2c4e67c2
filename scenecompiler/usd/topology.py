"""Mesh topology maths, numpy only: triangulation of n-gons and smooth vertex normals.

- :func:`triangulate` -- faces (counts, face-vertex indices) -> triangles, vectorised; concave
  polygons ear-clipped (:func:`ear_clip`); quads split on the diagonal that does not fold.
- :func:`vertex_normals` -- area-weighted smooth normals of a triangle mesh.

The decisions are listed in :mod:`scenecompiler.usd.geometry`'s docstring.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["triangulate", "quad_folds", "ear_clip", "vertex_normals", "normalize_rows"]

# ---------------------------------------------------------------------------------------------
# triangulation
# ---------------------------------------------------------------------------------------------

_QUAD_SPLIT = np.array([0, 1, 2, 0, 2, 3])
_QUAD_SPLIT_ALT = np.array([1, 2, 3, 1, 3, 0])


def triangulate(counts: np.ndarray, fvi: np.ndarray, points: np.ndarray,
                keep: Optional[np.ndarray] = None, *, point_indices: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate polygons given as USD faceVertexCounts / faceVertexIndices.

    Returns ``(tri, face)``: ``tri`` (T, 3) int64 indices into the *corner*
    array (positions in the face-vertex list, so ``fvi[tri]`` are point
    indices), or directly point indices when ``point_indices``;
    counter-clockwise when the polygon is; ``face`` (T,) the face each
    triangle came from, triangles in face order.  ``keep``: optional bool mask
    of faces to use (holes and faces with fewer than 3 vertices removed by the
    caller).  Meshes made only of triangles or only of quads take
    allocation-light fast paths (no per-corner index arithmetic).
    """
    counts = np.asarray(counts)
    nf = counts.shape[0]
    if nf == 0:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    all_kept = keep is None or bool(keep.all())
    if keep is None:
        keep = counts >= 3
        all_kept = bool(keep.all())
    if all_kept and fvi.size == 3 * nf and (counts == 3).all():
        src = fvi if point_indices else np.arange(3 * nf)
        return src.reshape(nf, 3).astype(np.int64), np.arange(nf, dtype=np.int64)
    if all_kept and fvi.size == 4 * nf and (counts == 4).all():
        q = fvi.reshape(nf, 4)
        alt = quad_folds(points, q)
        src = q if point_indices else np.arange(4 * nf).reshape(nf, 4)
        tri = np.take(src, _QUAD_SPLIT, axis=1).astype(np.int64, copy=False).reshape(nf, 2, 3)
        bad = np.flatnonzero(alt)
        if bad.size:  # reflex vertex at 1 or 3: split along 1-3 instead
            tri[bad] = np.take(src[bad], _QUAD_SPLIT_ALT, axis=1).reshape(-1, 2, 3)
        return tri.reshape(-1, 3), np.repeat(np.arange(nf, dtype=np.int64), 2)

    counts = counts.astype(np.int64, copy=False)
    offsets = np.cumsum(counts) - counts
    tris: list[np.ndarray] = []
    faces: list[np.ndarray] = []

    sel3 = np.flatnonzero(keep & (counts == 3))
    if sel3.size:
        tris.append(offsets[sel3, None] + np.arange(3))
        faces.append(sel3)

    sel4 = np.flatnonzero(keep & (counts == 4))
    if sel4.size:
        o = offsets[sel4]
        c = o[:, None] + np.arange(4)
        alt = quad_folds(points, fvi[c])
        a = np.where(alt, 1, 0)
        tq = np.empty((sel4.size, 2, 3), np.int64)
        tq[:, 0] = np.stack([a, a + 1, (a + 2) % 4], axis=1) + o[:, None]
        tq[:, 1] = np.stack([a, (a + 2) % 4, (a + 3) % 4], axis=1) + o[:, None]
        tris.append(tq.reshape(-1, 3))
        faces.append(np.repeat(sel4, 2))

    seln = np.flatnonzero(keep & (counts > 4))
    if seln.size:
        convex = _convex_mask(counts[seln], offsets[seln], fvi, points)
        cv = seln[convex]
        if cv.size:
            nt = counts[cv] - 2
            f = np.repeat(cv, nt)
            start = np.repeat(np.cumsum(nt) - nt, nt)
            j = np.arange(f.size) - start + 1
            o = offsets[f]
            tris.append(np.stack([o, o + j, o + j + 1], axis=1))
            faces.append(f)
        for fi in seln[~convex]:
            o, k = int(offsets[fi]), int(counts[fi])
            t = ear_clip(np.asarray(points[fvi[o:o + k]], dtype=np.float64)) + o
            tris.append(t)
            faces.append(np.full(t.shape[0], fi, np.int64))

    if not tris:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    tri = np.concatenate(tris).astype(np.int64, copy=False)
    face = np.concatenate(faces).astype(np.int64, copy=False)
    if len(tris) > 1:  # keep triangles in face order (stable, helps GeomSubsets and debugging)
        order = np.argsort(face, kind="stable")
        tri, face = tri[order], face[order]
    if point_indices:
        tri = np.asarray(fvi, dtype=np.int64)[tri]
    return tri, face


def quad_folds(points: np.ndarray, q: np.ndarray, chunk: int = 32768) -> np.ndarray:
    """True for quads (rows of 4 point indices) that the diagonal 0-2 would fold.

    The split (0,1,2) + (0,2,3) is right iff both triangles face the same
    way: n1 . n2 > 0 with n1 = e1 x d, n2 = d x e3 (d = p2 - p0, e1 = p1 - p0,
    e3 = p3 - p0).  By the Binet-Cauchy identity n1 . n2 = (e1.d)(d.e3) -
    (e1.e3)(d.d): four dot products, computed on structure-of-arrays
    components in cache-sized chunks with preallocated buffers (the fastest
    numpy form we found: ~3x fewer memory passes than whole-array temporaries).
    It runs in the points' own precision (float32 from USD): only
    near-degenerate quads, where either diagonal is fine, can flip.
    """
    n = q.shape[0]
    out = np.empty(n, bool)
    if n == 0:
        return out
    X, Y, Z = (np.ascontiguousarray(points[:, k]) for k in range(3))
    qT = np.ascontiguousarray(q.T)
    c0 = min(chunk, n)
    buf = np.empty((15, c0), X.dtype)
    for s0 in range(0, n, c0):
        c = min(c0, n - s0)
        i0, i1, i2, i3 = qT[0, s0:s0 + c], qT[1, s0:s0 + c], qT[2, s0:s0 + c], qT[3, s0:s0 + c]
        ax, ay, az, dx, dy, dz, ex, ey, ez, fx, fy, fz, t, u, w = (b[:c] for b in buf)
        np.take(X, i0, out=ax); np.take(Y, i0, out=ay); np.take(Z, i0, out=az)
        np.take(X, i2, out=dx); np.take(Y, i2, out=dy); np.take(Z, i2, out=dz)
        np.take(X, i1, out=ex); np.take(Y, i1, out=ey); np.take(Z, i1, out=ez)
        np.take(X, i3, out=fx); np.take(Y, i3, out=fy); np.take(Z, i3, out=fz)
        dx -= ax; ex -= ax; fx -= ax
        dy -= ay; ey -= ay; fy -= ay
        dz -= az; ez -= az; fz -= az
        # ax, ay: e1.d and d.e3;  az, t: e1.e3 and d.d;  u, w: scratch
        np.multiply(ex, dx, out=ax); np.multiply(ey, dy, out=u); ax += u; np.multiply(ez, dz, out=u); ax += u
        np.multiply(dx, fx, out=ay); np.multiply(dy, fy, out=u); ay += u; np.multiply(dz, fz, out=u); ay += u
        np.multiply(ex, fx, out=az); np.multiply(ey, fy, out=u); az += u; np.multiply(ez, fz, out=u); az += u
        np.multiply(dx, dx, out=t); np.multiply(dy, dy, out=u); t += u; np.multiply(dz, dz, out=u); t += u
        ax *= ay
        az *= t
        np.less(ax, az, out=out[s0:s0 + c])
    return out


def _convex_mask(counts: np.ndarray, offsets: np.ndarray, fvi: np.ndarray, points: np.ndarray) -> np.ndarray:
    """True for each polygon whose corners all turn the same way as its Newell normal."""
    nt = counts
    f = np.repeat(np.arange(counts.size), nt)
    start = np.repeat(np.cumsum(nt) - nt, nt)
    local = np.arange(f.size) - start
    o = offsets[f]
    k = counts[f]
    cur = points[fvi[o + local]]
    nxt = points[fvi[o + (local + 1) % k]]
    prv = points[fvi[o + (local - 1) % k]]
    starts = np.cumsum(nt) - nt
    newell = np.add.reduceat(np.cross(cur, nxt), starts, axis=0)  # (P, 3)
    turn = np.einsum("ij,ij->i", np.cross(cur - prv, nxt - cur), newell[f])
    scale = np.linalg.norm(newell, axis=1)[f] * np.linalg.norm(nxt - cur, axis=1) * np.linalg.norm(cur - prv, axis=1)
    reflex = turn < -1e-12 * np.maximum(scale, 1e-300)
    return ~np.logical_or.reduceat(reflex, starts)


def ear_clip(poly: np.ndarray) -> np.ndarray:
    """Ear-clipping triangulation of one simple polygon (k, 3) -> (k-2, 3) local indices.

    The polygon is projected onto the plane of its Newell normal; an ear is a
    convex corner whose triangle contains no other remaining vertex.  A
    degenerate polygon with no ear left falls back to clipping the next corner
    (keeps the triangle count at k-2; such triangles have ~zero area).
    """
    k = poly.shape[0]
    nrm = np.cross(poly, np.roll(poly, -1, axis=0)).sum(axis=0)
    ln = np.linalg.norm(nrm)
    if ln == 0.0:
        return np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], axis=1)
    nrm = nrm / ln
    # orthonormal basis (u, v) of the plane with u x v = nrm, so CCW stays CCW in 2D
    a = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, nrm)
    u /= np.linalg.norm(u)
    v = np.cross(nrm, u)
    xy = np.stack([poly @ u, poly @ v], axis=1)
    eps = 1e-14 * float(np.ptp(xy, axis=0).max() ** 2 + 1e-300)

    def cross2(o, p, q) -> float:
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    idx = list(range(k))
    out: list[tuple[int, int, int]] = []
    guard = 0
    i = 0
    while len(idx) > 3 and guard < 4 * k * k:
        guard += 1
        m = len(idx)
        ip, ic, inx = idx[(i - 1) % m], idx[i % m], idx[(i + 1) % m]
        A, B, C = xy[ip], xy[ic], xy[inx]
        ear = cross2(A, B, C) > eps
        if ear:
            for j in idx:
                if j in (ip, ic, inx):
                    continue
                P = xy[j]
                if cross2(A, B, P) >= -eps and cross2(B, C, P) >= -eps and cross2(C, A, P) >= -eps:
                    # a vertex on the triangle (coincident or on an edge) blocks only if not a duplicate of its corners
                    if not (np.allclose(P, A) or np.allclose(P, B) or np.allclose(P, C)):
                        ear = False
                        break
        if ear or guard > 2 * k * k:  # after many failures: degenerate polygon, clip anyway
            out.append((ip, ic, inx))
            idx.pop(i % m)
            i = max(i - 1, 0)
        else:
            i += 1
    out.append(tuple(idx))
    return np.array(out, dtype=np.int64)


# ---------------------------------------------------------------------------------------------
# shared helpers
# ---------------------------------------------------------------------------------------------

def vertex_normals(positions: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals: sum of the unnormalised cross products of the triangles at a vertex.

    Structure-of-arrays arithmetic and ``np.bincount`` per component and
    corner (several times faster than ``np.add.at`` or (N, 3) temporaries).
    Vertices on no (or only degenerate) triangles get the zero vector.
    """
    n = positions.shape[0]
    out = np.zeros((n, 3), np.float64)
    if tri.shape[0] == 0:
        return out
    X, Y, Z = (np.ascontiguousarray(positions[:, k], dtype=np.float64) for k in range(3))
    i0, i1, i2 = (np.ascontiguousarray(tri[:, k]) for k in range(3))
    ax, ay, az = np.take(X, i0), np.take(Y, i0), np.take(Z, i0)
    bx = np.take(X, i1); bx -= ax
    by = np.take(Y, i1); by -= ay
    bz = np.take(Z, i1); bz -= az
    cx = np.take(X, i2); cx -= ax
    cy = np.take(Y, i2); cy -= ay
    cz = np.take(Z, i2); cz -= az
    nx = by * cz; nx -= bz * cy
    ny = bz * cx; ny -= bx * cz
    nz = bx * cy; nz -= by * cx
    for k, comp in enumerate((nx, ny, nz)):
        acc = np.bincount(i0, comp, n)
        acc += np.bincount(i1, comp, n)
        acc += np.bincount(i2, comp, n)
        out[:, k] = acc
    ln = np.sqrt(np.einsum("ij,ij->i", out, out))[:, None]
    np.divide(out, ln, out=out, where=ln > 0)
    return out


def normalize_rows(n: np.ndarray) -> np.ndarray:
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ln > 0, n / np.where(ln > 0, ln, 1.0), 0.0)
