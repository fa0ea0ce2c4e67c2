"""Shadow rays traced where a float32 renderer traces them: which disagreements are visibility (docs/model.md §5, §7).

A float32 renderer cannot start a shadow ray at its hit point p: p is known to float32 precision
only, so the ray's end at p is a point offset off the surface, Mitsuba's ``offset_p``::

    e = p + delta(p) * n,    delta(x) = (1 + max_i |x_i|) * RAY_EPSILON,    RAY_EPSILON = 1500 * 2^-24

(n the surface normal, on the light's side).  The shadow ray of a point or spot light (``phong_direct``
and ``phong_local``, phong_plugin/shadow_ray.py) starts at the light x_l, where Mitsuba's float32 sphere
test is exact to rounding, and runs toward e over t in [delta(x_l), |e - x_l| - delta(p)/2]; a
directional light's ray starts at e (Mitsuba's ``spawn_ray``) and is unbounded.  The reference's own
rule (:mod:`.shading`, the two-ray rule) decides on the exact segment from p, to within
eps = 1e-5 x the scene scale.  delta grows with |p|: 0.9 mm at 9 m from the origin, where eps is
0.23 mm in a 23 m scene.  A shadow ray whose segment passes within about delta of an occluder's
silhouette can therefore be blocked in one and free in the other; on a receiver lit at incidence
angle theta that is a band about delta / cos(theta) wide (in the receiver's plane) along every shadow
boundary, one boundary per light and occluder.  With every light lighting every point (physical mode,
1/d^2 unbounded) the number of such bands in an image grows with the number of lights, so no fixed
fraction of pixels can bound it.

:func:`float32_origin_reference` is the reference at given points with every delta light's
visibility decided by that float32 shadow ray instead (everything else, the shading and the light
sums, as :func:`.shading.shade`).  A render pixel that disagrees with the reference but agrees with
this one differs from the model only by which side of a silhouette a shadow ray's end lies within
delta of the surface: the float32-versus-float64 visibility ambiguity of docs/model.md §5, found
pixel by pixel (:func:`scenecompiler.validation.passrule.judge`) rather than estimated.

Written from docs/model.md §7 "Visibility ambiguity" (the float32 ray rule is stated there); independent of phong_plugin.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

import numpy as np

from ..util.errors import SceneError
from ..model import BLACK, Scene
from . import area
from .camera import rays_from_film, stratum_offsets
from .caster import DEFAULT_MAX_TESTS, cast, occluded, scene_scale
from .constants import D_ZERO, FLOAT32_MAX, SHADOW_EPS_REL
from .float32 import float32_offset, float32_origin
from .shading import shade

__all__ = ["float32_origin_reference", "light_segments", "float32_origin_pixels"]

def light_segments(targets: np.ndarray, P: np.ndarray, N: np.ndarray):
    """The float32 renderer's shadow rays of point or spot lights at ``targets`` (K, 3) from the points
    P (K, 3) with normals N (module docstring): (origins, unit directions, t_min, t_max, far), each ray
    from the light x_l toward e = float32_origin(p), over t in [delta(x_l), |e - x_l| - delta(p)/2];
    ``far``: d = |x_l - p| >= D_ZERO and e != x_l (elsewhere nothing lies between, docs/model.md §7)."""
    v = targets - P
    d = np.sqrt(np.einsum("ij,ij->i", v, v))
    e = float32_origin(P, N, v)
    w = e - targets
    dist = np.sqrt(np.einsum("ij,ij->i", w, w))
    far = (d >= D_ZERO) & (dist > 0)
    dirs = w / np.where(far, dist, 1.0)[:, None]
    t_min = float32_offset(targets)
    t_max = np.maximum(dist - 0.5 * float32_offset(P), 0.0)
    return targets, dirs, t_min, t_max, far


def _delta_lights(scene: Scene):
    """The delta lights (point, spot, ideal directional): the ones with one shadow ray per point."""
    return [l for l in scene.lights if l.area is None and not (l.kind == "directional" and l.angle > 0.0)]


def _float32_blocked(scene: Scene, light, P: np.ndarray, N: np.ndarray, max_tests: int, extra=None) -> np.ndarray:
    """(K,) bool: the float32 renderer's shadow ray toward ``light`` is blocked (module docstring); N the
    normals it offsets along; ``extra`` an occluded(o, d, tmin, tmax) for the area lights' own surfaces."""
    if light.kind == "directional":
        L = -np.asarray(light.direction, np.float64)
        L = np.broadcast_to(L / np.linalg.norm(L), P.shape)
        o = float32_origin(P, N, L)
        blocked = occluded(scene.shapes, o, L, t_min=0.0, t_max=np.inf, max_tests=max_tests)
        return blocked | extra(o, L, 0.0, np.inf) if extra is not None else blocked
    target = np.broadcast_to(np.asarray(light.position, np.float64), P.shape)
    o, dirs, tmin, tmax, far = light_segments(target, P, N)   # far: the d = 0 rule (docs/model.md §7)
    blocked = np.zeros(P.shape[0], bool)
    if far.any():
        o, dirs, tmin, tmax = o[far], dirs[far], tmin[far], tmax[far]
        blocked[far] = occluded(scene.shapes, o, dirs, t_min=tmin, t_max=tmax, max_tests=max_tests)
        if extra is not None:
            blocked[far] |= extra(o, dirs, tmin, tmax)
    return blocked


