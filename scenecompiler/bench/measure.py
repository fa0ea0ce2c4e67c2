"""Timing renders after a warm-up (``dr.sync_thread()``), exact references per configuration, time to a target RMSE, reference cost."""
from __future__ import annotations

import dataclasses
import math
import statistics
import time
from typing import Any, Callable, Optional, Sequence

import numpy as np

from ..util.errors import SceneError, VariantError
from ..mitsuba.variants import select_variant, set_variant
from ..model import Scene
from ..reference import reference_image
from ..reference.image import reference_threads
from .configs import (
    EQUIVALENCE_TOL,
    RMSE_TARGET,
    SAMPLERS,
    VARIANT_ORDER,
    BenchOptions,
    builtin_exact,
    classic_equivalent,
    config_dict,
    load_mitsuba,
    physical_scene,
)


def _render(ms, spp: int, seed: int):
    import drjit as dr
    import mitsuba as mi
    img = mi.render(ms, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    return img


def measure(d, spp: int, seed: int, repeats: int) -> dict:
    """Load (timed: ``compile``), warm up (``first_render``), then the median of ``repeats`` timed renders."""
    t0 = time.perf_counter()
    ms = load_mitsuba(d)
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


def _render_once(d, spp: int, seed: int) -> np.ndarray:
    ms = load_mitsuba(d)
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


class Refs:
    """Lazily computed, cached references (module docstring, 'References')."""

    def __init__(self, scene: Scene, seed: int, tick: Callable[[str], None]) -> None:
        self.scene, self.seed, self.tick = scene, seed, tick
        self.cache: dict[tuple, tuple[np.ndarray, str, float]] = {}
        self.exact = builtin_exact(scene)
        self.equivalence: dict[int, float] = {}

    def float64(self, sc: Scene, spp: int, mode: str = "physical") -> tuple[np.ndarray, str, float]:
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
                d.plugins["integrator"] = dict(d.plugins["integrator"], bsdf_samples=0, emitter_samples=1)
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


def plan(opts: BenchOptions, variants: list[str]) -> list[dict]:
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


#: spp of the big-image renders that give the per-sample cost for the 1-megapixel time-to-1e-3 estimate.
BIG_SPP = 4


def reference_cost(scene: Scene, width: int, variant: str, seed: int, repeats: int) -> dict:
    """A ``width``-square float64 reference (classic equivalent and physical) against the 1 spp renders.

    Every time is the best of ``max(2, repeats)`` runs (renders after a warm-up): on a machine shared
    with other work the minimum is the least disturbed figure, for the reference as for the renders.
    Also renders ``direct`` and ``direct_builtin`` at :data:`BIG_SPP` spp with both samplers, for the
    per-sample cost at this size (``{config}_{sampler}_per_spp_s``).
    """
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
    out["reference_threads"] = reference_threads()
    return out
