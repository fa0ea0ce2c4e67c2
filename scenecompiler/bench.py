"""``scenecompiler bench``: error against time for integrators, samplers, spp and variants, in one run.

For every scene it renders, after a warm-up and with ``dr.sync_thread()``, a
sweep of samples per pixel with

==================  ============================================================================
``phong_local``     our classic integrator on the *classic equivalent* of the scene (below):
                    a deterministic sum over the lights, no sampling noise
``direct``          Mitsuba's ``direct`` with our ``phong`` BSDF and ``phong_*`` emitters
                    (physical mode, docs/model.md §3)
``path``            Mitsuba's ``path``, ``max_depth = 2`` (direct lighting only, so it estimates
                    the same image as ``direct`` and the float64 reference: see "choices")
``direct_builtin``  ``direct`` with Mitsuba's own ``diffuse`` (ks = 0) / ``roughplastic`` (ks > 0)
                    BSDFs and ``point`` / ``spot`` / ``directional`` emitters: the baseline
``path_builtin``    ``path`` (``max_depth = 2``) on the same built-in scene
==================  ============================================================================

in every variant that works here (``cuda_ad_rgb``, ``llvm_ad_rgb``, ``scalar_rgb``),
with two samplers:

- ``stratified`` without jitter (the project's default for square spp, see
  :func:`scenecompiler.mitsuba.build.sampler_dict`): the camera samples are
  the stratum centres, so the error is measured against the float64
  reference (:func:`scenecompiler.reference.reference_image`) at exactly
  those points.  Mitsuba's stratified sampler puts *every* dimension on
  stratum centres, the light choice of ``direct``/``path`` included: with
  ``spp = N^2`` the light index is ``floor(count * (i + 0.5) / N)``, so at
  1, 4 and 16 spp only 1, 2 and 4 of 8 lights are ever chosen (a biased
  image) and from 64 spp on each light gets exactly spp/8 samples per pixel
  (the error then shrinks much faster than 1/sqrt(spp)).
- ``independent`` (Mitsuba's default sampler): plain Monte Carlo,
  RMSE ~ 1/sqrt(spp).  The camera samples are random, so the reference at
  the same samples is rendered by Mitsuba itself (``per_light`` below).
  ``phong_local`` is benched with the stratified sampler only: it draws no
  sample besides the camera's, so its cost does not depend on the sampler.

References (``reference_kind`` in bench.json):

- ``float64``: the float64 model, docs/model.md §3 direct lighting, at the
  stratum centres (stratified sampler; our BSDF, and the built-in scene
  when it has the model's BRDF and emitters: ``diffuse`` and point or
  directional lights only).
- ``float64_classic``: the float64 classic model of the classic equivalent
  (``phong_local`` when the equivalent differs from docs/model.md §3, see below).
- ``per_light``: the sum over lights of one-light ``direct`` renders of the
  same scene (ours, or the built-in one) with the same sampler, seed and
  spp.  A point, spot or directional light on its own has no sampling
  noise (no light choice, nothing to sample on the light; BSDF samples
  cannot hit a delta light), so the sum is the exact direct lighting at the
  same camera samples, in Mitsuba's float32.  Used for the independent
  sampler, and for built-in scenes whose BRDF or spot profile is not the
  model's (``roughplastic`` is not modified Phong; Mitsuba's ``spot`` has a
  smooth falloff band).  bench.json's ``per_light_vs_float64_max_abs``
  checks it against the float64 model at 1 spp.

Classic equivalent (:func:`classic_equivalent`): kd := kd/pi,
ks := ks (n + 2) / (2 pi), lobe phong, attenuation inverse_square (point,
spot), no ambient (A = 0, Ca = 0, Cd = Cs = C), shadows on, clamp off, the
local viewer for perspective cameras (E = wo).  Then docs/model.md §2's diffuse
term is docs/model.md §3's kd/pi (N.L) C/d^2, term by term; the classic
*specular* term C ks S has no (N.L) factor while the physical f (N.L) has,
so with ks > 0 the two images differ on highlights
(``equivalence_max_abs`` in bench.json, the 1 spp float64 difference).
``phong_local`` is then measured against its own float64 classic
reference: each configuration against the exact image it computes, all
at the same camera samples, so "time to RMSE 1e-3" compares like with like.

Other choices: the physical scene drops the DomeLight ambient (docs/model.md §3's
reference has no environment integration); ``path`` uses ``max_depth = 2``
so that path = direct lighting and the same references apply (full global
illumination would need a converged path-traced reference per spp point);
``roughplastic`` takes ``diffuse_reflectance = kd``, Beckmann roughness
``alpha = sqrt(2 / (n + 2))`` (the Phong/Beckmann correspondence of Walter et
al. 2007) and the interior IOR whose normal-incidence Fresnel reflectance is
mean(ks).

Timing: scene load (``compile``) apart from rendering; the first render
(tracing and JIT compilation) is reported as ``first_render`` and not
counted; ``render`` is the median of ``repeats`` renders with the same seed
(the same kernel; one render when the first took over 0.5 s), each waited
for with ``dr.sync_thread()``.  Big sweeps render in passes of at most
:data:`MAX_WAVEFRONT` camera samples (Mitsuba's ``samples_per_pass``).  Efficiency =
1 / (MSE * render seconds).  Time to RMSE 1e-3: log-log interpolation
between the sweep points around 1e-3, or, when the sweep ends above it, the
last point extrapolated with RMSE ~ 1/sqrt(time) (Monte Carlo).  Small
images are dominated by the per-render launch cost, so the headlines also
give a big-image estimate: the spp each integrator needs for RMSE 1e-3 (from
the sweep, in spp: per-pixel noise does not depend on the image size) times
its per-spp cost measured on the reference-cost image (1 megapixel by
default), against ``phong_local``'s measured 1 spp render there.

Reference cost: a ``reference_cost_width``-square 1 spp float64 reference
(classic equivalent, and physical) against the 1 spp renders of the same
image; best of several runs for both (the machine may be shared).

Public API: :class:`BenchOptions`, :func:`run_bench`, :func:`write_report`,
:func:`format_table`, :func:`classic_equivalent`, :func:`builtin_scene_dict`,
:func:`time_to_rmse`.
"""
from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import html
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

import numpy as np

from .errors import SceneError
from .fsutil import write_text_atomically
from .model import BLACK, Light, LightModel, Material, Scene

