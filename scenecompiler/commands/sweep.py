"""``scenecompiler sweep SCENE --param PRIM.ATTR=V1,V2,... [--param ...] [--mode M] [--report DIR]
[--workers N] [--scheduler ADDRESS] [--resume]``.

Exit 0 when every point is within tolerance, 1 otherwise, 2 on bad input
(unknown prim or attribute, a value that does not fit its USD type).
"""
from __future__ import annotations

import argparse


def _fmt(v) -> str:
    from ..sweep import _label_value
    return _label_value(v)


def run(args: argparse.Namespace) -> int:
    from ..sweep import run_sweep
    res = run_sweep(args.scene, args.param, report=args.report, mode=args.mode,
                    spp=getattr(args, "spp", None), tol=getattr(args, "tol", None),
                    width=getattr(args, "width", None), height=getattr(args, "height", None),
                    variant=getattr(args, "variant", None) or "auto", workers=args.workers,
                    scheduler=args.scheduler, resume=args.resume)
    for p in res.points:
        r = p["record"]
        where = ", ".join(f"{k}={_fmt(v)}" for k, v in p["values"].items())
        if r is None:
            print(f"MISSING #{p['index']} {where}")
            continue
        m = (r.get("metrics") or {}).get(r.get("primary"), {})
        print(f"{'PASS' if r.get('passed') else 'FAIL'} #{p['index']} {where}: {r.get('primary')} max abs "
              f"{m.get('max_abs', float('nan')):.3g} (tol {r.get('tol', float('nan')):g}), RMSE "
              f"{m.get('rmse', float('nan')):.3g}, PSNR {m.get('psnr', float('nan')):.1f} dB")
    n_pass = sum(bool(p["record"] and p["record"].get("passed")) for p in res.points)
    extra = f", {res.resumed} taken from the previous run" if res.resumed else ""
    print(f"{n_pass} of {len(res.points)} points within tolerance ({res.ran} run{extra}, {res.seconds:.1f} s)")
    if args.report:
        print(f"report: {args.report}/report.html")
    return 0 if res.passed else 1
