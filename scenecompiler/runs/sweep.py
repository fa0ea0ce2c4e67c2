"""Parameter sweeps: validate a scene over the cartesian product of attribute values.

``scenecompiler sweep SCENE --param PRIM.ATTR=V1,V2,... [--param ...]``

- **PRIM.ATTR** is split at the last ``.`` after the last ``/``: the prim
  path, then the attribute name, which may contain ``:``
  (``/World/Key.inputs:intensity``, ``/World/Looks/Red/Phong.inputs:shininess``).
- **Values** are separated by commas outside parentheses and parsed
  according to the attribute's USD type (:func:`scenecompiler.usd.overrides.parse_value`):
  float/double/half, int, bool (true/false, 1/0), token/string, and vectors
  such as ``color3f``/``float3``/``int2`` written ``r;g;b`` or ``(r,g,b)``
  (``--param /World/Key.inputs:color=(1,0,0),(0,1,0)``).  Every parameter is
  checked against the stage before anything runs: a missing prim or
  attribute, or a value that does not fit, is a SceneError naming file, prim
  and attribute (exit 2).
- **Points**: the cartesian product, in the order the parameters and values
  are given (the last parameter varies fastest).  Each point is a set of
  session-layer overrides (:func:`scenecompiler.usd.overrides.apply_overrides`,
  called by the USD reader), never a rewrite of the user's file, and one job
  of :mod:`scenecompiler.runs.batch`, so the points run on Dask in parallel,
  resumably.
- **Report** (``--report DIR``): ``report.html`` (parameters, plots of each
  metric -- max abs, RMSE, PSNR, CIEDE2000 mean when the comparison reports
  it -- against each swept parameter, one line per combination of the other
  parameters, log axes where the values span more than two decades; and a
  table of every point), ``report.json`` and ``results.jsonl``.
"""
from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from typing import Any, Optional, Sequence

from . import batch
from ..util.errors import SceneError
from ..util.fsutil import write_text_atomically
from ..util.jsonio import dumps, plain
from ..validation.pipeline import run_validations
from ..validation.record import ERROR, ValidationRecord, exit_status
from ..report import plots
from ..report.html import flatten, render_sweep_html
from ..usd.overrides import find_attribute, parse_value, value_kind
from ..usd.stage import open_stage
from ..validation.scene import ValidateOptions

PLOT_METRICS = ("max_abs", "rmse", "psnr")


@dataclass(frozen=True)
class SweepParam:
    """One ``--param``: the attribute, its USD type name and the parsed values (JSON-able)."""

    prim: str
    attribute: str
    type_name: str
    values: tuple[Any, ...]

    @property
    def label(self) -> str:
        return f"{self.prim}.{self.attribute}"

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


@dataclass
class SweepResult:
    """A sweep: its parameters and points, each ``{"index", "overrides", "values": {label: value}, "key",
    "record"}`` with a :class:`~scenecompiler.validation.record.ValidationRecord` (an ERROR record for a point that
    could not run); ``ran`` / ``resumed``: points run now / taken from results.jsonl."""

    scene: str
    params: list[SweepParam]
    points: list[dict]
    ran: int = 0
    resumed: int = 0
    seconds: float = 0.0
    report: Optional[str] = None

    @property
    def records(self) -> list[ValidationRecord]:
        return [p["record"] for p in self.points]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.records)

    def exit_status(self, *, allow_incomplete: bool = False) -> int:
        return exit_status(self.records, allow_incomplete=allow_incomplete)


def split_target(target: str) -> tuple[str, str]:
    """``/World/Key.inputs:intensity`` -> (``/World/Key``, ``inputs:intensity``): the last '.' after the last '/'."""
    slash = target.rfind("/")
    dot = target.rfind(".")
    if not target.startswith("/") or dot <= slash or dot == len(target) - 1:
        raise SceneError(f"--param {target!r}: write PRIM.ATTR=V1,V2,... with an absolute prim path, "
                         "e.g. /World/Key.inputs:intensity=1,2,4")
    return target[:dot], target[dot + 1:]


