"""Model shapes -> Mitsuba shapes: spheres, disks and rectangles as dicts (:func:`shape_dict`),
triangle meshes as ``mi.Mesh`` objects filled from numpy (:func:`mesh_object`), and the flat-normal
rule that drops redundant vertex normals (:func:`without_redundant_normals`, docs/model.md §2: N)."""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Optional

import numpy as np

from ..model import Disk, Rectangle, Sphere, TriangleMesh
from .values import to_transform


def _frame(normal) -> np.ndarray:
    """3x3 rotation whose third column is ``normal`` (Frisvad/Duff et al. orthonormal basis)."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    sign = math.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    s = np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    t = np.array([b, sign + n[1] * n[1] * a, -n[1]])
    return np.stack([s, t, n], axis=1)


def disk_to_world(d: Disk) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _frame(d.normal) * d.radius
    m[:3, 3] = d.center
    return m


def rectangle_to_world(r: Rectangle) -> np.ndarray:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = r.u, r.v, r.normal
    m[:3, 3] = r.center
    return m


#: how far (unit vectors) a vertex normal may be from its triangle's own normal and still be dropped
FLAT_NORMAL_TOL = 1e-6


def without_redundant_normals(mesh: TriangleMesh) -> TriangleMesh:
    """``mesh`` with ``normals=None`` where its normals say nothing that flat shading does not.

    That holds when, at every corner of every triangle, the unit vertex normal is the triangle's own
    unit normal (its winding order's, which Mitsuba's flat shading uses) within
    :data:`FLAT_NORMAL_TOL`: a plane authored with a constant normal, a cube with faceVarying normals.
    Mitsuba then gives the geometric normal as the shading normal (docs/model.md §2: N), which differs
    by float32 rounding, and skips interpolating three normals per hit (about a tenth of a ``phong_local``
    render of a floor).  Any other mesh, or one with a degenerate triangle, is returned as it is."""
    N, tri = mesh.normals, mesh.indices
    if N is None or tri.shape[0] == 0:
        return mesh
    P = np.asarray(mesh.positions, np.float64)
    c = np.cross(P[tri[:, 1]] - P[tri[:, 0]], P[tri[:, 2]] - P[tri[:, 0]])
    cl = np.linalg.norm(c, axis=1)
    n = np.asarray(N, np.float64)
    nl = np.linalg.norm(n, axis=1)
    if not (np.all(cl > 0) and np.all(np.isfinite(cl)) and np.all(nl > 0) and np.all(np.isfinite(nl))):
        return mesh
    f = c / cl[:, None]
    u = n / nl[:, None]
    for k in range(3):
        if np.abs(u[tri[:, k]] - f).max() > FLAT_NORMAL_TOL:
            return mesh
    return replace(mesh, normals=None)


def mesh_object(mesh: TriangleMesh, bsdf: Any, emitter: Any = None, shape_id: Optional[str] = None):
    """An ``mi.Mesh`` filled straight from the model's numpy arrays (no file round trip)."""
    import mitsuba as mi
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    has_n = mesh.normals is not None
    has_uv = mesh.texcoords is not None
    m = mi.Mesh(shape_id or mesh.prim_path or "mesh", mesh.positions.shape[0], mesh.indices.shape[0], props,
                has_vertex_normals=has_n, has_vertex_texcoords=has_uv)
    params = mi.traverse(m)
    # The buffers' own types: mi.Float is a Python float in scalar variants, a JIT array elsewhere.
    ftype, itype = type(params["vertex_positions"]), type(params["faces"])
    params["vertex_positions"] = ftype(np.ascontiguousarray(mesh.positions, dtype=np.float32).ravel())
    params["faces"] = itype(np.ascontiguousarray(mesh.indices, dtype=np.uint32).ravel())
    if has_n:
        params["vertex_normals"] = ftype(np.ascontiguousarray(mesh.normals, dtype=np.float32).ravel())
    if has_uv:
        params["vertex_texcoords"] = ftype(np.ascontiguousarray(mesh.texcoords, dtype=np.float32).ravel())
    params.update()
    return m


def shape_dict(shape, bsdf_ref: dict, emitter: Optional[dict] = None) -> Any:
    """A Mitsuba shape dict for a sphere, disk or rectangle."""
    if isinstance(shape, TriangleMesh):
        raise TypeError("triangle meshes are built with mesh_object(), not as a dict")
    if isinstance(shape, Sphere):
        d = {"type": "sphere", "center": list(map(float, shape.center)), "radius": float(shape.radius)}
    elif isinstance(shape, Disk):
        d = {"type": "disk", "to_world": to_transform(disk_to_world(shape))}
    elif isinstance(shape, Rectangle):
        d = {"type": "rectangle", "to_world": to_transform(rectangle_to_world(shape))}
    else:  # pragma: no cover - the model has no other shapes
        raise TypeError(f"unknown shape {type(shape).__name__}")
    d["bsdf"] = bsdf_ref
    if emitter is not None:
        d["emitter"] = emitter
    return d
