"""What the per-term AOVs cost: ``phong_local`` (and ``phong_direct``) with ``terms`` against without.

    python benchmarks/bench_terms.py [SCENE] [--width W] [--repeats N]

Default scene: scenes_usd/lecture/05_multiple_lights.usda (three point lights, specular), classic;
scenes_usd/lecture/14_physical.usda for phong_direct.  Both configurations are loaded in this process,
rendered once untimed (tracing and compiling), then rendered ``repeats`` times each, interleaved,
with dr.sync_thread() after each render; prints the median seconds and the ratio terms / plain.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene", nargs="*", default=[os.path.join(ROOT, "scenes_usd", "lecture", n) for n in
                                                 ("05_multiple_lights.usda", "14_physical.usda")])
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    from scenecompiler.load import load_scene
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.loading import build_and_load
    from scenecompiler.mitsuba.variants import set_variant
    v = set_variant("auto")
    import drjit as dr
    import mitsuba as mi
    print(f"variant {v}, {os.cpu_count()} CPU threads, width {args.width}, median of {args.repeats}")
    for path in args.scene:
        scene = load_scene(path, width=args.width, height=args.width * 3 // 4)
        mode = scene.light_model.mode
        integrator = "phong_local" if mode == "classic" else "phong_direct"
        base = BuildOptions(mode=mode, integrator=integrator)
        ms = {k: build_and_load(scene, replace(base, terms=k)) for k in (False, True)}
        for m in ms.values():  # warm-up: trace and compile
            mi.render(m)
            dr.sync_thread()
        times = {False: [], True: []}
        for _ in range(args.repeats):
            for k, m in ms.items():
                t0 = time.perf_counter()
                dr.eval(mi.render(m))
                dr.sync_thread()
                times[k].append(time.perf_counter() - t0)
        plain, terms = (statistics.median(times[k]) for k in (False, True))
        print(f"{os.path.basename(path)} ({integrator}): plain {plain * 1e3:.1f} ms, terms {terms * 1e3:.1f} ms, "
              f"ratio terms / plain {terms / plain:.2f}")


if __name__ == "__main__":
    main()
