"""``scenecompiler validate SCENE... [--report DIR] [--tol X] [--mode M] [--spp N]``: exit 0 / 1 / 2."""
from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    from ..api import validate_paths
    results = validate_paths(args.scenes, report=args.report, mode=args.mode, spp=args.spp, tol=args.tol,
                             width=args.width, height=args.height, camera=args.camera, time=args.time,
                             variant=args.variant or "auto", global_=args.global_, workers=args.workers,
                             scheduler=args.scheduler, resume=args.resume, headlight=args.headlight)
    def num(v, spec: str) -> str:
        return "n/a" if v is None else format(v, spec)

    for r in results:
        m = r.metrics[r.primary]
        line = (f"{'PASS' if r.passed else 'FAIL'} {r.scene_path}: {r.mode}, {r.primary} max abs "
                f"{num(m.get('max_abs'), '.3g')} (tol {r.tol:g}), RMSE {num(m.get('rmse'), '.3g')}, "
                f"PSNR {num(m.get('psnr'), '.1f')} dB")
        if not r.passed:
            line += f"; worst pixel {m.get('worst_pixel')}"
        print(line)
    if args.report:
        print(f"report: {args.report}/report.html")
    return 0 if all(r.passed for r in results) else 1