def split_values(text: str) -> list[str]:
    """Split at commas outside parentheses: ``(1,0,0),(0,1,0)`` -> two values."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
            if depth < 0:
                raise ValueError(f"unbalanced ')' in {text!r}")
        if ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    if depth != 0:
        raise ValueError(f"unbalanced '(' in {text!r}")
    out.append("".join(cur).strip())
    return out


def parse_params(scene: str, specs: Sequence[str]) -> list[SweepParam]:
    """Parse every ``PRIM.ATTR=V1,V2,...`` against the stage of ``scene`` (types and existence checked)."""
    if not specs:
        raise SceneError("give at least one --param PRIM.ATTR=V1,V2,...", file=scene)
    stage, fname = open_stage(scene)
    params: list[SweepParam] = []
    seen: set[str] = set()
    for spec in specs:
        target, eq, vtext = spec.partition("=")
        if not eq or not vtext.strip():
            raise SceneError(f"--param {spec!r}: no values; write PRIM.ATTR=V1,V2,...", file=fname)
        prim, attribute = split_target(target.strip())
        if f"{prim}.{attribute}" in seen:
            raise SceneError("swept twice (give each attribute one --param)", file=fname, prim=prim, attribute=attribute)
        seen.add(f"{prim}.{attribute}")
        attr = find_attribute(stage, prim, attribute, file=fname)
        tn = str(attr.GetTypeName())
        try:
            value_kind(tn)
            texts = split_values(vtext)
            values = [parse_value(tn, t) for t in texts]
        except ValueError as e:
            raise SceneError(f"bad --param value: {e}", file=fname, prim=prim, attribute=attribute) from None
        allowed = attr.GetMetadata("allowedTokens")
        if tn == "token" and allowed:
            bad = [v for v in values if v not in list(allowed)]
            if bad:
                raise SceneError(f"token {bad[0]!r} is not one of {', '.join(allowed)}", file=fname, prim=prim,
                                 attribute=attribute)
        dup = [v for i, v in enumerate(values) if v in values[:i]]
        if dup:
            raise SceneError(f"value {dup[0]!r} is given twice", file=fname, prim=prim, attribute=attribute)
        params.append(SweepParam(prim, attribute, tn, tuple(values)))
    return params


def sweep_points(params: Sequence[SweepParam]) -> list[list[tuple[str, str, Any]]]:
    """The cartesian product as override lists (the last parameter varies fastest)."""
    return [[(p.prim, p.attribute, v) for p, v in zip(params, combo)]
            for combo in itertools.product(*(p.values for p in params))]


def run_sweep(scene: str, specs: Sequence[str], *, report: Optional[str] = None, mode: Optional[str] = None,
              spp: Optional[int] = None, tol: Optional[float] = None, width: Optional[int] = None,
              height: Optional[int] = None, camera: Optional[str] = None, time: Optional[float] = None,
              variant: str = "auto", workers: Optional[int] = None, scheduler: Optional[str] = None,
              resume: bool = False, retries: Optional[int] = None, progress: Optional[bool] = None,
              job_fn=None) -> SweepResult:
    """Validate ``scene`` at every point of the sweep; write the report into ``report`` when given."""
    if tol is not None and not (tol >= 0):
        raise SceneError(f"--tol must be >= 0, got {tol}")
    if spp is not None and spp < 1:
        raise SceneError(f"--spp must be >= 1, got {spp}")
    params = parse_params(scene, specs)
    opts = ValidateOptions(mode=mode, spp=spp, tol=tol, variant=variant, width=width, height=height,
                           camera=camera, time=time)
    stem = os.path.splitext(os.path.basename(scene))[0]
    pts = sweep_points(params)
    jobs = [batch.make_job(scene, ov, opts, name=f"{stem}-p{i:04d}", report_dir=report, images="quick")
            for i, ov in enumerate(pts)]
    records, res = run_validations(jobs, workers=workers, scheduler=scheduler, results_dir=report, resume=resume,
                                   retries=batch.DEFAULT_RETRIES if retries is None else retries, progress=progress,
                                   job_fn=job_fn)
    by_key = {r.key: r for r in records}
    points = [{"index": i, "overrides": plain([list(x) for x in ov]),
               "values": {p.label: v for p, (_, _, v) in zip(params, ov)}, "key": j["key"],
               "record": by_key[j["key"]]} for i, (ov, j) in enumerate(zip(pts, jobs))]
    out = SweepResult(scene=os.path.abspath(scene), params=params, points=points, ran=res.ran, resumed=res.resumed,
                      seconds=res.seconds, report=report)
    if report:
        write_sweep_report(out, report)
    return out


# ---------------------------------------------------------------------------- report

def _metric_keys(records: Sequence[ValidationRecord]) -> list[str]:
    """Plotted metrics of the primary comparison: max_abs, rmse, psnr, and a CIEDE2000 mean when present."""
    found: list[str] = []
    for r in records:
        flat = dict(flatten(dict(r.primary_metrics)))
        for k, v in flat.items():
            low = k.lower()
            want = k in PLOT_METRICS or (("ciede" in low or "delta_e" in low or "de2000" in low) and "mean" in low)
            if want and k not in found and isinstance(v, (int, float)) and not isinstance(v, bool):
                found.append(k)
    order = {m: i for i, m in enumerate(PLOT_METRICS)}
    return sorted(found, key=lambda k: (order.get(k, len(order)), k))


def _table_keys(points: Sequence[dict]) -> list[str]:
    """The sweep table's metric columns: the plotted metrics plus mean abs error and the fraction over tol."""
    recs = [p["record"] for p in points if p["record"].status != ERROR]
    keys = _metric_keys(recs)
    present = set()
    for r in recs:
        present |= set(r.primary_metrics)
    extra = [k for k in ("mean_abs", "fraction_over_tol", "nan_pixels") if k in present]
    return keys[:1] + [k for k in extra if k == "mean_abs"] + keys[1:] + [k for k in extra if k != "mean_abs"]


