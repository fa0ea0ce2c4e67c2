"""The physical reference's cost against its render's at equal error, for every shipped scene that has
extended sources (area lights, DistantLight cones, DomeLights, emissive surfaces that light others).

    python benchmarks/bench_equal_error.py [SCENE...] [--width W] [--repeats R] [--orders 2,4,8] [--spps ...]

For each scene, in one process, :func:`scenecompiler.bench.area.area_cost` (what ``scenecompiler bench``
reports as ``area_reference``): the float64 reference at quadrature orders n against a truth of order 32,
and the render validation judges (Mitsuba ``direct`` with our plugins, the independent sampler, every
camera ray through its pixel's centre) at several spp, both as RMSE against the truth; then, at the RMSE
of the reference's default order, the render's time to that RMSE (interpolated in its sweep, or
extrapolated as 1/sqrt(time)) and the ratio reference seconds / render seconds.  One table row a scene
(docs/performance.md); ratios, not absolute times, are the figures.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def shipped_physical() -> list[str]:
    """Every shipped scene (scenes_usd/, its lecture/, bench/ and anim/ folders)."""
    return sorted(glob.glob(os.path.join(ROOT, "scenes_usd", "*.usda"))) + sorted(
        glob.glob(os.path.join(ROOT, "scenes_usd", "lecture", "*.usda"))) + sorted(
        glob.glob(os.path.join(ROOT, "scenes_usd", "bench", "*.usda")))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--orders", default="2,4,8")
    ap.add_argument("--spps", default="16,64,256,1024")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    from scenecompiler.bench.area import area_cost, has_extended_sources
    from scenecompiler.mitsuba.variants import set_variant
    from scenecompiler.usd import read_stage
    variant = set_variant("auto")
    orders = tuple(int(x) for x in args.orders.split(","))
    spps = tuple(int(x) for x in args.spps.split(","))
    print(f"{variant}, width {args.width}, orders {orders}, spp {spps}, median of {args.repeats}, "
          f"load {os.getloadavg()[0]:.1f}")
    print("| scene | pixels | RMSE (order 8) | reference | render to that RMSE | reference / render |")
    print("|---|---|---|---|---|---|")
    for path in args.scenes or shipped_physical():
        scene = read_stage(path)
        if not has_extended_sources(scene):
            continue
        res = area_cost(scene, width=args.width, repeats=args.repeats, orders=orders, spps=spps)
        q = res["equal_error"]
        if q["rmse"] <= 1e-12:   # the default order is the truth to rounding: closed forms, no quadrature
            render, ratio = "never (the reference is exact here)", "0"
        else:
            render = "-" if not q["render_s"] else f"{q['render_s']:.3g} s ({q['render_how']})"
            ratio = f"{q['ratio_reference_vs_render']:.3g}"
        print(f"| `{os.path.relpath(path, ROOT)}` | {res['width']}x{res['height']} | {q['rmse']:.3g} | "
              f"{q['reference_s']:.3g} s | {render} | **{ratio}x** |", flush=True)


if __name__ == "__main__":
    main()