CONFIGS: tuple[str, ...] = ("phong_local", "direct", "path", "direct_builtin", "path_builtin")
#: Each configuration's built-in baseline for the ratios.
BASELINE: dict[str, str] = {"phong_local": "direct_builtin", "direct": "direct_builtin", "path": "path_builtin"}
SAMPLERS: tuple[str, ...] = ("stratified", "independent")
VARIANT_ORDER: tuple[str, ...] = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
RMSE_TARGET = 1e-3
PATH_MAX_DEPTH = 2
#: Camera samples per render pass (Mitsuba's samples_per_pass): bounds the JIT wavefront's memory.
MAX_WAVEFRONT = 1 << 22
EQUIVALENCE_TOL = 1e-9

FULL = dict(width=64, spp=(1, 4, 16, 64, 256, 1024), scalar_width=32, scalar_spp=(1, 4, 16),
            reference_cost_width=1024, repeats=3)
QUICK = dict(width=32, spp=(1, 4, 16, 64), scalar_width=8, scalar_spp=(1, 4), reference_cost_width=128,
             repeats=1)


@dataclass(frozen=True)
class BenchOptions:
    """What to run; ``None`` fields take the FULL (or, with ``quick``, the QUICK) defaults.

    width: image width of the JIT variants (the height keeps the scene's
    aspect); spp: their sweep (perfect squares for the stratified sampler).
    scalar_width / scalar_spp: the scalar_rgb sweep (Python plugins are
    called per ray there, so it is small); the JIT variants are rendered at
    that size too, for the scalar/JIT ratios.  variants: None = every
    variant that works here.  reference_cost_width: the square image for
    the reference-cost measurement (0: skip).
    """

    quick: bool = False
    variants: Optional[tuple[str, ...]] = None
    width: Optional[int] = None
    spp: Optional[tuple[int, ...]] = None
    scalar_width: Optional[int] = None
    scalar_spp: Optional[tuple[int, ...]] = None
    samplers: tuple[str, ...] = SAMPLERS
    configs: tuple[str, ...] = CONFIGS
    repeats: Optional[int] = None
    seed: int = 0
    reference_cost_width: Optional[int] = None
    progress: bool = True

    def resolved(self, name: str):
        v = getattr(self, name)
        return (QUICK if self.quick else FULL)[name] if v is None else v


# ---------------------------------------------------------------------------------------------------------
# Scene variants (model level)
# ---------------------------------------------------------------------------------------------------------

def resized(scene: Scene, width: int) -> Scene:
    """``scene`` with its film ``width`` pixels wide, the height keeping the aspect."""
    cam = scene.camera
    h = max(1, int(round(width * cam.height / cam.width)))
    return dataclasses.replace(scene, camera=dataclasses.replace(cam, width=int(width), height=h))


def physical_scene(scene: Scene) -> Scene:
    """The scene in physical mode without the DomeLight ambient (the reference has no environment)."""
    lm = dataclasses.replace(scene.light_model, mode="physical", ambient=BLACK)
    return dataclasses.replace(scene, light_model=lm)


def classic_equivalent(scene: Scene) -> Scene:
    """The classic scene whose docs/model.md §2 image is docs/model.md §3's direct lighting (module docstring).

    kd' = kd/pi, ks' = ks (n+2)/(2 pi), lobe 'phong', emission kept; lights
    with inverse_square attenuation (directional: none), no Ca/Cd/Cs; no
    ambient, shadows on, clamp off, local viewer iff perspective.  Where a
    ks' exceeds 1 (the BSDF accepts reflectances in [0, 1]) all kd', ks' are
    divided by the largest coefficient and all light colours multiplied by it.
    """
    coeffs = {m: (tuple(c / math.pi for c in m.kd), tuple(c * (m.exponent + 2.0) / (2.0 * math.pi) for c in m.ks))
              for m in scene.materials}
    # The BSDF takes reflectances in [0, 1] only: when ks (n+2)/(2 pi) exceeds 1, every kd, ks is divided and
    # every light colour multiplied by the same factor, which leaves each product C kd, C ks unchanged.
    scale = max([1.0] + [max(kd + ks) for kd, ks in coeffs.values()])
    mats: dict[Material, Material] = {}
    for m, (kd, ks) in coeffs.items():
        kd = tuple(c / scale for c in kd)
        mats[m] = dataclasses.replace(m, ka=kd, kd=kd, ks=tuple(c / scale for c in ks), lobe="phong")
    shapes = tuple(dataclasses.replace(s, material=mats[s.material]) for s in scene.shapes)
    lights = tuple(dataclasses.replace(l, attenuation="none" if l.kind == "directional" else "inverse_square",
                                       color=tuple(c * scale for c in l.color), ambient=BLACK, diffuse=None,
                                       specular=None) for l in scene.lights)
    lm = scene.light_model
    lm2 = LightModel(ambient=BLACK, local_viewer=scene.camera.projection == "perspective", two_sided=lm.two_sided,
                     shadows=True, clamp=False, mode="classic", background=lm.background)
    return dataclasses.replace(scene, shapes=shapes, lights=lights, light_model=lm2)


def builtin_exact(scene: Scene) -> bool:
    """True when the built-in scene has the model's BRDF and emitters (diffuse only; point/directional)."""
    return (all(not m.has_specular for m in scene.materials)
            and all(l.kind in ("point", "directional") and l.area is None for l in scene.lights))


def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def builtin_bsdf(m: Material, two_sided: bool = False) -> dict:
    """``diffuse`` (ks = 0) or ``roughplastic`` (module docstring for the mapping)."""
    if not m.has_specular:
        d: dict[str, Any] = {"type": "diffuse", "reflectance": _rgb(m.kd)}
    else:
        f0 = min(0.95, max(1e-4, float(np.mean(m.ks))))
        s = math.sqrt(f0)
        d = {"type": "roughplastic", "distribution": "beckmann",
             "alpha": float(math.sqrt(2.0 / (float(m.exponent) + 2.0))),
             "diffuse_reflectance": _rgb(m.kd), "int_ior": float((1.0 + s) / (1.0 - s)), "ext_ior": 1.0}
    return {"type": "twosided", "bsdf": d} if two_sided else d


