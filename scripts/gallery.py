"""Build the scene gallery: docs/gallery/<scene>.png and docs/gallery/README.md.

    python scripts/gallery.py [--out docs/gallery] [--variant auto]

Validates every scene in scenes_usd/lecture/ (and scenes_usd/default.usda)
and writes each render next to its validation numbers (max abs error and
RMSE against the float64 reference, PSNR, pass/fail), plus, for the physical
scene, the path-traced render that shows what global illumination adds.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "gallery"))
    ap.add_argument("--variant", default="auto")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from scenecompiler.mitsuba.render import write_image
    from scenecompiler.usd import read_stage
    from scenecompiler.validate import ValidateOptions, validate_scene
    os.makedirs(args.out, exist_ok=True)
    paths = sorted(glob.glob(os.path.join(ROOT, "scenes_usd", "lecture", "*.usda"))) + [
        os.path.join(ROOT, "scenes_usd", "default.usda")]
    rows = []
    for p in paths:
        name = os.path.splitext(os.path.basename(p))[0]
        physical = read_stage(p).light_model.mode == "physical"
        r = validate_scene(p, ValidateOptions(variant=args.variant, global_=physical))
        write_image(os.path.join(args.out, name + ".png"), r.render)
        extra = ""
        if r.global_render is not None:
            write_image(os.path.join(args.out, name + "_global.png"), r.global_render)
            extra = (f"<br>path traced: <img src=\"{name}_global.png\" width=\"160\"><br>global illumination adds "
                     f"{100 * r.global_metrics['fraction_of_light_from_gi']:.0f}% of the light")
        m = r.metrics[r.primary]
        rows.append(f"| <img src=\"{name}.png\" width=\"160\">{extra} | `{os.path.relpath(p, ROOT)}` | {r.mode} | "
                    f"{r.primary} | {m['max_abs']:.2e} | {m['rmse']:.2e} | {m['psnr']:.1f} | "
                    f"{r.tol:g} | {'PASS' if r.passed else 'FAIL'} |")
        print(f"{'PASS' if r.passed else 'FAIL'} {name}: max abs {m['max_abs']:.2e}")
    import mitsuba as mi
    with open(os.path.join(args.out, "README.md"), "w") as f:
        f.write("# Gallery: the lecture's figures, rendered and validated\n\n"
                f"Made by `python scripts/gallery.py` ({mi.variant()}, 1 sample per pixel at pixel centres for "
                "classic mode; errors against the float64 reference at Mitsuba's own hit points (`aov`) or "
                "the analytic caster's). Each scene file states what it shows in its `doc` string.\n\n"
                "| render | scene | mode | reference | max abs | RMSE | PSNR dB | tol | result |\n"
                "|---|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
    print(f"wrote {args.out}/README.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
