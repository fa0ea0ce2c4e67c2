"""The lighting model of docs/model.md, evaluated in float64 at given surface points.

Inputs are arrays: points P (K, 3), unit shading normals N (K, 3) and a
material index per point into a material table (default ``scene.materials``).
Everything else (lights, light model, camera for E) comes from the Scene.

Classic mode (docs/model.md §2)::

    I = e + ka*A + sum_i att_i * spot_i * [ka*Ca_i + Cd_i*kd*(L_i.N) + Cs_i*ks*S_i]

- S_i = max(0, R_i.E)^n (phong) or max(0, N.H_i)^n (blinn), with 0^0 = 1;
  when L_i = -E exactly, H is undefined and N.H is taken as 0.
- One-sided rule: where L_i.N <= 0 (or, with shadows on, where the light is
  blocked) the light adds only att_i*spot_i*ka*Ca_i.
- Two-sided (light_model.two_sided): N := -N where N.E < 0, before anything.
- E: local viewer E = normalize(camera.position - p) (either projection);
  infinite viewer E = -camera.forward (docs/model.md §1).
- Lights: point/spot L = normalize(position - p), d = |position - p|;
  directional L = -normalize(direction), att = 1.  The diffuse term uses
  ``light.diffuse_color`` (Cd, default C), the specular ``light.specular_color``.
- Attenuation att(d, r) per light.attenuation: none 1; linear max(0, 1-d/r);
  quadratic max(0, 1-d^2/r^2); smooth max(0, 1-d^2/r^2)^2; gaussian
  exp(-d^2/r^2); gl 1/(kc + kl d + kq d^2); inverse_square 1/d^2.
- Clamp (light_model.clamp): each channel of I clipped to [0, 1] at the end.
- Many lights (classic): a linear, quadratic or smooth light is exactly 0 in
  float64 at d >= r, so it is evaluated only at the points within r of it
  (found through the points binned in a uniform grid); elsewhere it would add
  an exact 0, so the result is the same to the bit (``CLASSIC_CULLING``).
- Many lights (physical): a spot light is evaluated only at the points its cone may reach (spot is
  exactly 0 elsewhere: :func:`_spot_cone_points`), and the shadow rays of several lights are traced
  in one caster call (:func:`_shadow_blocked`), their second rays culled against spheres by the cone
  from the light (:func:`_sphere_cone_masks`) and against flat meshes by the plane's slab
  (:func:`_plane_slab_masks`) instead of the caster's segment boxes; the result is the same to the bit.
  The loop keeps vectors and colours by component, (3, K) arrays (:func:`.caster.dot_t`), and evaluates the
  lobe's power only where it can change the sum (:func:`_lobe_power`): the same per-point arithmetic.
- Textures (``Material.kd_texture`` / ``ka_texture``): kd / ka at a point are the texture's
  bilinear value at the point's texture coordinates ``uvs`` (:mod:`.texture`), in both modes.

**The d = 0 rule** (docs/model.md §7; a point light exactly at the
shaded point): d < 1e-12 m (:data:`D_ZERO`) counts as d = 0; L is undefined
there, so L := N (the light lights the point head-on: L.N = 1, R = N).
Attenuation uses d_eff = max(d, 1e-12) in inverse_square (1/d_eff^2 <= 1e24)
and in gl where kc + kl d + kq d^2 = 0 (kc = 0 at d = 0); the other modes use
d = 0 (they are finite there).  The spot factor uses the same L (so
-L.A_s = -N.A_s).  Shadow rays are not cast at d = 0 (nothing can lie
between).  **No Inf/NaN out**: the final I per channel is clipped to [0, 1]
when clamping, else to [0, 3.4028235e38] (float32 max, what the float32
render can hold) with NaN -> 0 -- a guard, as 0 * inf := 0 is in
:func:`_safe_mul`.

**Spot factor** (docs/model.md §2, the UsdLux ShapingAPI rule as hdEmbree evaluates it): with
A_s = normalize(light.direction) (the light's -Z), c = -L.A_s, theta = acos(c), theta_c = cutoff_angle
and s = clamp(softness, 0, 1)::

    spot = F * (1 - smoothstep(theta; theta_c*(1 - s), theta_c)),   F = T + (1 - T) |c|^alpha

a ramp of zero width being the hard cone (spot = 0 for c < cos(theta_c)); theta_c = 180 with s = 0
has no cone but keeps F; T is the focusTint (per channel; 0 by default).  One function states it,
:func:`.factors.spot_of_cosine`; the tint is a sum of two lights (:func:`.factors.tint_split`).

Shadows (classic: when light_model.shadows; physical: always, as Mitsuba's
direct integrator traces visibility): a float64 shadow ray from
p + eps*N toward the light (eps = ``shadow_epsilon``, default 1e-5 x the
scene scale, enough to step off float32 hit points from Mitsuba), with
t in (eps, d - eps] for point/spot lights and (eps, inf) for directional.
Where the shading normal and the surface disagree about the light's side
(smooth normals on a folded or coarsely tessellated mesh), p + eps*N can lie
across the point's own triangle; Mitsuba's spawn_ray_to offsets along the
geometric normal toward the light instead.  So a second ray from p + eps*L
decides with the first: the light is blocked when both rays are blocked
(the own plane is behind the second ray: a fold does not shadow itself), or
when the second ray is blocked beyond SELF_HIT_EPS * eps (the far side of a
closed mesh whose facet faces away from the light; the second ray's own
near hits at grazing angles, from float32 points just inside a surface, do
not count).  docs/model.md §2: only what lies between p and the light
blocks it.

Physical mode (docs/model.md §3), direct lighting only, no clamp, no ambient::

    L_o = e + sum_i f(wi, wo) (wi.N) Li_i,
    f = kd/pi + ks (n+2)/(2 pi) max(0, R(wi).wo)^n,   R(wi) = 2 (wi.N) N - wi

- wi = L_i; wo = the true direction back along the camera ray
  (perspective: toward camera.position; orthographic: -forward); the
  local_viewer flag is classic-only.  A material with lobe = blinn uses
  ks (n+2)(n+4)/(8 pi (2^(-n/2) + n)) max(0, N.H)^n, H = normalize(wi + wo),
  the exactly normalised Blinn lobe the physical ``phong`` BSDF documents.
- Li = C_i / d^2 * spot_i for point/spot lights (C_i = light.color, the
  radiant intensity; attenuation modes and Cd/Cs/Ca are classic-only and
  ignored), C_i for directional lights (irradiance); the same d = 0 rule.
- Energy rule (docs/model.md §3): where kd + ks > 1 in a channel, kd and ks are both scaled by
  1/(kd + ks) in that channel (:func:`energy_scaled`) before f is formed.
- f = 0 unless wi.N > 0 and wo.N > 0; two-sided (light_model.two_sided)
  first flips N where wo.N < 0.
- e is added as emitted radiance where wo.N > 0 (or everywhere when
  two-sided), as a one-sided Mitsuba area emitter would show it.
- Extended sources (area lights, DistantLights with angle > 0, the DomeLight radiance A) are
  integrated by :mod:`.area` (closed forms and quadrature with shadow rays, with an error
  estimate); their own surfaces block the delta lights' shadow rays, as in the render.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..model import ATTENUATION_MODES, Light, Material, Scene, Sphere, TriangleMesh
from . import area
from .factors import (blinn_normalisation, energy_scaled, is_shaped, spot_cutoff_cosine, spot_factor, spot_of_cosine,
                      tints_split, unit)
from .ies import ies_toward
from .camera import eye_vectors, view_vectors
from .caster import CULL_PAD, CULL_PAD_FLAT, DEFAULT_MAX_TESTS, SELF_HIT_EPS, dot_t, occluded, scene_scale
from .point_bins import PointBins
from .texture import lookup

#: The default shadow-ray offset eps as a fraction of the scene's scale (module docstring; also
#: :mod:`.visibility`'s float32-origin rays).
SHADOW_EPS_REL = 1e-5
#: Shadow rays traced per caster call in classic mode (several lights at once; bounded memory).
_SHADOW_BATCH = 1 << 16
#: Physical mode traces a light with at least this many shadow rays in a caster call of its own (joining
#: such lights' rays would copy more than the calls' overhead saves).
_SHADOW_ALONE = 1 << 15
#: Physical mode holds the per-point arrays of the lights whose shadow rays wait for one caster call: at most
#: this many points x lights (about 50 MB), however few rays each light has.
_PENDING_POINTS = 1 << 20
#: below this distance (metres) a light is at the shading point (docs/model.md §7)
D_ZERO = 1e-12
#: float32's largest finite value: the ceiling of an unclamped I (docs/model.md §7)
FLOAT32_MAX = 3.4028234663852886e38


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def attenuation(light: Light, d: np.ndarray) -> np.ndarray:
    """att(d, r) of docs/model.md §2 for ``light`` at distances ``d`` (K,); see the module docstring for d = 0."""
    d = np.asarray(d, np.float64)
    # hard case: light at the shading point: d < 1e-12 m counts as 0 (docs/model.md §7)
    d = np.where(d < D_ZERO, 0.0, d)
    mode = light.attenuation
    if light.kind == "directional" or mode == "none":
        return np.ones_like(d)
    if mode not in ATTENUATION_MODES:
        raise SceneError(f"unknown attenuation mode {mode!r}", prim=light.prim_path, attribute="phong:attenuation")
    r = float(light.radius)
    if mode in ("linear", "quadratic", "smooth", "gaussian") and not r > 0:
        raise SceneError(f"attenuation radius {r} must be > 0", prim=light.prim_path,
                         attribute="phong:attenuationRadius")
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        if mode == "linear":
            return np.maximum(0.0, 1.0 - d / r)
        if mode == "quadratic":
            return np.maximum(0.0, 1.0 - d * d / (r * r))
        if mode == "smooth":
            return np.maximum(0.0, 1.0 - d * d / (r * r)) ** 2
        if mode == "gaussian":
            return np.exp(-d * d / (r * r))
        if mode == "gl":
            kc, kl, kq = (float(x) for x in light.gl_attenuation)
            den = kc + kl * d + kq * d * d
            # hard case: gl with kc = 0 at d = 0: a zero denominator uses d_eff = 1e-12
            den_eff = kc + kl * D_ZERO + kq * D_ZERO * D_ZERO
            return 1.0 / np.where(den == 0, den_eff, den)
        # inverse_square; hard case: d = 0 uses d_eff = max(d, 1e-12)
        de = np.maximum(d, D_ZERO)
        return 1.0 / (de * de)


def _light_geometry(light: Light, P: np.ndarray, N: np.ndarray):
    """(L (K,3), d (K,) or None): unit vectors toward the light and distances (d = 0 rule: L := N)."""
    if light.kind == "directional":
        L = np.broadcast_to(-unit(light.direction, "directional light direction", light), P.shape).copy()
        return L, None
    if light.kind not in ("point", "spot"):
        raise SceneError(f"unknown light kind {light.kind!r}", prim=light.prim_path)
    v = np.asarray(light.position, np.float64) - P
    d = np.sqrt(np.einsum("ij,ij->i", v, v))
    zero = d < D_ZERO  # hard case: the light at the shading point (docs/model.md §7): L := N
    if not zero.any():
        return v / d[:, None], d
    L = np.where(zero[:, None], N, v / np.where(zero, 1.0, d)[:, None])
    return L, np.where(zero, 0.0, d)


def _light_geometry_t(light: Light, PT: np.ndarray, NT: np.ndarray):
    """:func:`_light_geometry` with vectors by component: (L (3, K), d (K,) or None) for PT, NT (3, K)."""
    if light.kind == "directional":
        L = np.broadcast_to(-unit(light.direction, "directional light direction", light)[:, None], PT.shape)
        return L, None
    if light.kind not in ("point", "spot"):
        raise SceneError(f"unknown light kind {light.kind!r}", prim=light.prim_path)
    v = np.asarray(light.position, np.float64)[:, None] - PT
    d = np.sqrt(dot_t(v, v))
    zero = d < D_ZERO  # hard case: the light at the shading point (docs/model.md §7): L := N
    if not zero.any():
        v /= d
        return v, d
    L = np.where(zero, NT, v / np.where(zero, 1.0, d))
    return L, np.where(zero, 0.0, d)


def _shadow_blocked(shapes, first_rays, o2: np.ndarray, dirs: np.ndarray, tmax1: np.ndarray,
                    tmax2: np.ndarray, eps: float, max_tests: int, cone=None) -> np.ndarray:
    """(K,) bool: the two-ray rule of the module docstring for shadow rays of any lights.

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


