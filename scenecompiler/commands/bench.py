"""``scenecompiler bench SCENE... [--report DIR] [--quick] [--variant V[,V...]] [--width W] [--spp LIST]
[--scalar-width W] [--scalar-spp LIST] [--sampler LIST] [--config LIST] [--repeats N] [--no-progress]``.

Prints the table (every render: configuration, variant, sampler, size, spp, compile / first / median
render time, RMSE, max error, efficiency 1/(MSE*time)), the times to RMSE 1e-3 and the ratios against
the built-in baseline; with ``--report DIR`` also writes DIR/report.html (self-contained) and
DIR/bench.json.  Exit 0, or 2 on bad input.  See :mod:`scenecompiler.bench` for the method.
"""
from __future__ import annotations

import argparse
from typing import Optional

from ..errors import SceneError
from .options import check_variant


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


def run(args: argparse.Namespace) -> int:
    from ..bench import CONFIGS, SAMPLERS, BenchOptions, format_table, run_bench, write_report
    check_variant(getattr(args, "variant", None))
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
    res = run_bench(args.scenes, opts)
    print(format_table(res))
    if args.report:
        _, h = write_report(res, args.report)
        print(f"report: {h}")
    return 0
