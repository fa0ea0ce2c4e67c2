"""``scenecompiler validate SCENE... [--report DIR] [--tol X] [--mode M] [--spp N] [--allow-incomplete]``.

One line per scene on stdout (its status: PASS, FAIL, INCOMPLETE with what was left out, or ERROR on
stderr), then the exit status of :func:`scenecompiler.validation.record.exit_status`: 0 every scene PASS (or
INCOMPLETE with ``--allow-incomplete``), 1 a FAIL or INCOMPLETE, 2 bad input, 3 a job that failed.
"""
from __future__ import annotations

import argparse
import sys

from ..validation.record import ERROR, INCOMPLETE, ValidationRecord, exit_status
from .render import frames_given
from ..options import check_report, check_validate_spp, check_variant


def _num(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def record_line(r: ValidationRecord, label: str) -> str:
    """The one-line summary of a record (what validate and sweep print)."""
    if r.status == ERROR:
        return f"ERROR {label}: {r.error}"
    m = r.primary_metrics
    line = (f"{r.status} {label}: {r.mode}, {r.primary} max abs {_num(m.get('max_abs'), '.3g')} (tol {r.tol:g}), "
            f"RMSE {_num(m.get('rmse'), '.3g')}, PSNR {_num(m.get('psnr'), '.1f')} dB")
    st = r.metrics.get("statistical")
    if st:
        finite = lambda key: [v for v in st.get(key) or [] if v is not None] or [float("nan")]  # noqa: E731
        bias = max(finite("bias_rel"), key=abs)
        # relative to the reference's image mean; where that is 0 (no finite ratio), the absolute bias
        said = f"{bias:+.3%}" if bias == bias else f"{max(finite('bias'), key=abs):+.3g} (the reference's mean is 0)"
        line += (f"; extended sources ({st['spp']} spp Monte Carlo): image-mean bias {said}, "
                 f"{max(finite('exceed_share')):.2%} of pixels beyond noise "
                 f"(allowed {max(finite('allowed_share')):.2%})")
    if "analytic" not in r.metrics and any(n.startswith("analytic reference skipped") for n in r.notes):
        # a scene too large for the float64 caster is compared at the aov hit points only: say so here too
        line += "; analytic reference skipped (see the notes)"
    if r.arbiter:
        line += f"; arbiter: {r.arbiter.get('words', r.arbiter.get('verdict'))}"
    if r.status == INCOMPLETE:
        line += f"; left out of the reference: {'; '.join(r.left_out)}"
    elif not r.passed:
        wp = m.get("worst_scaled_pixel") or m.get("worst_pixel")   # on the tolerance's scale
        stat_failed = bool(st) and st.get("status") == "fail"
        # the deterministic part's worst pixel where it has something over tol (else the failure is the
        # statistical part's, and its own worst pixel is the one to look at)
        if wp and (not stat_failed or (m.get("max_scaled_error", m.get("max_abs")) or 0.0) > r.tol):
            line += f"; worst pixel (x, y) = ({wp[0]}, {wp[1]})"
        sw = st.get("worst") if stat_failed else None
        if sw and sw.get("x") is not None:
            line += f"; worst pixel beyond noise (x, y) = ({sw['x']}, {sw['y']}), z = {_num(sw.get('z'), '.3g')}"
        if stat_failed and st.get("float32_origins_pass"):
            line += ("; with shadow rays started where a float32 renderer starts them it passes: the renderer's "
                     "ray offset (docs/model.md §7)")
    return line


def run(args: argparse.Namespace) -> int:
    from ..api import validate_paths
    if getattr(args, "image", None):
        from .peer import run_images
        return run_images(args)
    check_validate_spp(args.spp)
    check_variant(args.variant)
    check_report(args.report)
    if frames_given(args):
        return _validate_frames(args)
    records = validate_paths(args.scenes, report=args.report, mode=args.mode, spp=args.spp, tol=args.tol,
                             width=args.width, height=args.height, camera=args.camera, time=args.time,
                             variant=args.variant or "auto", global_=args.global_, workers=args.workers,
                             scheduler=args.scheduler, resume=args.resume, headlight=args.headlight,
                             terms=args.terms, per_light=args.per_light, arbiter=args.arbiter)
    _print_records(records, lambda r: r.scene_path)
    return _finish(args, records)


def _validate_frames(args: argparse.Namespace) -> int:
    """One line per frame, then the status over all frames (the worst frame's, as exit_status)."""
    from ..runs.animation import validate_frames
    from ..report.html import report_status, summary_line
    from ..validation.scene import ValidateOptions
    opts = ValidateOptions(mode=args.mode, spp=args.spp, tol=args.tol, variant=args.variant or "auto",
                           width=args.width, height=args.height, camera=args.camera, global_=args.global_,
                           headlight=args.headlight, terms=args.terms, per_light=args.per_light,
                           arbiter=args.arbiter)
    records = validate_frames(args.scenes, args.frames, opts, report=args.report, workers=args.workers,
                              scheduler=args.scheduler, resume=args.resume)
    _print_records(records, lambda r: r.name, errors_named=True)
    print(f"over {len(records)} frames: {report_status(records)} ({summary_line(records)})")
    return _finish(args, records)


def _print_records(records, label, errors_named: bool = False) -> None:
    """One line per record: its status line on stdout, or its error on stderr."""
    for r in records:
        if r.status == ERROR:
            print(f"scenecompiler: error: {r.name + ': ' if errors_named else ''}{r.error}", file=sys.stderr)
        else:
            print(record_line(r, label(r)))


def _finish(args: argparse.Namespace, records) -> int:
    if args.report:
        print(f"report: {args.report}/report.html")
    return exit_status(records, allow_incomplete=args.allow_incomplete)
