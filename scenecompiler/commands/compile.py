"""``scenecompiler compile SCENE -o scene.xml [--explain]``."""
from __future__ import annotations

import argparse
import os

from ..errors import SceneError


def run(args: argparse.Namespace) -> int:
    from ..api import compile_file
    if os.path.splitext(args.output)[1].lower() != ".xml":
        raise SceneError("output must end in .xml", file=args.output)
    written, summary = compile_file(args.scene, args.output, mode=args.mode, spp=args.spp, width=args.width,
                                    height=args.height, camera=args.camera, time=args.time,
                                    variant=args.variant or "auto")
    if args.explain:
        print("\n".join(summary))
    print(f"wrote {args.output}" + (f" and {len(written) - 1} mesh file(s)" if len(written) > 1 else ""))
    return 0
