"""Emissive surfaces as light sources in the physical reference (float64, numpy only).

docs/model.md §4.2 "Emissive surfaces": in physical mode a shape whose material has an emission e
(PhongSurface / UsdPreviewSurface ``emissiveColor``) is an area light of constant radiance e on its
front (the side its geometric normal points to), on both sides in a two-sided scene (docs/model.md
§6); a sphere emits from its outside.  :mod:`.area` integrates such a shape as one more extended
source, with the rules of this module:

- :func:`emitting_shapes` -- the emissive shapes that light other surfaces: every emissive shape of a
  scene with more than one shape, and a lone emissive mesh that is not planar (it can light itself).
- :func:`source_fields` -- the :class:`.area_sources.Source` of one shape: a Sphere is the ``sphere`` source
  (its visible cap: the closed form pi sin^2(alpha) cos(beta) with horizon clipping, :func:`.irradiance.cone`),
  a Disk the ``disk`` source (frame -Z = the disk's normal), a Rectangle or a TriangleMesh a ``mesh``
  source: its triangles (T, 3, 3).
- :func:`mesh_nodes` -- the quadrature of a ``mesh`` source: per triangle, the Duffy square
  y = (1 - u) a + u ((1 - v) b + v c), dA = 2 A u du dv, with m x m Gauss-Legendre nodes,
  m = max(order // 8, ceil(order / sqrt(T))), so that order n and 2n differ (the error estimate of
  :mod:`.area`); dw = cos_l dA / d^2 where the node's side emits toward the point.
- :func:`mesh_closed_form` -- E/L of the unoccluded mesh: the sum over its triangles of Lambert's
  polygon formula with the triangle clipped at the receiver's horizon (:func:`.irradiance.polygon`),
  each triangle counted where the receiver is on its emitting side and off its plane (a point of the
  emitter's own surface gets nothing from the triangles it lies in).  Exact for the diffuse lobe; the
  mesh's own triangles that hide each other are the visibility term's (V - 1) part.
- :func:`hits` -- what a ray from a point receives from one shape source alone (the Phong lobe's nodes,
  :func:`.specular_lobe._lobe_specular`): e on the emitting side of the first hit of that shape beyond the
  rounding of the ray's origin, else 0.

The emitting shape stays a shape of the scene: its own surface is traced by the scene's caster (as an
occluder and where the camera sees it, with the emission term of :mod:`.shading`), not as a proxy.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..model import Disk, Rectangle, Scene, Shape, Sphere, TriangleMesh
from . import convex, emitter_side, irradiance, quadrature
from .caster import intersect

__all__ = ["emitting_shapes", "source_fields", "mesh_nodes", "mesh_closed_form", "hits"]

#: Relative size below which a triangle of an emitting mesh has no area (dropped from its source).
_DEGENERATE = 1e-12
#: Relative height (to the largest coordinate, at least 1) within which a point lies in a triangle's plane.
_ON_PLANE = 1e-9


def _planar(mesh: TriangleMesh) -> bool:
    p = mesh.positions[np.unique(mesh.indices)] if mesh.indices.size else mesh.positions
    if p.shape[0] < 4:
        return True
    q = p - p.mean(axis=0)
    s = np.linalg.svd(q, compute_uv=False)
    return bool(s[-1] <= 1e-9 * max(s[0], 1e-300))


def emitting_shapes(scene: Scene) -> list[Shape]:
    """The emissive shapes of ``scene`` that light a surface (module docstring), in scene order.  A mesh
    whose every triangle is degenerate (collinear points) has no area and lights nothing."""
    many = len(scene.shapes) > 1
    return [s for s in scene.shapes if s.material.has_emission
            and (many or (isinstance(s, TriangleMesh) and not _planar(s)))
            and not (isinstance(s, TriangleMesh) and _triangles(s)[0].shape[0] == 0)]


def _triangles(shape: Shape) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """(triangles (T, 3, 3), their vertex shading normals (T, 3, 3) or None for flat normals)."""
    if isinstance(shape, Rectangle):
        c, u, v = (np.asarray(x, np.float64) for x in (shape.center, shape.u, shape.v))
        # both triangles wound as u x v, the rectangle's normal
        return np.array([[c - u - v, c + u - v, c + u + v], [c - u - v, c + u + v, c - u + v]]), None
    tri = shape.positions[shape.indices]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=-1)
    scale = max(float(np.max(np.abs(tri))) if tri.size else 1.0, 1e-300)
    keep = area2 > _DEGENERATE * scale * scale
    nrm = None if shape.normals is None else shape.normals[shape.indices][keep]
    return tri[keep], nrm


def _frame_z(z: np.ndarray) -> np.ndarray:
    """A 3x3 rotation whose third column is the unit ``z``."""
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def source_fields(shape: Shape, two_sided: bool) -> dict:
    """Keyword arguments of the :class:`.area_sources.Source` of an emitting shape (module docstring)."""
    base = dict(prim_path=shape.prim_path, radiance=tuple(float(x) for x in shape.material.emission), shape=shape,
                two_sided=two_sided)
    frame = np.eye(4)
    if isinstance(shape, Sphere):
        frame[:3, 3] = shape.center
        return dict(base, kind="sphere", frame=frame, radius=float(shape.radius), two_sided=False)
    if isinstance(shape, Disk):
        n = np.asarray(shape.normal, np.float64)
        frame[:3, :3] = _frame_z(-n / np.linalg.norm(n))   # a disk source emits along its frame's -Z
        frame[:3, 3] = shape.center
        return dict(base, kind="disk", frame=frame, radius=float(shape.radius))
    tris, nrm = _triangles(shape)
    return dict(base, kind="mesh", triangles=tris, triangle_normals=nrm, convex=_convex_source(tris, nrm, two_sided))


def _convex_source(tris: np.ndarray, nrm: Optional[np.ndarray], two_sided: bool) -> bool:
    """Whether a mesh source may leave its own shadow rays out (:mod:`.convex`): a one-sided closed convex
    body whose emitting side is its faces' (no normals) or varies across its triangles (then the nodes
    decide, :func:`mesh_nodes`); a constant authored normal makes the closed form's side the normal's."""
    if two_sided or tris.shape[0] < 4:
        return False
    if nrm is not None and not np.isnan(emitter_side.flat_normals(nrm)).any():
        return False
    return convex.outward_normals(tris) is not None


def _geometry(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit geometric normals (T, 3), areas (T,)) of triangles (T, 3, 3)."""
    cr = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    a2 = np.linalg.norm(cr, axis=-1)
    return cr / np.maximum(a2, 1e-300)[:, None], 0.5 * a2