#: a point whose cosine to a spot light's axis is this far below the cutoff's is outside the cone
#: whatever the rounding (:func:`_spot_cone_points`; a cosine's rounding error is ~1e-16)
_CONE_MARGIN = 1e-9


def _spot_cone_points(light: Light, P: np.ndarray) -> Optional[np.ndarray]:
    """The indices of the points where a spot light's factor may be non-zero (None: most or all).

    spot = 0 where c = -L.A_s < cos(theta_c) (:func:`.factors.spot_factor`); here c is estimated as
    -(v.A_s)/|v| (v = position - p) and a point is left out only where that lies _CONE_MARGIN below the
    cutoff cosine, so the left-out points have spot = 0 there too; points within 2e-12 m of the light
    (the d = 0 rule: L := N) are always kept.  The caller evaluates the light at the kept points only,
    which gives the same values (per-point arithmetic) and adds the same exact 0 elsewhere."""
    cos_c = spot_cutoff_cosine(light)
    if cos_c is None:
        return None
    axis = unit(light.direction, "spot direction", light)
    v = np.asarray(light.position, np.float64)[:, None] - P.T   # by component (dot_t)
    vv = dot_t(v, v)
    keep = -dot_t(v, axis[:, None]) >= (cos_c - _CONE_MARGIN) * np.sqrt(vv)
    keep |= vv < (2.0 * D_ZERO) ** 2
    idx = np.flatnonzero(keep)
    return None if idx.size > 0.5 * P.shape[0] else idx


