"""Running the bench: every scene x variant x configuration x sampler x spp, and the machine it ran on."""
from __future__ import annotations

import datetime as _dt
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from tqdm import tqdm

from ..validation.compare import compare
from ..util.errors import SceneError
from ..load import load_scene
from ..mitsuba.variants import set_variant
from .area import ORDERS as AREA_ORDERS
from .area import SPPS as AREA_SPPS
from .area import area_cost, has_extended_sources
from .configs import (
    CONFIGS,
    PATH_MAX_DEPTH,
    RMSE_TARGET,
    SAMPLERS,
    BenchOptions,
    config_dict,
    resized,
)
from .measure import Refs, measure, plan, reference_cost, working_variants
from .summary import headlines, ratios, times_to_target


@dataclass(frozen=True)
class BenchRun:
    """One bench run: ``data``, the bench.json dict (plain values), and ``previews``, the first and last
    image of each sweep by sweep and label (float32 arrays for the report, not in the JSON)."""

    data: dict
    previews: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)


def run_bench(paths: Sequence[str], opts: BenchOptions = BenchOptions()) -> BenchRun:
    """Run the bench on the USD files ``paths``: the bench.json dict and the sweeps' preview images."""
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
    groups = plan(opts, variants)
    for g in groups:
        for spp in g["spp"]:
            if spp < 1:
                raise SceneError(f"spp must be >= 1, got {spp}")
            if "stratified" in g["samplers"] and int(round(math.sqrt(spp))) ** 2 != spp:
                raise SceneError(f"spp = {spp} is not a perfect square (the stratified sampler and the reference's "
                                 "stratum centres need N x N: 1, 4, 16, 64, ...)")
    repeats = int(opts.resolved("repeats"))
    scenes = [(p, load_scene(p)) for p in paths]
    for p, sc in scenes:
        if not sc.lights:
            raise SceneError("the bench needs a scene with at least one light", file=p)
    def jobs(g):
        return [(sampler, config, spp) for sampler in g["samplers"] for config in opts.configs for spp in g["spp"]
                if not (config == "phong_local" and sampler != "stratified")]

    total = sum(len(jobs(g)) for g in groups) * len(scenes)
    bar = tqdm(total=total, desc="bench", unit="render", disable=not opts.progress, file=sys.stderr,
               dynamic_ncols=True, leave=True)
    rows: list[dict] = []
    previews: dict[str, dict[str, np.ndarray]] = {}
    scene_info = []
    ref_cost = {}
    area: dict = {}
    for path, scene0 in scenes:
        name = os.path.splitext(os.path.basename(path))[0]
        refs = Refs(scene0, opts.seed, lambda msg: bar.set_postfix_str(msg[:48], refresh=True))
        notes = []
        if any(l.area is not None for l in scene0.lights):
            notes.append("area lights: the physical float64 reference integrates them (quadrature, "
                         "scenecompiler.reference.area); the classic equivalent keeps point lights")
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
            ref_cost[name] = reference_cost(scene0, rcw, jit[0], opts.seed, repeats)
        if has_extended_sources(scene0):
            bar.set_description(f"{name} area reference against render")
            set_variant(jit[0])
            area[name] = area_cost(scene0, width=min(64, int(opts.resolved("width"))), seed=opts.seed,
                                   repeats=repeats, orders=(2, 4, 8) if opts.quick else AREA_ORDERS,
                                   spps=(16, 64, 256) if opts.quick else AREA_SPPS)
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
        "scenes": scene_info, "rows": rows, "reference_cost": ref_cost, "area_reference": area,
    }
    result["time_to_target"] = times_to_target(rows)
    result["ratios"] = ratios(rows)
    result["headlines"] = headlines(result)
    result["total_s"] = time.perf_counter() - t_start
    return BenchRun(result, previews)


def _gpu_name() -> str:
    """The first NVIDIA GPU's name from ``nvidia-smi`` (so a cuda figure names its card), else ""."""
    if not shutil.which("nvidia-smi"):
        return ""
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name,memory.total", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip().splitlines()[0].strip() if out.returncode == 0 and out.stdout.strip() else ""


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
    gpu = _gpu_name()
    if gpu:
        info["gpu"] = gpu
    try:
        info["load_average"] = os.getloadavg()
    except OSError:  # pragma: no cover
        pass
    return info
