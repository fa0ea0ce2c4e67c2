"""Shadow rays of delta lights in bulk (docs/model.md §2, §3: only what lies between p and the light
blocks it): the two-ray rule of :mod:`.shading`'s docstring traced in its cheapest order
(:func:`_shadow_blocked`), and the exact culls of the second rays against spheres by the cone from
the light (:func:`_sphere_cone_masks`) and against flat meshes by their plane's slab
(:func:`_plane_slab_masks`); each the same answer, to the bit, as the caster's plain test."""
from __future__ import annotations

import numpy as np

from ..model import Scene, Sphere, TriangleMesh
from .caster import CULL_PAD, CULL_PAD_FLAT, SELF_HIT_EPS, occluded

#: Shadow rays traced per caster call in classic mode (several lights at once; bounded memory).
_SHADOW_BATCH = 1 << 16


def _shadow_blocked(shapes, first_rays, o2: np.ndarray, dirs: np.ndarray, tmax1: np.ndarray,
                    tmax2: np.ndarray, eps: float, max_tests: int, cone=None) -> np.ndarray:
    """(K,) bool: the two-ray rule of :mod:`.shading`'s docstring for shadow rays of any lights.

    The first ray from o1 = p + eps*N over t in (eps, tmax1], the second from o2 = p + eps*L over
    t in (t_min2, max(tmax2, t_min2)] with t_min2 = eps where the first is blocked, else
    SELF_HIT_EPS*eps; the light is blocked where the second ray is.  ``first_rays``: o1 (K, 3), or a
    function of ray indices giving o1 there (made only where needed).

    Traced in the order that needs fewest full rays, with the same answer.  The tests' hit distances
    do not depend on the range (only which count), so a range's answer is the OR of its parts'.  With
    e = SELF_HIT_EPS*eps, the narrow range (e, max(tmax2, e)] and the wide one (eps, max(tmax2, eps)]:
    wide = narrow OR near, near = (eps, min(max(tmax2, eps), e)].  A ray blocked over the narrow range
    is blocked whatever the first ray says; elsewhere the answer is first AND near.  So: the narrow
    range for every ray; the near one (a segment of about 9 eps: the cull leaves almost nothing to
    test) where that is clear; the first ray only where near is blocked.

    ``cone``: (shape indices, (S, K) bool) from :func:`_sphere_cone_masks`, the second rays' cull for
    those spheres (both of its ranges lie on the segment from the light toward p)."""
    e = SELF_HIT_EPS * eps
    masks = None if cone is None else dict(zip(cone[0], cone[1]))
    blocked = occluded(shapes, o2, dirs, t_min=e, t_max=np.maximum(tmax2, e), max_tests=max_tests, masks=masks)
    clear = np.flatnonzero(~blocked)
    if clear.size == 0:
        return blocked
    if cone is not None and len(cone[0]) == len(shapes):
        # every shape has its cull: the near range of the clear rays without gathering them (the
        # blocked ones are left out by the masks)
        free = ~blocked
        near = occluded(shapes, o2, dirs, t_min=eps, t_max=np.minimum(np.maximum(tmax2, eps), e),
                        max_tests=max_tests, masks={j: m & free for j, m in zip(cone[0], cone[1])})
        idx = np.flatnonzero(near)
    else:
        masks = None if cone is None else dict(zip(cone[0], cone[1][:, clear]))
        near = occluded(shapes, o2[clear], dirs[clear], t_min=eps,
                        t_max=np.minimum(np.maximum(tmax2[clear], eps), e), max_tests=max_tests, masks=masks)
        idx = clear[near]
    if idx.size:
        o1 = first_rays(idx) if callable(first_rays) else first_rays[idx]
        blocked[idx] = occluded(shapes, o1, dirs[idx], t_min=eps, t_max=tmax1[idx], max_tests=max_tests)
    return blocked


#: the most spheres :func:`_sphere_cone_masks` culls for (an (S, rays) array per light)
_CONE_SPHERES = 64


def _sphere_cone_setup(scene: Scene, P: np.ndarray):
    """(indices into scene.shapes, centres (S, 3), padded radii (S,)) of the spheres that
    :func:`_sphere_cone_masks` culls for, or None (none, or too many).  The pad, 1e-6 x the largest
    coordinate of the points, lights and spheres (at least 1 m), is the caster's sphere cull pad
    (:data:`.caster.CULL_PAD`): far above the rounding of a ray's line and of a grazing hit."""
    idx = [i for i, sh in enumerate(scene.shapes) if isinstance(sh, Sphere)]
    if not idx or len(idx) > _CONE_SPHERES or P.shape[0] == 0:
        return None
    c = np.array([scene.shapes[i].center for i in idx], np.float64)
    r = np.array([float(scene.shapes[i].radius) for i in idx], np.float64)
    q = [np.abs(np.asarray(l.position, np.float64)).max() for l in scene.lights if l.kind != "directional"]
    scale = max(1.0, float(np.abs(P).max()), float((np.abs(c).max(axis=1) + np.abs(r)).max()), *q)
    if not np.isfinite(scale):
        return None
    return idx, c, r + CULL_PAD * scale


