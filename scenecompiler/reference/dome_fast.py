"""A constant DomeLight by closed forms where the occluders allow it (float64, numpy only).

docs/model.md §3, §6: the light a constant dome of radiance L sends to a point p (normal N, view wo,
Phong lobe of exponent n) through the model's BSDF is::

    L_o = L * [ kd/pi * D + ks * c_n * S ]
    D = pi - sum_j O_j,        O_j = integral over occluder j (above the horizon) of max(0, N.w) dw
    S = S_H - sum_j Q_j,       Q_j = the same integral of max(0, R.w)^n max(0, N.w)

where the sum runs over the occluders that reach above p's horizon, exact whenever their solid
angles from p do not overlap (a union is then a sum).  This module evaluates the points where that
holds and every such occluder has a closed form or a small rule, and leaves every other point to the
general quadrature of :func:`.area.direct`:

- a sphere (a Sphere shape, a SphereLight's proxy): its cone of directions, half-angle asin(r/d);
  O_j is :func:`.irradiance.cone` (every horizon case);
- a planar polygon group (a Rectangle, a RectLight's proxy, a planar TriangleMesh of at most
  :data:`MAX_TRIANGLES` triangles, whose faces do not overlap): O_j is Lambert's formula per triangle
  with horizon clipping (:func:`.irradiance.polygon`); a point in the group's own plane sees none of it;
- a convex polyhedron (a Cube, or any closed, consistently wound, convex TriangleMesh of at most
  :data:`MAX_TRIANGLES` triangles): every ray from outside that meets it enters through exactly one
  face turned toward the point, so O_j is Lambert's formula, horizon-clipped, over those faces alone
  (a point on its surface sees none of it);
- anything else (disks, curved or large meshes, cylinder lights) that reaches above the horizon sends
  the point to the general rule.  Whether an occluder reaches above the horizon is decided on its
  bounding sphere, so the shapes left out are exactly those below it.

Overlap test: every occluder's directions lie in a cap (the sphere's own cone; for a polygon group the
smallest cap about the mean of its vertex directions that holds them all, itself convex below 90
degrees); two occluders are taken apart only where their caps are disjoint.

S_H (the unoccluded hemisphere, Phong lobe; n = 0: pi, the lobe being 1 over the whole hemisphere):
in the frame of R with a = N.R = N.wo, b = sqrt(1 - a^2) and t = cos(theta) about R,
S_H = integral_0^1 t^n G(t) dt, G(t) = integral_0^2pi max(0, a t + b sqrt(1 - t^2) cos(phi)) dphi;
for t >= b the horizon clips nothing and G = 2 pi a t, so that part is 2 pi a (1 - b^(n+2)) / (n + 2);
for t < b, G = 2 (a t phi_0 + sqrt(b^2 - t^2)), phi_0 = acos(-a t / (b sqrt(1 - t^2))), integrated
with t = b sin(psi) (which removes the square root's endpoint singularity) by Gauss-Legendre of
:data:`HEMISPHERE_NODES` and twice as many nodes; their difference is part of the error estimate.

Q_j is quadrature, as in :mod:`.area`: on the occluder's own nodes (the cone rule of
:func:`.quadrature.cone`; per triangle, a collapsed Gauss square with dw = |cos_l| dA / d^2) and on
nodes that follow the lobe (:func:`.specular_lobe._lobe_specular`, shadow rays against these occluders only),
at orders n and 2n, the rule kept by :func:`.specular_lobe._choose_specular` (the occluder's solid angle in place
of the source's).  D carries no quadrature error; S carries |S_2n - S_n|.  Blinn points, textured
domes and the float32-origin diagnosis use the general rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..model import Disk, Rectangle, Scene, Sphere, TriangleMesh
from . import convex, irradiance, quadrature
from .source_nodes import _to_frame
from .specular_lobe import _choose_specular, _lobe, _lobe_specular, _source_is_narrower

#: The largest planar mesh treated as polygons (each triangle costs a Lambert sum per point).
MAX_TRIANGLES = 64
#: Gauss-Legendre nodes of S_H's clipped part (and twice as many for its estimate).
HEMISPHERE_NODES = 48
#: Relative tolerance of "in the polygon's plane" and "on the sphere" (float64 hit points).
_PLANE_TOL = 1e-9
_BLOCK_ELEMENTS = 1 << 16


@dataclass(frozen=True)
class _Occluder:
    kind: str                                  # "sphere", "polygons", "convex" or "other"
    center: np.ndarray                         # bounding sphere (sphere: the sphere itself)
    radius: float
    tris: Optional[np.ndarray] = None          # (T, 3, 3) polygons group or convex polyhedron
    plane_n: Optional[np.ndarray] = None       # unit normal of a polygons group or a disk
    face_n: Optional[np.ndarray] = None        # (T, 3) outward unit normals of a convex polyhedron


_POLYGONAL = ("polygons", "convex")


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _planar(tris: np.ndarray) -> Optional[np.ndarray]:
    """The unit normal of a set of triangles (T, 3, 3) that all lie in one plane, else None."""
    cr = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    k = int(np.argmax(np.linalg.norm(cr, axis=1)))
    ln = float(np.linalg.norm(cr[k]))
    if not ln > 0:
        return None
    n = cr[k] / ln
    ext = float(np.max(np.abs(tris - tris[k, 0]))) + 1.0
    if np.max(np.abs((tris - tris[k, 0]) @ n)) > _PLANE_TOL * ext:
        return None
    return n


def occluders(shapes: Sequence) -> list[_Occluder]:
    """Every shape as an occluder (module docstring), with its bounding sphere."""
    out = []
    for s in shapes:
        if isinstance(s, Sphere):
            out.append(_Occluder("sphere", np.asarray(s.center, np.float64), float(s.radius)))
            continue
        if isinstance(s, Rectangle):
            c, u, v = (np.asarray(x, np.float64) for x in (s.center, s.u, s.v))
            q = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
            tris = np.array([[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        elif isinstance(s, TriangleMesh):
            tris = np.asarray(s.positions, np.float64)[np.asarray(s.indices, np.int64)]
        elif isinstance(s, Disk):
            out.append(_Occluder("other", np.asarray(s.center, np.float64), float(s.radius),
                                 plane_n=np.asarray(s.normal, np.float64) / np.linalg.norm(s.normal)))
            continue
        else:  # a cylinder light's proxy (center, radius of its bounding sphere)
            out.append(_Occluder("other", np.asarray(s[0], np.float64), float(s[1])))
            continue
        lo, hi = tris.reshape(-1, 3).min(axis=0), tris.reshape(-1, 3).max(axis=0)
        c = 0.5 * (lo + hi)
        r = float(np.max(np.linalg.norm(tris.reshape(-1, 3) - c, axis=1)))
        n = _planar(tris) if len(tris) <= MAX_TRIANGLES else None
        if n is not None:
            out.append(_Occluder("polygons", c, r, tris=tris, plane_n=n))
            continue
        fn = convex.outward_normals(tris) if len(tris) <= MAX_TRIANGLES else None
        out.append(_Occluder("convex" if fn is not None else "other", c, r, tris=tris, face_n=fn))
    return out


def _caps(o: _Occluder, P: np.ndarray, N: np.ndarray):
    """(relevant (K,), analytic (K,), axis (K, 3), half-angle (K,)) of one occluder seen from P."""
    k = P.shape[0]
    scale = 1.0 + np.linalg.norm(P, axis=1) + o.radius
    dc = o.center - P
    dist = np.linalg.norm(dc, axis=1)
    above = _dot(dc, N) > -o.radius * (1.0 - _PLANE_TOL)      # the bounding sphere reaches the upper side
    in_plane = np.zeros(k, bool)
    if o.plane_n is not None:
        in_plane = np.abs(dc @ o.plane_n) <= _PLANE_TOL * scale
    if o.kind == "sphere":
        relevant = _dot(dc, N) > -o.radius + _PLANE_TOL * scale
        outside = dist > o.radius * (1.0 + _PLANE_TOL)
        axis = dc / np.maximum(dist, 1e-300)[:, None]
        half = np.arcsin(np.clip(o.radius / np.maximum(dist, 1e-300), 0.0, 1.0))
        return relevant, outside, axis, np.where(outside, half, math.pi)
    if o.kind in _POLYGONAL:
        rel = o.tris.reshape(-1, 3)[None] - P[:, None]                     # (K, V, 3)
        h = _dot(rel, N[:, None, :])
        relevant = (h.max(axis=1) > _PLANE_TOL * scale) & ~in_plane
        u = rel / np.maximum(np.linalg.norm(rel, axis=-1, keepdims=True), 1e-300)
        m = u.sum(axis=1)
        ml = np.linalg.norm(m, axis=1)
        axis = m / np.maximum(ml, 1e-300)[:, None]
        half = np.arccos(np.clip(_dot(u, axis[:, None, :]).min(axis=1), -1.0, 1.0))
        half = np.where((ml > 1e-12) & (half < 0.5 * math.pi - 1e-9), half, math.pi)
        return relevant, np.ones(k, bool), axis, half
    relevant = above & ~in_plane
    return relevant, np.zeros(k, bool), np.zeros((k, 3)), np.full(k, math.pi)


def hemisphere_specular(a: np.ndarray, n: np.ndarray, nodes: int = HEMISPHERE_NODES) -> np.ndarray:
    """S_H (K,): integral over N's hemisphere of max(0, R.w)^n max(0, N.w) dw for a = N.R in (0, 1]
    (module docstring); n = 0 gives pi."""
    a = np.clip(np.asarray(a, np.float64), 0.0, 1.0)
    n = np.broadcast_to(np.asarray(n, np.float64), a.shape)
    b = np.sqrt(np.maximum(0.0, 1.0 - a * a))
    with np.errstate(divide="ignore", invalid="ignore"):
        upper = 2.0 * math.pi * a * (1.0 - np.power(b, n + 2.0)) / (n + 2.0)
    x, wx = quadrature.gauss_legendre(nodes)
    psi = 0.5 * math.pi * x[None, :]
    sp, cp = np.sin(psi), np.cos(psi)
    t = b[:, None] * sp
    den = b[:, None] * np.sqrt(np.maximum(0.0, 1.0 - t * t))
    with np.errstate(divide="ignore", invalid="ignore"):
        phi0 = np.arccos(np.clip(np.where(den > 0, -a[:, None] * t / den, -1.0), -1.0, 1.0))
        g = 2.0 * (a[:, None] * t * phi0 + b[:, None] * cp)
        lower = np.sum(np.power(t, n[:, None]) * g * b[:, None] * cp * (0.5 * math.pi * wx[None, :]), axis=1)
    return np.where(n == 0, math.pi, upper + np.where(b > 0, lower, 0.0))


def _facing(o: _Occluder, P: np.ndarray) -> np.ndarray:
    """(K, T) bool: the convex polyhedron's faces turned toward each point (strictly in front)."""
    scale = 1.0 + np.linalg.norm(P, axis=1) + o.radius
    h = np.einsum("tj,ktj->kt", o.face_n, P[:, None, :] - o.tris[None, :, 0])
    return h > _PLANE_TOL * scale[:, None]


