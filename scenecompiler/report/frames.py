"""The report of ``validate --frames``: the status over all frames, a plot of each metric against the
frame, a table of the frames worst first, then each frame's section (worst first).

- :func:`frame_of` -- a record's frame (its job's ``time`` option).
- :func:`worst_first` -- records ordered ERROR, FAIL, INCOMPLETE, PASS, then by the primary
  comparison's max_scaled_error / tol (the pass rule's measure, docs/model.md §5; max_abs where a
  record has no scaled error), largest first.
- :func:`render_frames_html`, :func:`write_frames_report` -- ``report.html`` and ``report.json``
  (``{"status", "passed", "frames": [{"frame", "name", "status", ...}], "scenes": [records]}``).

The status over all frames is the worst of them (:func:`scenecompiler.report.html.report_status`):
PASS only when every frame passes; the exit status is :func:`scenecompiler.validation.record.exit_status`.
"""
from __future__ import annotations

import html
import math
import os
from typing import Any, Optional, Sequence

from ..util.fsutil import write_text_atomically
from ..util.jsonio import dumps
from ..validation.record import ERROR, FAIL, INCOMPLETE, PASS, ValidationRecord
from . import plots
from .html import (CSS, MAX_VIEWERS, VIEWER_CSS, VIEWER_JS, fmt, img_tag, record_section, report_status, status_html,
                   summary_line)

__all__ = ["frame_of", "worst_first", "badness", "render_frames_html", "write_frames_report", "FRAME_METRICS"]

#: The metrics plotted against the frame (those of the primary comparison that exist).
FRAME_METRICS = ("max_scaled_error", "max_abs", "rmse", "psnr", "mean_abs", "fraction_over_tol")
_RANK = {ERROR: 0, FAIL: 1, INCOMPLETE: 2, PASS: 3}


def frame_of(rec: ValidationRecord) -> Optional[float]:
    t = (rec.options or {}).get("time")
    return float(t) if isinstance(t, (int, float)) else None


def badness(rec: ValidationRecord) -> float:
    """The primary comparison's max_scaled_error / tol (inf without numbers)."""
    m = rec.primary_metrics
    v = m.get("max_scaled_error", m.get("max_abs"))
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return math.inf
    return float(v) / rec.tol if rec.tol else float(v)


def worst_first(records: Sequence[ValidationRecord]) -> list[ValidationRecord]:
    """The records from the worst status and the largest max_abs/tol to the best (module docstring)."""
    return sorted(records, key=lambda r: (_RANK.get(r.status, 0), -badness(r)))


def _num(v: Any) -> Optional[float]:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def metric_plots(records: Sequence[ValidationRecord]) -> list[tuple[str, bytes]]:
    """One PNG per metric: its value against the frame, one line per scene."""
    out = []
    for m in FRAME_METRICS:
        series: dict[str, tuple[list[float], list[float]]] = {}
        for r in records:
            f, y = frame_of(r), _num(r.primary_metrics.get(m))
            if r.status == ERROR or f is None or y is None:
                continue
            xs, ys = series.setdefault(r.name.rsplit("@", 1)[0], ([], []))
            xs.append(f); ys.append(y)
        if not series:
            continue
        for name, (xs, ys) in series.items():
            order = sorted(range(len(xs)), key=xs.__getitem__)
            series[name] = ([xs[i] for i in order], [ys[i] for i in order])
        vals = [y for _, ys in series.values() for y in ys]
        logy = bool(vals) and all(v > 0 for v in vals) and max(vals) / min(vals) > 100.0
        out.append((f"{m} against the frame" + (" (log y)" if logy else ""),
                    plots.param_plot_png(series, "frame (time code)", m, title=f"{m} against the frame", logy=logy)))
    return out


def render_frames_html(records: Sequence[ValidationRecord], directory: str) -> str:
    """The frames page (module docstring)."""
    status = report_status(records)
    names = sorted({r.name.rsplit("@", 1)[0] for r in records})
    title = ", ".join(names)
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>scenecompiler frames: {html.escape(title)}</title>",
           f"<style>{CSS}\n{VIEWER_CSS}</style></head><body>",
           f"<h1>Validation over frames: {html.escape(title)}</h1>",
           f"<p>{len(records)} frames: {summary_line(records)}. Status over all frames: {status_html(status)} "
           "(PASS only when every frame passes; the worst frame's status wins).</p>"]
    figs = metric_plots(records)
    if figs:
        out.append('<h2>Metrics against the frame</h2><div class="imgs">')
        for cap, png in figs:
            out.append(f"<figure>{img_tag(png, cap)}<figcaption>{html.escape(cap)}</figcaption></figure>")
        out.append("</div>")
    ordered = worst_first(records)
    rows = []
    for i, r in enumerate(ordered):
        m = r.primary_metrics
        cells = (f'<td>{fmt(badness(r))}</td><td>{fmt(m.get("max_abs"))}</td><td>{fmt(r.tol)}</td><td>{fmt(m.get("rmse"))}</td>'
                 f'<td>{fmt(m.get("psnr"))}</td><td>{fmt(r.timings.get("compile"))}</td>'
                 f'<td>{fmt(r.timings.get("render"))}</td>') if r.status != ERROR else \
            f'<td colspan="7">{html.escape(str(r.error))}</td>'
        rows.append(f'<tr><td><a href="#f{i}">{html.escape(r.name)}</a></td><td>{fmt(frame_of(r))}</td>'
                    f"<td>{status_html(r.status)}</td>{cells}</tr>")
    out.append("<h2>Frames, worst first</h2><p>ordered by status, then by max scaled error / tolerance of the "
               "primary comparison (the pass rule's measure)</p><table><tr><th>record</th><th>frame</th>"
               "<th>result</th><th>max scaled / tol</th><th>max abs</th>"
               "<th>tol</th><th>RMSE</th><th>PSNR</th><th>compile s</th><th>render s</th></tr>"
               + "".join(rows) + "</table>")
    if len(ordered) > MAX_VIEWERS:
        out.append(f"<p>Interactive viewers for the {MAX_VIEWERS} worst frames only; the others show PNGs.</p>")
    for i, r in enumerate(ordered):   # interactive viewers for the worst frames only
        out.append(record_section(r, f"f{i}", directory, viewer=i < MAX_VIEWERS))
    out.append(f"<script>{VIEWER_JS}</script></body></html>")
    return "\n".join(out)


def write_frames_report(records: Sequence[ValidationRecord], directory: str | os.PathLike) -> tuple[str, str]:
    """``report.html`` and ``report.json`` of a validation over frames (the status over all frames)."""
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    status = report_status(records)
    frames = [{"frame": frame_of(r), "name": r.name, "status": r.status, "badness": badness(r),
               "max_scaled_error": r.primary_metrics.get("max_scaled_error"),
               "max_abs": r.primary_metrics.get("max_abs"), "tol": r.tol} for r in worst_first(records)]
    payload = {"status": status, "passed": bool(records) and status == PASS, "frames": frames,
               "scenes": [r.to_dict() for r in records]}
    json_path = os.path.join(directory, "report.json")
    html_path = os.path.join(directory, "report.html")
    write_text_atomically(json_path, dumps(payload, indent=1))
    write_text_atomically(html_path, render_frames_html(records, directory))
    return html_path, json_path
