"""UsdGeom gprims -> model shapes (world space, metres; docs/model.md §4).

Supported prims and what they become:

| USD | model |
|---|---|
| Mesh | TriangleMesh (n-gons triangulated, holes dropped) |
| Sphere | Sphere when the world transform is a similarity, else a tessellated TriangleMesh |
| Cube | TriangleMesh, flat normals (``normals=None``) |
| Plane | Rectangle (width/length/axis) |
| Cylinder, Cylinder_1, Cone, Capsule, Capsule_1 | tessellated TriangleMesh with smooth side normals, flat caps |

Decisions (documented here because docs/model.md is silent):

- **Triangulation.**  Triangles are copied; quads use the diagonal 0-2 unless
  that produces a folded triangle pair (a concave quad with its reflex vertex
  at 1 or 3), then the diagonal 1-3 -- all vectorised.  Polygons with 5+
  vertices are tested for convexity in one vectorised pass (every corner's
  turn against the polygon's Newell normal); convex ones are fanned, concave
  ones are ear-clipped one by one in Python (rare in practice).
- **Winding.**  USD's ``orientation = "leftHanded"`` flips the winding, and
  so does a world transform with negative determinant (a mirror), as Hydra
  does, so the model's counter-clockwise front stays the authored front.
- **Normals.**  ``primvars:normals`` (indexed primvars flattened) wins over
  ``normals``; constant, uniform, vertex/varying and faceVarying interpolation
  are honoured; uniform and faceVarying split the mesh into one vertex per
  face corner.  Normals are transformed by the inverse transpose of the world
  matrix and normalised; a zero-length normal is replaced by the geometric
  normal (the face normal for split corners, the area-weighted vertex normal
  otherwise).
- **No authored normals.**  ``subdivisionScheme`` ``none`` or ``bilinear``:
  flat shading (``normals=None``).  ``catmullClark`` (USD's fallback) or
  ``loop``: smooth area-weighted vertex normals, because that is what USD
  viewers show for an unrefined subdivision surface; we do not subdivide.
- Degenerate (zero-area) triangles are kept: they are never hit and add
  nothing to smooth normals.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np
from pxr import Usd, UsdGeom, Vt

from ..model import Material, Rectangle, Sphere, TriangleMesh
from .stage import ReadContext

#: tessellation of analytic prims that cannot stay analytic (segments around, rings along)
SEGMENTS = 64
RINGS = 32

GEOMETRY_TYPES = ("Mesh", "Sphere", "Cube", "Plane", "Cylinder", "Cylinder_1", "Cone", "Capsule", "Capsule_1")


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


def _normalize(n: np.ndarray) -> np.ndarray:
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ln > 0, n / np.where(ln > 0, ln, 1.0), 0.0)


def is_similarity(m3: np.ndarray, tol: float = 1e-6) -> Optional[float]:
    """The uniform scale s if ``m3`` = s * orthogonal (rotation or mirror), else None."""
    g = m3.T @ m3
    s2 = float(np.trace(g)) / 3.0
    if s2 <= 0.0:
        return None
    if np.max(np.abs(g - s2 * np.eye(3))) > tol * s2:
        return None
    return math.sqrt(s2)


_IDENTITY = np.eye(4)


def emit_mesh(ctx: ReadContext, prim: Usd.Prim, M: np.ndarray, positions: np.ndarray, tri: np.ndarray,
              normals: Optional[np.ndarray], material: Material, *, flip: bool = False,
              smooth: bool = False, path: Optional[str] = None, texcoords: Optional[np.ndarray] = None,
              weld=None) -> TriangleMesh:
    """Transform an object-space triangle mesh to world space and wrap it as a TriangleMesh.

    ``M``: 4x4 world matrix (metres).  ``normals``: object-space per-vertex
    normals or None; ``smooth``: compute area-weighted vertex normals when
    ``normals`` is None.  ``flip``: the mesh is leftHanded.  ``texcoords``:
    (V, 2) per vertex, copied as they are.  ``weld``: (points, vertex -> point)
    of a mesh split only for its texcoords: smooth normals are those of the
    welded mesh (a split must not facet it).
    """
    m3 = M[:3, :3]
    det = float(np.linalg.det(m3))
    if np.array_equal(M, _IDENTITY):
        P = positions  # common for a single exported mesh; saves a pass over V points
    else:
        P = positions @ m3.T + M[:3, 3]
    if flip != (det < 0.0):
        tri = tri[:, [0, 2, 1]]
    N = None
    if normals is not None:
        try:
            inv_t = np.linalg.inv(m3)  # rows: n @ inv(M3) == (M3^-T n)^T
        except np.linalg.LinAlgError:
            raise ctx.error("singular transform (zero scale)", prim, "xformOpOrder") from None
        N = normals @ inv_t
        ln = np.linalg.norm(N, axis=1)
        bad = ~(ln > 1e-30)
        N = N / np.where(bad, 1.0, ln)[:, None]
        if bad.any():
            # split corners belong to one face each, so the area-weighted normal there is the face normal
            N[bad] = vertex_normals(P, tri)[bad]
    elif smooth and weld is not None:
        wp, vmap = weld
        wP = wp @ m3.T + M[:3, 3]
        N = vertex_normals(wP, vmap[tri])[vmap]
    elif smooth:
        N = vertex_normals(P, tri)
    tc = None
    if texcoords is not None and material.textured:
        tc = texcoords
    return TriangleMesh(prim_path=path or str(prim.GetPath()), positions=P, indices=tri, normals=N,
                        material=material, texcoords=tc)


# ---------------------------------------------------------------------------------------------
# Mesh
# ---------------------------------------------------------------------------------------------

def _array(value, dtype) -> np.ndarray:
    if value is None:
        return np.zeros(0, dtype)
    return np.asarray(value).astype(dtype, copy=False)


class MeshData:
    """Object-space triangulation of one UsdGeom.Mesh (cached per prototype for instancing)."""

    __slots__ = ("positions", "tri", "face", "normals", "smooth", "flip", "corner_face", "texcoords", "weld")

    def __init__(self, positions, tri, face, normals, smooth, flip, corner_face, texcoords=None, weld=None):
        self.positions, self.tri, self.face = positions, tri, face
        self.normals, self.smooth, self.flip, self.corner_face = normals, smooth, flip, corner_face
        #: texcoords: (V, 2) per model vertex or None; weld: (points, vertex -> point)
        #: when the mesh was split only for its texcoords and smooth normals come from the welded mesh
        self.texcoords, self.weld = texcoords, weld


_VEC3_ARRAYS = (Vt.Vec3fArray, Vt.Vec3dArray, Vt.Vec3hArray)
_INT_ARRAYS = (Vt.IntArray,)


def _typed(ctx: ReadContext, prim: Usd.Prim, name: str, value, allowed, expected: str, consequence: str) -> bool:
    """False (with a note) when an authored value has a type the schema does not allow.

    USD composes an opinion whatever type it declares (``int[] points``, a scalar ``point3f
    points``) and hands the value back as authored; Hydra reads such a value as absent.  Roles do
    not matter (point3f[], normal3f[], color3f[] and float3[] are all arrays of GfVec3f).
    """
    if value is None or isinstance(value, allowed):
        return True
    ctx.ignore(prim, name, f"authored as {type(value).__name__}, expected {expected}: {consequence}")
    return False


def read_mesh_data(ctx: ReadContext, prim: Usd.Prim, st: Optional[str] = None) -> Optional[MeshData]:
    """Read and triangulate a UsdGeom.Mesh in its own space (validated, see module docstring).

    ``st``: the name of a texture-coordinate primvar to read (``primvars:<st>``), split like normals.

    None when the mesh's points or topology hold a value type the schema does not allow (noted;
    the mesh is not drawn, as in Hydra).
    """
    mesh = UsdGeom.Mesh(prim)
    raw = {}
    for attr, allowed, expected in ((mesh.GetPointsAttr(), _VEC3_ARRAYS, "point3f[]"),
                                    (mesh.GetFaceVertexCountsAttr(), _INT_ARRAYS, "int[]"),
                                    (mesh.GetFaceVertexIndicesAttr(), _INT_ARRAYS, "int[]")):
        v = attr.Get(ctx.time)
        if not _typed(ctx, prim, attr.GetName(), v, allowed, expected, "the mesh is not drawn"):
            return None
        ctx.check_finite(v, prim, attr.GetName())
        raw[attr.GetName()] = v
    # ctx.get checks NaN / Inf; arrays stay in USD's own dtype (float32, int32) until they must widen
    points32 = np.asarray(raw["points"] or np.zeros((0, 3), np.float32)).reshape(-1, 3)
    counts = np.asarray(raw["faceVertexCounts"] or np.zeros(0, np.int32))
    fvi = np.asarray(raw["faceVertexIndices"] or np.zeros(0, np.int32))
    points = points32
    if points.shape[0] == 0:
        if counts.size:  # topology without points (unauthored or empty): nothing to place, as Hydra draws it
            ctx.ignore(prim, "Mesh", "faces but no points authored; nothing to draw")
        return None
    if counts.size and counts.min() < 0:
        raise ctx.error("negative face vertex count", prim, "faceVertexCounts")
    if int(counts.sum()) != fvi.size:
        raise ctx.error(f"faceVertexCounts sum to {int(counts.sum())} but there are {fvi.size} faceVertexIndices",
                        prim, "faceVertexCounts")
    if fvi.size and (fvi.min() < 0 or fvi.max() >= points.shape[0]):
        raise ctx.error(f"faceVertexIndices out of range [0, {points.shape[0]})", prim, "faceVertexIndices")

    keep = counts >= 3
    if not keep.all():
        ctx.ignore(prim, "faces with < 3 vertices", f"{int((~keep).sum())} degenerate faces dropped", warn=False)
    holes = _array(ctx.get(prim, mesh.GetHoleIndicesAttr()), np.int64)
    if holes.size:
        holes = holes[(holes >= 0) & (holes < counts.size)]
        keep = keep.copy()
        keep[holes] = False
    flip = ctx.get(prim, mesh.GetOrientationAttr()) == UsdGeom.Tokens.leftHanded

    # authored normals: primvars:normals wins over normals (UsdGeom.PointBased docs)
    nvals = None
    interp = None
    nattr = "normals"
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
    if pv and pv.HasAuthoredValue() and _typed(ctx, prim, "primvars:normals", pv.Get(ctx.time), _VEC3_ARRAYS,
                                               "normal3f[]", "ignored, normals computed"):
        nvals = pv.ComputeFlattened(ctx.time)
        interp = pv.GetInterpolation()
        nattr = "primvars:normals"
    elif mesh.GetNormalsAttr().HasAuthoredValue() and _typed(ctx, prim, "normals",
                                                             mesh.GetNormalsAttr().Get(ctx.time), _VEC3_ARRAYS,
                                                             "normal3f[]", "ignored, normals computed"):
        nvals = mesh.GetNormalsAttr().Get(ctx.time)
        interp = mesh.GetNormalsInterpolation()
    if nvals is not None:
        normals = _array(nvals, np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(normals)):
            raise ctx.error("normals contain NaN or Inf", prim, nattr)
        if normals.shape[0] == 0:
            normals = None
    else:
        normals = None

    texcoords, tinterp = (None, None) if st is None else _read_texcoords(ctx, prim, st)
    corner_face = None
    split = ((normals is not None and interp in (UsdGeom.Tokens.uniform, UsdGeom.Tokens.faceVarying))
             or tinterp in (UsdGeom.Tokens.uniform, UsdGeom.Tokens.faceVarying))
    tri, face = triangulate(counts, fvi, points, keep, point_indices=not split)
    points = points32.astype(np.float64)
    if split:
        corner_face = np.repeat(np.arange(counts.size), counts)
    weld = None
    if normals is not None:
        normals = _per_vertex(ctx, prim, nattr, normals, interp, points.shape[0], counts.size, fvi, corner_face,
                              "normals")
        smooth = False
    else:
        scheme = ctx.get(prim, mesh.GetSubdivisionSchemeAttr())
        smooth = scheme in (UsdGeom.Tokens.catmullClark, UsdGeom.Tokens.loop)
        if smooth and split:  # smooth normals of the welded mesh, gathered to the split corners
            weld = (points, np.asarray(fvi, np.int64))
    if texcoords is not None:
        texcoords = _per_vertex(ctx, prim, f"primvars:{st}", texcoords, tinterp, points.shape[0], counts.size, fvi,
                                corner_face, "texture coordinates")
    pos = points[fvi] if split else points
    return MeshData(pos, tri, face, normals, smooth, flip, corner_face, texcoords, weld)


def _per_vertex(ctx, prim, attr, values, interp, n_points, n_faces, fvi, corner_face, what) -> np.ndarray:
    """A primvar (normals, texcoords) as one row per model vertex: per point, or per corner when split."""
    split = corner_face is not None
    if interp == UsdGeom.Tokens.constant:
        _need(ctx, prim, attr, values, 1, interp, what)
        return np.repeat(values[:1], fvi.size if split else n_points, axis=0)
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        _need(ctx, prim, attr, values, n_points, interp, what)
        return values[fvi] if split else values
    if interp == UsdGeom.Tokens.uniform:
        _need(ctx, prim, attr, values, n_faces, interp, what)
        return values[corner_face]
    if interp == UsdGeom.Tokens.faceVarying:
        _need(ctx, prim, attr, values, fvi.size, interp, what)
        return values
    raise ctx.error(f"unknown {what} interpolation {interp!r}", prim, attr)


_VEC2_ARRAYS = (Vt.Vec2fArray, Vt.Vec2dArray, Vt.Vec2hArray)


def _read_texcoords(ctx: ReadContext, prim: Usd.Prim, name: str):
    """(values (n, 2) float64, interpolation) of ``primvars:<name>`` (indexed primvars flattened), or (None, None)."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not pv or not pv.HasAuthoredValue():
        return None, None
    if not _typed(ctx, prim, f"primvars:{name}", pv.Get(ctx.time), _VEC2_ARRAYS, "texCoord2f[]",
                  "ignored, the texture's fallback is used"):
        return None, None
    vals = pv.ComputeFlattened(ctx.time)
    tc = _array(vals, np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(tc)):
        raise ctx.error("texture coordinates contain NaN or Inf", prim, f"primvars:{name}")
    if tc.shape[0] == 0:
        return None, None
    return tc, pv.GetInterpolation()