def _float32_blocked_pairs(scene: Scene, lights, li: np.ndarray, P: np.ndarray, N: np.ndarray,
                           max_tests: int) -> np.ndarray:
    """(K,) bool: :func:`_float32_blocked` for (point, light) pairs, ``lights[li[k]]`` at P[k], N[k],
    in one caster call (the same per-ray arithmetic; a ray's answer does not depend on the others')."""
    k = P.shape[0]
    directional = np.array([l.kind == "directional" for l in lights], bool)[li]
    # per light: the unit vector toward a directional light, the position of a point or spot light
    Ld = np.zeros((len(lights), 3))
    pos = np.zeros((len(lights), 3))
    for j, l in enumerate(lights):
        if l.kind == "directional":
            L = -np.asarray(l.direction, np.float64)
            Ld[j] = L / np.linalg.norm(L)
        else:
            pos[j] = np.asarray(l.position, np.float64)
    # a directional light's ray from e along L, unbounded; a point or spot light's from the light
    ol, dl, tmin_l, tmax_l, far = light_segments(pos[li], P, N)   # far: the d = 0 rule (docs/model.md §7)
    L = Ld[li]
    o = np.where(directional[:, None], float32_origin(P, N, L), ol)
    dirs = np.where(directional[:, None], L, dl)
    tmin = np.where(directional, 0.0, tmin_l)
    tmax = np.where(directional, np.inf, tmax_l)
    trace = directional | far
    blocked = np.zeros(k, bool)
    sel = np.flatnonzero(trace)
    if sel.size:
        blocked[sel] = occluded(scene.shapes, o[sel], dirs[sel], t_min=tmin[sel], t_max=tmax[sel],
                                max_tests=max_tests)
    return blocked


