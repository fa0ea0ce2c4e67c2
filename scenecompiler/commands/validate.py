"""``scenecompiler validate SCENE... [--report DIR] [--tol X] [--mode M] [--spp N] [--allow-incomplete]``.

One line per scene on stdout (its status: PASS, FAIL, INCOMPLETE with what was left out, or ERROR on
stderr), then the exit status of :func:`scenecompiler.record.exit_status`: 0 every scene PASS (or
INCOMPLETE with ``--allow-incomplete``), 1 a FAIL or INCOMPLETE, 2 bad input, 3 a job that failed.
"""
from __future__ import annotations

import argparse
import sys

from ..record import ERROR, INCOMPLETE, ValidationRecord, exit_status
from .options import check_validate_spp, check_variant


def _num(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def record_line(r: ValidationRecord, label: str) -> str:
    """The one-line summary of a record (what validate and sweep print)."""
    if r.status == ERROR:
        return f"ERROR {label}: {r.error}"
    m = r.primary_metrics
    line = (f"{r.status} {label}: {r.mode}, {r.primary} max abs {_num(m.get('max_abs'), '.3g')} (tol {r.tol:g}), "
            f"RMSE {_num(m.get('rmse'), '.3g')}, PSNR {_num(m.get('psnr'), '.1f')} dB")
    if r.status == INCOMPLETE:
        line += f"; left out of the reference: {'; '.join(r.left_out)}"
    elif not r.passed:
        wp = m.get("worst_pixel")
        line += f"; worst pixel (x, y) = ({wp[0]}, {wp[1]})" if wp else ""
    return line


def run(args: argparse.Namespace) -> int:
    from ..api import validate_paths
    check_validate_spp(args.spp)
    check_variant(args.variant)
    records = validate_paths(args.scenes, report=args.report, mode=args.mode, spp=args.spp, tol=args.tol,
                             width=args.width, height=args.height, camera=args.camera, time=args.time,
                             variant=args.variant or "auto", global_=args.global_, workers=args.workers,
                             scheduler=args.scheduler, resume=args.resume, headlight=args.headlight)
    for r in records:
        if r.status == ERROR:
            print(f"scenecompiler: error: {r.error}", file=sys.stderr)
        else:
            print(record_line(r, r.scene_path))
    if args.report:
        print(f"report: {args.report}/report.html")
    return exit_status(records, allow_incomplete=args.allow_incomplete)