def builtin_light(light: Light) -> dict:
    """Mitsuba's ``point`` / ``spot`` / ``directional`` for a model light (physical: C in W/sr or W/m^2)."""
    import mitsuba as mi
    if light.kind == "directional":
        return {"type": "directional", "direction": list(map(float, light.direction)),
                "irradiance": _rgb(light.color)}
    if light.kind == "point":
        return {"type": "point", "position": list(map(float, light.position)), "intensity": _rgb(light.color)}
    p = np.asarray(light.position, np.float64)
    a = np.asarray(light.direction, np.float64)
    a = a / np.linalg.norm(a)
    up = [0.0, 1.0, 0.0] if abs(a[1]) < 0.9 else [1.0, 0.0, 0.0]
    cutoff = min(float(light.cutoff_angle), 90.0)
    theta0 = cutoff * (1.0 - min(1.0, max(0.0, float(light.softness))))
    return {"type": "spot", "to_world": mi.ScalarTransform4f().look_at(origin=p.tolist(), target=(p + a).tolist(), up=up),
            "intensity": _rgb(light.color), "cutoff_angle": cutoff, "beam_width": max(1e-3, min(theta0, cutoff - 1e-3))}


def builtin_scene_dict(scene: Scene, integrator: dict, sensor: dict) -> dict:
    """The built-in-only Mitsuba dict of ``scene`` (physical): same shapes and camera, Mitsuba's own BSDFs/emitters."""
    from .mitsuba.build import BuildOptions, build_scene_dict
    d = build_scene_dict(physical_scene(scene), BuildOptions(mode="physical", integrator="direct"))
    d["integrator"], d["sensor"] = integrator, sensor
    two = scene.light_model.two_sided
    for i, m in enumerate(scene.materials):
        d[f"mat{i}"] = builtin_bsdf(m, two)
    for i, l in enumerate(scene.lights):
        key = f"light{i}"
        if isinstance(d.get(key), dict) and str(d[key].get("type", "")).startswith("phong_"):
            d[key] = builtin_light(l)
    return d


def _load(d: dict):
    """Load an edited scene dict (see :func:`scenecompiler.mitsuba.build.load_scene_dict`)."""
    from .mitsuba.build import load_scene_dict
    return load_scene_dict(d)


def _sampler(kind: str, spp: int, seed: int) -> dict:
    if kind == "stratified":
        root = int(round(math.sqrt(spp)))
        if root * root != spp:
            raise SceneError(f"spp = {spp} is not a perfect square (the stratified sampler needs N x N)")
        return {"type": "stratified", "sample_count": spp, "jitter": False, "seed": seed}
    if kind == "independent":
        return {"type": "independent", "sample_count": spp, "seed": seed}
    raise SceneError(f"unknown sampler {kind!r} (stratified or independent)")