def spans_decades(values: Sequence[float], decades: float = 2.0) -> bool:
    """True when every value is positive and finite and max/min exceeds 10**decades (log axis)."""
    vals = [float(v) for v in values if v is not None]
    if len(vals) < 2 or not all(math.isfinite(v) and v > 0 for v in vals):
        return False
    return max(vals) / min(vals) > 10.0 ** decades


def label_value(v: Any) -> str:
    if isinstance(v, list):
        return "(" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def sweep_plots(result: SweepResult) -> list[tuple[str, bytes]]:
    """One PNG per (metric, swept parameter): caption and bytes."""
    done = [p for p in result.points if p["record"].status != ERROR]
    if not done:
        return []
    metrics = _metric_keys([p["record"] for p in done])
    flat = {p["index"]: dict(flatten(dict(p["record"].primary_metrics))) for p in done}
    out = []
    for k, par in enumerate(result.params):
        others = [q for q in result.params if q is not par]
        if par.numeric:
            xs_of = {v: float(v) for v in par.values}
            ticks = None
            logx = spans_decades(par.values)
        else:
            xs_of = {label_value(v): float(i) for i, v in enumerate(par.values)}
            ticks = [label_value(v) for v in par.values]
            logx = False
        for m in metrics:
            series: dict[str, tuple[list[float], list[float]]] = {}
            for p in done:
                v = p["values"][par.label]
                x = xs_of[v] if par.numeric else xs_of[label_value(v)]
                y = flat[p["index"]].get(m)
                if not isinstance(y, (int, float)):
                    continue
                name = ", ".join(f"{q.attribute}={label_value(p['values'][q.label])}" for q in others) or m
                xs, ys = series.setdefault(name, ([], []))
                xs.append(x); ys.append(float(y))
            if not series:
                continue
            for name, (xs, ys) in series.items():
                order = sorted(range(len(xs)), key=lambda i: xs[i])
                series[name] = ([xs[i] for i in order], [ys[i] for i in order])
            logy = spans_decades([y for _, ys in series.values() for y in ys])
            png = plots.param_plot_png(series, par.label, m, title=f"{m} against {par.attribute}", logx=logx,
                                       logy=logy, xticklabels=ticks)
            out.append((f"{m} against {par.label}" + (" (log x)" if logx else "") + (" (log y)" if logy else ""), png))
    return out


def write_sweep_report(result: SweepResult, directory: str) -> tuple[str, str]:
    """``report.html`` and ``report.json`` of a sweep (results.jsonl is written by the batch runner)."""
    os.makedirs(directory, exist_ok=True)
    params = [{"label": p.label, "prim": p.prim, "attribute": p.attribute, "type": p.type_name,
               "values": list(p.values)} for p in result.params]
    done = result.points
    payload = {"passed": result.passed, "scene": result.scene, "params": params,
               "points": [{"index": p["index"], "values": p["values"], "key": p["key"],
                           "status": p["record"].status, "passed": p["record"].passed,
                           "record": p["record"].to_dict()} for p in result.points]}
    json_path = os.path.join(directory, "report.json")
    html_path = os.path.join(directory, "report.html")
    write_text_atomically(json_path, dumps(payload, indent=1))
    write_text_atomically(html_path, render_sweep_html(result.scene, params, done, sweep_plots(result), directory,
                                                       metric_names=_table_keys(done)))
    return html_path, json_path
