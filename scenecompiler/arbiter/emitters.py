"""Emissive surfaces as light sources for the arbiter (docs/model.md §4.2, §6), float64, exact pdfs.

In physical mode a shape whose material has an emission e is an area light of radiance e on its
front (the side its shading normal points to), on both sides in a two-sided scene; a sphere
emits toward points outside it from its outside only.  The emitting shapes: every emissive shape
of a scene with more than one shape, and a lone emissive mesh that is not planar (it can light
itself); a sphere, disk or parallelogram never lights itself.

| shape | sampled | weight e / pdf (solid angle) |
|---|---|---|
| Sphere (point outside) | uniform in its cone, 1 - cos theta_max = s^2 / (1 + sqrt(1 - s^2)), s = r / d | e 2 pi (1 - cos theta_max) |
| Disk | uniform over its area pi r^2 | e A |cos_l| / d^2 on an emitting side |
| Rectangle | uniform over its area 4 |u x v| | e A |cos_l| / d^2 on an emitting side |
| TriangleMesh | half the samples: a triangle with probability A_i / A_mesh, then uniform in it: (1 - sqrt u1) a + sqrt u1 ((1 - u2) b + u2 c); half: a cosine-weighted direction about the receiver's N and the mesh's nearest hit | e / (p_area / 2 + p_cos / 2) on an emitting side, p_area = d^2 / (A_mesh |cos_l|), p_cos = max(0, N.wi) / pi (:func:`_mesh_mis`) |

cos_l = n_g.(-wi) with n_g the shape's geometric normal; the front emits where n_s.(-wi) > 0, n_s
the shading normal at the sampled point (a mesh's vertex normals interpolated there, else n_g), the
back (two-sided scenes only) where it is < 0.  Shadow rays stop short of the sampled point; they ignore
a sphere, disk or parallelogram aimed at (it cannot hide its own sampled point), and a mesh's other
triangles hide its sampled point where they lie in between.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..model import Disk, Rectangle, Scene, Sphere, TriangleMesh
from .geometry import Surface, _mesh_t
from .sources import Sampled, _cone

__all__ = ["emitting_shapes", "sample_emitter"]


def _planar(mesh: TriangleMesh) -> bool:
    """Whether every vertex of ``mesh`` lies within 1e-9 of its extent from the plane of least spread."""
    p = mesh.positions[np.unique(mesh.indices)] if mesh.indices.size else mesh.positions
    if p.shape[0] < 4:
        return True
    q = p - p.mean(axis=0)
    _, vec = np.linalg.eigh(q.T @ q)
    return bool(np.abs(q @ vec[:, 0]).max() <= 1e-9 * max(float(np.ptp(p, axis=0).max()), 1e-300))


def emitting_shapes(scene: Scene) -> list[int]:
    """Indices into ``scene.shapes`` of the emissive shapes that light a surface (module docstring)."""
    many = len(scene.shapes) > 1
    return [i for i, s in enumerate(scene.shapes) if s.material.has_emission
            and (many or (isinstance(s, TriangleMesh) and not _planar(s)))]


def _triangles(s) -> np.ndarray:
    """(T, 3, 3) the triangles of a parallelogram or mesh, wound so e1 x e2 is the front normal."""
    if isinstance(s, Rectangle):
        c, u, v = (np.asarray(x, float) for x in (s.center, s.u, s.v))
        a, b, cc, d = c - u - v, c + u - v, c + u + v, c - u + v
        return np.array([[a, b, cc], [a, cc, d]])
    return s.positions[s.indices]


def _by_area(tri: np.ndarray, u1: np.ndarray, u2: np.ndarray, rng: np.random.Generator):
    """Points of the triangles ``tri`` (T, 3, 3), one per (u1, u2) (k, n): a triangle with probability
    A_i / A (one more draw of ``rng``), then (1 - sqrt u1) a + sqrt u1 ((1 - u2) b + u2 c).  Returns
    (e1 x e2 (T, 3), areas (T,), the triangle (k, n), the point (k, n, 3), its barycentrics of b and c)."""
    g = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ta = 0.5 * np.linalg.norm(g, axis=1)
    cdf = np.cumsum(ta) / max(float(ta.sum()), 1e-300)
    j = np.minimum(np.searchsorted(cdf, rng.random(u1.shape), side="right"), len(ta) - 1)
    su = np.sqrt(u1)
    bu, bv = su * (1 - u2), su * u2
    q = (1 - su)[..., None] * tri[j, 0] + bu[..., None] * tri[j, 1] + bv[..., None] * tri[j, 2]
    return g, ta, j, q, bu, bv


def _interpolated(s: TriangleMesh, j: np.ndarray, w0, w1, w2) -> np.ndarray:
    """The vertex normals of triangles ``j`` of mesh ``s`` at barycentric weights (w0, w1, w2) (unnormalised)."""
    vn = s.normals[s.indices]
    return w0[..., None] * vn[j, 0] + w1[..., None] * vn[j, 1] + w2[..., None] * vn[j, 2]


def sample_emitter(scene: Scene, index: int, P: np.ndarray, n: int, rng: np.random.Generator,
                   own: np.ndarray, N: Optional[np.ndarray] = None) -> Sampled:
    """n samples of emitting shape ``index`` at each of the points P (K, 3); ``own`` (K,) marks the
    points on that shape (a sphere, disk or parallelogram gives them nothing).  ``N`` (K, 3): the
    points' shading normals; with them a mesh is sampled by area and by cosine-weighted directions,
    combined (:func:`_mesh_mis`)."""
    s = scene.shapes[index]
    if isinstance(s, TriangleMesh) and N is not None:
        return _mesh_mis(scene, index, P, N, n, rng)
    e = np.asarray(s.material.emission, float)
    two = scene.light_model.two_sided
    k = P.shape[0]
    side = None   # the shading normal that decides the emitting side, where it is not n_g
    u1, u2 = rng.random((k, n)), rng.random((k, n))
    if isinstance(s, Sphere):
        c, r = np.asarray(s.center, float), float(s.radius)
        v = c - P
        dc = np.linalg.norm(v, axis=1)
        outside = (dc > r) & ~own
        sn = np.where(outside, r / np.maximum(dc, 1e-300), 0.0)
        omc = sn * sn / (1.0 + np.sqrt(np.maximum(1.0 - sn * sn, 0.0)))
        wi = _cone(v / np.maximum(dc, 1e-300)[:, None], omc, u1, u2)
        cos = np.einsum("knj,kj->kn", wi, v) / np.maximum(dc, 1e-300)[:, None]
        t = dc[:, None] * cos - np.sqrt(np.maximum(r * r - dc[:, None] ** 2 * (1 - cos * cos), 0.0))
        w = np.broadcast_to(e, wi.shape) * (2 * math.pi * omc * outside)[:, None, None]
        return Sampled(wi, np.maximum(t, 0.0), w, shape=index)
    if isinstance(s, Disk):
        c = np.asarray(s.center, float)
        N = np.asarray(s.normal, float)
        N = N / np.linalg.norm(N)
        x = np.cross(np.array([0.0, 1.0, 0.0]) if abs(N[0]) > 0.9 else np.array([1.0, 0.0, 0.0]), N)
        x = x / np.linalg.norm(x)
        y = np.cross(N, x)
        rr, phi = s.radius * np.sqrt(u1), 2 * math.pi * u2
        q = c + (rr * np.cos(phi))[..., None] * x + (rr * np.sin(phi))[..., None] * y
        area = math.pi * s.radius ** 2
        normal = np.broadcast_to(N, q.shape)
        skip = own
    else:
        tri = _triangles(s)
        g, ta, j, q, bu, bv = _by_area(tri, u1, u2, rng)
        area = float(ta.sum())
        normal = g[j] / np.maximum(2 * ta[j], 1e-300)[..., None]
        skip = own if isinstance(s, Rectangle) else np.zeros(k, bool)
        if isinstance(s, TriangleMesh) and s.normals is not None:
            side = _interpolated(s, j, 1 - np.sqrt(u1), bu, bv)
    v = q - P[:, None]
    dist = np.linalg.norm(v, axis=-1)
    wi = v / np.maximum(dist, 1e-300)[..., None]
    cos_l = -np.einsum("knj,knj->kn", wi, normal)
    cos_s = cos_l if side is None else -np.einsum("knj,knj->kn", wi, side)
    emits = (cos_s > 0) | ((cos_s < 0) & two)
    geo = np.where(emits & ~skip[:, None], area * np.abs(cos_l) / np.maximum(dist, 1e-300) ** 2, 0.0)
    return Sampled(wi, dist, e * geo[..., None], shape=-1 if isinstance(s, TriangleMesh) else index)


def _mesh_mis(scene: Scene, index: int, P: np.ndarray, N: np.ndarray, n: int, rng: np.random.Generator) -> Sampled:
    """n samples of the emissive mesh ``index`` at the points P (K, 3) of shading normals N: each one by
    area (a triangle by A_i / A_mesh, a point uniformly in it) or, with the same probability, a
    cosine-weighted direction about N and the mesh's nearest hit along it; weight
    e / (p_area / 2 + p_cos / 2) with both densities in solid angle, p_area = d^2 / (A_mesh |cos_l|)
    and p_cos = max(0, N.wi) / pi (the balance heuristic of the one-sample model: unbiased, and bounded
    where area samples alone are not: a point 4 mm from a 2 m triangle of its own mesh, lit by it,
    drew that light from one area sample in ~10^5)."""
    s = scene.shapes[index]
    e = np.asarray(s.material.emission, float)
    two = scene.light_model.two_sided
    k = P.shape[0]
    tri = _triangles(s)
    u1, u2, pick = rng.random((k, n)), rng.random((k, n)), rng.random((k, n)) < 0.5
    g, ta, j, q, bu, bv = _by_area(tri, u1, u2, rng)     # the area samples
    area = float(ta.sum())
    v = q - P[:, None]
    dist = np.linalg.norm(v, axis=-1)
    wi = v / np.maximum(dist, 1e-300)[..., None]
    # cosine samples: a direction, then the mesh's nearest hit along it
    x = np.cross(np.where(np.abs(N[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]]), N)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(N, x)
    r, phi = np.sqrt(u1), 2 * math.pi * u2
    cz = np.sqrt(np.maximum(1.0 - u1, 0.0))
    wc = ((r * np.cos(phi))[..., None] * x[:, None] + (r * np.sin(phi))[..., None] * y[:, None]
          + cz[..., None] * N[:, None])
    kk, nn = np.nonzero(~pick)
    if kk.size:
        o = P[kk]
        lo = 1e-9 * (1.0 + np.abs(o).max(axis=1))
        t, jt, tu, tv = _mesh_t(Surface("mesh", index, -1, np.zeros(3), mesh=s), o, wc[kk, nn], lo,
                                np.full(kk.size, np.inf))
        hit = jt >= 0
        wi[kk, nn] = wc[kk, nn]
        dist[kk, nn] = np.where(hit, t, np.inf)
        j[kk, nn] = np.where(hit, jt, 0)
        bu[kk, nn], bv[kk, nn] = np.where(hit, tu, 0.0), np.where(hit, tv, 0.0)
    fin = np.isfinite(dist)
    normal = g[j] / np.maximum(2 * ta[j], 1e-300)[..., None]
    cos_l = -np.einsum("knj,knj->kn", wi, normal)
    cos_s = cos_l
    if s.normals is not None:
        cos_s = -np.einsum("knj,knj->kn", wi, _interpolated(s, j, 1 - bu - bv, bu, bv))
    emits = fin & ((cos_s > 0) | ((cos_s < 0) & two)) & (ta[j] > 0)
    p_area = np.where(emits, np.where(fin, dist, 0.0) ** 2 / np.maximum(area * np.abs(cos_l), 1e-300), np.inf)
    p_cos = np.maximum(np.einsum("knj,kj->kn", wi, N), 0.0) / math.pi
    w = np.where(emits, 1.0 / (0.5 * p_area + 0.5 * p_cos), 0.0)
    return Sampled(wi, np.where(fin, dist, 1.0), e * w[..., None], shape=-1)