def _triangle_nodes(tris: np.ndarray, order: int):
    """World positions (M, 3), unit normals (M, 3) and area weights (M,) of the collapsed Gauss rule
    on every triangle: y = v0 + s (e1 + t (e2 - e1)), dA = s |e1 x e2| ds dt."""
    u, wu = quadrature.gauss_legendre(order)
    S, T = np.meshgrid(u, u, indexing="ij")
    S, T, W = S.ravel(), T.ravel(), np.outer(wu, wu).ravel()
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    cr = np.cross(e1, e2)
    area2 = np.linalg.norm(cr, axis=1)
    pos = v0[:, None] + S[None, :, None] * (e1[:, None] + T[None, :, None] * (e2 - e1)[:, None])
    nrm = np.broadcast_to((cr / area2[:, None])[:, None], pos.shape)
    dA = (S * W)[None, :] * area2[:, None]
    return pos.reshape(-1, 3), nrm.reshape(-1, 3), dA.ravel()


#: The lobe's cap: the directions where max(0, R.w)^n > LOBE_EPSILON (what it leaves out is below
#: LOBE_EPSILON * pi per unit radiance).
LOBE_EPSILON = 1e-12


def _lobe_meets(o: _Occluder, cap, P: np.ndarray, R: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(K,) bool: the lobe's cap about R (half-angle acos(LOBE_EPSILON^(1/n))) may meet the occluder:
    it meets the occluder's cap and, for a polygon group, the side of its plane away from the point
    (directions w with w.m < 0, m the plane's normal on the point's side)."""
    _, _, axis, half = cap
    with np.errstate(divide="ignore"):
        lobe = np.arccos(np.clip(np.power(LOBE_EPSILON, 1.0 / np.maximum(n, 1e-300)), 0.0, 1.0))
    lobe = np.where(n > 0, lobe, math.pi)
    meets = np.arccos(np.clip(_dot(R, axis), -1.0, 1.0)) < lobe + half
    if o.kind == "polygons":
        side = np.where((P - o.tris[0, 0]) @ o.plane_n >= 0, 1.0, -1.0)
        rm = np.arccos(np.clip(side * (R @ o.plane_n), -1.0, 1.0))
        meets &= rm + lobe > 0.5 * math.pi
    return meets


def _occluder_specular(o: _Occluder, P, N, wo, n, blinn, order: int):
    """(Q (K,), omega (K,)): the lobe integral over one occluder's own nodes and its solid angle."""
    if o.kind == "sphere":
        dc = o.center - P
        d = np.linalg.norm(dc, axis=1)
        s2 = (o.radius / d) ** 2
        omc = s2 / (1.0 + np.sqrt(1.0 - s2))
        local, dw = quadrature.cone(omc, order)
        w = _to_frame(local, dc / d[:, None])
    else:
        pos, nrm, dA = _triangle_nodes(o.tris, order)
        v = pos[None] - P[:, None]
        dist = np.sqrt(_dot(v, v))
        w = v / np.maximum(dist, 1e-300)[..., None]
        dw = np.abs(np.einsum("kmi,mi->km", w, nrm)) * dA[None] / np.maximum(dist * dist, 1e-300)
        if o.kind == "convex":    # the faces turned toward the point cover its solid angle once
            dw = dw * np.repeat(_facing(o, P), order * order, axis=1)
    cos_p = np.einsum("kmi,ki->km", w, N)
    cw = np.where(cos_p > 0, cos_p, 0.0) * dw
    return np.sum(cw * _lobe(w, N, wo, cos_p, n, blinn), axis=1), np.sum(np.where(cos_p > 0, dw, 0.0), axis=1)


def _shadow(occs: list[_Occluder], eps: float):
    """occluded(p, nrm, d, dist) against the analytic occluders only (rays from p + eps nrm, t > eps)."""
    spheres = [o for o in occs if o.kind == "sphere"]
    tris = [o.tris for o in occs if o.kind in _POLYGONAL]
    tris = np.concatenate(tris) if tris else np.zeros((0, 3, 3))

    def occ(p, nrm, d, dist) -> np.ndarray:
        org = p + eps * nrm
        hit = np.zeros(p.shape[0], bool)
        for s in spheres:
            oc = org - s.center
            b = _dot(oc, d)
            foot = oc - b[:, None] * d
            disc = s.radius ** 2 - _dot(foot, foot)
            sq = np.sqrt(np.maximum(disc, 0.0))
            hit |= (disc >= 0) & ((-b + sq) > eps)
        for v0, v1, v2 in tris:
            # Moller-Trumbore with one cross product per ray: a = (o - v0) x d, det = d.(e2 x e1),
            # u = e2.a / det, v = -e1.a / det, t = (o - v0).(e1 x e2) / det
            e1, e2 = v1 - v0, v2 - v0
            c12 = np.cross(e1, e2)
            tv = org - v0
            av = np.empty_like(tv)
            av[:, 0] = tv[:, 1] * d[:, 2] - tv[:, 2] * d[:, 1]
            av[:, 1] = tv[:, 2] * d[:, 0] - tv[:, 0] * d[:, 2]
            av[:, 2] = tv[:, 0] * d[:, 1] - tv[:, 1] * d[:, 0]
            det = -(d @ c12)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                uu = (av @ e2) * inv
                vv = -(av @ e1) * inv
                tt = (tv @ c12) * inv
            hit |= (det != 0) & (uu >= 0) & (vv >= 0) & (uu + vv <= 1) & (tt > eps)
        return hit
    return occ


def constant_dome(scene: Scene, sh, source, extra_shapes: Sequence, *, eps: float, order: int, signed: bool):
    """(handled (K,) bool, L_o (K, 3), error (K, 3)) of a constant dome ``source`` at the points of
    ``sh`` (:class:`.area.Shading`) that the closed forms cover (module docstring); 0 elsewhere.
    ``extra_shapes``: the other sources' own surfaces (their proxies; a cylinder as (center, radius))."""
    k = sh.P.shape[0]
    handled = np.zeros(k, bool)
    Lo = np.zeros((k, 3))
    err = np.zeros((k, 3))
    occs = occluders(list(scene.shapes) + list(extra_shapes))
    L = np.asarray(source.radiance, np.float64)
    spec_all = np.any(sh.ks != 0, axis=1)
    shadow = _shadow(occs, eps)
    m_nodes = 4 * order * order * max([1] + [2 * len(o.tris) for o in occs if o.kind in _POLYGONAL])
    block = max(1, _BLOCK_ELEMENTS // m_nodes)
    for b0 in range(0, k, block):
        idx = np.nonzero(sh.front[b0:b0 + block])[0] + b0
        if idx.size == 0:
            continue
        P, N, wo = sh.P[idx], sh.N[idx], sh.wo[idx]
        n, blinn, spec = sh.n[idx], sh.blinn[idx], spec_all[idx]
        caps = [_caps(o, P, N) for o in occs]
        ok = ~(spec & blinn)
        for i, (ri, ai, xi, hi) in enumerate(caps):
            ok &= ~ri | ai
            for rj, _, xj, hj in caps[i + 1:]:
                apart = np.arccos(np.clip(_dot(xi, xj), -1.0, 1.0)) > hi + hj
                ok &= ~(ri & rj) | apart
        if not ok.any():
            continue
        sel = np.nonzero(ok)[0]
        P, N, wo, n, blinn, spec = P[sel], N[sel], wo[sel], n[sel], blinn[sel], spec[sel]
        D = np.full(sel.size, math.pi)
        R = 2.0 * _dot(N, wo)[:, None] * N - wo
        caps_sel = [tuple(c[sel] for c in cap) for cap in caps]
        lobe_free = spec.copy()       # no occluder meets the lobe's cap: S = S_H
        Q1, Q2, omega = np.zeros(sel.size), np.zeros(sel.size), np.zeros(sel.size)
        for o, cap in zip(occs, caps_sel):
            r = cap[0]
            if not r.any():
                continue
            j = np.nonzero(r)[0]
            if o.kind == "sphere":
                dc = o.center - P[j]
                dist = np.linalg.norm(dc, axis=1)
                D[j] -= irradiance.cone(_dot(dc, N[j]) / dist, np.arcsin(np.clip(o.radius / dist, 0.0, 1.0)))
            elif o.kind == "convex":
                facing = _facing(o, P[j])
                for t, tri in enumerate(o.tris):
                    f = np.nonzero(facing[:, t])[0]
                    if f.size:
                        D[j[f]] -= irradiance.polygon(P[j[f]], N[j[f]], tri)
            else:
                for tri in o.tris:
                    D[j] -= irradiance.polygon(P[j], N[j], tri)
            js = j[spec[j] & _lobe_meets(o, tuple(c[j] for c in cap), P[j], R[j], n[j])]
            lobe_free[js] = False
            if js.size:
                q1, _ = _occluder_specular(o, P[js], N[js], wo[js], n[js], blinn[js], order)
                q2, om = _occluder_specular(o, P[js], N[js], wo[js], n[js], blinn[js], 2 * order)
                Q1[js] += q1
                Q2[js] += q2
                omega[js] += om
        S1 = np.zeros((sel.size, 3))
        S2 = np.zeros((sel.size, 3))
        if spec.any():
            a = _dot(N, wo)
            H1 = hemisphere_specular(a, n, HEMISPHERE_NODES)
            H2 = hemisphere_specular(a, n, 2 * HEMISPHERE_NODES)
            S1 = np.where(spec, H1 - Q1, 0.0)[:, None] * L
            S2 = np.where(spec, H2 - Q2, 0.0)[:, None] * L
            busy = spec & ~lobe_free
            if busy.any():
                L2 = _lobe_specular(source, P, N, wo, n, blinn, busy, 2 * order, shadow, S2)
                S1l = _lobe_specular(source, P, N, wo, n, blinn, busy, order, shadow, S1)
                S1b, S2b = _choose_specular(
                    S1, S2, S1l, L2,
                    _source_is_narrower(omega, N, wo, n, blinn))
                S1, S2 = np.where(busy[:, None], S1b, S1), np.where(busy[:, None], S2b, S2)
        g = idx[sel]
        kd, ks, c = sh.kd[g], sh.ks[g], sh.norm[g][:, None]
        D = np.maximum(D, 0.0)
        Lo[g] = kd / math.pi * D[:, None] * L + ks * c * S2
        e = ks * c * (S2 - S1)
        err[g] = e if signed else np.abs(e)
        handled[g] = True
    return handled, Lo, err