def _sphere_cone_masks(setup, q: np.ndarray, L: np.ndarray, d: np.ndarray, eps: float) -> np.ndarray:
    """(S, K) bool: which of the spheres of ``setup`` (:func:`_sphere_cone_setup`) the second shadow
    rays toward a light at q (directions L (K, 3), distances d (K,)) may meet: False only where none
    of their points can lie in the sphere.

    Both ranges of the second ray (:func:`_shadow_blocked`) lie on the segment from q toward p,
    q + s u with u = -L and s >= 0, when d >= 11 eps; the segment meets a sphere (c, r') only if
    t_c = u.(c - q) >= -r' and the line's distance^2 to c, |c - q|^2 - t_c^2, is at most r'^2 (here with
    a margin of 1e-9 |c - q|^2 for the rounding of u and t_c).  Where q is within r' of c, or the ray
    is short (d < 13 eps), every ray is kept.  r' the radius padded as :func:`_sphere_cone_setup` says,
    so a ray the exact test finds blocked by a sphere is always kept."""
    _, c, r2 = setup
    wc = c - q
    D2 = np.einsum("ij,ij->i", wc, wc)
    # (S, K): u.(c - q), per axis (no matrix product: BLAS threads would cost more CPU than they save)
    w, LT = q - c, np.ascontiguousarray(L.T)
    # (np.multiply.outer gives the same products ~10x slower than a broadcast over the rays)
    tc = w[:, 0:1] * LT[0]
    for a in (1, 2):
        tc += w[:, a:a + 1] * LT[a]
    keep = tc >= -r2[:, None]
    np.multiply(tc, tc, out=tc)
    # |c - q|^2 - t_c^2 <= r'^2 (+ the margin, which also covers this rearrangement's rounding)
    keep &= tc >= (D2 - (r2 * r2 + 1e-9 * D2))[:, None]
    keep[D2 <= r2 * r2] = True
    keep[:, d < 13.0 * eps] = True
    return keep


def _plane_slab_setup(scene: Scene, P: np.ndarray):
    """(indices into scene.shapes, unit normals n (M, 3), offsets h (M,), slab half-widths (M,), and the
    points' signed distances n.p - h (M, K)) of the flat triangle meshes (every vertex within 1e-9 x
    the scale of one plane) that :func:`_plane_slab_masks` culls for, or None.  The half-width is the
    vertices' largest distance from the plane plus the caster's flat-shape pad (:data:`.caster.CULL_PAD_FLAT`
    x (the mesh's largest |coordinate| + the largest of the points and lights), the pad its box cull uses)."""
    if P.shape[0] == 0:
        return None
    q = [np.abs(np.asarray(l.position, np.float64)).max() for l in scene.lights if l.kind != "directional"]
    scale = max(1.0, float(np.abs(P).max()), *q)
    idx, ns, hs, tol = [], [], [], []
    for i, sh in enumerate(scene.shapes):
        if not isinstance(sh, TriangleMesh) or sh.indices.shape[0] == 0 or len(idx) >= _CONE_SPHERES:
            continue
        pos = np.asarray(sh.positions, np.float64)
        if sh.indices.min() < 0 or sh.indices.max() >= pos.shape[0]:
            continue   # the caster's own error, from its exact test
        v0, v1, v2 = pos[sh.indices[:, 0]], pos[sh.indices[:, 1]], pos[sh.indices[:, 2]]
        cr = np.cross(v1 - v0, v2 - v0)
        k = int(np.argmax(np.einsum("ij,ij->i", cr, cr)))
        nn = float(np.linalg.norm(cr[k]))
        if not nn > 0:
            continue
        n = cr[k] / nn
        h = float(v0[k] @ n)
        big = float(np.abs(pos).max())
        dev = float(np.abs(pos @ n - h).max())
        if not (np.isfinite(big) and np.isfinite(dev)) or dev > 1e-9 * max(big, 1.0):
            continue
        idx.append(i)
        ns.append(n)
        hs.append(h)
        tol.append(dev + CULL_PAD_FLAT * (big + scale) * 4.0)
    if not idx or not np.isfinite(scale):
        return None
    n, h = np.array(ns), np.array(hs)
    PT = np.ascontiguousarray(P.T)
    G = n[:, 0:1] * PT[0]
    for a in (1, 2):
        G += n[:, a:a + 1] * PT[a]
    G -= h[:, None]
    return idx, n, h, np.array(tol), G


def _plane_slab_masks(setup, gs: np.ndarray, L: np.ndarray, d: np.ndarray, eps: float) -> np.ndarray:
    """(M, K) bool: which of the flat meshes of ``setup`` (:func:`_plane_slab_setup`) the second shadow
    rays from the points ``gs`` toward a point or spot light (directions L, distances d) may meet.

    Both of the second ray's ranges (:func:`_shadow_blocked`) lie on p + s L with s in
    [2 eps, eps + max(d - 2 eps, SELF_HIT_EPS eps)]; the signed distance to the plane there is
    g(s) = (n.p - h) + s (n.L), linear, so the segment meets the slab |g| <= half-width only if
    g at one end is at most the half-width and at the other at least minus it."""
    _, n, _, tol, G = setup
    LT = np.ascontiguousarray(L.T)
    nL = n[:, 0:1] * LT[0]
    for a in (1, 2):
        nL += n[:, a:a + 1] * LT[a]
    g0 = G[:, gs]
    s_hi = eps + np.maximum(d - 2.0 * eps, SELF_HIT_EPS * eps)
    lo = g0 + (2.0 * eps) * nL
    hi = g0 + s_hi * nL
    keep = np.minimum(lo, hi) <= tol[:, None]
    keep &= np.maximum(lo, hi) >= -tol[:, None]
    return keep