def _need(ctx, prim, attr, normals, n, interp, what: str = "normals") -> None:
    if normals.shape[0] != n:
        raise ctx.error(f"{interp} {what} need {n} values, got {normals.shape[0]}", prim, attr)


def mesh_data_cached(ctx: ReadContext, prim: Usd.Prim, st: Optional[str] = None) -> Optional[MeshData]:
    key = ("mesh", _proto_path(prim)) if st is None else ("mesh", _proto_path(prim), st)
    if key not in ctx.cache:
        ctx.cache[key] = read_mesh_data(ctx, prim, st)
    return ctx.cache[key]


def _texture_primvar(materials: list[Material]) -> Optional[str]:
    names = {t.primvar for m in materials for t in (m.kd_texture, m.ka_texture) if t is not None}
    return sorted(names)[0] if names else None


def untextured(ctx: ReadContext, prim: Usd.Prim, material: Material, why: str) -> Material:
    """``material`` without its textures (their constant fallbacks stay), with a note."""
    if not material.textured:
        return material
    from dataclasses import replace
    ctx.ignore(prim, "texture", f"{why}; the material's constant fallback is used")
    return replace(material, kd_texture=None, ka_texture=None)


def _proto_path(prim: Usd.Prim) -> str:
    return str(prim.GetPrimInPrototype().GetPath() if prim.IsInstanceProxy() else prim.GetPath())


