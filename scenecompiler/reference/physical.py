"""The physical model's delta lights at surface points (docs/model.md §3), in float64, and the
extended sources added by :mod:`.area`::

    L_o = e + sum_i f(wi, wo) (wi.N) Li_i,
    f = kd/pi + ks (n+2)/(2 pi) max(0, R(wi).wo)^n,   R(wi) = 2 (wi.N) N - wi

(Blinn: its exact normalisation), after the energy rule, one-sided unless two-sided, with the two-ray
visibility of :mod:`.shading`'s docstring; the terms of §9 (:data:`PHYSICAL_TERMS`).  Many lights: a
spot light only at its cone's points, several lights' shadow rays in one caster call, their second
rays culled against spheres and flat meshes (``sphere_cones``): the same result to the bit."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..model import Light, Scene
from . import area
from .camera import view_vectors
from .caster import dot_t
from .constants import D_ZERO
from .factors import blinn_normalisation, energy_scaled, spot_of_cosine, unit
from .ies import ies_toward
from .light_geometry import _dot, _light_geometry_t, _safe_mul, _spot_cone_points
from .materials import _MaterialArrays
from .shadow_rays import (_SHADOW_BATCH, _plane_slab_masks, _plane_slab_setup, _shadow_blocked, _sphere_cone_masks,
                          _sphere_cone_setup)

#: Physical mode traces a light with at least this many shadow rays in a caster call of its own (joining
#: such lights' rays would copy more than the calls' overhead saves).
_SHADOW_ALONE = 1 << 15
#: Physical mode holds the per-point arrays of the lights whose shadow rays wait for one caster call: at most
#: this many points x lights (about 50 MB), however few rays each light has.
_PENDING_POINTS = 1 << 20
#: The parts of the physical model's delta-light direct lighting (docs/model.md §9), in order.
PHYSICAL_TERMS = ("emission", "diffuse", "specular")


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



def _lobe_power(base: np.ndarray, n: np.ndarray, specular: np.ndarray) -> np.ndarray:
    """A stand-in for :func:`.classic._powered` that gives ks * (norm * it) the same value at every point, with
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
    two-ray visibility of :mod:`.shading`'s docstring.  Vectors and colours are kept by component, (3, K)
    (see :func:`.caster.dot_t`); the same arithmetic.

    - :meth:`add`: one light (its cone's points only for a spot);
    - :meth:`flush`: the waiting lights' shadow rays in one caster call (fewer, larger numpy passes),
      then their terms in scene order, so the sums are unchanged;
    - ``parts`` (the terms of docs/model.md §9) and ``light_terms`` (:func:`delta_light_terms`) as
      for :func:`_physical`."""

    def __init__(self, scene: Scene, P, N, wo, front, m: _MaterialArrays, Lo, eps: float, max_tests: int,
                 extra: Optional[Callable], parts: Optional[dict], light_terms: Optional[list],
                 sphere_cones: bool = True) -> None:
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
        # light-independent: the first shadow ray's origin p + eps*N (:mod:`.shading`'s two-ray rule)
        self.PN = P + eps * N if scene.shapes else None
        # the spheres' cull of the second shadow rays (point and spot lights: :func:`.shadow_rays._sphere_cone_masks`)
        self.cones = _sphere_cone_setup(scene, P) if scene.shapes and sphere_cones else None
        # and the flat meshes' (:func:`.shadow_rays._plane_slab_masks`); with both, no shape needs the caster's boxes
        self.slabs = _plane_slab_setup(scene, P) if scene.shapes and sphere_cones else None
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
              float32_origins: bool = False, sphere_cones: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """L_o and its error estimate; ``parts`` (a dict, filled in): the terms of docs/model.md §9
    (emission, diffuse kd/pi, specular lobe, each summed over the delta lights; extended sources).

    The emission where the point faces the camera, the delta lights (:class:`_PhysicalDeltaSums`), then
    the extended sources (:func:`.area.direct`, with its error estimate).

    ``light_terms`` (a list, filled in; :func:`delta_light_terms`): per delta light that adds something
    unshadowed, (light, g, value, unblocked): the points g where it does, the term
    f (wi.N) Li added there without the shadow rays (K_g, 3; the same per-point arithmetic as the sum's)
    and whether the two-ray rule leaves it unblocked (K_g,) bool.

    ``sphere_cones``: cull the second shadow rays of point and spot lights against spheres by their cone
    from the light (:func:`.shadow_rays._sphere_cone_masks`) and against flat meshes by their plane's
    slab (:func:`.shadow_rays._plane_slab_masks`): the same answer; False: the caster's box cull alone."""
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
    sums = _PhysicalDeltaSums(scene, P, N, wo, front, m, Lo, eps, max_tests, extra, parts, light_terms,
                              sphere_cones)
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