def _safe_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a * b with 0 * inf := 0 (the d = 0 rule)."""
    with np.errstate(invalid="ignore"):
        return np.where((a == 0) | (b == 0), 0.0, a * b)


class _MaterialArrays:
    """Per-point material coefficients gathered from a table by index."""

    def __init__(self, materials: Sequence[Material], index: np.ndarray) -> None:
        if len(materials) == 0:
            raise SceneError("no materials to shade with")
        index = np.asarray(index, np.int64)
        if index.size and (index.min() < 0 or index.max() >= len(materials)):
            raise SceneError(f"material index out of range 0..{len(materials) - 1}")
        tab = lambda f: np.array([f(m) for m in materials], np.float64)  # noqa: E731
        self.ka = tab(lambda m: m.ka)[index]
        self.kd = tab(lambda m: m.kd)[index]
        self.ks = tab(lambda m: m.ks)[index]
        self.e = tab(lambda m: m.emission)[index]
        self.n = tab(lambda m: m.exponent)[index]
        self.blinn = np.array([m.lobe == "blinn" for m in materials], bool)[index]
        if np.any(self.n < 0) or not np.all(np.isfinite(self.n)):
            raise SceneError("specular exponent must be finite and >= 0")
        self._materials, self._index = materials, index

    def apply_textures(self, uvs: Optional[np.ndarray]) -> None:
        """kd / ka from the textures at ``uvs`` (K, 2) where a point's material is textured."""
        for k, mat in enumerate(self._materials):
            if not mat.textured:
                continue
            sel = np.nonzero(self._index == k)[0]
            if sel.size == 0:
                continue
            if uvs is None:
                raise SceneError(f"material {mat.name} is textured: shading needs texture coordinates (uvs)")
            uv = uvs[sel]
            if mat.kd_texture is not None:
                self.kd[sel] = lookup(mat.kd_texture, uv)
            if mat.ka_texture is not None:
                self.ka[sel] = self.kd[sel] if mat.ka_texture == mat.kd_texture else lookup(mat.ka_texture, uv)


def shade(scene: Scene, points: np.ndarray, normals: np.ndarray, material_ids: np.ndarray, *,
          mode: Optional[str] = None, materials: Optional[Sequence[Material]] = None,
          shadow_epsilon: Optional[float] = None, max_tests: int = DEFAULT_MAX_TESTS,
          uvs: Optional[np.ndarray] = None, with_error: bool = False, order: Optional[int] = None,
          signed_error: bool = False, terms: bool = False, light_terms: Optional[list] = None,
          float32_origins: bool = False):
    """Colour at every point: (K, 3) float64 (module docstring; docs/model.md §2, §3).

    points (K, 3), normals (K, 3) (normalised here), material_ids (K,) into
    ``materials`` (default ``scene.materials``).  mode: 'classic' or
    'physical' (default ``scene.light_model.mode``).  uvs: (K, 2) texture
    coordinates, needed where a point's material is textured.  with_error: return
    (colour, error estimate) where the error is the quadrature estimate of the extended
    sources (:mod:`.area`; 0 in classic mode and for delta lights); order: their quadrature order;
    signed_error: the signed refinement I_2n - I_n instead of its absolute value (:func:`.area.direct`).
    float32_origins: the extended sources' shadow rays start where a float32 renderer starts them
    (:func:`.area.direct`; a diagnosis, not the model).
    terms (docs/model.md §9): return a dict instead: ``total`` (the colour) and its parts (K, 3).
    Classic, :data:`TERMS`, unclamped: ``emission`` e, ``ambient`` ka*A + sum_i att_i spot_i ka Ca_i,
    ``diffuse`` sum_i att_i spot_i Cd_i kd (L_i.N) and ``specular`` sum_i att_i spot_i Cs_i ks S_i
    (both only where lit).  Physical, :data:`PHYSICAL_TERMS`: ``emission`` (e where seen), ``diffuse``
    sum_i kd/pi (wi.N) Li_i V_i, ``specular`` the lobe's part of the same sum, and ``extended`` (the
    area lights, DistantLight cones and dome) when the scene has one.  with_error adds ``error``.
    light_terms (physical only): a list that receives each delta light's own unshadowed term and its
    two-ray visibility per point instead of their sum (:func:`_physical`; the returned colour is then
    the emission and extended sources alone).
    """
    P = np.asarray(points, np.float64).reshape(-1, 3)
    N = np.asarray(normals, np.float64).reshape(-1, 3)
    if N.shape != P.shape:
        raise SceneError(f"{P.shape[0]} points but {N.shape[0]} normals")
    ln = np.linalg.norm(N, axis=-1, keepdims=True)
    if np.any(~(ln > 0)):
        raise SceneError("a shading normal is zero or not finite")
    N = N / ln
    mats = scene.materials if materials is None else tuple(materials)
    m = _MaterialArrays(mats, np.asarray(material_ids).reshape(-1))
    if m.ka.shape[0] != P.shape[0]:
        raise SceneError(f"{P.shape[0]} points but {m.ka.shape[0]} material ids")
    if uvs is not None:
        uvs = np.asarray(uvs, np.float64).reshape(-1, 2)
        if uvs.shape[0] != P.shape[0]:
            raise SceneError(f"{P.shape[0]} points but {uvs.shape[0]} uvs")
    m.apply_textures(uvs)
    scene = tints_split(scene)   # focusTint: docs/model.md §2, a sum of two lights
    mode = scene.light_model.mode if mode is None else mode
    eps = SHADOW_EPS_REL * scene_scale(scene) if shadow_epsilon is None else float(shadow_epsilon)
    if mode == "classic":
        out = _classic(scene, P, N, m, eps, max_tests, terms)
        if terms:
            return {**out, "error": np.zeros_like(out["total"])} if with_error else out
        return (out, np.zeros_like(out)) if with_error else out
    if mode == "physical":
        parts: Optional[dict] = {} if terms else None
        out, err = _physical(scene, P, N, m, eps, max_tests, order, signed_error, parts, light_terms,
                             float32_origins)
        if terms:
            res = {"total": out, **parts}
            return {**res, "error": err} if with_error else res
        return (out, err) if with_error else out
    raise SceneError(f"unknown mode {mode!r} (classic or physical)")


def _scale_t(factor: np.ndarray, x: np.ndarray) -> np.ndarray:
    """factor * x for x by component (3, K) and factor (K,), with 0 * inf := 0 (the d = 0 rule) only where
    it can occur."""
    if np.all(np.isfinite(factor)):
        return factor * x
    return _safe_mul(factor, x)


