"""``scenecompiler sweep SCENE --param PRIM.ATTR=V1,V2,... [--param ...] [--mode M] [--report DIR]
[--workers N] [--scheduler ADDRESS] [--resume]``.

One line per point (as ``validate`` prints a scene), then the summary. Exit 0 when every point
PASSes (or is INCOMPLETE with ``--allow-incomplete``), 1 otherwise, 2 on bad input (unknown prim or
attribute, a value that does not fit its USD type, a point whose scene is bad).
"""
from __future__ import annotations

import argparse
import sys

from ..validation.record import ERROR
from ..report.html import summary_line
from ..options import check_report, check_validate_spp, check_variant
from .validate import record_line


def run(args: argparse.Namespace) -> int:
    from ..runs.sweep import label_value, run_sweep
    check_validate_spp(getattr(args, "spp", None))
    check_variant(getattr(args, "variant", None))
    check_report(args.report)
    res = run_sweep(args.scene, args.param, report=args.report, mode=args.mode,
                    spp=getattr(args, "spp", None), tol=getattr(args, "tol", None),
                    width=getattr(args, "width", None), height=getattr(args, "height", None),
                    variant=getattr(args, "variant", None) or "auto", workers=args.workers,
                    scheduler=args.scheduler, resume=args.resume)
    for p in res.points:
        r = p["record"]
        where = ", ".join(f"{k}={label_value(v)}" for k, v in p["values"].items())
        line = record_line(r, f"#{p['index']} {where}")
        print(line, file=sys.stderr if r.status == ERROR else sys.stdout)
    extra = f", {res.resumed} taken from the previous run" if res.resumed else ""
    print(f"{summary_line(res.records)} ({res.ran} run{extra}, {res.seconds:.1f} s)")
    if args.report:
        print(f"report: {args.report}/report.html")
    return res.exit_status(allow_incomplete=args.allow_incomplete)
