"""The classic model of docs/model.md §2 at surface points, in float64::

    I = e + ka*A + sum_i att_i * spot_i * [ka*Ca_i + Cd_i*kd*(L_i.N) + Cs_i*ks*S_i]

S_i = max(0, R_i.E)^n (phong) or max(0, N.H_i)^n (blinn), the one-sided and shadow rules, two-sided
flipping, the clamp and the guard of docs/model.md §7, and the terms of §9 (:data:`TERMS`), as
:mod:`.shading`'s docstring states them.  Many lights: a linear, quadratic or smooth light is evaluated
only at the points within r of it (``culling``), consecutive such point/spot lights together
(``batch``); both give the per-light loop's result to the bit."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..model import Light, Scene
from .camera import eye_vectors
from .caster import SELF_HIT_EPS, occluded
from .constants import D_ZERO, FLOAT32_MAX
from .factors import is_shaped, spot_factor, spot_of_cosine, unit
from .ies import ies_toward
from .light_geometry import _dot, _light_geometry, _safe_mul, attenuation
from .materials import _MaterialArrays
from .point_bins import PointBins
from .shadow_rays import _SHADOW_BATCH, _shadow_blocked

#: (light, point) pairs evaluated per batch at most (bounded memory: about 40 doubles per pair).
_PAIR_BATCH = 1 << 18
#: Attenuation modes that are exactly 0 in float64 for d >= r (d/r >= 1 and d*d/(r*r) >= 1 by monotonic rounding).
_BOUNDED = ("linear", "quadratic", "smooth")


#: The parts of the classic model a ``terms`` reference returns (docs/model.md §9), in order.
TERMS = ("emission", "ambient", "diffuse", "specular")


def _powered(base: np.ndarray, n: np.ndarray) -> np.ndarray:
    """max(0, min(base, 1))^n with 0^0 = 1 (numpy's 0.0 ** 0.0 == 1)."""
    return np.power(np.clip(base, 0.0, 1.0), n)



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
    ``o2`` = p + eps*L over t up to ``tmax2`` (:mod:`.shading`'s two-ray rule), along ``dirs`` = L."""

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

    Each keeps the per-light loop's sums bitwise (tests/reference/test_reference_culling.py,
    tests/reference/test_reference_shadow_batch.py)."""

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


def _classic(scene: Scene, P, N, m: _MaterialArrays, eps: float, max_tests: int, terms: bool = False,
             culling: bool = True, batch: bool = True):
    """I at the points P (docs/model.md §2): e + ka*A + the light sums (:class:`_ClassicSums`), clamped
    and guarded (docs/model.md §7); ``terms``: also its parts (docs/model.md §9).

    ``culling``: skip, per light, the points where it is exactly 0 (False: every point); ``batch``:
    evaluate runs of consecutive culled point/spot lights together (:meth:`_ClassicSums.add_run`:
    bitwise the per-light result; False: light by light)."""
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
    if culling and bounded and P.shape[0] > 64:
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
            if batch and light.kind in ("point", "spot") and light.ies is None:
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