def read_mesh(ctx: ReadContext, prim: Usd.Prim, M: np.ndarray, material: Material,
              subset_materials: Optional[list[tuple[str, np.ndarray, Material]]] = None) -> list[TriangleMesh]:
    """UsdGeom.Mesh -> TriangleMesh (one per bound GeomSubset, plus the rest).

    A textured material reads the primvar its texture names (one texture-coordinate set per mesh);
    without it the mesh keeps the material's constant fallback (noted).
    """
    mats = [material] + [m for _p, _f, m in (subset_materials or [])]
    st = _texture_primvar(mats)
    d = mesh_data_cached(ctx, prim, st)
    if d is None:
        return []
    if st is not None:
        def fix(m: Material) -> Material:
            if not m.textured:
                return m
            if d.texcoords is None:
                return untextured(ctx, prim, m, f"no texture coordinates primvars:{st}")
            names = {t.primvar for t in (m.kd_texture, m.ka_texture) if t is not None}
            if names != {st}:
                return untextured(ctx, prim, m, f"textures read primvars {sorted(names)}; only one set per mesh "
                                  f"({st}) is modelled")
            return m
        material = fix(material)
        if subset_materials:
            subset_materials = [(p, f, fix(m)) for p, f, m in subset_materials]
    if d.tri.shape[0] == 0:
        ctx.ignore(prim, "Mesh", "no faces with 3 or more vertices; nothing to draw", warn=False)
        return []
    kw = dict(texcoords=d.texcoords, weld=d.weld)
    if not subset_materials:
        return [emit_mesh(ctx, prim, M, d.positions, d.tri, d.normals, material, flip=d.flip, smooth=d.smooth, **kw)]
    out = []
    used = np.zeros(d.tri.shape[0], bool)
    nfaces = int(d.face.max()) + 1 if d.face.size else 0
    for path, faces, mat in subset_materials:
        fmask = np.zeros(max(nfaces, 1), bool)
        faces = faces[(faces >= 0) & (faces < nfaces)]
        fmask[faces] = True
        sel = fmask[d.face] & ~used if nfaces else np.zeros(0, bool)
        used |= sel
        if sel.any():
            out.append(emit_mesh(ctx, prim, M, d.positions, d.tri[sel], d.normals, mat, flip=d.flip,
                                 smooth=d.smooth, path=path, **kw))
    if (~used).any():
        out.append(emit_mesh(ctx, prim, M, d.positions, d.tri[~used], d.normals, material, flip=d.flip,
                             smooth=d.smooth, **kw))
    return out


