"""The extended-source reference of a physical validation against the Monte Carlo render it judges.

    python benchmarks/bench_dome_reference.py [SCENE...] [--width W] [--repeats R]

Default scenes: scenes_usd/default.usda and scenes_usd/area_light.usda.  For each scene, in one
process (ratios, not absolute times, are the figures: docs/performance.md): the float64 reference of
the extended sources as ``validate --mode physical`` evaluates it (closed forms where
:mod:`scenecompiler.reference.dome_fast` covers the point, quadrature elsewhere), the same with the
quadrature everywhere (``area.direct(..., closed_dome=False)``), and the K-pass Monte Carlo render of
:func:`scenecompiler.validation.montecarlo.check_extended` (16 passes of 16 spp through the pixel centres), each
the minimum of ``--repeats`` runs; with the reference's mean error estimate |I_2n - I_n| and the
render's mean per-pixel standard error (the error each side brings to the statistical check).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def _best(fn, repeats: int):
    best, out = float("inf"), None
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*", default=[os.path.join(ROOT, "scenes_usd", "default.usda"),
                                                  os.path.join(ROOT, "scenes_usd", "area_light.usda")])
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import numpy as np

    from scenecompiler.load import load_scene
    from scenecompiler.mitsuba.variants import set_variant
    from scenecompiler.validation.montecarlo import (DEFAULT_PASSES, DEFAULT_SPP_PER_PASS, _render, extended_scene)
    from scenecompiler.reference import area, reference_image
    from scenecompiler.reference.pixels import silhouettes
    v = set_variant("auto")
    direct = area.direct
    print(f"variant {v}, min of {args.repeats}")
    for path in args.scenes:
        ext = extended_scene(load_scene(path, mode="physical", width=args.width))
        if ext is None:
            print(f"{os.path.basename(path)}: no extended source")
            continue
        mask = ~silhouettes(ext)

        def ref(closed: bool):
            area.direct = lambda *a, **k: direct(*a, **{**k, "closed_dome": closed})
            try:
                return reference_image(ext, spp=1, mode="physical", with_error=True)
            finally:
                area.direct = direct

        _render(ext, 2, 1, 0, mask)  # warm-up: the kernels' compilation
        t_mc, p = _best(lambda: _render(ext, DEFAULT_PASSES, DEFAULT_SPP_PER_PASS, 0, mask), args.repeats)
        t_fast, (img, err) = _best(lambda: ref(True), args.repeats)
        t_quad, (img_q, err_q) = _best(lambda: ref(False), 1 if args.repeats < 3 else 2)
        name = os.path.basename(path)
        cam = ext.camera
        print(f"{name} {cam.width}x{cam.height}: render {t_mc:.3f} s (mean stderr {np.mean(p.stderr[mask]):.3g}); "
              f"reference {t_fast:.3f} s = x{t_fast / t_mc:.2f} the render (mean estimate {np.mean(err):.3g}); "
              f"quadrature only {t_quad:.3f} s = x{t_quad / t_mc:.2f} (mean estimate {np.mean(err_q):.3g}); "
              f"max |closed - quadrature| {np.max(np.abs(img - img_q)):.3g}")


if __name__ == "__main__":
    main()
