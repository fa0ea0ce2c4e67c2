"""Render one hard case and compare it with the float64 reference at Mitsuba's own hit points.

Used by ``tests/validation/test_hard_cases.py`` and ``benchmarks/hard_cases_table.py``.  Unlike validation's aov
reference (:mod:`scenecompiler.validation.scene`, which takes hit points from Mitsuba's ``aov`` integrator), the
hit points and normals here are ``phong_local``'s own AOVs of the very rays it shaded, and the tolerance
is per pixel (``spec.Tol``): the question is float32 exactness at the model's edges, not agreement.

:func:`run_case` (USD file, variant) -> :class:`CaseResult`:

1. ``scenecompiler.usd.read_stage`` -> scene model (so every case goes through the USD reader);
2. ``phong_local`` with ``aovs=True`` at 1 spp on pixel centres: RGB plus the hit position and
   shading normal of the very same rays (float32); a second render with Mitsuba's ``aov``
   integrator gives the shape index of each pixel (misses: -1);
3. ``scenecompiler.reference.shade_points`` (float64) at those hit points and normals, so geometry
   differences (float32 hit points) cannot hide shading errors;
4. the per-pixel tolerance of the case (``spec.Tol``): atol + rtol*|ref| + spread,
   spread = the largest change of the reference when its normals move by +-2^-20 per component and
   its points by +-2^-20 of their distance to the eye per axis (only for ``sens`` cases).
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..reference import attenuation, shade_points, spot_factor
from ..reference.camera import eye_vectors
from ..usd import read_stage
from . import cases as hs
from .generate import SCENES_DIR
from .spec import Case

HERE = SCENES_DIR

DELTA = 2.0 ** -20   # 16 float32 ulps of a unit quantity
EPS_COS = 2.0 ** -21  # the absolute error budget of a float32 cosine near 1 (R.E, N.H, -L.A_s): 16 ulps of 0.5..1


def _pow0(x, n):
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return np.where(n == 0, 1.0, np.power(np.clip(x, 0.0, 1.0), n))


def cosine_spread(scene, P, N, sid) -> np.ndarray:
    """(H, W, 3): how much I moves when each float64 cosine raised to a power (R.E or N.H to n,
    -L.A_s to alpha) moves by +-EPS_COS -- the float32 rounding of the cosine itself, which an
    input perturbation cannot model near x = 1 (d(1 - theta^2/2) / d theta -> 0 there).

    Written from docs/model.md §2 for the tolerance only; the value compared is the reference's.
    """
    lead = P.shape[:-1]
    P = P.reshape(-1, 3)
    N = N.reshape(-1, 3)
    hit = sid.reshape(-1) >= 0
    out = np.zeros_like(P)
    if not hit.any():
        return out.reshape(lead + (3,))
    mats = scene.materials
    table = np.array([mats.index(s.material) for s in scene.shapes])
    mid = table[np.maximum(sid.reshape(-1), 0)]
    ks = np.array([m.ks for m in mats])[mid]
    kd = np.array([m.kd for m in mats])[mid]
    ka = np.array([m.ka for m in mats])[mid]
    n = np.array([m.exponent for m in mats])[mid]
    blinn = np.array([m.lobe == "blinn" for m in mats])[mid]
    lm = scene.light_model
    N = N / np.where(np.linalg.norm(N, axis=-1, keepdims=True) > 0, np.linalg.norm(N, axis=-1, keepdims=True), 1)
    E = eye_vectors(scene.camera, P, local=lm.local_viewer)
    if lm.two_sided:
        N = np.where((np.sum(N * E, -1) < 0)[:, None], -N, N)
    for light in scene.lights:
        if light.kind == "directional":
            L = np.broadcast_to(-np.asarray(light.direction) / np.linalg.norm(light.direction), P.shape)
            att = np.ones(len(P))
        else:
            v = np.asarray(light.position) - P
            d = np.linalg.norm(v, axis=-1)
            z = d < 1e-12
            L = np.where(z[:, None], N, v / np.where(z, 1.0, d)[:, None])
            att = attenuation(light, d)
        spot = spot_factor(light, L)
        NL = np.sum(L * N, -1)
        lit = (NL > 0) & hit
        R = 2 * NL[:, None] * N - L
        H = L + E
        hn = np.linalg.norm(H, axis=-1, keepdims=True)
        H = np.where(hn > 0, H / np.where(hn > 0, hn, 1.0), 0.0)
        x = np.where(blinn, np.sum(N * H, -1), np.sum(R * E, -1))
        S = _pow0(x, n)
        dS = np.maximum(np.abs(_pow0(x + EPS_COS, n) - S), np.abs(_pow0(x - EPS_COS, n) - S))
        Cs = np.asarray(light.specular_color)
        Cd = np.asarray(light.diffuse_color)
        Ca = np.asarray(light.ambient)
        with np.errstate(invalid="ignore", over="ignore"):
            f = np.nan_to_num(att * spot, posinf=3.4e38)
            out += np.where(lit[:, None], f[:, None] * Cs * ks * dS[:, None], 0.0)
            if light.kind == "spot" and light.cutoff_angle < 180.0 and light.spot_exponent > 0:
                axis = np.asarray(light.direction) / np.linalg.norm(light.direction)
                c = -(L @ axis)
                a = light.spot_exponent
                base = _pow0(c, a)
                dc = np.maximum(np.abs(_pow0(c + EPS_COS, a) - base), np.abs(_pow0(c - EPS_COS, a) - base))
                bracket = ka * Ca + np.where(lit[:, None], Cd * kd * NL[:, None] + Cs * ks * S[:, None], 0.0)
                out += np.nan_to_num(att)[:, None] * dc[:, None] * bracket
    return out.reshape(lead + (3,))


@dataclass
class CaseResult:
    name: str
    variant: str
    render: np.ndarray      # (H, W, 3) float64 (from float32)
    reference: np.ndarray   # (H, W, 3) float64
    tol: np.ndarray         # (H, W, 3) per-channel allowance
    hit: np.ndarray         # (H, W) bool
    render_finite: bool
    reference_finite: bool

    @property
    def err(self) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return np.abs(self.render - self.reference)

    @property
    def worst(self) -> float:
        e = self.err
        return float(np.nanmax(e)) if np.all(np.isfinite(e)) else float("inf")

    @property
    def worst_ratio(self) -> float:
        e = self.err
        if not np.all(np.isfinite(e)):
            return float("inf")
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(e == 0, 0.0, e / self.tol)
        return float(r.max())

    @property
    def passed(self) -> bool:
        return self.render_finite and self.reference_finite and bool(np.all(self.err <= self.tol))


def case_by_name(name: str) -> Case:
    for c in hs.CASES:
        if c.name == name:
            return c
    raise KeyError(name)


def _use(variant: str) -> None:
    import mitsuba as mi
    import phong_plugin
    if mi.variant() != variant:
        mi.set_variant(variant)
    phong_plugin.register()


def _shape_index(ms, shape_index) -> np.ndarray:
    """Model shape index per pixel from Mitsuba's aov integrator (the mapping validate.py uses)."""
    import mitsuba as mi
    from ..mitsuba.render import model_shape_index
    aov = mi.load_dict({"type": "aov", "aovs": "si:shape_index"})
    img = np.array(mi.render(ms, integrator=aov, spp=1), dtype=np.float64)
    return model_shape_index(ms, img[..., 0], shape_index)


