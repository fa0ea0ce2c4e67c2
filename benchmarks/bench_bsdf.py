"""Benchmark: the ``phong`` BSDF against Mitsuba's built-ins in the ``path`` integrator.

Renders the same scene (a sphere on a floor, a point light and a constant
environment, path integrator, max_depth 6) with

- ``phong`` (kd, ks, n) vs. ``roughplastic`` (GGX, alpha 0.1) -- target ratio <= 1.0,
- ``phong`` with ks = 0 vs. ``diffuse`` -- target ratio <= 1.1,

at the same resolution and spp, in one process, after a warm-up render of each
(kernel compilation is cached then), timing with ``dr.sync_thread()`` (Mitsuba
renders asynchronously otherwise). Prints the median of ``--repeats`` timings
and the ratios.

    python benchmarks/bench_bsdf.py [--variant llvm_ad_rgb] [--res 128] [--spp 64]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def build_scene(mi, bsdf: dict, res: int, spp: int):
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 6},
        "sensor": {"type": "perspective", "fov": 35,
                   "to_world": T().look_at(origin=[0, 1.0, 4.5], target=[0, -0.2, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "mat": bsdf,
        "sphere": {"type": "sphere", "bsdf": {"type": "ref", "id": "mat"}},
        "floor": {"type": "rectangle", "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(4),
                  "bsdf": {"type": "ref", "id": "mat"}},
        "light": {"type": "point", "position": [2.0, 3.0, 3.0], "intensity": {"type": "rgb", "value": [15, 15, 15]}},
        "env": {"type": "constant", "radiance": {"type": "rgb", "value": [0.3, 0.3, 0.3]}},
    })


def time_render(mi, dr, scene, spp: int, repeats: int) -> float:
    img = mi.render(scene, spp=spp, seed=0)  # warm-up: traces and compiles the kernel
    dr.eval(img)
    dr.sync_thread()
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        img = mi.render(scene, spp=spp, seed=i + 1)
        dr.eval(img)
        dr.sync_thread()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)

    import drjit as dr
    import mitsuba as mi

    mi.set_variant(args.variant)
    from phong_plugin import bsdf as phong_bsdf
    phong_bsdf.register()

    kd = {"type": "rgb", "value": [0.5, 0.35, 0.2]}
    cases = {
        "phong (ks=0.4, n=40)": {"type": "phong", "diffuse_reflectance": kd, "specular_reflectance": 0.4,
                                 "exponent": 40.0},
        "roughplastic (a=0.1)": {"type": "roughplastic", "diffuse_reflectance": kd, "alpha": 0.1},
        "phong (ks=0)": {"type": "phong", "diffuse_reflectance": kd},
        "diffuse": {"type": "diffuse", "reflectance": kd},
    }
    t = {}
    for name, bsdf in cases.items():
        t[name] = time_render(mi, dr, build_scene(mi, bsdf, args.res, args.spp), args.spp, args.repeats)
    print(f"variant {args.variant}, {args.res}x{args.res}, {args.spp} spp, path max_depth 6, "
          f"median of {args.repeats} after warm-up")
    for name, v in t.items():
        print(f"  {name:24s} {v * 1e3:8.1f} ms")
    r1 = t["phong (ks=0.4, n=40)"] / t["roughplastic (a=0.1)"]
    r2 = t["phong (ks=0)"] / t["diffuse"]
    print(f"  ratio phong / roughplastic = {r1:.3f}  (target <= 1.0)")
    print(f"  ratio phong(ks=0) / diffuse = {r2:.3f}  (target <= 1.1)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