def _add_cols(acc: np.ndarray, g, x: np.ndarray) -> None:
    """acc[:, g] += x for (3, K) ``acc`` (``g`` a slice or distinct indices)."""
    if isinstance(g, slice):
        acc[:, g] += x
    else:
        acc[:, g] = np.take(acc, g, axis=1) + x


def _powered(base: np.ndarray, n: np.ndarray) -> np.ndarray:
    """max(0, min(base, 1))^n with 0^0 = 1 (numpy's 0.0 ** 0.0 == 1)."""
    return np.power(np.clip(base, 0.0, 1.0), n)


def _lobe_power(base: np.ndarray, n: np.ndarray, specular: np.ndarray) -> np.ndarray:
    """A stand-in for :func:`_powered` that gives ks * (norm * it) the same value at every point, with
    np.power (~100 multiplies' time) only where that needs it.  x = max(0, min(base, 1)):

    - x = 0 and n > 0: 0^n = 0 exactly, set as such;
    - ``specular`` False (every channel of ks is 0) and x finite: x^n is finite and >= 0, so
      ks * (norm * x^n) = 0 * finite = 0 for any such value: 0 is used (norm is finite, n finite >= 0);
    - elsewhere (some ks != 0 with x > 0 or n = 0; x NaN, which ks = 0 does not cancel): np.power."""
    x = np.clip(base, 0.0, 1.0)
    need = specular & ((x > 0.0) | (n == 0.0))
    need |= np.isnan(x)
    if need.all():
        return np.power(x, n)
    out = np.zeros_like(x)
    idx = np.flatnonzero(need)
    if idx.size:
        out[idx] = np.power(x[idx], n[idx])
    return out


#: Physical mode culls the second shadow rays of point and spot lights against spheres by their cone
#: from the light (:func:`_sphere_cone_masks`) and against flat meshes by their plane's slab
#: (:func:`_plane_slab_masks`): the same answer; False: the caster's box cull alone.
SPHERE_CONES = True
#: Classic mode skips, per light, the points where it is exactly 0 (:func:`_classic`); False: every point.
CLASSIC_CULLING = True
#: Classic mode evaluates runs of consecutive culled point/spot lights together
#: (:meth:`_ClassicSums.add_run`: bitwise the per-light result); False: light by light.
CLASSIC_BATCH = True
#: (light, point) pairs evaluated per batch at most (bounded memory: about 40 doubles per pair).
_PAIR_BATCH = 1 << 18
#: Attenuation modes that are exactly 0 in float64 for d >= r (d/r >= 1 and d*d/(r*r) >= 1 by monotonic rounding).
_BOUNDED = ("linear", "quadratic", "smooth")


#: The parts of the classic model a ``terms`` reference returns (docs/model.md §9), in order.
TERMS = ("emission", "ambient", "diffuse", "specular")
#: The parts of the physical model's delta-light direct lighting (docs/model.md §9), in order.
PHYSICAL_TERMS = ("emission", "diffuse", "specular")


def _clean(x: np.ndarray) -> np.ndarray:
    """The unclamped guard of docs/model.md §7: NaN -> 0, then [0, float32 max]."""
    return np.clip(np.where(np.isnan(x), 0.0, x), 0.0, FLOAT32_MAX)


def _classic_lobe_base(L: np.ndarray, N: np.ndarray, E: np.ndarray, ndotl: np.ndarray, blinn: np.ndarray,
                       phong_any: bool, blinn_any: bool) -> np.ndarray:
    """The cosine the classic specular term raises to n (docs/model.md §2), per point: R.E with
    R = 2 (L.N) N - L (Phong), or N.H with H = (L + E) / |L + E| (Blinn, 0 where L + E = 0); only the
    lobes some point uses are computed (``phong_any``, ``blinn_any``)."""
    base = np.zeros(L.shape[0])
    if phong_any:
        # a cosine of unit vectors, clipped to [0, 1] by _powered as in the plugin
        re = 2.0 * ndotl * _dot(N, E) - _dot(L, E)
        base = re if not blinn_any else np.where(blinn, 0.0, re)
    if blinn_any:
        H = L + E
        hn = np.sqrt(_dot(H, H))
        nh = np.where(hn > 0, _dot(N, H) / np.where(hn > 0, hn, 1.0), 0.0)
        base = np.where(blinn, nh, base)
    return base


@dataclass
class _ShadowRays:
    """A light's shadow rays waiting for :meth:`_ClassicSums.flush`: at its points ``sel`` (indices into
    the light's points), the first ray from ``o1`` = p + eps*N over (eps, ``tmax``] and the second from
    ``o2`` = p + eps*L over t up to ``tmax2`` (the module docstring's two-ray rule), along ``dirs`` = L."""

    o1: np.ndarray
    dirs: np.ndarray
    tmax: np.ndarray
    sel: np.ndarray
    o2: np.ndarray
    tmax2: np.ndarray


@dataclass
class _LightAtPoints:
    """One light at its points ``idx`` (or every point): L, d (None: directional), att*spot, L.N, lit;
    ``rays``: its shadow rays, traced later (``lit`` is then cleared where they are blocked)."""

    light: Light
    idx: np.ndarray
    L: np.ndarray
    d: Optional[np.ndarray]
    factor: np.ndarray
    ndotl: np.ndarray
    lit: np.ndarray
    rays: Optional[_ShadowRays] = None