def per_triangle_order(order: int, triangles: int) -> int:
    """m of the m x m rule per triangle (module docstring)."""
    return max(order // 8, math.ceil(order / math.sqrt(max(triangles, 1))), 1)


def mesh_nodes(s, P: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w (K, M, 3) unit directions from P, dist (K, M), weight (K, M) in solid angle) of a ``mesh``
    source ``s`` (an :class:`.area_sources.Source`) at points P (K, 3)."""
    w, dist, geo, emits, _ = _mesh_node_parts(s, P, order)
    return w, dist, np.where(emits, geo, 0.0)


def _mesh_node_parts(s, P: np.ndarray, order: int):
    """(w, dist, geo = |cos_l| dA / d^2 (K, M), emits (K, M) bool, the triangle of each node (M,)) of the
    rule of :func:`mesh_nodes`."""
    tris = s.triangles
    nrm, area = _geometry(tris)
    m = per_triangle_order(order, tris.shape[0])
    u, wu = quadrature.gauss_legendre(m)
    U, V = (x.ravel() for x in np.meshgrid(u, u, indexing="ij"))
    W = np.outer(wu, wu).ravel()
    a, b, c = tris[:, 0, None], tris[:, 1, None], tris[:, 2, None]
    Y = ((1.0 - U)[None, :, None] * a + U[None, :, None] * ((1.0 - V)[None, :, None] * b + V[None, :, None] * c))
    dA = 2.0 * area[:, None] * (U * W)[None, :]                      # (T, m^2)
    Y = Y.reshape(-1, 3)
    NY = np.repeat(nrm, m * m, axis=0)
    dA = dA.ravel()
    v = Y[None, :, :] - P[:, None, :]
    dist = np.sqrt(np.einsum("kmi,kmi->km", v, v))
    w = v / np.maximum(dist, 1e-300)[..., None]
    cos_l = -np.einsum("kmi,mi->km", w, NY)
    if s.two_sided:
        emits = cos_l != 0
    elif s.triangle_normals is None:
        emits = cos_l > 0
    else:   # the side the shading normal at the node faces (module docstring)
        tn = s.triangle_normals[:, :, None, :]
        NS = ((1.0 - U)[None, :, None] * tn[:, 0] + U[None, :, None] * ((1.0 - V)[None, :, None] * tn[:, 1]
                                                                      + V[None, :, None] * tn[:, 2]))
        emits = -np.einsum("kmi,mi->km", w, NS.reshape(-1, 3)) > 0
    if s.convex:
        # a closed convex body hides every node behind its face's plane from a point outside or on it;
        # its own shadow rays are left out (area.direct), so that is said here
        emits &= cos_l > 0
    geo = np.abs(cos_l) * dA[None, :] / np.maximum(dist * dist, 1e-300)
    return w, dist, geo, emits, np.repeat(np.arange(tris.shape[0]), m * m)


def mesh_closed_form(s, P: np.ndarray, N: np.ndarray, order: Optional[int] = None) -> Optional[np.ndarray]:
    """Unoccluded E/L (K,) of a ``mesh`` source at points P (K, 3) with unit normals N (module docstring).

    A one-sided triangle whose shading normal varies across it emits from a part bounded by a quadric,
    which no polygon formula covers.  With ``order`` that triangle takes the emitting part of the
    constant normal n0 it has at the point's foot (:func:`.emitter_side.foot_normals`) in closed form,
    plus the quadrature of order ``order`` of the difference between its true emitting part and that
    one (:func:`mesh_nodes`' rule): exact as the nodes converge, for any n0, and the nodes no longer
    carry the near field, where the two parts agree (a fan's triangle 4 mm from a point of its own
    mesh, 16 nodes 50 cm apart on it: E/L 0.013 for 0.57).  Without ``order``: None there."""
    tris = s.triangles
    nrm, _ = _geometry(tris)
    flat = None
    if s.triangle_normals is not None and not s.two_sided:
        flat = emitter_side.flat_normals(s.triangle_normals)
        if np.isnan(flat).any() and order is None:
            return None
    out = np.zeros(P.shape[0])
    varying = np.zeros(tris.shape[0], bool) if flat is None else np.isnan(flat).any(axis=1)
    if flat is not None:
        flat = np.where(varying[:, None], 0.0, flat)
    near = _near(P, tris, varying)
    n0 = {}
    scale = np.maximum(np.max(np.abs(P), axis=1), float(np.max(np.abs(tris))) if tris.size else 1.0)
    for t in np.nonzero(~varying | near.any(axis=0))[0]:   # a varying face no point is near: nodes only
        h = (P - tris[t, 0]) @ nrm[t]
        # a point in the triangle's own plane (a point of the emitter itself, up to the rounding of
        # its height) receives nothing from it: the polygon formula there is pi or 0 by that rounding
        off = np.abs(h) > _ON_PLANE * np.maximum(scale, 1.0)
        lit = off if s.two_sided else off & (h > 0)
        if varying[t]:
            # the near field only (within two of its circumradii, in front of its plane); elsewhere, and
            # behind its plane, the nodes alone carry the face (the closed convex path leaves those out)
            sel = off & (h > 0) & near[:, t]
            if sel.any():
                feet = emitter_side.foot_normals(P, tris[t], s.triangle_normals[t])
                n0[t] = (sel, feet)
                out[sel] += emitter_side.clipped_polygon(P[sel], N[sel], tris[t], feet[sel])
        elif flat is not None:
            # the emitting part: where the triangle's constant shading normal faces the point
            if off.any():
                out[off] += emitter_side.clipped_polygon(P[off], N[off], tris[t], flat[t])
        elif lit.any():
            out[lit] += irradiance.polygon(P[lit], N[lit], tris[t])
    if varying.any():
        out += _side_difference(s, P, N, order, varying, n0)
    return out


def _near(P: np.ndarray, tris: np.ndarray, varying: np.ndarray) -> np.ndarray:
    """(K, T) bool: P within two circumradii (about the centroid) of the triangles ``varying``."""
    out = np.zeros((P.shape[0], tris.shape[0]), bool)
    idx = np.nonzero(varying)[0]
    if idx.size:
        c = tris[idx].mean(axis=1)
        r = np.max(np.linalg.norm(tris[idx] - c[:, None], axis=-1), axis=1)
        d2 = np.einsum("kti,kti->kt", P[:, None] - c[None], P[:, None] - c[None])
        out[:, idx] = d2 < (2.0 * r[None]) ** 2
    return out


def _side_difference(s, P: np.ndarray, N: np.ndarray, order: int, varying: np.ndarray, n0: dict) -> np.ndarray:
    """(K,) the quadrature of order ``order`` over the triangles ``varying`` of their true emitting part
    minus what the closed form took of them: the part of the foot normal for the (point, triangle)
    pairs in ``n0`` (index -> (the points it serves (K,) bool, their foot normals (K, 3))), nothing for
    the others (:func:`mesh_closed_form`)."""
    w, _, geo, emits, tri = _mesh_node_parts(s, P, order)
    cols = varying[tri]
    w, geo, emits, tri = w[:, cols], geo[:, cols], emits[:, cols], tri[cols]
    taken = np.zeros(emits.shape, bool)
    if n0:
        nrm, _ = _geometry(s.triangles)
        for t, (sel, feet) in n0.items():
            c = np.nonzero(tri == t)[0]
            r = np.nonzero(sel)[0]
            wt = w[np.ix_(r, c)]
            taken[np.ix_(r, c)] = ((-np.einsum("kmi,ki->km", wt, feet[r]) > 0)
                                   & (-np.einsum("kmi,i->km", wt, nrm[t]) > 0))
    cos_p = np.maximum(np.einsum("kmi,ki->km", w, N), 0.0)
    return np.sum((emits.astype(float) - taken.astype(float)) * geo * cos_p, axis=1)


def hits(s, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), radiance (K, 3)) that rays (o, d) receive from the shape of source ``s`` alone: its
    radiance where the first hit at t > 1e-9 max(1, |o|_inf) is on an emitting side, else 0; t = inf for
    a miss."""
    # rays leave points of surfaces, the emitter's own among them: a hit within rounding of the origin is
    # the point's own surface (the render's rays are spawned off it), not light arriving there
    t_min = _ON_PLANE * np.maximum(np.max(np.abs(o), axis=1), 1.0)
    h = intersect([s.shape], o, d, t_min=t_min, t_max=np.full(o.shape[0], np.inf))
    front = np.einsum("ij,ij->i", d, h.shading_normal) < 0   # the shading normal's side (module docstring)
    if s.two_sided and not isinstance(s.shape, Sphere):
        front = np.ones_like(front)
    L = np.asarray(s.radiance, np.float64)
    return h.t, np.where((np.isfinite(h.t) & front)[:, None], L, 0.0)

