"""Ray tests of the reference caster's triangle meshes, float64: the hits of camera rays and of the
shadow rays of docs/model.md §2 and §7 (the caster is :mod:`.caster`).

Moller-Trumbore per (ray, triangle) pair, barycentrics inclusive of the edges, t in (t_min, t_max];
the pairs come from the bounding-volume hierarchy (:mod:`.mesh_bvh`, only pairs whose padded boxes
the segment misses are skipped) or, for a mesh of at most :data:`SMALL_MESH_FACES` faces, every face
in turn.  The closest hit per ray, the lowest face index among equal t; geometric normal
normalize((p1 - p0) x (p2 - p0)); shading normal the barycentric interpolation of the vertex normals,
normalised (the geometric normal where there are none or it vanishes); texture coordinates the
barycentric interpolation of ``texcoords``.
"""
from __future__ import annotations

import numpy as np

from ..util.errors import SceneError
from ..model import TriangleMesh
from .mesh_bvh import mesh_bvh, pair_blocks
from .ray_shapes import _normalize


def _moller_trumbore(o, d, v0, e1, e2, t_min, t_max):
    """(t, u, v) of rays o + t d against triangles v0 + u e1 + v e2, pair by pair ((P, 3) / (P,)
    arrays); t = inf where the pair misses (u, v >= 0, u + v <= 1 inclusive, t in (t_min, t_max])."""
    pvec = np.cross(d, e2)
    det = np.einsum("pi,pi->p", pvec, e1)
    good = det != 0
    inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
    tvec = o - v0
    uu = np.einsum("pi,pi->p", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    vv = np.einsum("pi,pi->p", d, qvec) * inv
    tt = np.einsum("pi,pi->p", qvec, e2) * inv
    ok = good & (uu >= 0) & (vv >= 0) & (uu + vv <= 1) & (tt > t_min) & (tt <= t_max)
    return np.where(ok, tt, np.inf), uu, vv


#: Meshes of at most this many faces (a Cube's 12 triangles) are tested face by face against every ray
#: (no BVH): a shadow ray per quadrature node against a box costs half as much so.
SMALL_MESH_FACES = 12


def _mesh(s: TriangleMesh, o, d, t_min, t_max):
    pos, idx = s.positions, s.indices
    k = o.shape[0]
    f = idx.shape[0]
    best_t = np.full(k, np.inf)
    best_f = np.full(k, -1, np.int64)
    best_u = np.zeros(k)
    best_v = np.zeros(k)
    if f == 0 or k == 0:
        uv0 = None if s.texcoords is None else np.full((k, 2), np.nan)
        return best_t, np.full((k, 3), np.nan), np.full((k, 3), np.nan), np.full((k, 3), np.nan), uv0
    if idx.min() < 0 or idx.max() >= pos.shape[0]:
        raise SceneError(f"mesh face indices reach outside its {pos.shape[0]} points", prim=s.prim_path)
    v0, v1, v2 = pos[idx[:, 0]], pos[idx[:, 1]], pos[idx[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    tmin, tmax = np.broadcast_to(t_min, (k,)), np.broadcast_to(t_max, (k,))
    # only the pairs whose boxes the segments meet (mesh_bvh): the same answer as every pair; in blocks
    # of bounded size, a ray's pairs all in one block
    if f <= SMALL_MESH_FACES:
        # every ray against each face in turn: the same pairs' arithmetic as below, without the BVH's
        # bookkeeping (most of a two-triangle floor's cost); a later face wins only when strictly closer,
        # so equal t keeps the lowest face index, as below
        for fi in range(f):
            tt, uu, vv = _moller_trumbore(o, d, *(np.broadcast_to(x[fi], (k, 3)) for x in (v0, e1, e2)), tmin, tmax)
            closer = tt < best_t
            best_t = np.where(closer, tt, best_t)
            best_f = np.where(closer, fi, best_f)
            best_u = np.where(closer, uu, best_u)
            best_v = np.where(closer, vv, best_v)
    for rr, ff in ([] if f <= SMALL_MESH_FACES else pair_blocks(mesh_bvh(s), o, d, tmin, tmax)):
        tt, uu, vv = _moller_trumbore(o[rr], d[rr], v0[ff], e1[ff], e2[ff], tmin[rr], tmax[rr])
        hit = np.isfinite(tt)
        rr, ff, tt, uu, vv = rr[hit], ff[hit], tt[hit], uu[hit], vv[hit]
        # the closest hit per ray, the lowest face index among equal t (as an argmin over all faces)
        first = np.lexsort((ff, tt, rr))
        rr, ff, tt, uu, vv = rr[first], ff[first], tt[first], uu[first], vv[first]
        lead = np.ones(rr.shape[0], bool)
        lead[1:] = rr[1:] != rr[:-1]
        j = rr[lead]
        best_t[j], best_f[j], best_u[j], best_v[j] = tt[lead], ff[lead], uu[lead], vv[lead]
    hit = best_f >= 0
    fi = np.where(hit, best_f, 0)
    p = o + np.where(hit, best_t, 0.0)[:, None] * d
    ng = _normalize(np.cross(e1[fi], e2[fi]))
    if s.normals is not None:
        nv = s.normals
        w0 = 1.0 - best_u - best_v
        ns = (w0[:, None] * nv[idx[fi, 0]] + best_u[:, None] * nv[idx[fi, 1]] + best_v[:, None] * nv[idx[fi, 2]])
        ln = np.linalg.norm(ns, axis=-1, keepdims=True)
        ns = np.where(ln > 0, ns / np.where(ln > 0, ln, 1.0), ng)
    else:
        ns = ng
    uv = None
    if s.texcoords is not None:
        tc = s.texcoords
        w0 = 1.0 - best_u - best_v
        uv = w0[:, None] * tc[idx[fi, 0]] + best_u[:, None] * tc[idx[fi, 1]] + best_v[:, None] * tc[idx[fi, 2]]
        uv[~hit] = np.nan
    return best_t, p, ng, ns, uv