# ---------------------------------------------------------------------------------------------
# analytic prims
# ---------------------------------------------------------------------------------------------

def _positive(ctx: ReadContext, prim: Usd.Prim, attr, name: str, *, allow_zero: bool = True) -> float:
    v = float(ctx.get(prim, attr))
    if v < 0.0 or (not allow_zero and v == 0.0):
        raise ctx.error(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v:g}", prim, attr.GetName())
    return v


def _axis_matrix(axis: str) -> np.ndarray:
    """Rotation taking the canonical +Z-axis primitive to the USD ``axis`` (a cyclic permutation)."""
    if axis == "X":
        return np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], np.float64)  # (x,y,z) -> (z,x,y)
    if axis == "Y":
        return np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], np.float64)  # (x,y,z) -> (y,z,x)
    return np.eye(3)


def lathe(profile: np.ndarray, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface of revolution about +Z of a profile of rows (r, z, nr, nz), outward normals, CCW outside."""
    K = profile.shape[0]
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    c, s = np.cos(phi), np.sin(phi)
    r, z, nr, nz = (profile[:, i][:, None] for i in range(4))
    P = np.stack([r * c, r * s, np.broadcast_to(z, (K, segments + 1))], axis=-1).reshape(-1, 3)
    N = np.stack([nr * c, nr * s, np.broadcast_to(nz, (K, segments + 1))], axis=-1).reshape(-1, 3)
    k, j = np.meshgrid(np.arange(K - 1), np.arange(segments), indexing="ij")
    a = (k * (segments + 1) + j).ravel()
    b, cc, d = a + 1, a + segments + 2, a + segments + 1
    tri = np.concatenate([np.stack([a, b, cc], 1), np.stack([a, cc, d], 1)])
    return P, tri.astype(np.int64), N


def disk_cap(radius: float, z: float, up: bool, segments: int = SEGMENTS):
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)[:-1]
    P = np.concatenate([[[0.0, 0.0, z]], np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full(segments, z)], 1)])
    j = np.arange(segments)
    a, b = 1 + j, 1 + (j + 1) % segments
    tri = np.stack([np.zeros(segments, np.int64), a, b], 1) if up else np.stack([np.zeros(segments, np.int64), b, a], 1)
    N = np.tile([0.0, 0.0, 1.0 if up else -1.0], (segments + 1, 1))
    return P, tri.astype(np.int64), N


def _merge(parts):
    Ps, Ts, Ns, off = [], [], [], 0
    for P, T, N in parts:
        Ps.append(P); Ts.append(T + off); Ns.append(N); off += P.shape[0]
    return np.concatenate(Ps), np.concatenate(Ts), np.concatenate(Ns)


def sphere_mesh(radius: float, rings: int = RINGS, segments: int = SEGMENTS):
    th = np.linspace(-math.pi / 2, math.pi / 2, rings + 1)
    prof = np.stack([radius * np.cos(th), radius * np.sin(th), np.cos(th), np.sin(th)], 1)
    return lathe(prof, segments)


def frustum_mesh(r_bottom: float, r_top: float, height: float, segments: int = SEGMENTS):
    """Cylinder/cone/frustum along +Z from -h/2 (r_bottom) to +h/2 (r_top), smooth side, flat caps."""
    h2 = height / 2.0
    n = np.array([height, r_bottom - r_top])
    n = n / (np.linalg.norm(n) or 1.0)
    prof = np.array([[r_bottom, -h2, n[0], n[1]], [r_top, h2, n[0], n[1]]])
    parts = [lathe(prof, segments)]
    if r_bottom > 0:
        parts.append(disk_cap(r_bottom, -h2, False, segments))
    if r_top > 0:
        parts.append(disk_cap(r_top, h2, True, segments))
    return _merge(parts)


def capsule_mesh(r_bottom: float, r_top: float, height: float, rings: int = RINGS // 2, segments: int = SEGMENTS):
    """Capsule along +Z: a spine of ``height`` between two hemispheres."""
    h2 = height / 2.0
    tb = np.linspace(-math.pi / 2, 0.0, rings + 1)
    tt = np.linspace(0.0, math.pi / 2, rings + 1)
    bot = np.stack([r_bottom * np.cos(tb), -h2 + r_bottom * np.sin(tb), np.cos(tb), np.sin(tb)], 1)
    top = np.stack([r_top * np.cos(tt), h2 + r_top * np.sin(tt), np.cos(tt), np.sin(tt)], 1)
    return lathe(np.concatenate([bot, top]), segments)


_CUBE_P = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
# quads (outward CCW) over the vertex numbering i = 4*(x>0) + 2*(y>0) + (z>0)
_CUBE_Q = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
_CUBE_T = np.concatenate([_CUBE_Q[:, [0, 1, 2]], _CUBE_Q[:, [0, 2, 3]]])


def read_gprim(ctx: ReadContext, prim: Usd.Prim, M: np.ndarray, material: Material, type_name: str):
    """Sphere, Cube, Plane, Cylinder(_1), Cone, Capsule(_1) -> model shapes (see the module table).

    Textures are modelled on meshes only: these prims keep the material's constant fallback (noted).
    """
    material = untextured(ctx, prim, material, f"textures are modelled on Mesh prims only, not on {type_name}")
    if type_name == "Sphere":
        g = UsdGeom.Sphere(prim)
        r = _positive(ctx, prim, g.GetRadiusAttr(), "radius")
        s = is_similarity(M[:3, :3])
        if s is not None:
            c = M[:3, 3]
            return [Sphere(str(prim.GetPath()), (float(c[0]), float(c[1]), float(c[2])), r * s, material)]
        P, T, N = sphere_mesh(r)
        return [emit_mesh(ctx, prim, M, P, T, N, material)]
    if type_name == "Cube":
        size = _positive(ctx, prim, UsdGeom.Cube(prim).GetSizeAttr(), "size")
        return [emit_mesh(ctx, prim, M, _CUBE_P * (size / 2.0), _CUBE_T, None, material)]
    if type_name == "Plane":
        g = UsdGeom.Plane(prim)
        w = _positive(ctx, prim, g.GetWidthAttr(), "width")
        l = _positive(ctx, prim, g.GetLengthAttr(), "length")
        axis = ctx.get(prim, g.GetAxisAttr())
        ex, ey, ez = np.eye(3)
        # UsdGeom.Plane: width along x (z for axis X), length along y (z for axis Y); normal = +axis.
        if axis == "X":
            u, v = ey * (l / 2), ez * (w / 2)
        elif axis == "Y":
            u, v = ez * (l / 2), ex * (w / 2)
        else:
            u, v = ex * (w / 2), ey * (l / 2)
        m3 = M[:3, :3]
        U, V = m3 @ u, m3 @ v
        if np.linalg.det(m3) < 0:  # a mirror flips u x v; swap to keep the front face
            U, V = V, U
        c = M[:3, 3]
        return [Rectangle(str(prim.GetPath()), tuple(map(float, c)), tuple(map(float, U)), tuple(map(float, V)),
                          material)]
    if type_name in ("Cylinder", "Cone", "Cylinder_1"):
        g = {"Cylinder": UsdGeom.Cylinder, "Cone": UsdGeom.Cone, "Cylinder_1": UsdGeom.Cylinder_1}[type_name](prim)
        h = _positive(ctx, prim, g.GetHeightAttr(), "height")
        if type_name == "Cylinder_1":
            rb = _positive(ctx, prim, g.GetRadiusBottomAttr(), "radiusBottom")
            rt = _positive(ctx, prim, g.GetRadiusTopAttr(), "radiusTop")
        else:
            rb = _positive(ctx, prim, g.GetRadiusAttr(), "radius")
            rt = rb if type_name == "Cylinder" else 0.0
        P, T, N = frustum_mesh(rb, rt, h)
        R = _axis_matrix(ctx.get(prim, g.GetAxisAttr()))
        return [emit_mesh(ctx, prim, M, P @ R.T, T, N @ R.T, material)]
    if type_name in ("Capsule", "Capsule_1"):
        g = UsdGeom.Capsule(prim) if type_name == "Capsule" else UsdGeom.Capsule_1(prim)
        h = _positive(ctx, prim, g.GetHeightAttr(), "height")
        if type_name == "Capsule_1":
            rb = _positive(ctx, prim, g.GetRadiusBottomAttr(), "radiusBottom")
            rt = _positive(ctx, prim, g.GetRadiusTopAttr(), "radiusTop")
        else:
            rb = rt = _positive(ctx, prim, g.GetRadiusAttr(), "radius")
        P, T, N = capsule_mesh(rb, rt, h)
        R = _axis_matrix(ctx.get(prim, g.GetAxisAttr()))
        return [emit_mesh(ctx, prim, M, P @ R.T, T, N @ R.T, material)]
    raise AssertionError(type_name)  # pragma: no cover
