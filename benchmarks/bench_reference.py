"""Cost of the float64 reference against the llvm render of the same image (target: at most 10x).

Scene: scenes_usd/bench/eight_lights.usda (a sphere on a floor, 8 point lights, shadows on), a
RES x RES image (default 1024: one megapixel), 1 sample per pixel (pixel centres).

- reference: :func:`scenecompiler.reference.reference_image` of the classic equivalent
  (:func:`scenecompiler.bench.classic_equivalent`: the noise-free image phong_local renders) and of
  the physical scene (docs/model.md §3 direct lighting), with 1 thread and with the default thread count
  (``SCENECOMPILER_REFERENCE_THREADS``, else the CPU count, at most 8).
- render: ``phong_local`` (classic equivalent) and Mitsuba's ``direct`` with built-in BSDFs, both at
  1 spp, median of ``--repeats`` after a warm-up, each followed by ``dr.sync_thread()``.

    python benchmarks/bench_reference.py [--res 1024] [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SCENE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenes_usd", "bench",
                     "eight_lights.usda")


def _median_time(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scene", default=SCENE)
    args = ap.parse_args(argv)

    import dataclasses
    from scenecompiler.load import load_scene as load
    from scenecompiler.bench import classic_equivalent, config_dict, measure, physical_scene
    from scenecompiler.mitsuba.variants import set_variant
    from scenecompiler.reference import image as ref_image

    s = load(args.scene)
    s = dataclasses.replace(s, camera=dataclasses.replace(s.camera, width=args.res, height=args.res))
    variant = set_variant("llvm_ad_rgb")
    renders = {c: measure(config_dict(c, s, 1, "stratified", 0), 1, 0, args.repeats)["render_s"]
               for c in ("phong_local", "direct_builtin")}
    threads_default = ref_image.reference_threads()
    out = {}
    for label, th in (("1 thread", "1"), (f"{threads_default} threads", None)):
        if th is None:
            os.environ.pop("SCENECOMPILER_REFERENCE_THREADS", None)
        else:
            os.environ["SCENECOMPILER_REFERENCE_THREADS"] = th
        out[("classic", label)] = _median_time(
            lambda: ref_image.reference_image(classic_equivalent(s), spp=1, mode="classic"), args.repeats)
        out[("physical", label)] = _median_time(
            lambda: ref_image.reference_image(physical_scene(s), spp=1, mode="physical"), args.repeats)
    os.environ.pop("SCENECOMPILER_REFERENCE_THREADS", None)
    print(f"{args.res}x{args.res}, {len(s.lights)} lights, shadows on, 1 spp, {variant}, {os.cpu_count()} CPU threads, "
          f"median of {args.repeats}")
    print(f"phong_local render       : {renders['phong_local'] * 1e3:8.1f} ms")
    print(f"direct (built-in) render : {renders['direct_builtin'] * 1e3:8.1f} ms")
    for (mode, label), t in out.items():
        base = renders["phong_local"] if mode == "classic" else renders["direct_builtin"]
        what = "phong_local" if mode == "classic" else "direct_builtin"
        print(f"reference {mode:8s} {label:10s}: {t:6.2f} s = x{t / base:5.1f} {what}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