def dr_is_jit() -> bool:
    import drjit as dr
    import mitsuba as mi
    return dr.is_jit_v(mi.Float)


def _render_with_aovs(path: str, variant: str):
    """(scene model, Mitsuba scene, float64 image with phong_local's RGB + position + normal AOVs,
    Mitsuba shape id -> model shape index)."""
    import mitsuba as mi
    from ..mitsuba.build import BuildOptions, build_scene
    from ..mitsuba.loading import load_built
    scene = read_stage(path)
    _use(variant)
    built = build_scene(scene, BuildOptions(mode="classic", integrator="phong_local", spp=1, aovs=True))
    ms = load_built(built)
    return scene, ms, np.array(mi.render(ms, spp=1), dtype=np.float64), built.shape_index


def run_case(path: str, variant: str, case: Optional[Case] = None) -> CaseResult:
    name = os.path.splitext(os.path.basename(path))[0]
    case = case or case_by_name(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene, ms, img, shape_index = _render_with_aovs(path, variant)
        sid = _shape_index(ms, shape_index)
    rgb, P, N = img[..., 0:3], img[..., 3:6], img[..., 6:9]
    # a hit has a shape and a non-zero shading normal (phong_local's AOVs are 0 on misses)
    sid = np.where(np.linalg.norm(N, axis=-1) > 0, sid, -1)
    hit = sid >= 0
    ref = shade_points(scene, P, N, sid)
    t = case.tol
    tol = t.atol + t.rtol * np.abs(ref)
    if t.sens and hit.any():
        eye = np.asarray(scene.camera.position, np.float64)
        rho = DELTA * np.linalg.norm(P - eye, axis=-1, keepdims=True)
        spread = np.zeros_like(ref)
        for k in range(3):
            for sgn in (-1.0, 1.0):
                e = np.zeros(3)
                e[k] = sgn
                Nk = N + DELTA * e
                # a normal that the perturbation zeroes (it never happens for unit normals) stays unperturbed
                Nk = np.where(np.linalg.norm(Nk, axis=-1, keepdims=True) > 0, Nk, N)
                for Pk, Nq in ((P, Nk), (P + rho * e, N)):
                    alt = shade_points(scene, np.where(hit[..., None], Pk, P), np.where(hit[..., None], Nq, N), sid)
                    spread = np.maximum(spread, np.abs(alt - ref))
        tol = tol + spread + cosine_spread(scene, P, N, sid)
    return CaseResult(name=name, variant=variant, render=rgb, reference=ref, tol=tol, hit=hit,
                      render_finite=bool(np.all(np.isfinite(rgb))), reference_finite=bool(np.all(np.isfinite(ref))))


def closed_form_failures(res: CaseResult, case: Case) -> list[str]:
    """The case's own closed-form values ('centre' pixel, 'all' pixels) against render and reference."""
    out = []
    h, w = res.render.shape[:2]
    for key, exp in case.extra.items():
        exp = np.asarray(exp, np.float64)
        sel = (slice(h // 2, h // 2 + 1), slice(w // 2, w // 2 + 1)) if key == "centre" else (slice(None), slice(None))
        for label, img in (("render", res.render), ("reference", res.reference)):
            got = img[sel].reshape(-1, 3)
            bad = np.abs(got - exp) > 2.0 ** -22 + 2.0 ** -16 * np.abs(exp)
            if bad.any():
                out.append(f"{res.name} [{res.variant}] {label} {key}: got {got[bad.any(axis=1)][0]} expected {exp}")
    return out


def probe_cosines(path: str, variant: str) -> dict[str, float]:
    """The float32 cosines the plugin raises to powers at the first hit pixel, before its clip.

    Recomputed with Dr.Jit in ``variant`` from the render's own AOV normal and the plugin objects'
    inputs (the emitter's direction / position, the integrator's E), the way phong_local computes
    them: 'R.E', 'N.H' and, for spots, '-L.A_s'.  A value above 1 proves the clip guard is needed
    (x^1e9 = inf for x = 1 + 2^-23).
    """
    import drjit as dr
    import mitsuba as mi
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _scene, ms, img, _ids = _render_with_aovs(path, variant)
    hits = np.argwhere(np.linalg.norm(img[..., 6:9], axis=-1) > 0)
    y, x = hits[0]
    p = mi.Point3f(*[float(v) for v in img[y, x, 3:6]])
    N = mi.Vector3f(*[float(v) for v in img[y, x, 6:9]])
    light = ms.emitters()[0]
    kind, ev = ms.integrator()._viewer(ms)
    E = dr.normalize(mi.Point3f(*ev) - p) if kind == "local" else mi.Vector3f(*ev)
    out = {}
    if light.kind == "directional":
        L = mi.Vector3f(*(-v for v in light.direction))
    else:
        to = mi.Point3f(*light.position) - p
        L = to * dr.rcp(dr.norm(to))
    R = 2.0 * dr.dot(N, L) * N - L
    out["R.E"] = dr.dot(R, E)
    out["N.H"] = dr.dot(N, dr.normalize(L + E))
    if light.kind == "spot":
        out["-L.A_s"] = dr.dot(-L, mi.Vector3f(*light.direction))
    return {k: float(v[0]) if dr.is_array_v(v) and dr.width(v) else float(v) for k, v in out.items()}