def float32_origin_reference(scene: Scene, positions: np.ndarray, normals: np.ndarray,
                             shape_ids: np.ndarray, *, mode: Optional[str] = None,
                             uvs: Optional[np.ndarray] = None, shadow_epsilon: Optional[float] = None,
                             max_tests: int = DEFAULT_MAX_TESTS,
                             offset_normals: Optional[np.ndarray] = None,
                             reference: Optional[np.ndarray] = None, batched: bool = True) -> np.ndarray:
    """The reference colour (K, 3) at hit points with every delta light's visibility decided by the
    float32 renderer's shadow ray (module docstring) instead of the reference's own rule.

    positions, normals (K, 3), shape_ids (K,) >= 0 into ``scene.shapes`` (hits only), uvs as in
    :func:`.image.shade_points`; offset_normals (K, 3): the normals the float32 renderer offsets along,
    its geometric normals (Mitsuba's ``si.n``; default ``normals``, the same on spheres and flat
    meshes).  reference (K, 3): I at these points as :func:`.shading.shade` gives it with the clamp off
    (:func:`.image.shade_points`' result at the same points and shadow epsilon, where no clamp applies:
    physical mode, or classic with ``clamp`` off), used instead of shading them once more.
    Area lights' own surfaces block the float32 rays as they block the reference's.  With I = the reference (unclamped), S_i light i's own shadowed term
    and U_i the same term without shadow rays (both with the scene's emission, ambient and the light's
    Ca set to 0, so S_i = V_i U_i exactly)::

        I' = I + sum_i (V32_i U_i - S_i),    V32_i = 1 - [the float32 ray toward light i is blocked]

    then the clamp of docs/model.md §2 (classic, when on) or the guard of §7.  Where no shadow rays are
    traced (classic with shadows off) I' = I.  Extended sources keep the reference's own rule.
    batched: physical scenes of delta lights alone are re-evaluated for all lights at once (bitwise the
    per-light loop's result); False: light by light.
    """
    P = np.asarray(positions, np.float64).reshape(-1, 3)
    N = np.asarray(normals, np.float64).reshape(-1, 3)
    ids = np.asarray(shape_ids, np.int64).reshape(-1)
    if N.shape != P.shape or ids.shape[0] != P.shape[0]:
        raise SceneError(f"{P.shape[0]} points, {N.shape[0]} normals, {ids.shape[0]} shape ids")
    if ids.size and (ids.min() < 0 or ids.max() >= len(scene.shapes)):
        raise SceneError("float32_origin_reference: every point must be a hit (shape id in range)")
    mode = scene.light_model.mode if mode is None else mode
    lm = scene.light_model
    mats = scene.materials
    mat = np.array([mats.index(s.material) for s in scene.shapes], np.int64)[ids] if ids.size else ids
    eps = SHADOW_EPS_REL * scene_scale(scene) if shadow_epsilon is None else float(shadow_epsilon)
    kw = {"mode": mode, "shadow_epsilon": eps, "max_tests": max_tests, "uvs": uvs}
    if reference is None:
        total = shade(replace(scene, light_model=replace(lm, clamp=False)), P, N, mat, **kw)
    else:
        total = np.asarray(reference, np.float64).reshape(-1, 3)
        if total.shape != P.shape:
            raise SceneError(f"{P.shape[0]} points but {total.shape[0]} reference colours")
    if mode == "classic" and not lm.shadows:
        return shade(scene, P, N, mat, **kw)
    Ng = N if offset_normals is None else np.asarray(offset_normals, np.float64).reshape(-1, 3)
    if Ng.shape != P.shape:
        raise SceneError(f"{P.shape[0]} points but {Ng.shape[0]} offset normals")
    Nn = Ng / np.linalg.norm(Ng, axis=1, keepdims=True)
    dark = tuple(replace(m, emission=BLACK) for m in mats)   # the light's own term alone
    lm_one = replace(lm, clamp=False, ambient=BLACK)
    delta = _delta_lights(scene)
    only = replace(scene, lights=tuple(delta), light_model=lm_one)
    if batched and mode == "physical" and len(delta) == len(scene.lights) and not area.sources(scene) \
            and not area.sources(only):
        # Every light at once (no extended source, so nothing but the scene's shapes blocks): the
        # per-light terms U_i and the two-ray visibility from one pass over the lights (shadow rays
        # batched), the float32 rays of all (point, light) pairs in one caster call, then the same sum
        # in light order as the loop below: the same values to the bit, without two shade() calls and
        # a caster call per light.
        terms: list = []
        shade(only, P, N, mat, materials=dark, light_terms=terms, **kw)
        U_rows, adds_rows = [], []
        for light, g, value, unblocked in terms:
            u = 0.0 + value    # shade()'s L_o: a zero emission plus the term
            U_rows.append(u)
            adds_rows.append(np.any(u != 0, axis=1))
        none = [np.zeros(0, np.int64)]
        li = np.concatenate([np.full(int(a.sum()), j, np.int64) for j, a in enumerate(adds_rows)] + none)
        pi = np.concatenate([t[1][a] for t, a in zip(terms, adds_rows)] + none)
        blocked32 = _float32_blocked_pairs(scene, [t[0] for t in terms], li, P[pi], Nn[pi], max_tests)
        k0 = 0
        for (light, g, value, unblocked), u, a in zip(terms, U_rows, adds_rows):
            n = int(a.sum())
            if n == 0:
                continue
            U = np.zeros(P.shape)
            U[g] = u
            S = np.zeros(P.shape)
            S[g] = np.where(unblocked[:, None], u, 0.0)
            free = np.zeros(P.shape[0], bool)
            free[g[a]] = ~blocked32[k0:k0 + n]
            k0 += n
            total = total + np.where(free[:, None], U, 0.0) - S
        total = np.where(np.isnan(total), 0.0, total)
        return np.clip(total, 0.0, FLOAT32_MAX)
    srcs = area.sources(scene)
    extra = area.blocker(srcs) if srcs else None
    # the area lights' surfaces stay as blockers of S_i, with no emission of their own (docs/model.md §6)
    panels = tuple(replace(l, area=replace(l.area, radiance=BLACK)) for l in scene.lights if l.area is not None)
    for light in _delta_lights(scene):
        one = replace(scene, lights=(replace(light, ambient=BLACK),), light_model=lm_one)
        S = shade(replace(one, lights=one.lights + panels), P, N, mat, materials=dark, **kw)
        U = shade(replace(one, shapes=()), P, N, mat, materials=dark, **kw)
        adds = np.any(U != 0, axis=1)
        if not adds.any():
            continue
        free = np.zeros(P.shape[0], bool)
        free[adds] = ~_float32_blocked(scene, light, P[adds], Nn[adds], max_tests, extra)
        total = total + np.where(free[:, None], U, 0.0) - S
    total = np.where(np.isnan(total), 0.0, total)
    return np.clip(total, 0.0, 1.0 if (mode == "classic" and lm.clamp) else FLOAT32_MAX)