class _ClassicSums:
    """The light sums of classic mode at the points P (docs/model.md §2), light by light in scene order::

        D = sum_i w_d,i Cd_i,   S = sum_i w_s,i Cs_i,   A = sum_i att_i spot_i Ca_i

    with w_d = att*spot*(L.N) and w_s = att*spot*S_i where the light is lit (one-sided, unshadowed);
    :func:`_classic` adds kd*D + ks*S + ka*A to I once at the end (the same sum, fewer passes).  A sum
    that no material uses is not kept (None): the result is the same, the cost is not.

    - :meth:`add`: one light at every point, or at the points ``idx`` within its radius (culling);
    - :meth:`add_run`: consecutive culled point and spot lights together (every (light, point) pair in
      one set of numpy passes);
    - :meth:`flush`: with shadows, the waiting lights' shadow rays in one caster call (fewer, larger
      numpy passes), then their sums, in scene order.

    Each keeps the per-light loop's sums bitwise (tests/test_reference_culling.py,
    tests/test_reference_shadow_batch.py)."""

    def __init__(self, scene: Scene, P: np.ndarray, N: np.ndarray, E: np.ndarray, m: _MaterialArrays,
                 eps: float, max_tests: int) -> None:
        self.scene, self.shadows = scene, scene.light_model.shadows
        self.P, self.N, self.E, self.m, self.eps, self.max_tests = P, N, E, m, eps, max_tests
        self.spec_mask = np.any(m.ks != 0, axis=-1)   # only these points have a specular term
        self.specular = bool(self.spec_mask.any())
        self.blinn_any = bool((m.blinn & self.spec_mask).any())
        self.phong_any = bool((~m.blinn & self.spec_mask).any())
        self.n_uniform = self.specular and bool(np.all(m.n[self.spec_mask] == m.n[self.spec_mask][0]))
        self.ambient_any = bool(np.any(m.ka != 0))
        self.D = np.zeros(P.shape)
        self.A = np.zeros(P.shape) if self.ambient_any else None
        self.S = np.zeros(P.shape) if self.specular else None
        self.everything = np.arange(P.shape[0])
        self.pending: list[_LightAtPoints] = []
        self.pending_rays = 0

    def _exponent(self, at):
        """n at the points ``at`` (one float when every specular point has the same n)."""
        return float(self.m.n[self.spec_mask][0]) if self.n_uniform else self.m.n[at]

    def accumulate(self, x: _LightAtPoints) -> None:
        """Add the light ``x`` to D, S and A at its points."""
        m, idx, full = self.m, x.idx, x.idx is self.everything
        Ni = self.N if full else self.N[idx]
        factor, ndotl, lit, L = x.factor, x.ndotl, x.lit, x.L
        # factor is finite (the d = 0 rule), but 0 * inf := 0 is kept for safety
        wlit = _safe_mul(factor, np.where(lit, 1.0, 0.0)) if not np.all(np.isfinite(factor)) else factor * lit
        dterm = np.multiply.outer(wlit * ndotl, np.asarray(x.light.diffuse_color, np.float64))
        if full:
            self.D[...] += dterm
        else:
            self.D[idx] += dterm
        if self.specular:
            sp = np.nonzero(self.spec_mask if full else self.spec_mask[idx])[0]
            if sp.size:
                at = sp if full else idx[sp]
                base = _classic_lobe_base(L[sp], Ni[sp], self.E[at], ndotl[sp], m.blinn[at], self.phong_any,
                                          self.blinn_any)
                self.S[at] += np.multiply.outer(_powered(base, self._exponent(at)) * wlit[sp],
                                                np.asarray(x.light.specular_color, np.float64))
        Ca = np.asarray(x.light.ambient, np.float64)
        if self.ambient_any and np.any(Ca != 0):
            if full:
                self.A[...] += np.multiply.outer(factor, Ca)
            else:
                self.A[idx] += np.multiply.outer(factor, Ca)

    def add(self, light: Light, idx: np.ndarray) -> None:
        """The light at the points ``idx`` (``self.everything``: all): its geometry, att*spot and, with
        shadows, its shadow rays where it adds something (never at d = 0: nothing lies between)."""
        full = idx is self.everything
        Pi, Ni = (self.P, self.N) if full else (self.P[idx], self.N[idx])
        L, d = _light_geometry(light, Pi, Ni)
        factor = np.ones(Pi.shape[0]) if d is None else attenuation(light, d)
        if light.kind == "spot":
            factor = _safe_mul(factor, spot_factor(light, L))
        if light.ies is not None:
            factor = _safe_mul(factor, ies_toward(light, L))
        ndotl = _dot(L, Ni)
        x = _LightAtPoints(light, idx, L, d, factor, ndotl, ndotl > 0)
        if self.shadows:
            active = x.lit & (factor != 0)
            if d is not None:
                active &= d > 0
            sel = np.nonzero(active)[0]
            if sel.size:
                eps = self.eps
                tmax = np.full(sel.size, np.inf) if d is None else np.maximum(d[sel] - eps, eps)
                tmax2 = np.full(sel.size, np.inf) if d is None else np.maximum(d[sel] - 2.0 * eps, eps)
                x.rays = _ShadowRays(Pi[sel] + eps * Ni[sel], L[sel], tmax, sel, Pi[sel] + eps * L[sel], tmax2)
                self.pending_rays += sel.size
        self.pending.append(x)
        if self.pending_rays >= _SHADOW_BATCH or not self.shadows:
            self.flush()

    def flush(self) -> None:
        """Trace the waiting lights' shadow rays in one caster call, then accumulate them in order."""
        with_rays = [x for x in self.pending if x.rays is not None]
        if self.shadows and self.pending_rays:
            o = np.concatenate([x.rays.o1 for x in with_rays])
            dirs = np.concatenate([x.rays.dirs for x in with_rays])
            tmax = np.concatenate([x.rays.tmax for x in with_rays])
            if self.scene.shapes:
                o2 = np.concatenate([x.rays.o2 for x in with_rays])
                tmax2 = np.concatenate([x.rays.tmax2 for x in with_rays])
                blocked = _shadow_blocked(self.scene.shapes, o, o2, dirs, tmax, tmax2, self.eps, self.max_tests)
            else:
                blocked = np.zeros(o.shape[0], bool)
            k = 0
            for x in with_rays:
                nrays = x.rays.o1.shape[0]
                x.lit[x.rays.sel] &= ~blocked[k:k + nrays]
                k += nrays
        for x in self.pending:
            self.accumulate(x)
        self.pending.clear()
        self.pending_rays = 0

    def add_run(self, run: list) -> None:
        """Consecutive culled point/spot lights ``run`` [(light, idx)], evaluated together: every
        (light, point) pair in one set of numpy passes, with the per-light code's operations (the same
        elementwise expressions and row-wise dot products; a spot's cosine -L.A_s by the same matmul
        per light; attenuation and cone per group of lights sharing their parameters), and the sums
        accumulated with ``np.add.at`` in pair order, i.e. light by light in scene order at every point:
        bitwise the per-light loop's result, without its per-light numpy overhead."""
        m, eps, shapes = self.m, self.eps, self.scene.shapes
        lights_ = [l for l, _ in run]
        counts = np.array([i.size for _, i in run], np.int64)
        starts = np.cumsum(counts) - counts
        pi = np.concatenate([i for _, i in run])
        li = np.repeat(np.arange(len(run)), counts)
        Pi, Ni = self.P[pi], self.N[pi]
        v = np.array([l.position for l in lights_], np.float64)[li] - Pi
        d = np.sqrt(np.einsum("ij,ij->i", v, v))
        zero = d < D_ZERO  # the d = 0 rule of _light_geometry
        if zero.any():
            L = np.where(zero[:, None], Ni, v / np.where(zero, 1.0, d)[:, None])
            d = np.where(zero, 0.0, d)
        else:
            L = v / d[:, None]
        factor = np.empty(pi.size)
        group: dict = {}
        gid = np.array([group.setdefault((l.attenuation, float(l.radius)), len(group)) for l in lights_])
        for g in group.values():
            sel = np.nonzero(gid[li] == g)[0]
            factor[sel] = attenuation(lights_[int(np.argmax(gid == g))], d[sel])
        spots = [k for k, l in enumerate(lights_) if l.kind == "spot"]
        if spots:
            c = np.empty(pi.size)
            cone: dict = {}
            cid = np.full(len(run), -1)
            for k in spots:
                l = lights_[k]
                if is_shaped(l):
                    axis = unit(l.direction, "spot direction", l)
                    c[starts[k]:starts[k] + counts[k]] = -(L[starts[k]:starts[k] + counts[k]].copy() @ axis)
                cid[k] = cone.setdefault((l.cutoff_angle >= 180.0, float(l.cutoff_angle), float(l.spot_exponent),
                                          float(l.softness)), len(cone))
            sf = np.empty(pi.size)
            for g in cone.values():
                sel = np.nonzero(cid[li] == g)[0]
                sf[sel] = spot_of_cosine(lights_[int(np.argmax(cid == g))], c[sel])
            sel = np.nonzero(cid[li] >= 0)[0]
            factor[sel] = _safe_mul(factor[sel], sf[sel])
        ndotl = _dot(L, Ni)
        lit = ndotl > 0
        if self.shadows and shapes:
            sel = np.nonzero(lit & (factor != 0) & (d > 0))[0]
            for k0 in range(0, sel.size, _SHADOW_BATCH):
                s_ = sel[k0:k0 + _SHADOW_BATCH]
                tmax = np.maximum(d[s_] - eps, eps)
                tmax2 = np.maximum(d[s_] - 2.0 * eps, eps)
                first = occluded(shapes, Pi[s_] + eps * Ni[s_], L[s_], t_min=eps, t_max=tmax,
                                 max_tests=self.max_tests)
                t_min2 = np.where(first, eps, SELF_HIT_EPS * eps)
                blocked = occluded(shapes, Pi[s_] + eps * L[s_], L[s_], t_min=t_min2,
                                   t_max=np.maximum(tmax2, t_min2), max_tests=self.max_tests)
                lit[s_] &= ~blocked
        # accumulate(): wlit per light (the 0 * inf rule where a light's factor is not all finite)
        finite = np.isfinite(factor)
        with np.errstate(invalid="ignore"):
            wlit = factor * lit
            if not finite.all():
                bad = np.zeros(len(run), bool)
                bad[li[~finite]] = True
                wlit = np.where(bad[li], _safe_mul(factor, np.where(lit, 1.0, 0.0)), wlit)
        Cd = np.array([l.diffuse_color for l in lights_], np.float64)[li]
        np.add.at(self.D, pi, (wlit * ndotl)[:, None] * Cd)
        if self.specular:
            sp = np.nonzero(self.spec_mask[pi])[0]
            if sp.size:
                ip = pi[sp]
                base = _classic_lobe_base(L[sp], Ni[sp], self.E[ip], ndotl[sp], m.blinn[ip], self.phong_any,
                                          self.blinn_any)
                Cs = np.array([l.specular_color for l in lights_], np.float64)[li[sp]]
                np.add.at(self.S, ip, (_powered(base, self._exponent(ip)) * wlit[sp])[:, None] * Cs)
        if self.ambient_any:
            Ca = np.array([l.ambient for l in lights_], np.float64)
            has = np.any(Ca != 0, axis=1)[li]
            if has.any():
                np.add.at(self.A, pi[has], factor[has][:, None] * Ca[li[has]])


