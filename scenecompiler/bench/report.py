"""The bench report: plots and ``report.html`` + ``bench.json``."""
from __future__ import annotations

import html
import os
from typing import Optional

from ..util.fsutil import write_text_atomically
from ..util.jsonio import dumps, plain
from ..report.html import fmt, flatten, img_tag, page, table_html, text_html
from ..report.plots import image_png, loglog_png
from .configs import RMSE_TARGET
from .method import METHOD
from .summary import TABLE_COLUMNS, table_rows


def _plots(res: dict) -> list[tuple[str, bytes]]:
    figs = []
    for (scene, variant, width, sampler) in sorted({(r["scene"], r["variant"], r["width"], r["sampler"]) for r in res["rows"]}):
        series = {}
        for cfg in res["configs"]:
            rs = sorted((r for r in res["rows"] if (r["scene"], r["variant"], r["width"], r["sampler"], r["config"])
                         == (scene, variant, width, sampler, cfg)), key=lambda r: r["spp"])
            label = cfg
            if not rs and cfg == "phong_local":
                # phong_local runs with the stratified sampler only; its cost does not depend on the sampler
                rs = sorted((r for r in res["rows"] if (r["scene"], r["variant"], r["width"], r["sampler"], r["config"])
                             == (scene, variant, width, "stratified", cfg)), key=lambda r: r["spp"])
                label = "phong_local (stratified)"
            if rs:
                series[label] = ([r["render_s"] for r in rs], [max(r["rmse"], 1e-12) for r in rs])
        if series:
            ts = [t for x, _ in series.values() for t in x if t > 0]
            series[f"RMSE {RMSE_TARGET:g}"] = ([min(ts), max(ts)], [RMSE_TARGET, RMSE_TARGET])
            title = f"{scene}: {variant}, {width}px, {sampler} sampler (points: spp sweep)"
            figs.append((title, loglog_png(series, "render time (s)", "RMSE against the reference", title)))
    return figs


def _headline_rows(headlines: dict) -> list[list]:
    """(scene, headline, value) rows: nested headline dicts flattened to dotted names."""
    return [[scene, k, v] for scene, h in headlines.items()
            for k, v in (flatten(h) if isinstance(h, dict) else [("", h)])]


def write_report(res: dict, directory: str, previews: Optional[dict] = None) -> tuple[str, str]:
    """Write ``directory``/bench.json and a self-contained ``report.html`` (images inlined); returns both paths.

    ``res``: the bench.json dict (:attr:`.run.BenchRun.data`); ``previews``: the images to show by sweep
    and label (:attr:`.run.BenchRun.previews`), none by default.

    The page is built from the report parts of :mod:`scenecompiler.report.html` (style, tables, images).
    """
    os.makedirs(directory, exist_ok=True)
    previews = previews or {}
    data = plain(res, finite=True)
    jpath = os.path.join(directory, "bench.json")
    write_text_atomically(jpath, dumps(data, indent=1))

    esc = html.escape
    machine = ", ".join(f"{k} {v}" for k, v in data["machine"].items())
    skipped = (f" (not available: {esc('; '.join(f'{k}: {v}' for k, v in data['variants_skipped'].items()))})"
               if data["variants_skipped"] else "")
    parts = ["<h1>scenecompiler bench</h1>",
             f"<p>{esc(data['created'])}; machine: {esc(machine)}; variants: {esc(', '.join(data['variants']))}"
             f"{skipped}; repeats {data['repeats']}; total {data['total_s']:.1f} s.</p>",
             "<h2>Headlines</h2>" + table_html(("scene", "headline", "value"), _headline_rows(data["headlines"])),
             "<h2>Method</h2>" + text_html(METHOD)]
    for s in data["scenes"]:
        pl = s["per_light_vs_float64_max_abs"]
        per_light = ", ".join(f"{k} {fmt(v)}" for k, v in pl.items()) if isinstance(pl, dict) else fmt(pl)
        parts.append(f"<h3>{esc(s['scene'])}</h3><p>{esc(s['path'])}: {s['lights']} lights, {s['shapes']} shapes; "
                     f"built-in scene has the model's BRDF/emitters: {s['builtin_exact']}; classic equivalent vs "
                     f"physical reference max |diff| at 1 spp: {fmt(s['equivalence_max_abs'])}; per-light "
                     f"direct sum vs float64 at 1 spp: {esc(per_light)}. " + esc(" ".join(s["notes"])) + "</p>")
    parts.append("<h2>Error against time</h2><div class='imgs'>")
    for title, png in _plots(res):
        parts.append(img_tag(png, title))
    parts.append("</div><h2>All renders</h2>" + table_html(TABLE_COLUMNS, table_rows(res)))
    parts.append(f"<h2>Time to RMSE {RMSE_TARGET:g}</h2>" + table_html(
        ("scene", "variant", "width", "sampler", "config", "ms", "how"),
        [[d["scene"], d["variant"], d["width"], d["sampler"], d["config"], d["seconds"] and d["seconds"] * 1e3,
          d["how"]] for d in data["time_to_target"]]))
    parts.append("<h2>Ratios against the built-in baseline (same run)</h2>" + table_html(
        ("scene", "variant", "width", "sampler", "spp", "config", "baseline", "time ratio", "efficiency ratio",
         "time-to-1e-3 ratio"),
        [[r["scene"], r["variant"], r["width"], r["sampler"], r["spp"], r["config"], r["baseline"], r["time_ratio"],
          r["efficiency_ratio"], r["time_to_target_ratio"]] for r in data["ratios"]]))
    if data["reference_cost"]:
        parts.append("<h2>Cost of the float64 reference</h2>" + table_html(
            ("scene", "quantity", "value"),
            [[name, k, v] for name, rc in data["reference_cost"].items() for k, v in flatten(rc)]))
    if previews:
        parts.append("<h2>Images (first and last spp of each sweep)</h2>")
        for key, imgs in previews.items():
            parts.append(f"<h3>{esc(key)}</h3><div class='imgs'>")
            for label, img in imgs.items():
                parts.append(f"<figure>{img_tag(image_png(img), label, 160)}<figcaption>{esc(label)}</figcaption></figure>")
            parts.append("</div>")
    hpath = os.path.join(directory, "report.html")
    write_text_atomically(hpath, page("scenecompiler bench", parts))
    return jpath, hpath