def _spp_per_pass(scene: Scene, spp: int) -> int:
    px = scene.camera.width * scene.camera.height
    per = max(1, MAX_WAVEFRONT // max(1, px))
    if per >= spp:
        return spp
    while spp % per:   # whole passes only
        per -= 1
    return per


def config_dict(config: str, scene: Scene, spp: int, sampler: str, seed: int) -> dict:
    """The Mitsuba dict of one bench configuration (module docstring)."""
    from .mitsuba.build import BuildOptions, build_scene_dict, sensor_dict
    sensor = sensor_dict(scene.camera, spp, seed)
    sensor["sampler"] = _sampler(sampler, spp, seed)
    spp_pass = _spp_per_pass(scene, spp)
    if config == "phong_local":
        d = build_scene_dict(classic_equivalent(scene), BuildOptions(mode="classic", spp=spp, seed=seed))
    elif config in ("direct", "path"):
        d = build_scene_dict(physical_scene(scene), BuildOptions(
            mode="physical", integrator=config, spp=spp, seed=seed,
            max_depth=PATH_MAX_DEPTH if config == "path" else -1))
    elif config in ("direct_builtin", "path_builtin"):
        integ = {"type": "direct"} if config == "direct_builtin" else {"type": "path", "max_depth": PATH_MAX_DEPTH}
        d = builtin_scene_dict(scene, integ, sensor)
    else:
        raise SceneError(f"unknown bench configuration {config!r} (one of {', '.join(CONFIGS)})")
    d["sensor"] = sensor
    if spp_pass < spp:
        d["integrator"] = dict(d["integrator"], samples_per_pass=spp_pass)
    return d


# ---------------------------------------------------------------------------------------------------------
# Measuring
# ---------------------------------------------------------------------------------------------------------

def _render(ms, spp: int, seed: int):
    import drjit as dr
    import mitsuba as mi
    img = mi.render(ms, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    return img


def measure(d: dict, spp: int, seed: int, repeats: int) -> dict:
    """Load (timed: ``compile``), warm up (``first_render``), then the median of ``repeats`` timed renders."""
    t0 = time.perf_counter()
    ms = _load(d)
    t1 = time.perf_counter()
    _render(ms, spp, seed)
    t2 = time.perf_counter()
    times = []
    img = None
    # A render of over half a second is timed once: its median would cost more than it tells.
    for _ in range(max(1, repeats if t2 - t1 < 0.5 else 1)):
        a = time.perf_counter()
        img = _render(ms, spp, seed)
        times.append(time.perf_counter() - a)
    arr = np.array(img, dtype=np.float64)[..., :3]
    return {"image": arr, "compile_s": t1 - t0, "first_render_s": t2 - t1, "render_s": statistics.median(times),
            "render_runs_s": times}


def _render_once(d: dict, spp: int, seed: int) -> np.ndarray:
    ms = _load(d)
    return np.array(_render(ms, spp, seed), dtype=np.float64)[..., :3]


def time_to_rmse(points: Sequence[tuple[float, float]], target: float = RMSE_TARGET) -> tuple[Optional[float], str]:
    """Seconds to reach RMSE ``target`` from (seconds, rmse) sweep points; and how it was found.

    'measured' (the first point is already there), 'interpolated' (log-log
    between the points around it) or 'extrapolated' (from the last point,
    RMSE ~ 1/sqrt(time)).  (None, 'none') without usable points.
    """
    pts = sorted((float(t), float(r)) for t, r in points if t and t > 0 and r is not None and math.isfinite(r))
    if not pts:
        return None, "none"
    if pts[0][1] <= target:
        return pts[0][0], "measured"
    for (t0, r0), (t1, r1) in zip(pts, pts[1:]):
        if r1 <= target < r0 and r1 > 0:
            a = (math.log(target) - math.log(r0)) / (math.log(r1) - math.log(r0))
            return math.exp(math.log(t0) + a * (math.log(t1) - math.log(t0))), "interpolated"
    t, r = pts[-1]
    return t * (r / target) ** 2, "extrapolated"


class _Refs:
    """Lazily computed, cached references (module docstring, 'References')."""

    def __init__(self, scene: Scene, seed: int, tick: Callable[[str], None]) -> None:
        self.scene, self.seed, self.tick = scene, seed, tick
        self.cache: dict[tuple, tuple[np.ndarray, str, float]] = {}
        self.exact = builtin_exact(scene)
        self.equivalence: dict[int, float] = {}

    def float64(self, sc: Scene, spp: int, mode: str = "physical") -> tuple[np.ndarray, str, float]:
        from .reference import reference_image
        key = ("float64", sc.camera.width, spp, mode)
        if key not in self.cache:
            self.tick(f"float64 reference {sc.camera.width}px {spp} spp")
            src = physical_scene(sc) if mode == "physical" else classic_equivalent(sc)
            t = time.perf_counter()
            img = reference_image(src, spp=spp, mode=mode)
            self.cache[key] = (img, "float64" if mode == "physical" else "float64_classic", time.perf_counter() - t)
        return self.cache[key]

    def equivalence_max_abs(self, sc: Scene) -> float:
        """max |classic-equivalent reference - physical reference| at 1 spp (module docstring)."""
        w = sc.camera.width
        if w not in self.equivalence:
            a = self.float64(sc, 1, "physical")[0]
            b = self.float64(sc, 1, "classic")[0]
            self.equivalence[w] = float(np.max(np.abs(a - b))) if a.size else 0.0
        return self.equivalence[w]

    def per_light(self, family: str, variant: str, sc: Scene, sampler: str, spp: int) -> tuple[np.ndarray, str, float]:
        """Sum of one-light ``direct`` renders (``family`` 'ours' or 'builtin') at the same samples."""
        key = ("per_light", family, variant, sc.camera.width, sampler, spp)
        if key not in self.cache:
            self.tick(f"per-light reference {family} {sampler} {spp} spp")
            t = time.perf_counter()
            total = np.zeros((sc.camera.height, sc.camera.width, 3))
            for i in range(len(sc.lights)):
                one = dataclasses.replace(sc, lights=(sc.lights[i],))
                d = config_dict("direct" if family == "ours" else "direct_builtin", one, spp, sampler, self.seed)
                d["integrator"] = dict(d["integrator"], bsdf_samples=0, emitter_samples=1)
                total += _render_once(d, spp, self.seed)
            self.cache[key] = (total, "per_light", time.perf_counter() - t)
        return self.cache[key]

    def get(self, config: str, variant: str, sc: Scene, sampler: str, spp: int) -> tuple[np.ndarray, str, float]:
        if config == "phong_local":
            if sampler != "stratified":
                raise SceneError("phong_local is benched with the stratified sampler only (it draws no samples "
                                 "besides the camera's)")
            if self.equivalence_max_abs(sc) > EQUIVALENCE_TOL:
                return self.float64(sc, spp, "classic")
            return self.float64(sc, spp, "physical")
        family = "builtin" if config.endswith("_builtin") else "ours"
        if sampler == "stratified" and (family == "ours" or self.exact):
            return self.float64(sc, spp, "physical")
        return self.per_light(family, variant, sc, sampler, spp)


def working_variants(requested: Optional[Sequence[str]] = None) -> tuple[list[str], dict[str, str]]:
    """The variants to bench (JIT ones first) and, for the others, why not."""
    from .errors import VariantError
    from .mitsuba.variants import select_variant
    names = list(requested) if requested else list(VARIANT_ORDER)
    ok, why = [], {}
    for v in names:
        try:
            got, _ = select_variant(v)
            if got != v:  # pragma: no cover - select_variant returns explicit names unchanged
                raise VariantError(f"{v} resolved to {got}")
            ok.append(v)
        except VariantError as e:
            if requested:
                raise
            why[v] = str(e)
    ok.sort(key=lambda v: VARIANT_ORDER.index(v) if v in VARIANT_ORDER else len(VARIANT_ORDER))
    return ok, why


def _plan(opts: BenchOptions, variants: list[str]) -> list[dict]:
    """Run groups: (variant, width, spp list, samplers). Scalar gets its small sweep; JIT variants repeat it."""
    groups = []
    jit = [v for v in variants if v != "scalar_rgb"]
    for v in jit:
        groups.append({"variant": v, "width": int(opts.resolved("width")), "spp": tuple(opts.resolved("spp")),
                       "samplers": tuple(opts.samplers), "purpose": "sweep"})
    if "scalar_rgb" in variants:
        sw, sspp = int(opts.resolved("scalar_width")), tuple(opts.resolved("scalar_spp"))
        groups.append({"variant": "scalar_rgb", "width": sw, "spp": sspp, "samplers": ("stratified",),
                       "purpose": "sweep"})
        for v in jit:
            if sw != int(opts.resolved("width")) or not set(sspp) <= set(opts.resolved("spp")):
                groups.append({"variant": v, "width": sw, "spp": sspp, "samplers": ("stratified",),
                               "purpose": "scalar_match"})
    return groups


def _clean(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


#: spp of the big-image renders that give the per-sample cost for the 1-megapixel time-to-1e-3 estimate.
BIG_SPP = 4


def _reference_cost(scene: Scene, width: int, variant: str, seed: int, repeats: int) -> dict:
    """A ``width``-square float64 reference (classic equivalent and physical) against the 1 spp renders.

    Every time is the best of ``max(2, repeats)`` runs (renders after a warm-up): on a machine shared
    with other work the minimum is the least disturbed figure, for the reference as for the renders.
    Also renders ``direct`` and ``direct_builtin`` at :data:`BIG_SPP` spp with both samplers, for the
    per-sample cost at this size (``{config}_{sampler}_per_spp_s``).
    """
    from .mitsuba.variants import set_variant
    from .reference import reference_image
    n = max(2, repeats)
    sq = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=width))
    out: dict[str, Any] = {"width": width, "height": width, "lights": len(scene.lights), "variant": variant,
                           "timing": f"best of {n}"}
    set_variant(variant)
    for config in ("phong_local", "direct_builtin", "direct"):
        m = measure(config_dict(config, sq, 1, "stratified", seed), 1, seed, n)
        out[f"{config}_render_s"] = min(m["render_runs_s"])
    for config in ("direct_builtin", "direct"):
        for sampler in SAMPLERS:
            m = measure(config_dict(config, sq, BIG_SPP, sampler, seed), BIG_SPP, seed, n)
            out[f"{config}_{sampler}_per_spp_s"] = min(m["render_runs_s"]) / BIG_SPP
    for mode, src in (("classic", classic_equivalent(sq)), ("physical", physical_scene(sq))):
        ts = []
        for _ in range(n):
            t = time.perf_counter()
            reference_image(src, spp=1, mode=mode)
            ts.append(time.perf_counter() - t)
        out[f"reference_{mode}_s"] = min(ts)
        out[f"reference_{mode}_runs_s"] = ts
    out["ratio_classic_vs_phong_local"] = out["reference_classic_s"] / out["phong_local_render_s"]
    out["ratio_physical_vs_direct"] = out["reference_physical_s"] / out["direct_render_s"]
    out["ratio_physical_vs_direct_builtin"] = out["reference_physical_s"] / out["direct_builtin_render_s"]
    from .reference.image import _threads
    out["reference_threads"] = _threads()
    return out


def run_bench(paths: Sequence[str], opts: BenchOptions = BenchOptions()) -> dict:
    """Run the bench on the USD files ``paths``; returns the bench.json dict (images not included)."""
    from .api import load
    from .compare import compare
    from .mitsuba.variants import set_variant
    t_start = time.perf_counter()
    variants, skipped = working_variants(opts.variants)
    if not variants:
        raise SceneError("no Mitsuba variant works here (see `scenecompiler doctor`)")
    for s in opts.samplers:
        if s not in SAMPLERS:
            raise SceneError(f"unknown sampler {s!r} (stratified or independent)")
    for c in opts.configs:
        if c not in CONFIGS:
            raise SceneError(f"unknown bench configuration {c!r} (one of {', '.join(CONFIGS)})")
    groups = _plan(opts, variants)
    for g in groups:
        for spp in g["spp"]:
            if spp < 1:
                raise SceneError(f"spp must be >= 1, got {spp}")
            if "stratified" in g["samplers"] and int(round(math.sqrt(spp))) ** 2 != spp:
                raise SceneError(f"spp = {spp} is not a perfect square (the stratified sampler and the reference's "
                                 "stratum centres need N x N: 1, 4, 16, 64, ...)")
    repeats = int(opts.resolved("repeats"))
    scenes = [(p, load(p)) for p in paths]
    for p, sc in scenes:
        if not sc.lights:
            raise SceneError("the bench needs a scene with at least one light", file=p)
    def jobs(g):
        return [(sampler, config, spp) for sampler in g["samplers"] for config in opts.configs for spp in g["spp"]
                if not (config == "phong_local" and sampler != "stratified")]

    total = sum(len(jobs(g)) for g in groups) * len(scenes)
    from tqdm import tqdm
    bar = tqdm(total=total, desc="bench", unit="render", disable=not opts.progress, file=sys.stderr,
               dynamic_ncols=True, leave=True)
    rows: list[dict] = []
    previews: dict[str, dict[str, np.ndarray]] = {}
    scene_info = []
    ref_cost = {}
    for path, scene0 in scenes:
        name = os.path.splitext(os.path.basename(path))[0]
        refs = _Refs(scene0, opts.seed, lambda msg: bar.set_postfix_str(msg[:48], refresh=True))
        notes = []
        if any(l.area is not None for l in scene0.lights):
            notes.append("area lights: the physical renders use Mitsuba area emitters, the references point "
                         "lights: their error includes that approximation")
        if any(c != 0 for c in scene0.light_model.ambient):
            notes.append("DomeLight ambient dropped in the physical configurations (no environment in the reference)")
        for g in groups:
            set_variant(g["variant"])
            sc = resized(scene0, g["width"])
            for sampler, config, spp in jobs(g):
                bar.set_description(f"{name} {g['variant'].split('_')[0]} {config} {sampler[:5]} {spp}")
                ref, ref_kind, ref_s = refs.get(config, g["variant"], sc, sampler, spp)
                m = measure(config_dict(config, sc, spp, sampler, opts.seed), spp, opts.seed, repeats)
                met = compare(m["image"], ref, flip=False)
                mse = met.rmse ** 2
                rows.append({
                    "scene": name, "config": config, "variant": g["variant"], "sampler": sampler,
                    "width": sc.camera.width, "height": sc.camera.height, "spp": spp,
                    "purpose": g["purpose"],
                    "compile_s": m["compile_s"], "first_render_s": m["first_render_s"],
                    "render_s": m["render_s"], "render_runs_s": m["render_runs_s"],
                    "rmse": met.rmse, "max_abs": met.max_abs, "mean_abs": met.overall.mean_abs,
                    "efficiency": (1.0 / (mse * m["render_s"])) if mse > 0 else math.inf,
                    "reference_kind": ref_kind, "reference_s": ref_s,
                    "nan_pixels": met.nan_pixels, "inf_pixels": met.inf_pixels,
                })
                if g["purpose"] == "sweep" and sampler == g["samplers"][0] and spp in (g["spp"][0], g["spp"][-1]):
                    key = f"{name}|{g['variant']}|{sampler}"
                    previews.setdefault(key, {})[f"{config} {spp} spp"] = m["image"]
                    previews[key].setdefault(f"reference ({ref_kind}) {spp} spp", ref)
                bar.update(1)
        main = resized(scene0, int(opts.resolved("width")))
        eq = refs.equivalence_max_abs(main)
        checks = {}
        jit = [v for v in variants if v != "scalar_rgb"] or variants
        set_variant(jit[0])
        bar.set_postfix_str("per-light check", refresh=True)
        f64 = refs.float64(main, 1, "physical")[0]
        for family in ("ours",) + (("builtin",) if refs.exact else ()):
            pl = refs.per_light(family, jit[0], main, "stratified", 1)[0]
            checks[family] = float(np.max(np.abs(pl - f64)))
        rcw = int(opts.resolved("reference_cost_width") or 0)
        if rcw > 0:
            bar.set_description(f"{name} reference cost {rcw}x{rcw}")
            ref_cost[name] = _reference_cost(scene0, rcw, jit[0], opts.seed, repeats)
        scene_info.append({"scene": name, "path": path, "lights": len(scene0.lights),
                           "shapes": len(scene0.shapes), "materials": len(scene0.materials),
                           "builtin_exact": refs.exact, "equivalence_max_abs": eq, "notes": notes,
                           "per_light_vs_float64_max_abs": checks,
                           "reference_seconds": {f"{k[0]}|{k[1]}|{k[2]}|{k[3]}" if len(k) == 4 else "|".join(map(str, k)): v[2]
                                                 for k, v in refs.cache.items()}})
    bar.close()
    result = {
        "schema": "scenecompiler-bench/1",
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "quick": opts.quick,
        "machine": machine_info(),
        "variants": variants, "variants_skipped": skipped,
        "configs": list(opts.configs), "samplers": list(opts.samplers),
        "groups": [dict(g, spp=list(g["spp"]), samplers=list(g["samplers"])) for g in groups],
        "repeats": repeats, "seed": opts.seed, "rmse_target": RMSE_TARGET, "path_max_depth": PATH_MAX_DEPTH,
        "scenes": scene_info, "rows": rows, "reference_cost": ref_cost,
    }
    result["time_to_target"] = _times_to_target(rows)
    result["ratios"] = _ratios(rows)
    result["headlines"] = _headlines(result)
    result["total_s"] = time.perf_counter() - t_start
    result["_previews"] = previews
    return result


def machine_info() -> dict:
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpu_count": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import drjit
        import mitsuba
        info["mitsuba"], info["drjit"] = mitsuba.__version__, drjit.__version__
    except Exception:  # pragma: no cover
        pass
    try:
        info["load_average"] = os.getloadavg()
    except OSError:  # pragma: no cover
        pass
    return info


def _series(rows: list[dict]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault((r["scene"], r["variant"], r["width"], r["sampler"], r["config"]), []).append(r)
    for v in out.values():
        v.sort(key=lambda r: r["spp"])
    return out


def _times_to_target(rows: list[dict]) -> list[dict]:
    out = []
    for (scene, variant, width, sampler, config), rs in _series(rows).items():
        t, how = time_to_rmse([(r["render_s"], r["rmse"]) for r in rs])
        out.append({"scene": scene, "variant": variant, "width": width, "sampler": sampler, "config": config,
                    "seconds": t, "how": how})
    return out


def _ratios(rows: list[dict]) -> list[dict]:
    """Each configuration against its built-in baseline at the same scene, variant, size, sampler and spp."""
    idx = {(r["scene"], r["variant"], r["width"], r["sampler"], r["spp"], r["config"]): r for r in rows}
    tt = {(d["scene"], d["variant"], d["width"], d["sampler"], d["config"]): d for d in _times_to_target(rows)}
    out = []
    for (scene, variant, width, sampler, spp, config), r in idx.items():
        base = BASELINE.get(config)
        b = idx.get((scene, variant, width, sampler, spp, base)) if base else None
        if b is None:
            continue
        ta = tt.get((scene, variant, width, sampler, config), {}).get("seconds")
        tb = tt.get((scene, variant, width, sampler, base), {}).get("seconds")
        out.append({"kind": "builtin", "scene": scene, "variant": variant, "width": width, "sampler": sampler,
                    "spp": spp, "config": config, "baseline": base, "time_ratio": r["render_s"] / b["render_s"],
                    # None where the baseline is exact (inf efficiency: e.g. one light, no noise to compare)
                    "efficiency_ratio": (None if not math.isfinite(b["efficiency"]) else
                                         r["efficiency"] / b["efficiency"] if b["efficiency"] > 0 else math.inf),
                    "time_to_target_ratio": (ta / tb) if ta and tb else None})
    # scalar against each JIT variant, same configuration, size, sampler and spp
    for (scene, variant, width, sampler, spp, config), r in idx.items():
        if variant != "scalar_rgb":
            continue
        for (s2, v2, w2, sa2, spp2, c2), r2 in idx.items():
            if v2 != "scalar_rgb" and (s2, w2, sa2, spp2, c2) == (scene, width, sampler, spp, config):
                out.append({"kind": "variant", "scene": scene, "variant": "scalar_rgb", "width": width, "sampler": sampler, "spp": spp,
                            "config": config, "baseline": f"{config} @ {v2}",
                            "time_ratio": r["render_s"] / r2["render_s"], "efficiency_ratio": None,
                            "time_to_target_ratio": None})
    return out


def _headlines(res: dict) -> dict:
    """The figures the README quotes (see module docstring); None where a piece was not run."""
    rows = res["rows"]
    tt = res["time_to_target"]
    jit = [v for v in res["variants"] if v != "scalar_rgb"]
    h: dict[str, Any] = {}
    if not jit:
        return h
    v = jit[0]
    h["variant"] = v
    for s in res["scenes"]:
        name = s["scene"]
        e: dict[str, Any] = {}
        width = max((r["width"] for r in rows if r["scene"] == name and r["variant"] == v), default=None)
        t = {(d["sampler"], d["config"]): d for d in tt if d["scene"] == name and d["variant"] == v
             and d["width"] == width}
        for sampler in res["samplers"]:
            pl = t.get(("stratified", "phong_local")) or t.get((sampler, "phong_local"))
            for other in ("direct_builtin", "direct"):
                o = t.get((sampler, other))
                if pl and o and pl["seconds"] and o["seconds"]:
                    e[f"phong_local_vs_{other}_{sampler}_time_to_1e-3"] = {
                        "phong_local_s": pl["seconds"], f"{other}_s": o["seconds"], f"{other}_how": o["how"],
                        "ratio": pl["seconds"] / o["seconds"]}
        top = max((x["spp"] for x in rows if x["scene"] == name and x["variant"] == v and x["width"] == width),
                  default=None)
        for sampler in res["samplers"]:
            big = {r["config"]: r for r in rows if r["scene"] == name and r["variant"] == v and r["width"] == width
                   and r["sampler"] == sampler and r["spp"] == top}
            for ours, theirs in (("path", "path_builtin"), ("direct", "direct_builtin")):
                if ours in big and theirs in big:
                    e[f"{ours}_phong_vs_builtin_{sampler}_time_ratio"] = {
                        "spp": top, "width": width, "ratio": big[ours]["render_s"] / big[theirs]["render_s"],
                        "builtin_bsdfs": "diffuse" if s["builtin_exact"] else "diffuse + roughplastic"}
        sc = [r for r in res["ratios"] if r["scene"] == name and r["kind"] == "variant"]
        if sc:
            top = max(r["spp"] for r in sc)
            e["scalar_vs_jit_time_ratio"] = {f"{r['config']} ({r['baseline'].split(' @ ')[1]}, {r['width']}px, {top} spp)":
                                             r["time_ratio"] for r in sc if r["spp"] == top}
        if name in res["reference_cost"]:
            rc = res["reference_cost"][name]
            # Time to RMSE 1e-3 for a big image: the spp each configuration needs (from this sweep: the
            # per-pixel noise does not depend on the image size) times its measured per-spp cost there.
            big = {}
            for sampler in res["samplers"]:
                for cfg in ("direct_builtin", "direct"):
                    pts = [(r["spp"], r["rmse"]) for r in rows if r["scene"] == name and r["variant"] == v
                           and r["width"] == width and r["sampler"] == sampler and r["config"] == cfg]
                    need, how = time_to_rmse(pts)
                    per = rc.get(f"{cfg}_{sampler}_per_spp_s")
                    if need and per:
                        big[f"{cfg}_{sampler}"] = {"spp_needed": need, "spp_how": how, "seconds": need * per}
            pl = rc["phong_local_render_s"]
            e[f"time_to_1e-3_at_{rc['width']}x{rc['height']}_estimate"] = {
                "phong_local_s": pl, **{k: dict(d, phong_local_ratio=pl / d["seconds"]) for k, d in big.items()}}
            e["reference_cost"] = {k: rc[k] for k in ("width", "ratio_classic_vs_phong_local", "ratio_physical_vs_direct",
                                                      "ratio_physical_vs_direct_builtin", "reference_classic_s",
                                                      "reference_physical_s", "phong_local_render_s",
                                                      "direct_render_s", "direct_builtin_render_s", "timing")}
        h[name] = e
    return h


# ---------------------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------------------

def _fmt(v, spec: str = ".3g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return format(v, spec)


TABLE_COLUMNS = ("scene", "config", "variant", "sampler", "size", "spp", "compile ms", "first ms", "render ms",
                 "RMSE", "max err", "efficiency", "reference")


def table_rows(res: dict) -> list[list[str]]:
    out = []
    for r in res["rows"]:
        out.append([r["scene"], r["config"], r["variant"], r["sampler"], f"{r['width']}x{r['height']}", str(r["spp"]),
                    _fmt(r["compile_s"] * 1e3, ".1f"), _fmt(r["first_render_s"] * 1e3, ".0f"),
                    _fmt(r["render_s"] * 1e3, ".2f"), _fmt(r["rmse"], ".2e"), _fmt(r["max_abs"], ".2e"),
                    _fmt(r["efficiency"], ".3g"), r["reference_kind"]])
    return out


def format_table(res: dict) -> str:
    """The plain-text table printed by the CLI (one row per render, then times to 1e-3 and ratios)."""
    rows = table_rows(res)
    widths = [max(len(c), *(len(r[i]) for r in rows)) if rows else len(c) for i, c in enumerate(TABLE_COLUMNS)]
    line = lambda cells: "  ".join(c.rjust(w) if i >= 5 else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
    out = [line(TABLE_COLUMNS), line(["-" * w for w in widths])] + [line(r) for r in rows]
    out.append("")
    out.append(f"time to RMSE {RMSE_TARGET:g}:")
    for d in res["time_to_target"]:
        out.append(f"  {d['scene']} {d['variant']} {d['width']}px {d['sampler']:11s} {d['config']:15s} "
                   f"{_fmt(d['seconds'] and d['seconds'] * 1e3, '.3g')} ms ({d['how']})")
    out.append("")
    out.append("against the built-in baseline (same scene, variant, size, sampler, spp): time ratio, efficiency ratio")
    for r in res["ratios"]:
        if r["kind"] != "builtin":
            continue
        out.append(f"  {r['scene']} {r['variant']} {r['width']}px {r['sampler']:11s} {r['spp']:5d} spp "
                   f"{r['config']:12s}/{r['baseline']:15s} time x{_fmt(r['time_ratio'])}  "
                   f"efficiency x{_fmt(r['efficiency_ratio'])}")
    sc = [r for r in res["ratios"] if r["kind"] == "variant"]
    if sc:
        out.append("")
        out.append("scalar_rgb against the JIT variant (same configuration, size, sampler, spp): time ratio")
        for r in sc:
            out.append(f"  {r['scene']} {r['width']}px {r['spp']:4d} spp {r['config']:15s} vs {r['baseline']:30s} "
                       f"x{_fmt(r['time_ratio'])}")
    for name, rc in res["reference_cost"].items():
        out.append("")
        out.append(f"reference cost ({name}, {rc['width']}x{rc['height']}, {rc['lights']} lights, "
                   f"{rc['reference_threads']} threads): classic {rc['reference_classic_s']:.2f} s = "
                   f"x{rc['ratio_classic_vs_phong_local']:.1f} the {rc['variant']} phong_local 1 spp render "
                   f"({rc['phong_local_render_s'] * 1e3:.0f} ms); physical {rc['reference_physical_s']:.2f} s = "
                   f"x{rc['ratio_physical_vs_direct']:.1f} direct ({rc['direct_render_s'] * 1e3:.0f} ms), "
                   f"x{rc['ratio_physical_vs_direct_builtin']:.1f} direct_builtin "
                   f"({rc['direct_builtin_render_s'] * 1e3:.0f} ms)")
    out.append(f"\ntotal {res['total_s']:.1f} s on {res['machine'].get('cpu_count')} CPU threads")
    return "\n".join(out)


def _png_tag(png: bytes, alt: str, width: Optional[int] = None) -> str:
    w = f' width="{width}"' if width else ""
    return (f'<img alt="{html.escape(alt)}"{w} src="data:image/png;base64,'
            f'{base64.b64encode(png).decode("ascii")}">')


def _plots(res: dict) -> list[tuple[str, bytes]]:
    from .report.plots import loglog_png
    figs = []
    for (scene, variant, width, sampler) in sorted({(r["scene"], r["variant"], r["width"], r["sampler"]) for r in res["rows"]}):
        series = {}
        for cfg in res["configs"]:
            rs = sorted((r for r in res["rows"] if (r["scene"], r["variant"], r["width"], r["sampler"], r["config"])
                         == (scene, variant, width, sampler, cfg)), key=lambda r: r["spp"])
            label = cfg
            if not rs and cfg == "phong_local":
                # phong_local runs with the stratified sampler only; its cost does not depend on the sampler
                rs = sorted((r for r in res["rows"] if (r["scene"], r["variant"], r["width"], r["sampler"], r["config"])
                             == (scene, variant, width, "stratified", cfg)), key=lambda r: r["spp"])
                label = "phong_local (stratified)"
            if rs:
                series[label] = ([r["render_s"] for r in rs], [max(r["rmse"], 1e-12) for r in rs])
        if series:
            ts = [t for x, _ in series.values() for t in x if t > 0]
            series[f"RMSE {RMSE_TARGET:g}"] = ([min(ts), max(ts)], [RMSE_TARGET, RMSE_TARGET])
            title = f"{scene}: {variant}, {width}px, {sampler} sampler (points: spp sweep)"
            figs.append((title, loglog_png(series, "render time (s)", "RMSE against the reference", title)))
    return figs


def write_report(res: dict, directory: str) -> tuple[str, str]:
    """Write ``directory``/bench.json and a self-contained ``report.html`` (images inlined); returns both paths."""
    from .report.plots import image_png
    os.makedirs(directory, exist_ok=True)
    previews = res.get("_previews", {})
    data = _clean({k: v for k, v in res.items() if not k.startswith("_")})
    jpath = os.path.join(directory, "bench.json")
    write_text_atomically(jpath, json.dumps(data, indent=1))

    esc = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler bench</title><style>",
             "body{font-family:sans-serif;margin:1.5em;max-width:1400px} table{border-collapse:collapse;font-size:12px}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right} th{background:#eee}"
             "td.l{text-align:left} pre{background:#f6f6f6;padding:.6em;font-size:12px;white-space:pre-wrap}"
             ".figs img{margin:4px}</style></head><body>",
             "<h1>scenecompiler bench</h1>",
             f"<p>{esc(data['created'])}; machine: {esc(json.dumps(data['machine']))}; variants: "
             f"{esc(', '.join(data['variants']))}"
             + (f" (not available: {esc('; '.join(f'{k}: {v}' for k, v in data['variants_skipped'].items()))})"
                if data["variants_skipped"] else "")
             + f"; repeats {data['repeats']}; total {data['total_s']:.1f} s.</p>",
             "<h2>Headlines</h2><pre>" + esc(json.dumps(data["headlines"], indent=1)) + "</pre>",
             "<h2>Method</h2><pre>" + esc(__doc__.split("Public API")[0].strip()) + "</pre>"]
    for s in data["scenes"]:
        parts.append(f"<h3>{esc(s['scene'])}</h3><p>{esc(s['path'])}: {s['lights']} lights, {s['shapes']} shapes; "
                     f"built-in scene has the model's BRDF/emitters: {s['builtin_exact']}; classic equivalent vs "
                     f"physical reference max |diff| at 1 spp: {_fmt(s['equivalence_max_abs'], '.2e')}; per-light "
                     f"direct sum vs float64 at 1 spp: {esc(json.dumps(s['per_light_vs_float64_max_abs']))}. "
                     + esc(" ".join(s["notes"])) + "</p>")
    parts.append("<h2>Error against time</h2><div class='figs'>")
    for title, png in _plots(res):
        parts.append(_png_tag(png, title))
    parts.append("</div><h2>All renders</h2><table><tr>" + "".join(f"<th>{esc(c)}</th>" for c in TABLE_COLUMNS)
                 + "</tr>")
    for r in table_rows(res):
        parts.append("<tr>" + "".join(f"<td class='l'>{esc(c)}</td>" if i < 5 else f"<td>{esc(c)}</td>"
                                      for i, c in enumerate(r)) + "</tr>")
    parts.append("</table><h2>Time to RMSE 1e-3</h2><table><tr><th>scene</th><th>variant</th><th>width</th>"
                 "<th>sampler</th><th>config</th><th>ms</th><th>how</th></tr>")
    for d in data["time_to_target"]:
        parts.append(f"<tr><td class='l'>{esc(d['scene'])}</td><td class='l'>{esc(d['variant'])}</td><td>{d['width']}</td>"
                     f"<td class='l'>{d['sampler']}</td><td class='l'>{d['config']}</td>"
                     f"<td>{_fmt(d['seconds'] and d['seconds'] * 1e3)}</td><td class='l'>{d['how']}</td></tr>")
    parts.append("</table><h2>Ratios against the built-in baseline (same run)</h2><table><tr><th>scene</th>"
                 "<th>variant</th><th>width</th><th>sampler</th><th>spp</th><th>config</th><th>baseline</th>"
                 "<th>time ratio</th><th>efficiency ratio</th><th>time-to-1e-3 ratio</th></tr>")
    for r in data["ratios"]:
        parts.append(f"<tr><td class='l'>{esc(r['scene'])}</td><td class='l'>{r['variant']}</td><td>{r['width']}</td>"
                     f"<td class='l'>{r['sampler']}</td><td>{r['spp']}</td><td class='l'>{r['config']}</td>"
                     f"<td class='l'>{esc(r['baseline'])}</td><td>{_fmt(r['time_ratio'])}</td>"
                     f"<td>{_fmt(r['efficiency_ratio'])}</td><td>{_fmt(r['time_to_target_ratio'])}</td></tr>")
    parts.append("</table>")
    if data["reference_cost"]:
        parts.append("<h2>Cost of the float64 reference</h2><pre>" + esc(json.dumps(data["reference_cost"], indent=1))
                     + "</pre>")
    if previews:
        parts.append("<h2>Images (first and last spp of each sweep)</h2>")
        for key, imgs in previews.items():
            parts.append(f"<h3>{esc(key)}</h3><div class='figs'>")
            for label, img in imgs.items():
                parts.append(f"<figure style='display:inline-block'>{_png_tag(image_png(img), label, 160)}"
                             f"<figcaption style='font-size:11px'>{esc(label)}</figcaption></figure>")
            parts.append("</div>")
    parts.append("</body></html>")
    hpath = os.path.join(directory, "report.html")
    write_text_atomically(hpath, "\n".join(parts))
    return jpath, hpath