def _classic(scene: Scene, P, N, m: _MaterialArrays, eps: float, max_tests: int, terms: bool = False):
    """I at the points P (docs/model.md §2): e + ka*A + the light sums (:class:`_ClassicSums`), clamped
    and guarded (docs/model.md §7); ``terms``: also its parts (docs/model.md §9)."""
    lm = scene.light_model
    E = eye_vectors(scene.camera, P, local=lm.local_viewer)
    if lm.two_sided:
        N = np.where((_dot(N, E) < 0)[:, None], -N, N)
    I = m.e + m.ka * np.asarray(lm.ambient, np.float64)
    sums = _ClassicSums(scene, P, N, E, m, eps, max_tests)
    # Exact culling (docs/model.md §2): a linear/quadratic/smooth light is exactly 0 at d >= r, so it
    # is evaluated only at the points within r of it (adding an exact 0 elsewhere changes nothing).
    bounded = [l for l in scene.lights if l.kind != "directional" and l.attenuation in _BOUNDED]
    bounded_ids = {id(l) for l in bounded}
    bins = near = None
    if CLASSIC_CULLING and bounded and P.shape[0] > 64:
        bins = PointBins(P, float(np.median([float(l.radius) for l in bounded])))
        # the points within r of each bounded light, in the loop's order, found for many lights at once
        near = bins.within_each(np.array([l.position for l in bounded], np.float64).reshape(-1, 3),
                                np.array([float(l.radius) for l in bounded], np.float64))
    run: list = []   # consecutive culled point/spot lights not yet evaluated (add_run)
    run_pairs = 0
    for light in scene.lights:
        idx = sums.everything
        if bins is not None and id(light) in bounded_ids:
            if not float(light.radius) > 0:
                attenuation(light, np.zeros(1))   # the radius error, as without culling
            idx = next(near)
            if idx.size == 0:
                continue
            if CLASSIC_BATCH and light.kind in ("point", "spot") and light.ies is None:
                if sums.pending:
                    sums.flush()  # the lights before the run accumulate first (scene order)
                run.append((light, idx))
                run_pairs += idx.size
                if run_pairs >= _PAIR_BATCH:
                    sums.add_run(run)
                    run, run_pairs = [], 0
                continue
        if run:
            sums.add_run(run)
            run, run_pairs = [], 0
        sums.add(light, idx)
    if run:
        sums.add_run(run)
    sums.flush()
    D, A, S, spec_mask = sums.D, sums.A, sums.S, sums.spec_mask
    parts = {}
    with np.errstate(invalid="ignore"):  # inf * 0 -> NaN is mapped to 0 below, as before
        if terms:
            # the same products as the sum below, kept apart (docs/model.md §9)
            parts["emission"] = m.e.copy()
            parts["ambient"] = m.ka * np.asarray(lm.ambient, np.float64) + (m.ka * A if A is not None else 0.0)
            parts["diffuse"] = m.kd * D
            parts["specular"] = np.zeros(P.shape)
            if S is not None:
                parts["specular"][spec_mask] = m.ks[spec_mask] * S[spec_mask]
        I += m.kd * D
        if A is not None:
            I += m.ka * A
        if S is not None:
            I[spec_mask] += m.ks[spec_mask] * S[spec_mask]
    # hard case: no Inf/NaN out (docs/model.md §7): [0, 1] when clamping, else [0, float32 max], NaN -> 0
    I = np.where(np.isnan(I), 0.0, I)
    I = np.clip(I, 0.0, 1.0 if lm.clamp else FLOAT32_MAX)
    if not terms:
        return I
    return {"total": I, **{k: _clean(parts[k]) for k in TERMS}}


