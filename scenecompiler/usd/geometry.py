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
from dataclasses import replace
from typing import Optional

import numpy as np
from pxr import Usd, UsdGeom, Vt

from ..model import Material, TriangleMesh
from .context import ReadContext
from .topology import triangulate, vertex_normals

GEOMETRY_TYPES = ("Mesh", "Sphere", "Cube", "Plane", "Cylinder", "Cylinder_1", "Cone", "Capsule", "Capsule_1")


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
