"""The UsdLux conformance table of a peer renderer: ``scenecompiler peer cycles --suite`` (docs/peers.md).

- :func:`run_suite` -- every case of :data:`scenecompiler.peers.suite.CASES` rendered by Cycles and judged
  (:func:`scenecompiler.peers.cycles.peer_scene`): one :class:`Row` each.
- :func:`markdown_table` -- the rows as the Markdown table docs/peers.md shows.
- :func:`write_suite_report` -- ``DIR/report.html`` (every case's section, as ``validate`` writes it: render,
  reference, error, probe) and ``DIR/suite.html``: the table with Cycles' image and the reference side by side.

A row's ratio is the image mean of Cycles' images over the reference's, per channel (pixels off
silhouettes); its verdict is the statistical rule of docs/model.md §5 over the K images.
"""
from __future__ import annotations

import html
import math
import os
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from ..util.fsutil import write_text_atomically
from ..validation.record import ValidationRecord
from ..report.html import write_report
from ..report.images import safe_name, write_images
from .cycles import DEFAULT_SEEDS, DEFAULT_SPP, peer_scene
from .suite import CASES, write_case

__all__ = ["Row", "run_suite", "markdown_table", "write_suite_report", "why"]


@dataclass(frozen=True)
class Row:
    """One feature: the case, the record of its judgement, and what Blender made of the light."""

    feature: str
    light: str
    record: ValidationRecord
    blender_light: str

    @property
    def ratio(self) -> tuple[float, ...]:
        st = self.record.metrics.get("statistical") or {}
        return tuple(m / r if r else float("nan") for m, r in zip(st.get("image_mean", ()), st.get("reference_mean", ())))

    @property
    def verdict(self) -> str:
        return self.record.status


def _light_text(name: str) -> str:
    c = CASES[name]
    attrs = ", ".join(f"{k} {v}" for k, v in c.inputs.items())
    return f"{c.light}" + (" treatAsPoint" if c.treat_as_point else "") + (f" ({attrs})" if attrs else "") + (
        " + latlong texture" if c.dome_texture else "")


def _blender_light(notes: Sequence[str]) -> str:
    lights = [n[len("Blender light "):].split(": ", 1)[-1] for n in notes if n.startswith("Blender light ")]
    world = [n[len("Blender world: "):] for n in notes if n.startswith("Blender world: ")]
    return "; ".join(lights) or (f"world {world[0]}" if world else "none")


def run_suite(out_dir: str, *, seeds: int = DEFAULT_SEEDS, spp: int = DEFAULT_SPP, names: Optional[Sequence[str]] = None,
              report: Optional[str] = None, progress: Optional[Callable[[Row], None]] = None) -> list[Row]:
    """Write, render and judge every case (or ``names``) under ``out_dir``; with ``report``, its pages."""
    rows, results = [], []
    for name in names or list(CASES):
        path = write_case(name, os.path.join(out_dir, "scenes"))
        res, _, disagree = peer_scene(path, os.path.join(out_dir, "cycles"), seeds=seeds, spp=spp, name=name)
        if res is None:   # (every case is a Lambertian UsdPreviewSurface: a defect of the suite)
            raise RuntimeError(f"conformance case {name!r}: surfaces Blender cannot express: {disagree}")
        row = Row(feature=name, light=_light_text(name), record=res.record, blender_light=_blender_light(res.record.notes))
        rows.append(row)
        results.append(res)
        if progress:
            progress(row)
    if report:
        write_suite_report(rows, results, report)
    return rows


def _fmt_ratio(r: Sequence[float]) -> str:
    if not r:
        return "n/a"
    if max(r) - min(r) <= 5e-4 * max(abs(v) for v in r):
        return f"{r[1]:.4g}"
    return " / ".join(f"{v:.4g}" for v in r)


