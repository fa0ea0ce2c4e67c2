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
from typing import Any, Sequence

from ..fsutil import write_text_atomically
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
    write_text_atomically(json_path, json.dumps(payload, indent=1, allow_nan=True, default=_json_default))
    write_text_atomically(html_path, render_html(results))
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


# ---------------------------------------------------------------------------- records-based reports
# Batch runs (scenecompiler.batch) get small JSON records back from their workers, not arrays: the
# workers write the images (EXR + PNG) under DIR/images/ and the pages below are built from the records.

def _file_img(directory: str, rel: str | None, alt: str, width: int | None = None, inline: bool = True) -> str:
    """An image written by a worker: inlined (self-contained page) or linked (relative path)."""
    if not rel:
        return ""
    path = os.path.join(directory, rel)
    if inline:
        try:
            with open(path, "rb") as f:
                return _img(f.read(), alt, width)
        except OSError:
            return f"<em>missing image {html.escape(rel)}</em>"
    w = f' width="{width}"' if width else ""
    return f'<img alt="{html.escape(alt)}"{w} loading="lazy" style="image-rendering:pixelated" src="{html.escape(rel)}">'


def record_section(rec: dict, anchor: str, directory: str, inline: bool = True) -> str:
    """:func:`scene_section` for a batch record (images read from the files the worker wrote)."""
    name = html.escape(str(rec.get("name")))
    if rec.get("error"):
        return (f'<section id="{anchor}"><h2>{name} <span class="fail">ERROR</span></h2>'
                f"<p><code>{html.escape(str(rec.get('scene')))}</code></p><p>{html.escape(rec['error'])}</p></section>")
    status = '<span class="pass">PASS</span>' if rec.get("passed") else '<span class="fail">FAIL</span>'
    imgs = rec.get("images") or {}
    disp = max(256, min(512, int(rec.get("width") or 128) * 2))
    parts = [f'<section id="{anchor}"><h2>{name} {status}</h2>',
             f"<p><code>{html.escape(str(rec.get('scene')))}</code> &mdash; mode <b>{html.escape(str(rec.get('mode')))}</b>, "
             f"tolerance {_fmt(rec.get('tol'))} (max abs error per channel), {html.escape(str(rec.get('criterion', '')))}</p>"]
    if rec.get("overrides"):
        parts.append("<p>overrides (session layer): " + ", ".join(
            f"<code>{html.escape(str(p))}.{html.escape(str(a))} = {_fmt(v)}</code>" for p, a, v in rec["overrides"]) + "</p>")
    parts.append('<div class="imgs">')
    for kind, cap in (("render_png", f"render ({rec.get('variant')}, {rec.get('integrator')}, {rec.get('spp')} spp)"),
                      ("reference_png", f"float64 reference ({rec.get('reference_kind')})"),
                      ("error_png", "signed error, render \u2212 reference (channel mean)"),
                      ("global_png", "path-traced physical render (global illumination)"),
                      ("global_error_png", "what global illumination adds (path \u2212 direct)")):
        if imgs.get(kind):
            parts.append(f"<figure>{_file_img(directory, imgs[kind], cap, disp, inline)}"
                         f"<figcaption>{html.escape(cap)}</figcaption></figure>")
    parts.append("</div>")
    exr = [f'<a href="{html.escape(imgs[k])}">{k}</a>' for k in ("render", "reference", "error") if imgs.get(k)]
    if exr:
        parts.append("<p>linear EXR: " + " &middot; ".join(exr) + "</p>")
    parts.append("<h3>Metrics</h3>" + _metrics_table(rec.get("metrics") or {}))
    if rec.get("global_metrics"):
        parts.append("<h3>Local against global</h3>" + _metrics_table({"global vs direct": rec["global_metrics"]}))
    timings = dict(rec.get("timings") or {})
    if rec.get("job_seconds") is not None:
        timings["job (worker total)"] = rec["job_seconds"]
    parts.append("<h3>Timings (seconds)</h3><table>" + "".join(
        f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>" for k, v in timings.items()) + "</table>")
    if rec.get("worker"):
        parts.append(f"<p>worker <code>{html.escape(str(rec['worker']))}</code>, job key <code>{html.escape(str(rec.get('key')))}</code></p>")
    if rec.get("features"):
        parts.append("<h3>Features used</h3><p>" + ", ".join(f"<code>{html.escape(f)}</code>" for f in rec["features"]) + "</p>")
    if rec.get("notes"):
        parts.append("<h3>Ignored / approximated</h3><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in rec["notes"]) + "</ul>")
    parts.append("</section>")
    return "\n".join(parts)


def _primary_metrics(rec: dict) -> dict:
    return (rec.get("metrics") or {}).get(rec.get("primary") or "", {}) or {}


def _failures_html(failures: dict[str, str] | None) -> str:
    if not failures:
        return ""
    return ("<h2>Jobs that did not finish</h2><p>They have no record; rerun with <code>--resume</code> to run only "
            "them.</p><ul>" + "".join(f"<li><code>{html.escape(k)}</code>: {html.escape(v)}</li>"
                                     for k, v in failures.items()) + "</ul>")


def render_records_html(records: Sequence[dict], directory: str, *, failures: dict[str, str] | None = None,
                        inline: bool = True) -> str:
    """The validation page for batch records: a summary table, then one section per scene."""
    title = str(records[0].get("name")) if len(records) == 1 else f"{len(records)} scenes"
    n_pass = sum(bool(r.get("passed")) for r in records)
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler validation: {html.escape(title)}</title>",
           f"<style>{_CSS}</style></head><body>",
           f"<h1>Validation: {html.escape(title)}</h1><p>{n_pass} of {len(records) + len(failures or {})} within tolerance.</p>"]
    rows = []
    for i, r in enumerate(records):
        m = _primary_metrics(r)
        res = "ERROR" if r.get("error") else ("PASS" if r.get("passed") else "FAIL")
        rows.append(f'<tr><td><a href="#s{i}">{html.escape(str(r.get("name")))}</a></td><td>{html.escape(str(r.get("mode", "")))}</td>'
                    f'<td class="{"pass" if r.get("passed") else "fail"}">{res}</td>'
                    f'<td>{_fmt(m.get("max_abs"))}</td><td>{_fmt(m.get("rmse"))}</td><td>{_fmt(m.get("psnr"))}</td>'
                    f'<td>{_fmt((r.get("timings") or {}).get("render"))}</td><td>{_fmt(r.get("job_seconds"))}</td></tr>')
    out.append("<table><tr><th>scene</th><th>mode</th><th>result</th><th>max abs</th><th>RMSE</th><th>PSNR</th>"
               "<th>render s</th><th>job s</th></tr>" + "".join(rows) + "</table>")
    out.append(_failures_html(failures))
    for i, r in enumerate(records):
        out.append(record_section(r, f"s{i}", directory, inline))
    out.append("</body></html>")
    return "\n".join(out)


def write_records_report(records: Sequence[dict], directory: str | os.PathLike, *,
                         failures: dict[str, str] | None = None) -> tuple[str, str]:
    """``report.html`` (images inlined) and ``report.json`` (``{"passed", "scenes": records}``) from batch records."""
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    html_path = os.path.join(directory, "report.html")
    json_path = os.path.join(directory, "report.json")
    payload = {"passed": bool(records) and not failures and all(r.get("passed") for r in records),
               "scenes": list(records), "failures": dict(failures or {})}
    write_text_atomically(json_path, json.dumps(payload, indent=1, allow_nan=True, default=_json_default))
    write_text_atomically(html_path, render_records_html(records, directory, failures=failures))
    return html_path, json_path


def render_sweep_html(scene: str, params: Sequence[dict], points: Sequence[dict], plots_png: Sequence[tuple[str, bytes]],
                      directory: str, *, failures: dict[str, str] | None = None,
                      metric_names: Sequence[str] | None = None) -> str:
    """The sweep page: swept parameters, metric plots, and a table of every point.

    ``params``: dicts with ``label``, ``type``, ``values``; ``points``: dicts with ``index``,
    ``values`` (label -> value), ``record``; ``plots_png``: (caption, PNG bytes);
    ``metric_names``: the table's metric columns (flattened names of the primary
    comparison; default: every number it has).
    Per-point images are linked (relative paths under ``images/``), not inlined, so
    large sweeps stay a small page.
    """
    n_pass = sum(bool(p["record"].get("passed")) for p in points)
    total = len(points) + len(failures or {})
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler sweep: {html.escape(os.path.basename(scene))}</title>",
           f"<style>{_CSS}</style></head><body>",
           f"<h1>Sweep: {html.escape(os.path.basename(scene))}</h1>",
           f"<p><code>{html.escape(scene)}</code> &mdash; {total} points (cartesian product), {n_pass} within tolerance. "
           "Each point overrides the scene in the stage's session layer; the file itself is not changed.</p>",
           "<table><tr><th>parameter</th><th>USD type</th><th>values</th></tr>" + "".join(
               f"<tr><td><code>{html.escape(p['label'])}</code></td><td>{html.escape(p['type'])}</td>"
               f"<td>{', '.join(_fmt(v) for v in p['values'])}</td></tr>" for p in params) + "</table>",
           _failures_html(failures)]
    if plots_png:
        out.append('<h2>Metrics against parameters</h2><div class="imgs">')
        for cap, png in plots_png:
            out.append(f"<figure>{_img(png, cap)}<figcaption>{html.escape(cap)}</figcaption></figure>")
        out.append("</div>")
    metric_names = list(metric_names) if metric_names is not None else []
    for p in points if not metric_names else ():
        for k, v in _flatten(_primary_metrics(p["record"])):
            if k not in metric_names and isinstance(v, (int, float)) and not isinstance(v, bool):
                metric_names.append(k)
    head = ("<tr><th>#</th>" + "".join(f"<th>{html.escape(p['label'])}</th>" for p in params) + "<th>result</th>"
            + "".join(f"<th>{html.escape(m)}</th>" for m in metric_names) + "<th>job s</th><th>images</th></tr>")
    rows = []
    for p in points:
        r = p["record"]
        flat = dict(_flatten(_primary_metrics(r)))
        res = "ERROR" if r.get("error") else ("PASS" if r.get("passed") else "FAIL")
        imgs = r.get("images") or {}
        links = " ".join(f'<a href="{html.escape(imgs[k])}">{k.replace("_png", "")}</a>'
                         for k in ("render_png", "reference_png", "error_png") if imgs.get(k))
        if imgs.get("error_png_lim") is not None:  # the bare error map's colour scale (blue -lim .. red +lim)
            links += f" (&plusmn;{_fmt(imgs['error_png_lim'])})"
        cells = "".join(f"<td>{_fmt(p['values'].get(q['label']))}</td>" for q in params)
        mcells = ("".join(f"<td>{_fmt(flat.get(m, ''))}</td>" for m in metric_names) if not r.get("error")
                  else f'<td colspan="{len(metric_names) or 1}">{html.escape(r["error"])}</td>')
        rows.append(f'<tr><td>{p["index"]}</td>{cells}<td class="{"pass" if r.get("passed") else "fail"}">{res}</td>'
                    f'{mcells}<td>{_fmt(r.get("job_seconds"))}</td><td>{links}</td></tr>')
    out.append(f"<h2>Points</h2><p>metrics of the primary comparison ({html.escape(str(points[0]['record'].get('primary')) if points else '')})</p>"
               f"<table>{head}{''.join(rows)}</table>")
    out.append("</body></html>")
    return "\n".join(out)
