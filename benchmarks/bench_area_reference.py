"""The physical float64 reference's cost against the render's at equal error, for an area light.

    python benchmarks/bench_area_reference.py [SCENE] [--width W]

Default scene: scenes_usd/area_light.usda (a RectLight and a ball casting a penumbra on a floor).
Prints, after a warm-up and with dr.sync_thread() (scenecompiler.bench.area): the reference per
quadrature order (seconds, RMSE against order 32, its own error estimate), the ``direct`` render per
spp, and the ratio reference seconds / render seconds at the RMSE of the default order.
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene", nargs="?", default=os.path.join(ROOT, "scenes_usd", "area_light.usda"))
    ap.add_argument("--width", type=int, default=64)
    args = ap.parse_args()
    from scenecompiler.load import load_scene as load
    from scenecompiler.bench.area import area_cost, format_lines
    from scenecompiler.mitsuba.variants import set_variant
    v = set_variant("auto")
    res = area_cost(load(args.scene), width=args.width)
    print(f"variant {v}")
    print("\n".join(format_lines(os.path.basename(args.scene), res)))


if __name__ == "__main__":
    main()
