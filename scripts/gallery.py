"""Build the scene gallery: docs/gallery/README.md and its images under docs/gallery/images/.

    python scripts/gallery.py [--out docs/gallery] [--variant auto]

Validates every scene in scenes_usd/lecture/ (and scenes_usd/default.usda) through the one
validation (``validate_scene`` with ``terms``) and the one image writer (``write_images``, PNGs only),
and shows each lecture figure as a teacher would: the render, then its terms side by side
(emission, ambient, diffuse, specular: docs/model.md §9), each part with its own error against the
float64 reference, then the total's numbers (max abs error and RMSE, PSNR, pass/fail).  The
physical scene shows the path-traced render, what global illumination adds.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

TERMS = ("emission", "ambient", "diffuse", "specular")


def _img(rel: str, width: int = 150) -> str:
    return f'<img src="{rel}" width="{width}">'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "gallery"))
    ap.add_argument("--variant", default="auto")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from scenecompiler.report.images import write_images
    from scenecompiler.usd import read_stage
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    os.makedirs(args.out, exist_ok=True)
    paths = sorted(glob.glob(os.path.join(ROOT, "scenes_usd", "lecture", "*.usda"))) + [
        os.path.join(ROOT, "scenes_usd", "default.usda")]
    rows = []
    for p in paths:
        name = os.path.splitext(os.path.basename(p))[0]
        stage = read_stage(p)
        physical = stage.light_model.mode == "physical"
        r = validate_scene(p, ValidateOptions(variant=args.variant, global_=physical, terms=not physical))
        imgs = write_images(r, args.out, name, style="png")
        m = r.metrics[r.primary]
        cells = [_img(imgs["render_png"])]
        for t in TERMS:
            if f"term_{t}_render_png" in imgs:
                tm = r.term_metrics[t]
                cells.append(f"{_img(imgs[f'term_{t}_render_png'])}<br>max abs {tm['max_abs']:.1e}")
            elif t == "emission" and r.global_render is not None:
                cells.append(f"path traced: {_img(imgs['global_png'])}<br>global illumination adds "
                             f"{100 * r.global_metrics['fraction_of_light_from_gi']:.0f}% of the light")
            else:
                cells.append("(physical: no classic terms)" if physical else "")
        rows.append(f"| **{name}**<br>`{os.path.relpath(p, ROOT)}`<br>{r.mode} | " + " | ".join(cells)
                    + f" | {r.primary}: {m['max_abs']:.2e} / {m['rmse']:.2e} / {m['psnr']:.1f} | {r.tol:g} | "
                    f"{'PASS' if r.passed else 'FAIL'} |")
        print(f"{'PASS' if r.passed else 'FAIL'} {name}: max abs {m['max_abs']:.2e}")
    import mitsuba as mi
    with open(os.path.join(args.out, "README.md"), "w") as f:
        f.write("# Gallery: the lecture's figures, rendered, taken apart and validated\n\n"
                f"Made by `python scripts/gallery.py` ({mi.variant()}, 1 sample per pixel at pixel centres for "
                "classic mode). Each classic figure is shown with its terms side by side (docs/model.md §9: "
                "I = emission + ambient + diffuse + specular, clamped), each term the render's `phong_local` "
                "AOV with its max abs error against the same term of the float64 reference; the last "
                "columns are the total's errors against the reference at Mitsuba's own hit points (`aov`) "
                "or the analytic caster's. Each scene file states what it shows in its `doc` string.\n\n"
                "| scene | render | emission e | ambient ka*A + sum ka*Ca | diffuse sum Cd*kd*(L.N) | "
                "specular sum Cs*ks*S | max abs / RMSE / PSNR dB | tol | result |\n"
                "|---|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
    print(f"wrote {args.out}/README.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