def why(row: Row) -> str:
    """What decided the verdict: the image-mean bias (relative, and in standard errors) and the share of
    pixels beyond noise against the share noise explains (docs/model.md §5)."""
    st = row.record.metrics.get("statistical") or {}
    if not st:
        return ""
    rel = [v - 1.0 for v in row.ratio if v == v]   # per channel, relative to that channel's mean
    z = [math.inf if v is None else v for v in st.get("bias_z") or []]
    b = max(rel, key=abs) if rel else float("nan")
    zz = max(z, key=abs) if z else float("nan")
    text = f"bias {b:+.3%} ({'noise-free' if math.isinf(zz) else f'z {zz:+.3g}'})"
    n = [a + b for a, b in zip(st["stochastic_pixels"], st["deterministic_pixels"])]
    beyond = max((a + b) / m for a, b, m in zip(st["exceed_count"], st["deterministic_mismatches"], n) if m)
    allowed = max(a / m for a, m in zip(st["allowed_count"], n) if m)
    text += f", {beyond:.1%} of pixels beyond noise (noise explains {allowed:.1%})"
    if row.record.left_out:
        text += "; left out of the reference: " + "; ".join(row.record.left_out)
    return text


def markdown_table(rows: Sequence[Row]) -> str:
    """| feature | UsdLux light | Blender's import | Cycles / reference | verdict | why | (docs/peers.md)."""
    out = ["| feature | UsdLux light | Blender's import | Cycles / reference (image mean) | verdict | why |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.feature} | {r.light} | {r.blender_light} | {_fmt_ratio(r.ratio)} | {r.verdict} | {why(r)} |")
    return "\n".join(out)


def write_suite_report(rows: Sequence[Row], results: Sequence, directory: str) -> str:
    """``directory/report.html`` (the cases' validation sections) and ``directory/suite.html`` (the table with
    Cycles' mean image, the reference and the error side by side); returns suite.html's path."""
    os.makedirs(directory, exist_ok=True)
    records = []
    for res in results:
        images = write_images(res, directory, safe_name(res.record.name))
        records.append(res.record.replace(images=images))
    write_report(records, directory)
    body = ["<!doctype html><meta charset='utf-8'><title>UsdLux conformance: Cycles</title>",
            "<style>body{font-family:sans-serif}td,th{border:1px solid #ccc;padding:4px;vertical-align:top}"
            "table{border-collapse:collapse}img{width:192px;image-rendering:pixelated}.PASS{color:#070}"
            ".FAIL,.INCOMPLETE{color:#a00}</style>",
            "<h1>UsdLux conformance: Blender's USD importer + Cycles against the float64 reference</h1>",
            "<p>Each row: one light feature over a Lambertian floor (docs/peers.md). Images: linear radiance shown "
            "as sRGB, no tonemapping; the error map is (Cycles &minus; reference) / max(1, |reference|). "
            "<a href='report.html'>Every case's validation, with the probe</a>.</p><table>",
            "<tr><th>feature</th><th>UsdLux light</th><th>Blender's import</th><th>Cycles / reference</th>"
            "<th>verdict</th><th>why</th><th>Cycles (mean of K seeds)</th><th>reference</th><th>error</th></tr>"]
    for row, rec in zip(rows, records):
        imgs = rec.images
        cells = "".join(f"<td><img src='{html.escape(imgs[k])}' alt='{k}'></td>" if imgs.get(k) else "<td></td>"
                        for k in ("render_png", "reference_png", "error_png"))
        body.append(f"<tr><td>{html.escape(row.feature)}</td><td>{html.escape(row.light)}</td>"
                    f"<td>{html.escape(row.blender_light)}</td><td>{html.escape(_fmt_ratio(row.ratio))}</td>"
                    f"<td class='{row.verdict}'>{row.verdict}</td><td>{html.escape(why(row))}</td>{cells}</tr>")
    body.append("</table>")
    path = os.path.join(directory, "suite.html")
    write_text_atomically(path, "\n".join(body))
    return path
