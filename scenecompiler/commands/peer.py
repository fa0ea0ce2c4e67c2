"""``scenecompiler peer cycles SCENE... | --suite`` and ``scenecompiler validate SCENE --image IMG...`` (docs/peers.md).

``validate --image``: another renderer's images of one scene judged against its float64 reference
(:func:`scenecompiler.peers.judge.judge_images`).  ``peer cycles``: each scene rendered by Blender's USD
importer and Cycles (:mod:`scenecompiler.peers.cycles`) and judged the same way; ``--suite``: the UsdLux
conformance table (:mod:`scenecompiler.peers.table`).  One line per scene; the exit status of
:func:`scenecompiler.validation.record.exit_status` (0 all PASS, 1 a FAIL or INCOMPLETE, or a scene SKIPPED because
Blender's materials cannot express it, 2 bad input).
"""
from __future__ import annotations

import argparse
import os
import sys

from ..util.errors import EXIT_FAIL, EXIT_OK, SceneError
from ..validation.record import exit_status
from ..options import check_report

__all__ = ["run", "run_images"]


def _write(results, report: str) -> None:
    from ..report.html import write_report
    from ..report.images import safe_name, write_images
    records = [r.record.replace(images=write_images(r, report, safe_name(r.record.name))) for r in results]
    write_report(records, report)
    print(f"report: {report}/report.html")


def run_images(args: argparse.Namespace) -> int:
    """``validate SCENE --image ...``."""
    from ..peers.judge import judge_images, summary_line
    check_report(args.report)
    if len(args.scenes) != 1:
        raise SceneError(f"--image judges the images of one scene; {len(args.scenes)} scenes given")
    for opt in ("frames", "spp", "width", "height"):
        if getattr(args, opt, None) is not None:
            raise SceneError(f"--{opt} does not apply with --image: the images are judged at the USD camera and "
                             "resolution as they are")
    res = judge_images(args.scenes[0], args.image, mode=args.mode, camera=args.camera, time_code=args.time,
                       renderer=args.renderer, tol=args.tol if args.tol is not None else 1e-4)
    print(summary_line(res))
    for n in res.record.notes:
        if n.startswith(("statistical rule:", "underpowered")):
            print(f"  {n}")
    if args.report:
        _write([res], args.report)
    return exit_status([res.record], allow_incomplete=args.allow_incomplete)


def run(args: argparse.Namespace) -> int:
    """``peer cycles``."""
    from ..peers.cycles import BPY_ENV, bpy_available, bpy_python, peer_scene
    from ..peers.judge import summary_line
    check_report(args.report)
    if args.seeds < 1 or args.spp < 1:
        raise SceneError("--seeds and --spp must be >= 1")
    if bool(args.scenes) == bool(args.suite):
        raise SceneError("give scenes or --suite (not both)")
    if not bpy_available():
        raise SceneError(f"{bpy_python()} cannot import bpy: pip install '.[peers]' (Blender as a Python module), "
                         f"or name a Python that can in ${BPY_ENV}")
    out = args.out
    os.makedirs(out, exist_ok=True)
    if args.suite:
        from ..peers.table import markdown_table, run_suite
        rows = run_suite(out, seeds=args.seeds, spp=args.spp, report=args.report,
                         progress=lambda r: print(summary_line_row(r), flush=True))
        table = markdown_table(rows)
        with open(os.path.join(out, "table.md"), "w") as f:
            f.write(table + "\n")
        print(table)
        if args.report:
            print(f"report: {args.report}/suite.html")
        return exit_status([r.record for r in rows])
    results, records, skipped = [], [], 0
    for path in args.scenes:
        res, _, disagree = peer_scene(path, out, seeds=args.seeds, spp=args.spp, any_material=args.any_material,
                                      mode=args.mode)
        if res is None:
            print(f"SKIPPED {path}: Blender's materials cannot express this scene's, so it is not compared "
                  f"(only Lambertian UsdPreviewSurface; --any-material compares it anyway): {'; '.join(disagree)}")
            skipped += 1
            continue
        print(summary_line(res), flush=True)
        results.append(res)
        records.append(res.record)
    if args.report and results:
        _write(results, args.report)
    # a scene not compared is not a PASS (as INCOMPLETE: exit 1)
    return max(exit_status(records), EXIT_FAIL if skipped else EXIT_OK)


def summary_line_row(row) -> str:
    ratio = ", ".join(f"{v:.4g}" for v in row.ratio)
    return f"{row.verdict} {row.feature}: Cycles / reference {ratio}; Blender: {row.blender_light}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use: scenecompiler peer ...")
