"""``report.html`` (self-contained: images inlined as data URIs, opens offline) and ``report.json``.

:func:`write_report` takes :class:`scenecompiler.validate.ValidationResult` objects.
One scene gives one page; several give a summary table on top with a
section per scene.  Both files are written to temporary names and renamed.
"""
from __future__ import annotations

import base64
import html
import json
import os
import tempfile
from typing import Any, Iterable, Sequence

from . import plots


def _img(png: bytes, alt: str, width: int | None = None) -> str:
    w = f' width="{width}"' if width else ""
    return (f'<img alt="{html.escape(alt)}"{w} style="image-rendering:pixelated" '
            f'src="data:image/png;base64,{base64.b64encode(png).decode()}">')


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v:
            return "nan"
        if v == 0:
            return "0"
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    return html.escape(str(v))


def _flatten(d: dict, prefix: str = "") -> list[tuple[str, Any]]:
    rows = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            rows += _flatten(v, key + ".")
        else:
            rows.append((key, v))
    return rows


def _metrics_table(metrics: dict[str, dict]) -> str:
    """Rows: metric names; columns: each comparison (e.g. 'aov', 'analytic')."""
    cols = [c for c in metrics if metrics[c]]
    flat = {c: dict(_flatten(metrics[c])) for c in cols}
    names: list[str] = []
    for c in cols:
        for k in flat[c]:
            if k not in names:
                names.append(k)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr><td>" + html.escape(n) + "</td>" + "".join(f"<td>{_fmt(flat[c].get(n, ''))}</td>" for c in cols)
                   + "</tr>" for n in names)
    return f"<table><tr><th>metric</th>{head}</tr>{body}</table>"


_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:13px}td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}
th{background:#f3f3f3}.pass{color:#080;font-weight:bold}.fail{color:#b00;font-weight:bold}
.imgs{display:flex;gap:1em;flex-wrap:wrap;align-items:flex-start}.imgs figure{margin:0}figcaption{font-size:12px;color:#555}
code{background:#f5f5f5;padding:0 3px}section{border-top:2px solid #ddd;margin-top:1.5em}"""


def scene_section(r, anchor: str) -> str:
    status = '<span class="pass">PASS</span>' if r.passed else '<span class="fail">FAIL</span>'
    disp = max(256, min(512, r.render.shape[1] * 2))
    figs = [(r.render, f"render ({r.variant}, {r.integrator}, {r.spp} spp)"),
            (r.reference, f"float64 reference ({r.reference_kind})")]
    parts = [f'<section id="{anchor}"><h2>{html.escape(r.name)} {status}</h2>',
             f"<p><code>{html.escape(r.scene_path)}</code> &mdash; mode <b>{r.mode}</b>, tolerance {r.tol:g} "
             f"(max abs error per channel), {html.escape(r.criterion)}</p>", '<div class="imgs">']
    for img, cap in figs:
        parts.append(f"<figure>{_img(plots.image_png(img), cap, disp)}<figcaption>{html.escape(cap)}</figcaption></figure>")
    parts.append(f"<figure>{_img(plots.error_map_png(r.render, r.reference), 'error', disp)}"
                 "<figcaption>signed error, render &minus; reference (channel mean)</figcaption></figure>")
    if r.global_render is not None:
        parts.append(f"<figure>{_img(plots.image_png(r.global_render), 'global', disp)}"
                     "<figcaption>path-traced physical render (global illumination)</figcaption></figure>")
        parts.append(f"<figure>{_img(plots.error_map_png(r.global_render, r.global_direct, 'global - direct'), 'gi', disp)}"
                     "<figcaption>what global illumination adds (path &minus; direct)</figcaption></figure>")
    parts.append("</div><h3>Metrics</h3>" + _metrics_table(r.metrics))
    if r.global_metrics:
        parts.append("<h3>Local against global</h3>" + _metrics_table({"global vs direct": r.global_metrics}))
    parts.append("<h3>Timings (seconds)</h3><table>" +
                 "".join(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>" for k, v in r.timings.items()) + "</table>")
    parts.append("<h3>Features used</h3><p>" + ", ".join(f"<code>{html.escape(f)}</code>" for f in r.features) + "</p>")
    if r.notes:
        parts.append("<h3>Ignored / approximated</h3><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in r.notes) + "</ul>")
    parts.append("</section>")
    return "\n".join(parts)


def _atomic_write(path: str, data: str) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(data)
    os.replace(tmp, path)


def render_html(results: Sequence) -> str:
    title = results[0].name if len(results) == 1 else f"{len(results)} scenes"
    n_pass = sum(r.passed for r in results)
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler validation: {html.escape(title)}</title>",
           f"<style>{_CSS}</style></head><body>",
           f"<h1>Validation: {html.escape(title)}</h1><p>{n_pass} of {len(results)} within tolerance.</p>"]
    if len(results) > 1:
        rows = []
        for i, r in enumerate(results):
            m = r.metrics.get(r.primary, {})
            rows.append(f'<tr><td><a href="#s{i}">{html.escape(r.name)}</a></td><td>{r.mode}</td>'
                        f'<td class="{"pass" if r.passed else "fail"}">{"PASS" if r.passed else "FAIL"}</td>'
                        f'<td>{_fmt(m.get("max_abs"))}</td><td>{_fmt(m.get("rmse"))}</td><td>{_fmt(m.get("psnr"))}</td>'
                        f'<td>{_fmt(r.timings.get("render"))}</td></tr>')
        out.append("<table><tr><th>scene</th><th>mode</th><th>result</th><th>max abs</th><th>RMSE</th><th>PSNR</th>"
                   "<th>render s</th></tr>" + "".join(rows) + "</table>")
    for i, r in enumerate(results):
        out.append(scene_section(r, f"s{i}"))
    out.append("</body></html>")
    return "\n".join(out)


def write_report(results: Sequence, directory: str | os.PathLike) -> tuple[str, str]:
    """Write ``report.html`` and ``report.json`` into ``directory`` (created); returns their paths."""
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    html_path = os.path.join(directory, "report.html")
    json_path = os.path.join(directory, "report.json")
    payload = {"passed": all(r.passed for r in results), "scenes": [r.to_dict() for r in results]}
    _atomic_write(json_path, json.dumps(payload, indent=1, allow_nan=True, default=_json_default))
    _atomic_write(html_path, render_html(results))
    return html_path, json_path


def _json_default(o: Any):
    import numpy as np
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (set, frozenset)):
        return sorted(o)
    raise TypeError(type(o).__name__)
