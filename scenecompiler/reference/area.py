"""Direct light from extended sources in the physical reference (float64, numpy only).

docs/model.md §3, §4.2: every UsdLux light is light transport.  The sources here are the ones
that are not delta lights:

| source | from the model | emits |
|---|---|---|
| rect, disk | ``Light.area`` kind rect / disk | radiance L along the light's -Z only |
| (any of the above with ShapingAPI) | ``Light.kind`` spot | L times the spot factor of the emission direction about the light's -Z (cone, focus, softness) |
| sphere | ``Light.area`` kind sphere | L from its whole outer surface |
| cylinder | ``Light.area`` kind cylinder (axis X) | L from its side, no end caps |
| cone | a directional ``Light`` with angle > 0 | L = E / sizeFactor(theta_max) from every direction within theta_max of the source |
| dome | ``light_model.ambient`` (+ ``light_model.environment``) in physical mode | radiance A (+ the latlong texture's scale * texel(w), :func:`.environment.environment_lookup`) from every direction |
| sphere, disk, mesh | an emissive shape (:mod:`.emissive`) | its emission e from its front (both sides when two-sided) |

Outgoing radiance at a point p (normal N, view direction wo) from one source, with the
energy-scaled kd, ks of docs/model.md §3 (the caller scales them)::

    L_o = L * [ kd/pi * D + ks * c_n * S ]
    D = integral max(0, N.w) V(p, w) dw,   S = integral lobe(w) max(0, N.w) V(p, w) dw

c_n = (n+2)/(2 pi) (Phong, lobe = max(0, R(w).wo)^n) or the Blinn normalisation of
:func:`.factors.blinn_normalisation` (lobe = max(0, N.H)^n); V is the visibility of the source
along w, traced as float64 shadow rays against the scene's shapes (the two-ray rule of the delta
lights, :mod:`.shading`) and the other sources' own surfaces (Mitsuba renders an area light as an
opaque black shape that emits).  Surface sources
are integrated over their area (dw = cos_l dA / d^2), the sphere over its visible cap and the cone
over its directions, the dome over the hemisphere of N, each with the rules of :mod:`.quadrature`.
Every source's specular integral is also evaluated on nodes that follow the lobe, and the value of
the rule that the other confirms is kept (:func:`.specular_lobe._lobe_specular`, :func:`.specular_lobe._choose_specular`).

Closed forms where they are exact (:mod:`.irradiance`): for the rect (Lambert's formula with
horizon clipping), the sphere and the cone (every horizon case) and the dome (pi), D is computed as
the closed form plus the quadrature of (V - 1) max(0, N.w): exact wherever nothing occludes the
source, quadrature only in the penumbra.  Each integral is evaluated at orders n and 2n; the
2n value is returned and |I_2n - I_n| (times the material factors) is the per-pixel error
estimate.

A surface source seen directly (by a camera ray) shows L on its emitting side and 0 on the other
(its black BSDF): :func:`.source_surfaces.camera_hits`.

This module integrates (:func:`direct` at the points of a :class:`Shading`); the parts are modules of
their own: :mod:`.area_sources` (a scene's sources, :func:`.area_sources.sources`), :mod:`.environment`
(the dome's texture), :mod:`.source_surfaces` (the sources' own surfaces: occluders and camera hits),
:mod:`.source_nodes` (each source's quadrature nodes and closed forms) and :mod:`.specular_lobe` (the
lobe's nodes and the rule between them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..model import Scene, TriangleMesh
from . import dome_fast
from .area_sources import Source, sources
from .caster import DEFAULT_MAX_TESTS, SELF_HIT_EPS, occluded
from .environment import environment_lookup, escaped_radiance
from .factors import spot_factor
from .ies import ies_toward
from .light_texture import rect_texture_at
from .source_nodes import _closed_form, _nodes
from .source_surfaces import _proxies, blocker, camera_hits
from .specular_lobe import _choose_specular, _lobe, _lobe_specular, _source_is_narrower

#: The names the other reference modules reach as ``area.<name>`` (defined in the modules above).
__all__ = ["DEFAULT_ORDER", "Shading", "direct", "Source", "sources", "blocker", "camera_hits",
           "escaped_radiance"]

#: Default quadrature order n (the estimate compares n with 2n per dimension).
DEFAULT_ORDER = 8
#: (points x nodes) per block: bounds the (block, nodes, 3) float64 temporaries to a few MB.
_BLOCK_ELEMENTS = 1 << 17


# -- the integrals ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Shading:
    """What :func:`direct` needs of the points: N already flipped for two-sided, ``front`` the
    points that see light (wo.N > 0 or two-sided), kd / ks energy-scaled (docs/model.md §3),
    ``norm`` the lobe normalisation c_n per point, ``blinn`` per point."""

    P: np.ndarray
    N: np.ndarray
    wo: np.ndarray
    front: np.ndarray
    kd: np.ndarray
    ks: np.ndarray
    n: np.ndarray
    blinn: np.ndarray
    norm: np.ndarray


def _integrals(s: Source, P, N, wo, n, blinn, spec, order: int, occ: Callable, eps: float):
    """(L * D (K, 3), L * S (K, 3), omega (K,)) of one source at order ``order`` (module docstring);
    omega is the solid angle the source's rule covers from each point (the sum of its weights)."""
    w, dist, wgt = _nodes(s, P, N, order)
    omega = np.sum(wgt, axis=1)
    if s.shaped:
        # ShapingAPI (docs/model.md §2): the factor of the emission direction -w about the light's -Z,
        # the same rule as a spot light's (factors.spot_factor with L = w)
        km = w.shape[:2]
        w3 = w.reshape(-1, 3)
        wgt = wgt * (spot_factor(s.shaping, w3) * ies_toward(s.shaping, w3)).reshape(km)
    cos_p = np.einsum("kmi,ki->km", w, N)
    cw = np.where(cos_p > 0, cos_p, 0.0) * wgt
    need = cw > 0
    V = np.ones(cw.shape)
    if need.any():
        idx = np.nonzero(need)
        V[idx] = np.where(occ(P[idx[0]], N[idx[0]], w[idx], dist[idx]), 0.0, 1.0)
    L = np.asarray(s.radiance, np.float64)
    if s.env is not None or s.texture is not None:
        # per-node radiance A + scale * texel(w) (dome) or L * texel(node) (textured rect): the
        # integrals carry it, channel by channel
        rad = (L + environment_lookup(s.env, w) if s.env is not None else
               L * rect_texture_at(s.texture, s.frame, s.width, s.height, P[:, None, :] + w * dist[..., None]))
        D = np.einsum("km,kmc->kc", cw * V, rad)
        S = np.zeros((P.shape[0], 3))
        if spec.any():
            S = np.where(spec[:, None], np.einsum("km,kmc->kc", cw * V * _lobe(w, N, wo, cos_p, n, blinn), rad), 0.0)
        return D, S, omega
    closed = _closed_form(s, P, N, order)
    if closed is None:
        D = np.sum(cw * V, axis=1)
    else:
        D = closed + np.sum(cw * (V - 1.0), axis=1)
    S = np.zeros(P.shape[0])
    if spec.any():
        S = np.where(spec, np.sum(cw * V * _lobe(w, N, wo, cos_p, n, blinn), axis=1), 0.0)
        # a lobe of exponent 0 is 1 wherever wi.N > 0 (docs/model.md §2, x^0 = 1): S is D, closed form
        # and all (the nodes alone were 30% off under a large emitter 0.4 m from the point)
        S = np.where(spec & (n == 0), D, S)
    return D[:, None] * L, S[:, None] * L, omega


