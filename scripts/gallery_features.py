"""Build the feature gallery: docs/gallery/features.md and its images under docs/gallery/images/.

    python scripts/gallery_features.py [--out docs/gallery] [--width 160] [--variant auto]

One row per UsdLux feature this round's model added (IES profiles, ShapingAPI focus and focusTint,
textured RectLights, EXR domes, emissive surfaces as lights, light and shadow linking): the shipped
scene that shows it, validated through the one validation (``validate_scene``) and written by the
one image writer (``write_images``, PNGs only), the render beside the float64 reference, with the
verdict and its numbers.  Physical scenes with extended sources are Monte Carlo renders compared
statistically (docs/model.md §5): their render is the K-pass mean.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: (scene, mode, what it shows)
FEATURES = (
    ("ies_point.usda", "classic", "an IES profile (LM-63) on a point light, the lecture's model"),
    ("ies_point.usda", "physical", "the same profile as radiant intensity"),
    ("ies_rect.usda", "physical", "an IES profile on a RectLight (Monte Carlo)"),
    ("shaping_focus_tint.usda", "physical", "focus at cone 180 with a focusTint; a shaped rect light in view"),
    ("rect_textured.usda", "physical", "a textured RectLight: L times the texel, UsdLux's orientation"),
    ("dome_exr.usda", "physical", "an EXR latlong DomeLight"),
    ("physical_mix.usda", "physical", "an emissive sphere lighting the scene"),
    ("light_linking.usda", "classic", "light and shadow linking"),
    ("light_linking.usda", "physical", "light and shadow linking, physical"),
)


def _img(rel: str, width: int = 160) -> str:
    return f'<img src="{rel}" width="{width}">'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "gallery"))
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--variant", default="auto")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from scenecompiler.report.images import write_images
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    rows = []
    for scene, mode, what in FEATURES:
        path = os.path.join(ROOT, "scenes_usd", scene)
        r = validate_scene(path, ValidateOptions(variant=args.variant, mode=mode, width=args.width))
        name = f"feature_{os.path.splitext(scene)[0]}_{mode}"
        imgs = write_images(r, args.out, name, style="png")
        render, reference = imgs["render_png"], imgs["reference_png"]
        m = r.metrics[r.primary]
        numbers = f"{r.primary}: max abs {m['max_abs']:.2e}"
        if r.extended is not None:
            bias = max(r.extended.stat.bias_rel, key=abs)
            numbers += (f"; Monte Carlo: image-mean bias {100 * bias:+.3f}% (largest channel), "
                        f"{r.extended.spp} spp")
        rows.append(f"| **{what}**<br>`scenes_usd/{scene}`<br>{mode} | {_img(render)} | {_img(reference)} | "
                    f"{r.status}<br>{numbers} |")
    text = ("# Gallery: the UsdLux features, render beside reference\n\n"
            "Made by `python scripts/gallery_features.py` (the machine's variant, "
            f"{args.width} px wide). Each row is a shipped scene validated as `scenecompiler validate` does "
            "(docs/model.md §5): the render (for a Monte Carlo part, its K-pass mean) beside the float64 "
            "reference, and the verdict.\n\n"
            "| feature | render | reference | verdict |\n|---|---|---|---|\n" + "\n".join(rows) + "\n")
    with open(os.path.join(args.out, "features.md"), "w", encoding="utf-8") as f:
        f.write(text)
    print(f"wrote {os.path.join(args.out, 'features.md')} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
