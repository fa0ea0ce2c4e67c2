"""The bench report: plots and ``report.html`` + ``bench.json``."""
from __future__ import annotations

import base64
import html
import json
import os
from typing import Optional


from ..fsutil import write_text_atomically
from .configs import RMSE_TARGET
from .measure import clean
from .summary import TABLE_COLUMNS, fmt, table_rows

def _png_tag(png: bytes, alt: str, width: Optional[int] = None) -> str:
    w = f' width="{width}"' if width else ""
    return (f'<img alt="{html.escape(alt)}"{w} src="data:image/png;base64,'
            f'{base64.b64encode(png).decode("ascii")}">')


def _plots(res: dict) -> list[tuple[str, bytes]]:
    from ..report.plots import loglog_png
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


def write_report(res: dict, directory: str) -> tuple[str, str]:
    """Write ``directory``/bench.json and a self-contained ``report.html`` (images inlined); returns both paths."""
    from ..report.plots import image_png
    os.makedirs(directory, exist_ok=True)
    previews = res.get("_previews", {})
    data = clean({k: v for k, v in res.items() if not k.startswith("_")})
    jpath = os.path.join(directory, "bench.json")
    write_text_atomically(jpath, json.dumps(data, indent=1))

    esc = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler bench</title><style>",
             "body{font-family:sans-serif;margin:1.5em;max-width:1400px} table{border-collapse:collapse;font-size:12px}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right} th{background:#eee}"
             "td.l{text-align:left} pre{background:#f6f6f6;padding:.6em;font-size:12px;white-space:pre-wrap}"
             ".figs img{margin:4px}</style></head><body>",
             "<h1>scenecompiler bench</h1>",
             f"<p>{esc(data['created'])}; machine: {esc(json.dumps(data['machine']))}; variants: "
             f"{esc(', '.join(data['variants']))}"
             + (f" (not available: {esc('; '.join(f'{k}: {v}' for k, v in data['variants_skipped'].items()))})"
                if data["variants_skipped"] else "")
             + f"; repeats {data['repeats']}; total {data['total_s']:.1f} s.</p>",
             "<h2>Headlines</h2><pre>" + esc(json.dumps(data["headlines"], indent=1)) + "</pre>",
             "<h2>Method</h2><pre>" + esc(__doc__.split("Public API")[0].strip()) + "</pre>"]
    for s in data["scenes"]:
        parts.append(f"<h3>{esc(s['scene'])}</h3><p>{esc(s['path'])}: {s['lights']} lights, {s['shapes']} shapes; "
                     f"built-in scene has the model's BRDF/emitters: {s['builtin_exact']}; classic equivalent vs "
                     f"physical reference max |diff| at 1 spp: {fmt(s['equivalence_max_abs'], '.2e')}; per-light "
                     f"direct sum vs float64 at 1 spp: {esc(json.dumps(s['per_light_vs_float64_max_abs']))}. "
                     + esc(" ".join(s["notes"])) + "</p>")
    parts.append("<h2>Error against time</h2><div class='figs'>")
    for title, png in _plots(res):
        parts.append(_png_tag(png, title))
    parts.append("</div><h2>All renders</h2><table><tr>" + "".join(f"<th>{esc(c)}</th>" for c in TABLE_COLUMNS)
                 + "</tr>")
    for r in table_rows(res):
        parts.append("<tr>" + "".join(f"<td class='l'>{esc(c)}</td>" if i < 5 else f"<td>{esc(c)}</td>"
                                      for i, c in enumerate(r)) + "</tr>")
    parts.append("</table><h2>Time to RMSE 1e-3</h2><table><tr><th>scene</th><th>variant</th><th>width</th>"
                 "<th>sampler</th><th>config</th><th>ms</th><th>how</th></tr>")
    for d in data["time_to_target"]:
        parts.append(f"<tr><td class='l'>{esc(d['scene'])}</td><td class='l'>{esc(d['variant'])}</td><td>{d['width']}</td>"
                     f"<td class='l'>{d['sampler']}</td><td class='l'>{d['config']}</td>"
                     f"<td>{fmt(d['seconds'] and d['seconds'] * 1e3)}</td><td class='l'>{d['how']}</td></tr>")
    parts.append("</table><h2>Ratios against the built-in baseline (same run)</h2><table><tr><th>scene</th>"
                 "<th>variant</th><th>width</th><th>sampler</th><th>spp</th><th>config</th><th>baseline</th>"
                 "<th>time ratio</th><th>efficiency ratio</th><th>time-to-1e-3 ratio</th></tr>")
    for r in data["ratios"]:
        parts.append(f"<tr><td class='l'>{esc(r['scene'])}</td><td class='l'>{r['variant']}</td><td>{r['width']}</td>"
                     f"<td class='l'>{r['sampler']}</td><td>{r['spp']}</td><td class='l'>{r['config']}</td>"
                     f"<td class='l'>{esc(r['baseline'])}</td><td>{fmt(r['time_ratio'])}</td>"
                     f"<td>{fmt(r['efficiency_ratio'])}</td><td>{fmt(r['time_to_target_ratio'])}</td></tr>")
    parts.append("</table>")
    if data["reference_cost"]:
        parts.append("<h2>Cost of the float64 reference</h2><pre>" + esc(json.dumps(data["reference_cost"], indent=1))
                     + "</pre>")
    if previews:
        parts.append("<h2>Images (first and last spp of each sweep)</h2>")
        for key, imgs in previews.items():
            parts.append(f"<h3>{esc(key)}</h3><div class='figs'>")
            for label, img in imgs.items():
                parts.append(f"<figure style='display:inline-block'>{_png_tag(image_png(img), label, 160)}"
                             f"<figcaption style='font-size:11px'>{esc(label)}</figcaption></figure>")
            parts.append("</div>")
    parts.append("</body></html>")
    hpath = os.path.join(directory, "report.html")
    write_text_atomically(hpath, "\n".join(parts))
    return jpath, hpath
