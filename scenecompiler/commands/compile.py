"""``scenecompiler compile SCENE -o scene.xml [--explain]``."""
from __future__ import annotations

import argparse

from .options import check_output, check_variant


def run(args: argparse.Namespace) -> int:
    from ..api import compile_file
    check_output(args.output, (".xml",))
    check_variant(args.variant)
    written, summary = compile_file(args.scene, args.output, mode=args.mode, spp=args.spp, width=args.width,
                                    height=args.height, camera=args.camera, time=args.time,
                                    variant=args.variant or "auto")
    if args.explain:
        print("\n".join(summary))
    print(f"wrote {args.output}" + (f" and {len(written) - 1} mesh file(s)" if len(written) > 1 else ""))
    return 0
