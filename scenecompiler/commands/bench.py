"""``scenecompiler bench --lights N1,N2,... [--physical-max N] [--raycast-width W] [--report DIR]``, or
``scenecompiler bench SCENE... [--report DIR] [--quick] [--variant V[,V...]] [--width W] [--spp LIST]
[--scalar-width W] [--scalar-spp LIST] [--sampler LIST] [--config LIST] [--repeats N] [--no-progress]``.

Prints the table (every render: configuration, variant, sampler, size, spp, compile / first / median
render time, RMSE, max error, efficiency 1/(MSE*time)), the times to RMSE 1e-3 and the ratios against
the built-in baseline; with ``--report DIR`` also writes DIR/report.html (self-contained) and
DIR/bench.json.  Exit 0, or 2 on bad input.  See :mod:`scenecompiler.bench` for the method.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
from typing import Optional

from ..util.errors import EXIT_OK, SceneError
from ..options import check_report, check_variant


def _ints(text: Optional[str], what: str) -> Optional[tuple[int, ...]]:
    if text is None:
        return None
    try:
        vals = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise SceneError(f"{what} must be a comma-separated list of integers, got {text!r}") from None
    if not vals or any(v < 1 for v in vals):
        raise SceneError(f"{what} needs positive integers, got {text!r}")
    return vals


def _names(text: Optional[str]) -> Optional[tuple[str, ...]]:
    if text is None or text in ("", "all", "auto"):
        return None
    return tuple(x.strip() for x in text.split(",") if x.strip())


def _bench_frames(args: argparse.Namespace) -> int:
    """``bench SCENE... --frames SPEC``: frames per second, in place against rebuilt (scenecompiler.bench.frames)."""
    from ..bench.frames import bench_frames, format_frames_table
    from ..util.fsutil import write_text_atomically
    from ..util.jsonio import dumps
    repeats = getattr(args, "repeats", None)
    if repeats is not None and repeats < 1:
        raise SceneError(f"--repeats must be >= 1, got {repeats}")
    spp = _ints(getattr(args, "spp", None), "--spp")
    out = []
    for scene in args.scenes:
        b = bench_frames(scene, args.frames, width=args.width, spp=spp[0] if spp else None,
                         variant=getattr(args, "variant", None) or "auto", repeats=repeats or (1 if args.quick else 3))
        print(format_frames_table(b))
        out.append(dict(dataclasses.asdict(b), ratio=b.ratio))
    if args.report:
        os.makedirs(args.report, exist_ok=True)
        path = os.path.join(args.report, "bench_frames.json")
        write_text_atomically(path, dumps(out, indent=1))
        print(f"report: {path}")


def run_lights(args: argparse.Namespace) -> int:
    """``bench --lights N1,N2,...`` (:mod:`scenecompiler.bench.lights`)."""
    from ..bench.lights import format_lights_table, run_lights_bench, write_lights_report
    if args.scenes:
        raise SceneError("bench --lights generates its own scene: give no SCENE")
    counts = _ints(args.lights, "--lights")
    if args.physical_max < 0:
        raise SceneError(f"--physical-max must be >= 0, got {args.physical_max}")
    width = getattr(args, "width", None) or 256
    if width < 1:
        raise SceneError(f"--width must be >= 1, got {width}")
    repeats = getattr(args, "repeats", None) or 3
    if args.raycast_width < 0:
        raise SceneError(f"--raycast-width must be >= 0, got {args.raycast_width}")
    variants = _names(getattr(args, "variant", None)) or ["auto"]
    if len(variants) != 1:
        raise SceneError(f"bench --lights takes one --variant, got {','.join(variants)}")
    res = run_lights_bench(counts, width=width, height=max(1, round(width * 160 / 256)), repeats=repeats,
                           physical_max=args.physical_max, progress=not getattr(args, "no_progress", False),
                           raycast_width=args.raycast_width, variant=variants[0])
    print(format_lights_table(res))
    if args.report:
        j, p = write_lights_report(res, args.report)
        print(f"report: {j}, {p}")
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    check_report(getattr(args, "report", None))
    if getattr(args, "frames", None) is not None:
        return _bench_frames(args)
    from ..bench import CONFIGS, SAMPLERS, BenchOptions, format_table, run_bench, write_report
    check_variant(getattr(args, "variant", None))
    if getattr(args, "lights", None):
        return run_lights(args)
    if not args.scenes:
        raise SceneError("bench needs at least one SCENE (or --lights N1,N2,...)")
    width = getattr(args, "width", None)
    sw = getattr(args, "scalar_width", None)
    for name, v in (("--width", width), ("--scalar-width", sw)):
        if v is not None and v < 1:
            raise SceneError(f"{name} must be >= 1, got {v}")
    repeats = getattr(args, "repeats", None)
    if repeats is not None and repeats < 1:
        raise SceneError(f"--repeats must be >= 1, got {repeats}")
    opts = BenchOptions(
        quick=bool(args.quick), variants=_names(getattr(args, "variant", None)), width=width,
        spp=_ints(getattr(args, "spp", None), "--spp"), scalar_width=sw,
        scalar_spp=_ints(getattr(args, "scalar_spp", None), "--scalar-spp"),
        samplers=_names(getattr(args, "sampler", None)) or SAMPLERS,
        configs=_names(getattr(args, "config", None)) or CONFIGS,
        repeats=repeats, progress=not getattr(args, "no_progress", False))
    run = run_bench(args.scenes, opts)
    print(format_table(run.data))
    if args.report:
        _, h = write_report(run.data, args.report, run.previews)
        print(f"report: {h}")
    return EXIT_OK
