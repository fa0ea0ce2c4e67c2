"""``report.html`` (self-contained: images inlined as data URIs, opens offline) and ``report.json``.

Every page is built from :class:`scenecompiler.validation.record.ValidationRecord` objects and the image files
:func:`scenecompiler.report.images.write_images` wrote; one scene or many, in-process or on Dask.

- :func:`record_section` -- one scene's section: status, images, what was left out, metrics, timings.
- :func:`render_html`, :func:`write_report` -- the validation page (a summary table, then a section
  per scene) and ``report.json`` with the same numbers.
- :func:`render_sweep_html` -- the sweep page (parameters, plots, a table of every point).
- :func:`page`, :func:`table_html`, :func:`text_html`, :func:`img_tag`, :func:`flatten`, :func:`fmt`,
  :func:`status_html`, :data:`CSS` -- the parts the bench and sweep pages reuse.

Both files are written to temporary names and renamed.
"""
from __future__ import annotations

import base64
import html
import os
import re
from typing import Any, Optional, Sequence

from ..util.fsutil import write_text_atomically
from ..util.jsonio import dumps
from ..validation.record import ERROR, FAIL, INCOMPLETE, PASS, ValidationRecord
from .arbiter import arbiter_html
from .interactive import VIEWER_CSS, VIEWER_JS, read_values, viewer_html

__all__ = ["record_section", "render_html", "write_report", "render_sweep_html", "flatten", "fmt", "status_html",
           "img_tag", "table_html", "text_html", "page", "CSS", "glance_table", "MAX_VIEWERS", "VIEWER_CSS", "VIEWER_JS"]

def img_tag(png: bytes, alt: str, width: int | None = None) -> str:
    w = f' width="{width}"' if width else ""
    return (f'<img alt="{html.escape(alt)}"{w} style="image-rendering:pixelated" '
            f'src="data:image/png;base64,{base64.b64encode(png).decode()}">')


def _num_or_dash(v: Any) -> str:
    return "-" if v is None else fmt(v)


def _psnr(m: dict) -> str:
    """PSNR in dB; None means identical images (+inf) where the comparison has pixels, else '-'."""
    if m.get("psnr") is not None:
        return fmt(m["psnr"])
    return "&infin;" if m.get("max_abs") == 0 else "-"


def _monte_carlo_cell(st: Optional[dict]) -> str:
    """The statistical check of the extended sources in a few words, '-' without one."""
    if not st:
        return "-"
    bias = [v for v in st.get("bias_rel") or [] if v is not None]
    share = [v for v in st.get("exceed_share") or [] if v is not None]
    allowed = [v for v in st.get("allowed_share") or [] if v is not None]
    said = f"bias {100.0 * max(bias, key=abs):+.3f}%" if bias else "bias -"
    if share:
        said += f", {100.0 * max(share):.2f}% beyond noise"
        if allowed:
            said += f" (allowed {100.0 * max(allowed):.2f}%)"
    return f"{status_html(PASS if st.get('status') == 'pass' else FAIL)} {html.escape(said)}"


def fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v:
            return "nan"
        if v == 0:
            return "0"
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(fmt(x) for x in v) + ")"
    return html.escape(str(v))


def flatten(d: dict, prefix: str = "") -> list[tuple[str, Any]]:
    rows = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            rows += flatten(v, key + ".")
        else:
            rows.append((key, v))
    return rows