@dataclass
class _DeltaShadowRays:
    """A delta light's shadow rays waiting for :meth:`_PhysicalDeltaSums.flush`, at its points ``sel``
    (indices into the light's points; ``points``: into all points, whose p + eps*N starts the first
    ray): the second rays' origins p + eps*wi and directions wi, (3, n) by component, the distances to
    the light (inf: directional) and, with the sphere and slab culls, their mask rows (else None)."""

    sel: np.ndarray
    points: np.ndarray
    o2: np.ndarray
    dirs: np.ndarray
    dist: np.ndarray
    cone: Optional[np.ndarray] = None


@dataclass
class _DeltaAtPoints:
    """A delta light at its points ``pts`` (None: all): wi (3, K_l), the falloff times the spot factor,
    wi.N and where it adds something (front, lit, factor != 0; cleared where its shadow rays are
    blocked); ``unshadowed``: ``active`` before the shadow rays (light_terms only)."""

    light: Light
    pts: Optional[np.ndarray]
    wi: np.ndarray
    factor: np.ndarray
    cos_i: np.ndarray
    active: np.ndarray
    rays: Optional[_DeltaShadowRays] = None
    unshadowed: Optional[np.ndarray] = None


class _PhysicalDeltaSums:
    """L_o of the delta lights at the points P (docs/model.md §3), light by light in scene order::

        L_o += f(wi, wo) (wi.N) C_i / d_i^2 * spot_i * V_i

    with f = kd/pi + ks (n+2)/(2 pi) max(0, R(wi).wo)^n (Blinn: its own normalisation) after the energy
    rule, where the point faces the camera and the light (one-sided unless two-sided) and V_i the
    two-ray visibility of the module docstring.  Vectors and colours are kept by component, (3, K)
    (see :func:`.caster.dot_t`); the same arithmetic.

    - :meth:`add`: one light (its cone's points only for a spot);
    - :meth:`flush`: the waiting lights' shadow rays in one caster call (fewer, larger numpy passes),
      then their terms in scene order, so the sums are unchanged;
    - ``parts`` (the terms of docs/model.md §9) and ``light_terms`` (:func:`delta_light_terms`) as
      for :func:`_physical`."""

    def __init__(self, scene: Scene, P, N, wo, front, m: _MaterialArrays, Lo, eps: float, max_tests: int,
                 extra: Optional[Callable], parts: Optional[dict], light_terms: Optional[list]) -> None:
        self.scene, self.m, self.eps, self.max_tests, self.extra = scene, m, eps, max_tests, extra
        self.parts, self.light_terms, self.front = parts, light_terms, front
        kd, ks = energy_scaled(m.kd, m.ks)
        self.kd, self.ks = kd, ks
        self.specular = bool(np.any(ks != 0))
        self.blinn_any = bool(m.blinn.any())
        self.norm = np.where(m.blinn, blinn_normalisation(m.n), (m.n + 2.0) / (2.0 * math.pi))
        self.PT, self.NT, self.woT = (np.ascontiguousarray(x.T) for x in (P, N, wo))
        self.LoT = np.ascontiguousarray(Lo.T)
        self.f_diffuse = np.ascontiguousarray((kd / math.pi).T)
        self.ksT = np.ascontiguousarray(ks.T)
        self.diffT = np.zeros(self.PT.shape) if parts is not None else None
        self.specT = np.zeros(self.PT.shape) if parts is not None else None
        self.ndotwo = dot_t(self.NT, self.woT) if self.specular else None
        # where the lobe's power is needed (_lobe_power)
        self.ks_any = np.any(ks != 0, axis=1) if self.specular else None
        # light-independent: the first shadow ray's origin p + eps*N (the module docstring's rule)
        self.PN = P + eps * N if scene.shapes else None
        # the spheres' cull of the second shadow rays (point and spot lights: :func:`_sphere_cone_masks`)
        self.cones = _sphere_cone_setup(scene, P) if scene.shapes and SPHERE_CONES else None
        # and the flat meshes' (:func:`_plane_slab_masks`); with both, no shape needs the caster's boxes
        self.slabs = _plane_slab_setup(scene, P) if scene.shapes and SPHERE_CONES else None
        self.culled = (self.cones[0] if self.cones else []) + (self.slabs[0] if self.slabs else [])
        self.pending: list[_DeltaAtPoints] = []
        self.pending_rays = 0

    @staticmethod
    def _cols(a: np.ndarray, idx) -> np.ndarray:
        return a[:, idx] if isinstance(idx, slice) else np.take(a, idx, axis=-1)

    def accumulate(self, x: _DeltaAtPoints) -> None:
        """Add the light ``x``'s term where it adds something (front, lit, unblocked, factor != 0):
        elsewhere the product is an exact 0 (f, C and factor are finite), and adding it changed
        nothing.  Most points: the whole arrays, no gathers.  With ``unshadowed`` (light_terms only)
        the term is recorded there instead of summed (the same per-point values)."""
        m, cols, specular = self.m, self._cols, self.specular
        active, cos_i = x.active, x.cos_i
        loc = np.flatnonzero(active if x.unshadowed is None else x.unshadowed)
        if loc.size == 0:
            return
        if x.unshadowed is None and x.pts is None and loc.size > 0.5 * active.size:
            loc = g = slice(None)
            w = cos_i * active
        else:
            g = loc if x.pts is None else x.pts[loc]
            w = cos_i[loc]   # cos_i * active where active
        C = np.asarray(x.light.color, np.float64)[:, None]
        fd = cols(self.f_diffuse, g)
        f = fd
        if specular:
            # Phong: max(0, R(wi).wo)^n; Blinn (the BSDF's lobe = blinn): max(0, N.H)^n
            wi_a, wo_a = cols(x.wi, loc), cols(self.woT, g)
            base = 2.0 * w * self.ndotwo[g] - dot_t(wi_a, wo_a)
            if self.blinn_any:
                H = wi_a + wo_a
                hn = np.sqrt(dot_t(H, H))
                base = np.where(m.blinn[g], np.where(hn > 0, dot_t(cols(self.NT, g), H) / np.where(hn > 0, hn, 1.0),
                                                     0.0), base)
            sf = cols(self.ksT, g) * (self.norm[g] * _lobe_power(base, m.n[g], self.ks_any[g]))
            f = f + sf
        fa = x.factor[loc]
        term = _scale_t(fa, f * w * C)
        if x.unshadowed is not None:
            self.light_terms.append((x.light, g, np.ascontiguousarray(term.T), active[loc]))
            return
        _add_cols(self.LoT, g, term)
        if self.parts is not None:
            # the same product with f's diffuse part alone; specular = the rest of f (docs/model.md §9)
            _add_cols(self.diffT, g, _scale_t(fa, fd * w * C))
            if specular:
                _add_cols(self.specT, g, _scale_t(fa, sf * w * C))

    def flush(self) -> None:
        """Trace the waiting lights' shadow rays in one caster call, then accumulate them in order."""
        traced = [x for x in self.pending if x.rays is not None]
        if traced:
            eps = self.eps

            def joined(name: str, axis: int = 0) -> np.ndarray:
                # one light's arrays as they are (a light with many rays is traced alone: no copy)
                parts_k = [getattr(x.rays, name) for x in traced]
                return parts_k[0] if len(parts_k) == 1 else np.concatenate(parts_k, axis=axis)
            ray_pts = joined("points")
            # (3, n) by component; the caster takes the (n, 3) views
            o2, dirs = joined("o2", 1).T, joined("dirs", 1).T
            dist = joined("dist")
            tmax1 = np.maximum(dist - eps, eps)
            tmax2 = np.maximum(dist - 2.0 * eps, eps)
            cone = (self.culled, joined("cone", 1)) if all(x.rays.cone is not None for x in traced) else None
            PN = self.PN
            blocked = _shadow_blocked(self.scene.shapes, lambda i: np.take(PN, np.take(ray_pts, i), axis=0), o2,
                                      dirs, tmax1, tmax2, eps, self.max_tests, cone)
            if self.extra is not None:
                # blockers that are not scene shapes cannot be the point's own surface: the first ray decides
                blocked |= self.extra(np.take(PN, ray_pts, axis=0), np.ascontiguousarray(dirs), eps, tmax1)
            k = 0
            for x in traced:
                s_ = x.rays.sel
                x.active[s_] &= ~blocked[k:k + s_.size]
                k += s_.size
        for x in self.pending:
            self.accumulate(x)
        self.pending.clear()
        self.pending_rays = 0

    def add(self, light: Light) -> None:
        """A point, spot or ideal directional light: its falloff, spot factor and, where it adds
        something, its shadow rays (never at d = 0: nothing lies between)."""
        scene, eps, PT, NT = self.scene, self.eps, self.PT, self.NT
        pts = _spot_cone_points(light, PT.T) if light.kind == "spot" else None
        if pts is not None and pts.size == 0:
            return   # no point in the cone: the light adds an exact 0 everywhere
        Pl, Nl, fr = (PT, NT, self.front) if pts is None else (np.take(PT, pts, axis=1), np.take(NT, pts, axis=1),
                                                                 self.front[pts])
        wi, d = _light_geometry_t(light, Pl, Nl)
        if d is None:
            factor = np.ones(Pl.shape[1])
        else:
            de = np.maximum(d, D_ZERO)  # the d = 0 rule's d_eff, as in classic inverse_square
            factor = 1.0 / (de * de)
        if light.kind == "spot":
            axis = unit(light.direction, "spot direction", light)
            factor = _safe_mul(factor, spot_of_cosine(light, -dot_t(wi, axis[:, None])))
        if light.ies is not None:
            factor = _safe_mul(factor, ies_toward(light, wi.T))
        cos_i = dot_t(wi, Nl)
        active = fr & (cos_i > 0) & (factor != 0)
        traced = active if d is None else active & (d > 0)
        sel = np.flatnonzero(traced) if scene.shapes else np.zeros(0, np.int64)
        rays = None
        if sel.size:
            # the second ray from p + eps*L (the first, from p + eps*N, is PN's); directional: t up to inf
            gs = sel if pts is None else pts[sel]
            wi_s = np.take(wi, sel, axis=1)
            o2 = np.take(Pl, sel, axis=1)
            o2 += eps * wi_s
            rays = _DeltaShadowRays(sel, gs, o2, wi_s, np.full(sel.size, np.inf) if d is None else d[sel])
            if self.culled and d is not None:
                q = np.asarray(light.position, np.float64)
                rows = [_sphere_cone_masks(self.cones, q, wi_s.T, rays.dist, eps)] if self.cones else []
                rows += [_plane_slab_masks(self.slabs, gs, wi_s.T, rays.dist, eps)] if self.slabs else []
                rays.cone = rows[0] if len(rows) == 1 else np.concatenate(rows)
        if sel.size >= _SHADOW_ALONE and self.pending:
            self.flush()   # the light's rays are enough for one caster call of their own
        self.pending_rays += sel.size
        self.pending.append(_DeltaAtPoints(light, pts, wi, factor, cos_i, active, rays,
                                           None if self.light_terms is None else active.copy()))
        if self.pending_rays >= _SHADOW_BATCH or sel.size >= _SHADOW_ALONE or \
                sum(x.cos_i.size for x in self.pending) >= _PENDING_POINTS:
            self.flush()