def float32_origin_pixels(scene: Scene, pixels: np.ndarray, *, spp: int = 1, mode: Optional[str] = None,
                          max_tests: int = DEFAULT_MAX_TESTS) -> np.ndarray:
    """(K, 3): the analytic reference (:func:`.image.reference_image`) of the pixels ``pixels`` (flat
    indices y * W + x) with every delta light's visibility decided by the float32 renderer's shadow ray.

    The same camera rays (the spp stratum centres of each pixel) and the caster's own first hits as
    the reference image; at each hit :func:`float32_origin_reference` (offset along the caster's
    geometric normal), a miss the background (plus the DomeLight radiance), a ray that reaches an area
    light first what it sees there; the mean over the pixel's samples.  What the analytic comparison
    re-evaluates its pixels over tol with (docs/model.md §7 "Visibility ambiguity")."""
    mode = scene.light_model.mode if mode is None else mode
    cam = scene.camera
    w, h = int(cam.width), int(cam.height)
    pix = np.asarray(pixels, np.int64).reshape(-1)
    off = stratum_offsets(spp)
    film = np.stack([((pix % w)[:, None] + off[None, :, 0]) / w, ((pix // w)[:, None] + off[None, :, 1]) / h],
                    axis=-1)
    rays = rays_from_film(cam, film)
    o, d, t_max = rays.origins.reshape(-1, 3), rays.directions.reshape(-1, 3), rays.t_max.reshape(-1)
    hits = cast(scene, o, d, t_min=0.0, t_max=t_max, max_tests=max_tests)
    val = np.empty((o.shape[0], 3))
    val[:] = np.asarray(scene.light_model.background, np.float64)
    hit = hits.hit
    srcs = area.sources(scene) if mode == "physical" else []
    if any(s.kind == "dome" for s in srcs) and not hit.all():
        val[~hit] += area.escaped_radiance(scene, d[~hit])
    if srcs:
        t_src, seen = area.camera_hits(srcs, o, d, t_max)
        on_src = t_src < hits.t
        val[on_src] = seen[on_src]
        hit = hit & ~on_src
    if hit.any():
        val[hit] = float32_origin_reference(scene, hits.position[hit], hits.shading_normal[hit],
                                            hits.shape_index[hit], mode=mode, max_tests=max_tests,
                                            uvs=None if hits.uv is None else hits.uv[hit],
                                            offset_normals=hits.geometric_normal[hit])
    return val.reshape(pix.size, -1, 3).mean(axis=1)