def glance_table(rows: Sequence[tuple[str, dict]], tol: float) -> str:
    """One row per comparison (``rows``: label, metrics dict of :func:`scenecompiler.validation.compare.compare`),
    the channels as columns: max |d| over all channels and per R, G, B, RMSE, PSNR, the worst pixel as
    x and y; and on the tolerance's own scale (docs/model.md §5: |d| / max(1, |reference|), absolute up
    to 1, relative above) whether every pixel is within it, the largest such error / tol and the share
    of pixels over it.  (On the absolute |d| an unclamped image of values ~1e3 that agrees to 1e-7 read
    "within tol: no" beside its PASS.)  Records without the scaled metrics fall back to |d|."""
    head = ("<tr><th>comparison</th><th>all pixels within tol</th><th>max |d|</th><th>R</th><th>G</th><th>B</th>"
            "<th>max e / tol</th><th>RMSE</th><th>PSNR dB</th><th>worst pixel</th><th>over tol</th></tr>")
    body = []
    for label, m in rows:
        if not m:
            continue
        pc = m.get("per_channel") or {}
        mx = m.get("max_abs")
        e = m.get("max_scaled_error", mx)
        ok = e is not None and e <= tol and not m.get("nan_pixels") and not m.get("inf_pixels")
        wp = m.get("worst_scaled_pixel") or m.get("worst_pixel")   # on e where the record has it
        body.append(f"<tr><td>{html.escape(label)}</td><td>{status_html(PASS if ok else FAIL).replace('PASS', 'yes').replace('FAIL', 'no')}</td>"
                    f"<td><b>{fmt(mx)}</b></td>" + "".join(f"<td>{fmt((pc.get(c) or {}).get('max_abs'))}</td>" for c in "RGB")
                    + f"<td>{fmt(e / tol) if e is not None and tol > 0 else '-'}</td><td>{fmt(m.get('rmse'))}</td>"
                    f"<td>{fmt(m.get('psnr')) if m.get('psnr') is not None else '&infin;'}</td>"
                    f"<td>{f'x = {wp[0]}, y = {wp[1]}' if wp else '-'}</td>"
                    f"<td>{fmt(m.get('fraction_scaled_over_tol', m.get('fraction_over_tol')))}</td></tr>")
    note = ("<p class='hint'>e = |render &minus; reference| / max(1, |reference|) per pixel and channel: the "
            "tolerance's scale (docs/model.md §5; absolute up to 1, relative above); max |d|, R, G, B and RMSE are "
            "absolute. The status follows the criterion above, which may allow a share of pixels over tol.</p>")
    return f"<table class='glance'>{head}{''.join(body)}</table>{note}"


def statistical_table(st: dict | None) -> str:
    """The statistical check of a Monte Carlo part (docs/model.md §5), channels as columns; '' for none."""
    if not st:
        return ""
    ch = lambda key, f=fmt: [f(v) for v in (st.get(key) or [])]  # noqa: E731
    pct = lambda v: "-" if v is None else f"{100.0 * v:+.3f}%"  # noqa: E731
    share = lambda v: "-" if v is None else f"{100.0 * v:.3f}%"  # noqa: E731
    rows = [("image-mean bias", *ch("bias_rel", pct)), ("bias / its standard error (z)", *ch("bias_z")),
            ("pixels beyond noise (share)", *ch("exceed_share", share)), ("allowed share", *ch("allowed_share", share))]
    head = (f"<h4>Extended sources: Monte Carlo render ({st.get('integrator')}, {st.get('sampler')} sampler, "
            f"{st.get('passes')} passes, {st.get('spp')} spp) against the float64 reference: "
            f"{status_html(PASS if st.get('status') == 'pass' else FAIL)}</h4>"
            f"<p>smallest image-mean bias detected with 99% probability: {share(st.get('min_detectable_bias'))} "
            f"({'powered' if st.get('powered') else 'underpowered'} for the 1% promise); "
            f"{st.get('pixels_compared')} pixels compared, {st.get('silhouette_pixels_left_out')} silhouette pixels "
            "left out (float32 and float64 rays grazing an outline may hit different shapes)</p>")
    reasons = "".join(f"<li>{html.escape(r)}</li>" for r in st.get("reasons") or [])
    return head + table_html(("", "R", "G", "B"), rows) + (f"<ul>{reasons}</ul>" if reasons else "")


def metrics_table(metrics: dict[str, dict]) -> str:
    """Rows: metric names; columns: each comparison (e.g. 'aov', 'analytic').  ``overall`` is left out
    (its numbers are the top-level max_abs, rmse, ... already)."""
    cols = [c for c in metrics if metrics[c]]
    flat = {c: dict(flatten({k: v for k, v in metrics[c].items() if k != "overall"})) for c in cols}
    names: list[str] = []
    for c in cols:
        for k in flat[c]:
            if k not in names:
                names.append(k)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr><td>" + html.escape(n) + "</td>" + "".join(f"<td>{fmt(flat[c].get(n, ''))}</td>" for c in cols)
                   + "</tr>" for n in names)
    return f"<table><tr><th>metric</th>{head}</tr>{body}</table>"


CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:13px}td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}
th{background:#f3f3f3}.pass{color:#080;font-weight:bold}.fail{color:#b00;font-weight:bold}.incomplete{color:#a60;font-weight:bold}
.imgs{display:flex;gap:1em;flex-wrap:wrap;align-items:flex-start}.imgs figure{margin:0}figcaption{font-size:12px;color:#555}
code{background:#f5f5f5;padding:0 3px}section{border-top:2px solid #ddd;margin-top:1.5em}"""

def page(title: str, body: Sequence[str]) -> str:
    """A self-contained HTML page with the report style."""
    return "\n".join([f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
                      f"<style>{CSS}</style></head><body>", *body, "</body></html>"])


def table_html(columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A table: a header row of ``columns`` and one row per entry of ``rows`` (values through :func:`fmt`)."""
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{fmt(v)}</td>" for v in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def text_html(text: str) -> str:
    """Plain docstring text as HTML: blank-line paragraphs, ``- `` items as lists, ````code```` as code,
    indented blocks (``::``) and ``===`` tables as preformatted text."""
    out = []
    for block in text.strip().split("\n\n"):
        lines = block.split("\n")
        esc = html.escape(block)
        if all(l.startswith("  ") or not l.strip() for l in lines) or lines[0].lstrip().startswith("==="):
            out.append(f"<pre>{esc}</pre>")
            continue
        inline = lambda t: re.sub(r"``([^`]+)``", r"<code>\1</code>", re.sub(r":[a-z]+:`~?([^`]+)`", r"<code>\1</code>", t))  # noqa: E731
        if lines[0].startswith("- "):
            items = re.split(r"\n(?=- )", html.escape(block))
            out.append("<ul>" + "".join(f"<li>{inline(i[2:])}</li>" for i in items) + "</ul>")
        else:
            out.append(f"<p>{inline(esc)}</p>")
    return "\n".join(out)


_STATUS_CLASS = {PASS: "pass", FAIL: "fail", INCOMPLETE: "incomplete", ERROR: "fail"}


def status_html(status: str) -> str:
    """The status word, coloured (PASS green, FAIL and ERROR red, INCOMPLETE amber)."""
    return f'<span class="{_STATUS_CLASS.get(status, "fail")}">{html.escape(status)}</span>'


def file_img(directory: str, rel: str | None, alt: str, width: int | None = None, inline: bool = True) -> str:
    """An image file of the report directory: inlined (self-contained page) or linked (relative path)."""
    if not rel:
        return ""
    path = os.path.join(directory, rel)
    if inline:
        try:
            with open(path, "rb") as f:
                return img_tag(f.read(), alt, width)
        except OSError:
            return f"<em>missing image {html.escape(rel)}</em>"
    w = f' width="{width}"' if width else ""
    return f'<img alt="{html.escape(alt)}"{w} loading="lazy" style="image-rendering:pixelated" src="{html.escape(rel)}">'


def _items(title: str, items: Sequence[str]) -> str:
    return f"<h3>{title}</h3><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in items) + "</ul>" if items else ""


#: Records per page that get an interactive viewer (each embeds its float images); the rest show PNGs.
MAX_VIEWERS = 8


def record_section(rec: ValidationRecord, anchor: str, directory: str, inline: bool = True,
                   viewer: bool = True) -> str:
    """One scene's section of the validation page (images read from the files the job wrote); ``viewer``:
    the interactive viewer where the record has a values file (the page must hold :data:`VIEWER_JS`)."""
    name = html.escape(rec.name)
    head = f'<section id="{anchor}"><h2>{name} {status_html(rec.status)}</h2>'
    if rec.status == ERROR:
        return (f"{head}<p><code>{html.escape(rec.scene)}</code></p><p>{html.escape(str(rec.error))}</p></section>")
    imgs = rec.images or {}
    disp = max(256, min(512, int(rec.width or 128) * 2))
    parts = [head, f"<p><code>{html.escape(rec.scene)}</code> &mdash; mode <b>{html.escape(rec.mode)}</b>, "
                   f"tolerance {fmt(rec.tol)} on |render &minus; reference| / max(1, |reference|) per channel "
                   f"(docs/model.md §5), {html.escape(rec.criterion)}</p>"]
    if rec.left_out:
        parts.append('<p class="incomplete">INCOMPLETE: these light the image but are not in the reference, so '
                     "the comparison above does not cover them:</p>" + _items("Left out of the reference",
                                                                               rec.left_out))
    if rec.overrides:
        parts.append("<p>overrides (session layer): " + ", ".join(
            f"<code>{html.escape(str(p))}.{html.escape(str(a))} = {fmt(v)}</code>" for p, a, v in rec.overrides) + "</p>")
    viewer = viewer and bool(imgs.get("values"))
    if viewer:
        parts.append(_viewer(rec, directory, anchor))
    parts.append('<details><summary>PNG images</summary>' if viewer else "")
    parts.append('<div class="imgs">')
    st = rec.metrics.get("statistical")
    # a physical image with extended sources is the deterministic render plus their Monte Carlo one
    mc_cap = (f" + the extended sources' Monte Carlo render ({st.get('integrator')}, {st.get('passes')} passes "
              f"of {st.get('spp')} spp)") if st else ""
    render_cap = f"render ({rec.variant}, {rec.integrator}, {rec.spp} spp{mc_cap})"
    if rec.primary == "external":   # another renderer's images (docs/peers.md): their mean
        render_cap = f"{rec.variant}: the mean of {rec.integrator}"
    for kind, cap in (("render_png", render_cap),
                      ("reference_png", f"float64 reference ({rec.reference_kind})"),
                      ("error_png", "signed error on the tolerance's scale, (render \u2212 reference) / max(1, |reference|) "
                                   "(channel mean; scale \u00b1tol)"),
                      ("global_png", "path-traced physical render (global illumination)"),
                      ("global_error_png", "what global illumination adds (path \u2212 direct)")):
        if imgs.get(kind):
            parts.append(f"<figure>{file_img(directory, imgs[kind], cap, disp, inline)}"
                         f"<figcaption>{html.escape(cap)}</figcaption></figure>")
    parts.append("</div>" + ("</details>" if viewer else ""))
    exr = [f'<a href="{html.escape(imgs[k])}">{k}</a>' for k in ("render", "reference", "error") if imgs.get(k)]
    if exr and not viewer:  # (the viewer links every EXR itself)
        parts.append("<p>linear EXR: " + " &middot; ".join(exr) + "</p>")
    rows = [(k, dict(m)) for k, m in rec.metrics.items() if k != "statistical"]
    rows += [(f"{'light ' + m['light'] if m.get('light') else 'term: ' + t} ({rec.primary})", dict(m))
             for t, m in (rec.term_metrics or {}).items()]
    parts.append("<h3>Metrics</h3>" + glance_table(rows, float(rec.tol or 0.0))
                 + statistical_table(rec.metrics.get("statistical"))
                 + "<details><summary>every metric</summary>" + metrics_table(dict(rec.metrics))
                 + (metrics_table({f"term {t}": dict(m) for t, m in rec.term_metrics.items()}) if rec.term_metrics else "")
                 + "</details>")
    parts.append(arbiter_html(rec.arbiter))
    if rec.global_metrics:
        parts.append("<h3>Local against global</h3>" + metrics_table({"global vs direct": dict(rec.global_metrics)}))
    timings = dict(rec.timings)
    if rec.job_seconds is not None:
        timings["job (total)"] = rec.job_seconds
    parts.append("<h3>Timings (seconds)</h3><table>" + "".join(
        f"<tr><td>{html.escape(k)}</td><td>{fmt(v)}</td></tr>" for k, v in timings.items()) + "</table>")
    if rec.worker:
        parts.append(f"<p>worker <code>{html.escape(rec.worker)}</code>, job key <code>{html.escape(rec.key)}</code></p>")
    if rec.features:
        parts.append("<h3>Features used</h3><p>" + ", ".join(f"<code>{html.escape(f)}</code>" for f in rec.features) + "</p>")
    parts.append(_items("Ignored / approximated", rec.notes))
    parts.append("</section>")
    return "\n".join(parts)


def _viewer(rec: ValidationRecord, directory: str, anchor: str) -> str:
    """The interactive viewer of a record (:mod:`scenecompiler.report.interactive`), from its values file."""
    imgs = rec.images or {}
    try:
        values = read_values(os.path.join(directory, imgs["values"]))
    except (OSError, ValueError, KeyError) as e:
        return f"<p><em>interactive viewer unavailable: {html.escape(str(e))}</em></p>"
    exr = {k.replace("term_", ""): imgs[k] for k in imgs
           if k in ("render", "reference", "error") or (k.startswith(("term_", "mc_")) and not k.endswith("_png"))}
    labels = {t: f"{t}: {m['light']}" for t, m in (rec.term_metrics or {}).items() if m.get("light")}
    mc = ""
    if rec.metrics.get("statistical"):
        mc = ("<p class='vnote'>These images include a Monte Carlo part (the extended sources): its sampling noise "
              "shows in the total's error panel and worst pixels on the deterministic tolerance's scale; that part "
              "is judged by the statistical check under Metrics, not by tol")
        mc += (", and its own row below shows it on that check's scale (z), the deterministic part's row on "
               "tol's.</p>" if "mc:z" in values else ".</p>")
    return "<h3>Images</h3>" + mc + viewer_html(values, float(rec.tol or 0.0), f"v-{anchor}", exr, labels)


def summary_line(records: Sequence[ValidationRecord]) -> str:
    """'2 of 3 PASS, 1 INCOMPLETE' (every status that occurs)."""
    counts = {s: sum(r.status == s for r in records) for s in (PASS, FAIL, INCOMPLETE, ERROR)}
    rest = ", ".join(f"{n} {s}" for s, n in counts.items() if n and s != PASS)
    return f"{counts[PASS]} of {len(records)} PASS" + (f", {rest}" if rest else "")


def render_html(records: Sequence[ValidationRecord], directory: str, *, inline: bool = True) -> str:
    """The validation page: a summary table, then one section per scene."""
    title = records[0].name if len(records) == 1 else f"{len(records)} scenes"
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler validation: {html.escape(title)}</title>",
           f"<style>{CSS}\n{VIEWER_CSS}</style></head><body>",
           f"<h1>Validation: {html.escape(title)}</h1><p>{summary_line(records)}.</p>"]
    rows = []
    for i, r in enumerate(records):
        m = r.primary_metrics
        cells = [fmt(m.get("max_abs")), fmt(m.get("rmse")), _psnr(m)] if m else ["-", "-", "-"]
        rows.append(f'<tr><td><a href="#s{i}">{html.escape(r.name)}</a></td><td>{html.escape(r.mode)}</td>'
                    f"<td>{status_html(r.status)}</td>" + "".join(f"<td>{c}</td>" for c in cells)
                    + f"<td>{_monte_carlo_cell(r.metrics.get('statistical'))}</td>"
                    f'<td>{_num_or_dash(r.timings.get("render"))}</td><td>{_num_or_dash(r.job_seconds)}</td></tr>')
    out.append("<table><tr><th>scene</th><th>mode</th><th>result</th><th>max abs</th><th>RMSE</th><th>PSNR</th>"
               "<th>extended sources (Monte Carlo)</th><th>render s</th><th>job s</th></tr>" + "".join(rows)
               + "</table><p class='hint'>max abs, RMSE and PSNR: the deterministic comparison (classic; "
               "physical delta lights and the emission the camera sees). A physical scene with area lights, a "
               "DomeLight or a DistantLight of angle &gt; 0 also has their Monte Carlo render, judged "
               "statistically (docs/model.md §5): its image-mean bias and share of pixels beyond the noise.</p>")
    if len(records) > MAX_VIEWERS:
        out.append(f"<p>Interactive viewers for the first {MAX_VIEWERS} scenes only (each embeds its images' "
                   "float values); the others show PNGs and link their EXRs.</p>")
    for i, r in enumerate(records):
        out.append(record_section(r, f"s{i}", directory, inline, viewer=i < MAX_VIEWERS))
    out.append(f"<script>{VIEWER_JS}</script></body></html>")
    return "\n".join(out)


def report_status(records: Sequence[ValidationRecord]) -> str:
    """The status of a set of records: the worst of them (ERROR > FAIL > INCOMPLETE > PASS); PASS for none."""
    order = (PASS, INCOMPLETE, FAIL, ERROR)
    return max((r.status for r in records), key=order.index, default=PASS)


def write_report(records: Sequence[ValidationRecord], directory: str | os.PathLike) -> tuple[str, str]:
    """``report.html`` (images inlined) and ``report.json`` (``{"status", "passed", "scenes"}``)."""
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    html_path = os.path.join(directory, "report.html")
    json_path = os.path.join(directory, "report.json")
    status = report_status(records)
    payload = {"status": status, "passed": bool(records) and status == PASS,
               "scenes": [r.to_dict() for r in records]}
    write_text_atomically(json_path, dumps(payload, indent=1))
    write_text_atomically(html_path, render_html(records, directory))
    return html_path, json_path


def render_sweep_html(scene: str, params: Sequence[dict], points: Sequence[dict], plots_png: Sequence[tuple[str, bytes]],
                      directory: str, *,
                      metric_names: Sequence[str] | None = None) -> str:
    """The sweep page: swept parameters, metric plots, and a table of every point.

    ``params``: dicts with ``label``, ``type``, ``values``; ``points``: dicts with ``index``,
    ``values`` (label -> value), ``record`` (a :class:`~scenecompiler.validation.record.ValidationRecord`);
    ``plots_png``: (caption, PNG bytes);
    ``metric_names``: the table's metric columns (flattened names of the primary
    comparison; default: every number it has).
    Per-point images are linked (relative paths under ``images/``), not inlined, so
    large sweeps stay a small page.
    """
    total = len(points)
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler sweep: {html.escape(os.path.basename(scene))}</title>",
           f"<style>{CSS}</style></head><body>",
           f"<h1>Sweep: {html.escape(os.path.basename(scene))}</h1>",
           f"<p><code>{html.escape(scene)}</code> &mdash; {total} points (cartesian product), {summary_line([p['record'] for p in points])}. "
           "Each point overrides the scene in the stage's session layer; the file itself is not changed.</p>",
           "<table><tr><th>parameter</th><th>USD type</th><th>values</th></tr>" + "".join(
               f"<tr><td><code>{html.escape(p['label'])}</code></td><td>{html.escape(p['type'])}</td>"
               f"<td>{', '.join(fmt(v) for v in p['values'])}</td></tr>" for p in params) + "</table>"]
    if plots_png:
        out.append('<h2>Metrics against parameters</h2><div class="imgs">')
        for cap, png in plots_png:
            out.append(f"<figure>{img_tag(png, cap)}<figcaption>{html.escape(cap)}</figcaption></figure>")
        out.append("</div>")
    metric_names = list(metric_names) if metric_names is not None else []
    for p in points if not metric_names else ():
        for k, v in flatten(dict(p["record"].primary_metrics)):
            if k not in metric_names and isinstance(v, (int, float)) and not isinstance(v, bool):
                metric_names.append(k)
    head = ("<tr><th>#</th>" + "".join(f"<th>{html.escape(p['label'])}</th>" for p in params) + "<th>result</th>"
            + "".join(f"<th>{html.escape(m)}</th>" for m in metric_names) + "<th>job s</th><th>images</th></tr>")
    rows = []
    for p in points:
        r = p["record"]
        flat = dict(flatten(dict(r.primary_metrics)))
        imgs = r.images or {}
        links = " ".join(f'<a href="{html.escape(imgs[k])}">{k.replace("_png", "")}</a>'
                         for k in ("render_png", "reference_png", "error_png") if imgs.get(k))
        if imgs.get("error_png_lim") is not None:  # the bare error map's colour scale (blue -lim .. red +lim)
            links += f" (&plusmn;{fmt(imgs['error_png_lim'])})"
        cells = "".join(f"<td>{fmt(p['values'].get(q['label']))}</td>" for q in params)
        mcells = ("".join(f"<td>{fmt(flat.get(m, ''))}</td>" for m in metric_names) if r.status != ERROR
                  else f'<td colspan="{len(metric_names) or 1}">{html.escape(str(r.error))}</td>')
        rows.append(f'<tr><td>{p["index"]}</td>{cells}<td>{status_html(r.status)}</td>'
                    f'{mcells}<td>{fmt(r.job_seconds)}</td><td>{links}</td></tr>')
    out.append(f"<h2>Points</h2><p>metrics of the primary comparison ({html.escape(points[0]['record'].primary if points else '')})</p>"
               f"<table>{head}{''.join(rows)}</table>")
    out.append("</body></html>")
    return "\n".join(out)