def _float32_occ(scene: Scene, extra: Optional[Callable], max_tests: int) -> Callable:
    """occluded(p, n, d, dist) for shadow rays started as a float32 renderer starts them (Mitsuba's
    ``spawn_ray_to``: o = p + delta(p) n toward the node's side of n, to the node's point, stopping
    (1 - SHADOW_EPSILON) of the way; an escaping direction unbounded)."""
    from .float32 import SHADOW_EPSILON, float32_origin

    def occ(p, nrm, d, dist):
        o = float32_origin(p, nrm, d)
        fin = np.isfinite(dist)
        w = np.where(fin[:, None], p + np.where(fin, dist, 0.0)[:, None] * d - o, d)
        length = np.where(fin, np.sqrt(np.einsum("ij,ij->i", w, w)), 1.0)
        dirs = w / np.where(length > 0, length, 1.0)[:, None]
        tmax = np.where(fin, length * (1.0 - SHADOW_EPSILON), np.inf)
        b = occluded(scene.shapes, o, dirs, t_min=0.0, t_max=tmax, max_tests=max_tests) if scene.shapes \
            else np.zeros(p.shape[0], bool)
        return b | extra(o, dirs, 0.0, tmax) if extra is not None else b
    return occ


def direct(scene: Scene, sh: Shading, *, eps: float, order: int = DEFAULT_ORDER,
           max_tests: int = DEFAULT_MAX_TESTS, srcs: Optional[Sequence[Source]] = None, signed: bool = False,
           float32_origins: bool = False, closed_dome: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(L_o (K, 3), error estimate (K, 3)) from every extended source at the points of ``sh``.

    The estimate is sum |I_2n - I_n| over sources and terms; ``signed``: sum (I_2n - I_n) instead (its
    mean over an image estimates the error of the image mean, where per-pixel errors partly cancel).
    ``float32_origins``: every shadow ray starts where a float32 renderer starts it instead, at
    p + delta(p) n on the node's side of the normal n of ``sh`` and stopping (1 - SHADOW_EPSILON) of the
    way to the node (:mod:`.visibility`, docs/model.md §7 "Visibility ambiguity"): a diagnosis of a
    failed statistical check, not the model.  ``closed_dome``: a constant dome's points that
    :func:`.dome_fast.constant_dome` covers take its closed forms (False: the quadrature everywhere)."""
    srcs = sources(scene) if srcs is None else list(srcs)
    k = sh.P.shape[0]
    Lo = np.zeros((k, 3))
    err = np.zeros((k, 3))
    if not srcs or k == 0:
        return Lo, err
    tris = sum(s.triangle_count for s in scene.shapes if isinstance(s, TriangleMesh))
    spec_all = np.any(sh.ks != 0, axis=1)
    for s in srcs:
        extra = blocker(srcs, exclude=s.prim_path)
        # a closed convex emitter cannot occlude its own visible nodes (reference/convex.py)
        own = [x for x in scene.shapes if not (s.convex and x is s.shape)]

        def occ(p, nrm, d, dist, _extra=extra, shapes=own):
            # the two-ray rule of the delta lights (reference/shading.py's module docstring), so that a
            # smooth or authored normal that disagrees with the surface about the source's side is
            # shadowed as Mitsuba's spawn_ray_to (offset along the geometric normal) shadows it: the
            # first ray from p + eps*N over (eps, d - eps], the second from p + eps*w over
            # (t_min2, d - 2 eps] with t_min2 = eps where the first is blocked, else SELF_HIT_EPS*eps;
            # the second decides.  The other sources' surfaces are not the point's own: the first decides.
            fin = np.isfinite(dist)
            o1 = p + eps * nrm
            tmax1 = np.where(fin, np.maximum(dist - eps, eps), np.inf)
            b = np.zeros(p.shape[0], bool)
            if shapes:
                first = occluded(shapes, o1, d, t_min=eps, t_max=tmax1, max_tests=max_tests)
                tmin2 = np.where(first, eps, SELF_HIT_EPS * eps)
                tmax2 = np.where(fin, np.maximum(dist - 2.0 * eps, eps), np.inf)
                b = occluded(shapes, p + eps * d, d, t_min=tmin2, t_max=np.maximum(tmax2, tmin2),
                             max_tests=max_tests)
            return b | _extra(o1, d, eps, tmax1) if _extra is not None else b

        if float32_origins:
            occ = _float32_occ(scene, extra, max_tests)
        todo = sh.front
        if closed_dome and s.kind == "dome" and s.env is None and not float32_origins:
            done, add, e = dome_fast.constant_dome(scene, sh, s, _proxies(srcs, s.prim_path), eps=eps,
                                                   order=order, signed=signed)
            Lo += add
            err += e
            todo = sh.front & ~done
        m_max = _nodes(s, sh.P[:1], sh.N[:1], 2 * order)[0].shape[1]
        block = max(1, _BLOCK_ELEMENTS // m_max)
        if tris:
            block = max(1, min(block, max_tests // max(1, tris * m_max)))
        for b0 in range(0, k, block):
            sl = slice(b0, min(k, b0 + block))
            act = np.nonzero(todo[sl])[0] + b0
            if act.size == 0:
                continue
            P, N, wo = sh.P[act], sh.N[act], sh.wo[act]
            n, blinn, spec = sh.n[act], sh.blinn[act], spec_all[act]
            D1, S1, _ = _integrals(s, P, N, wo, n, blinn, spec, order, occ, eps)
            D2, S2, omega = _integrals(s, P, N, wo, n, blinn, spec, 2 * order, occ, eps)
            if spec.any():
                S1, S2 = _choose_specular(S1, S2, _lobe_specular(s, P, N, wo, n, blinn, spec, order, occ, S1),
                                          _lobe_specular(s, P, N, wo, n, blinn, spec, 2 * order, occ, S2),
                                          _source_is_narrower(omega, N, wo, n, blinn))
            kd, ks, c = sh.kd[act], sh.ks[act], sh.norm[act][:, None]
            Lo[act] += kd / math.pi * D2 + ks * c * S2
            if signed:
                err[act] += kd / math.pi * (D2 - D1) + ks * c * (S2 - S1)
            else:
                err[act] += kd / math.pi * np.abs(D2 - D1) + ks * c * np.abs(S2 - S1)
    return Lo, err
