"""``phong_local`` with 8 lights against a bare primary-ray cast (Mitsuba's ``aov`` integrator, depth AOV).

Scene: ``scenes_usd/bench/eight_lights.usda`` (a glossy sphere on a floor, 8 point lights with
inverse-square attenuation: unbounded, so no culling), compiled by scenecompiler, rendered at
RES x RES (default 1024: one megapixel), 1 spp at pixel centres, llvm_ad_rgb.  In one process,
after a warm-up render of each, interleaved repeats (the machine is shared), each followed by
``dr.sync_thread()``; the median is reported, and the ratio to the ray cast.  ``phong_local`` runs with
shadows off (the classic default; the file turns them on for physical mode); also timed: with the
lights removed (the cost of the material fetch alone) and with shadows on (8 shadow rays per pixel).

    python benchmarks/bench_raycast_limit.py --res 1024 --repeats 9 [--sampler independent] [--kernels]

``--kernels``: also where the time goes, from Dr.Jit's kernel history of further interleaved renders:
per case the kernels one render launches (type, size, IR operations) and their median execution times.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings
from dataclasses import replace

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--sampler", choices=("stratified", "independent"), default="stratified",
                    help="stratified: 1 spp at the pixel centre (the classic default); independent: "
                         "1 uniform sample in the pixel (Mitsuba's independent sampler)")
    ap.add_argument("--kernels", action="store_true", help="per-kernel execution times (kernel history)")
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    import drjit as dr
    import mitsuba as mi
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.loading import build_and_load
    from scenecompiler.mitsuba.variants import set_variant
    from scenecompiler.usd import read_stage
    set_variant(a.variant)
    scene = read_stage(os.path.join(ROOT, "scenes_usd", "bench", "eight_lights.usda"), mode="classic",
                       width=a.res, height=a.res)
    opts = BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0,
                        monte_carlo=a.sampler == "independent")
    # the file has shadows on (8 shadow rays per pixel: a cost of its own); the comparison with one
    # primary ray is made without them, the classic default
    lit = replace(scene, light_model=replace(scene.light_model, shadows=False))
    cases = {
        "aov depth (ray cast)": (build_and_load(scene, opts), mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})),
        "phong_local, 8 lights": (build_and_load(lit, opts), None),
        "phong_local, 0 lights": (build_and_load(replace(lit, lights=()), opts), None),
        "phong_local, 8 lights, shadows": (build_and_load(replace(lit, light_model=scene.light_model), opts), None),
    }

    def run(ms, integ):
        t = time.perf_counter()
        img = mi.render(ms, integrator=integ, spp=1, seed=0)
        dr.eval(img)
        dr.sync_thread()
        return time.perf_counter() - t

    for ms, integ in cases.values():
        run(ms, integ)
        run(ms, integ)
    times = {k: [] for k in cases}
    for _ in range(a.repeats):
        for k, (ms, integ) in cases.items():
            times[k].append(run(ms, integ))
    base = statistics.median(times["aov depth (ray cast)"])
    print(f"{a.res}x{a.res}, 1 spp, {a.sampler} sampler, {mi.variant()}, median of {a.repeats} (interleaved), load {os.getloadavg()[0]:.1f}")
    for k, ts in times.items():
        m = statistics.median(ts)
        print(f"  {k:32s} {m * 1e3:8.1f} ms  {m / base:5.2f}x the ray cast")
    if a.kernels:
        print_kernels(cases, run, a.repeats)


def print_kernels(cases: dict, run, repeats: int) -> None:
    """Per case: the kernels of one render (type, size, IR ops) with median execution times (ms)."""
    import drjit as dr
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    hist: dict = {k: [] for k in cases}
    try:
        for _ in range(repeats):
            for k, (ms, integ) in cases.items():
                dr.kernel_history()
                run(ms, integ)
                hist[k].append(dr.kernel_history())
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    print("kernels per render (median execution time over the repeats; memsets under 0.05 ms left out):")
    for k, runs in hist.items():
        print(f"  {k}: {len(runs[0])} launches")
        for i, e in enumerate(runs[0]):
            t = statistics.median(r[i]["execution_time"] for r in runs if len(r) > i)
            if t < 0.05:
                continue
            ops = e.get("operation_count")
            print(f"    {str(e['type']).split('.')[-1]:9s} size {e['size']:>9}" + (f" ops {ops:5d}" if ops else " " * 10)
                  + f"  {t:7.2f} ms")


if __name__ == "__main__":
    main()