def _physical(scene: Scene, P, N, m: _MaterialArrays, eps: float, max_tests: int,
              order: Optional[int] = None, signed: bool = False,
              parts: Optional[dict] = None, light_terms: Optional[list] = None,
              float32_origins: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """L_o and its error estimate; ``parts`` (a dict, filled in): the terms of docs/model.md §9
    (emission, diffuse kd/pi, specular lobe, each summed over the delta lights; extended sources).

    The emission where the point faces the camera, the delta lights (:class:`_PhysicalDeltaSums`), then
    the extended sources (:func:`.area.direct`, with its error estimate).

    ``light_terms`` (a list, filled in; :func:`delta_light_terms`): per delta light that adds something
    unshadowed, (light, g, value, unblocked): the points g where it does, the term
    f (wi.N) Li added there without the shadow rays (K_g, 3; the same per-point arithmetic as the sum's)
    and whether the two-ray rule leaves it unblocked (K_g,) bool."""
    lm = scene.light_model
    srcs = area.sources(scene)
    extra = area.blocker(srcs) if srcs else None  # area lights are opaque shapes for the delta lights too
    wo = view_vectors(scene.camera, P)
    front = _dot(N, wo) > 0
    if lm.two_sided:
        N = np.where(front[:, None], N, -N)
        front = np.ones_like(front)
    Lo = np.where(front[:, None], m.e, 0.0)   # a one-sided emitter is dark from behind
    if parts is not None:
        parts.update(emission=Lo.copy())
    sums = _PhysicalDeltaSums(scene, P, N, wo, front, m, Lo, eps, max_tests, extra, parts, light_terms)
    for light in scene.lights:
        if light.area is not None or (light.kind == "directional" and light.angle > 0.0):
            continue  # an extended source: integrated by .area below
        sums.add(light)
    sums.flush()
    Lo = np.ascontiguousarray(sums.LoT.T)
    if parts is not None:
        parts.update(diffuse=np.ascontiguousarray(sums.diffT.T), specular=np.ascontiguousarray(sums.specT.T))
    err = np.zeros_like(Lo)
    if srcs:
        sh = area.Shading(P=P, N=N, wo=wo, front=front, kd=sums.kd, ks=sums.ks, n=m.n, blinn=m.blinn,
                          norm=sums.norm)
        add, err = area.direct(scene, sh, eps=eps, order=order or area.DEFAULT_ORDER, max_tests=max_tests,
                               srcs=srcs, signed=signed, float32_origins=float32_origins)
        Lo = Lo + add
        if parts is not None:
            parts["extended"] = add
    return Lo, err
