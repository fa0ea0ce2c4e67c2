"""Ray tests of the reference caster's analytic shapes, float64: the hits of camera rays and of the
shadow rays of docs/model.md §2 and §7 (the caster is :mod:`.caster`).

- Sphere(c, r): the roots t of |o + t d - c| = r (the distance^2 from the centre to the ray's line from
  the foot of the perpendicular); the nearer root in (t_min, t_max], else the farther; normal (p - c) / r.
- Disk(c, n, r): the plane (p - c).n = 0 with |p - c| <= r; normal n.
- Rectangle(c, u, v): c + s u + t v, |s|, |t| <= 1 (the 2x2 Gram system solved by Cramer's rule);
  normal normalize(u x v).

Each gives (t, position, geometric normal, shading normal) per ray, t = inf for a miss;
:func:`dot_t` is the row-wise dot product of vectors stored by component, (3, K).
"""
from __future__ import annotations

import numpy as np

from ..util.errors import SceneError
from ..model import Disk, Rectangle, Sphere


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def _sphere_roots(s: Sphere, o, d, dd=None):
    """(t0, t1, disc): the two roots t0 <= t1 of the sphere's quadratic (NaN where the line misses:
    disc < 0) for :func:`_sphere_t`; ``dd``: d.d if known.  o, d (K, 3); :func:`_sphere_hit` takes the
    rays by component (:func:`_sphere_roots_t`)."""
    return _sphere_roots_t(s, o.T, d.T, dd)


def dot_t(a, b):
    """Row-wise dot products of vectors stored by component, a and b (3, K): (K,), in one order of the
    sums for every caller (the caster's tests and the physical shading loop of :mod:`.shading`).

    An operation between a (K, 3) array and a (3,) or (K, 1) one runs numpy's inner loop over the 3
    elements of each row, ~10x slower than over the K elements of a component."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


def _sphere_roots_t(s: Sphere, oT, dT, dd=None):
    """:func:`_sphere_roots` with the rays by component, oT and dT (3, K) (any strides): numpy's loops
    then run over the K rays of a component, not over the 3 components of each ray."""
    c = np.asarray(s.center, np.float64)[:, None]
    r = float(s.radius)
    if not r > 0:
        raise SceneError(f"sphere radius {r} is not positive", prim=s.prim_path)
    oc = oT - c
    if dd is None:
        dd = dot_t(dT, dT)
    b = dot_t(oc, dT)
    b /= dd
    # Distance^2 from the centre to the ray's line, computed from the foot of
    # the perpendicular: far more accurate than b^2 - c for distant spheres.
    foot = np.multiply(b, dT)
    np.subtract(oc, foot, out=foot)
    disc = dot_t(foot, foot)
    np.subtract(r * r, disc, out=disc)
    disc /= dd
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(disc)
    t0 = np.negative(b)
    t1 = t0 + sq
    t0 -= sq
    return t0, t1, disc


def _sphere_t(s: Sphere, o, d, t_min, t_max) -> np.ndarray:
    """The sphere's hit distances t (K,), inf for a miss (the nearer root in (t_min, t_max], else the farther)."""
    t0, t1, disc = _sphere_roots(s, o, d)
    ok = disc >= 0
    t = np.where((t1 > t_min) & (t1 <= t_max) & ok, t1, np.inf)
    return np.where((t0 > t_min) & (t0 <= t_max) & ok, t0, t)


def _sphere_hit(s: Sphere, oT, dT, t_min, t_max, dd=None) -> np.ndarray:
    """(K,) bool: ``np.isfinite(_sphere_t(...))`` from the same roots (NaN roots fail the comparisons as
    disc < 0 does; an overflowed root, inf, is not a hit there: t_max is capped at the largest float).
    The rays by component: oT, dT (3, K)."""
    t0, t1, _ = _sphere_roots_t(s, oT, dT, dd)
    hi = np.minimum(t_max, _FLOAT_MAX)
    hit = (t0 > t_min) & (t0 <= hi)
    hit |= (t1 > t_min) & (t1 <= hi)
    return hit


_FLOAT_MAX = float(np.finfo(np.float64).max)


def _sphere(s: Sphere, o, d, t_min, t_max):
    t = _sphere_t(s, o, d, t_min, t_max)
    c = np.asarray(s.center, np.float64)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    n = (p - c) / float(s.radius)
    return t, p, n, n


def _plane_t(center, normal, o, d, t_min, t_max):
    """Hit distances with the plane (K,) (inf: none in range) and the indices of the finite ones."""
    denom = d @ normal
    with np.errstate(invalid="ignore", divide="ignore"):
        t = ((center - o) @ normal) / denom
    t = np.where((denom != 0) & (t > t_min) & (t <= t_max), t, np.inf)
    return t, np.nonzero(np.isfinite(t))[0]


def _disk_t(s: Disk, o, d, t_min, t_max):
    """(t, unit normal): the disk's hit distances (inf for a miss)."""
    n = np.asarray(s.normal, np.float64)
    nn = np.linalg.norm(n)
    if not (nn > 0 and s.radius > 0):
        raise SceneError("disk needs a non-zero normal and a positive radius", prim=s.prim_path)
    n = n / nn
    c = np.asarray(s.center, np.float64)
    t, idx = _plane_t(c, n, o, d, t_min, t_max)
    # The inside test only where the plane is hit in range (for shadow rays: rarely).
    ti = t[idx]
    q = (o[idx] + ti[:, None] * d[idx]) - c
    inside = np.einsum("ij,ij->i", q, q) <= s.radius * s.radius
    t[idx] = np.where(inside, ti, np.inf)
    return t, n


def _rect_t(s: Rectangle, o, d, t_min, t_max):
    """(t, unit normal): the rectangle's hit distances (inf for a miss)."""
    u = np.asarray(s.u, np.float64)
    v = np.asarray(s.v, np.float64)
    n = np.cross(u, v)
    nn = np.linalg.norm(n)
    if not nn > 0:
        raise SceneError("rectangle half-edges u and v are parallel or zero", prim=s.prim_path)
    n = n / nn
    c = np.asarray(s.center, np.float64)
    t, idx = _plane_t(c, n, o, d, t_min, t_max)
    ti = t[idx]
    q = (o[idx] + ti[:, None] * d[idx]) - c
    # The 2x2 Gram system [[uu, uv], [uv, vv]] (s, t) = (q.u, q.v), solved by Cramer's rule (one
    # determinant for all rays; the Gram matrix is positive definite since u x v != 0).
    uu, uv, vv = float(u @ u), float(u @ v), float(v @ v)
    det = uu * vv - uv * uv
    qu, qv = q @ u, q @ v
    st_s = (vv * qu - uv * qv) / det
    st_t = (uu * qv - uv * qu) / det
    inside = (np.abs(st_s) <= 1.0) & (np.abs(st_t) <= 1.0)
    t[idx] = np.where(inside, ti, np.inf)
    return t, n


def _flat_hits(t, n, o, d):
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    nrm = np.broadcast_to(n, p.shape)
    return t, p, nrm, nrm


def _disk(s: Disk, o, d, t_min, t_max):
    return _flat_hits(*_disk_t(s, o, d, t_min, t_max), o, d)


def _rectangle(s: Rectangle, o, d, t_min, t_max):
    return _flat_hits(*_rect_t(s, o, d, t_min, t_max), o, d)
