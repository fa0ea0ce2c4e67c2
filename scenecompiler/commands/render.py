"""``scenecompiler render SCENE -o OUT.exr|OUT.png``."""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import SceneError


def run(args: argparse.Namespace) -> int:
    from ..api import render_file
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in (".exr", ".png"):
        raise SceneError("output must end in .exr (linear) or .png (sRGB)", file=args.output)
    res = render_file(args.scene, args.output, mode=args.mode, spp=args.spp, width=args.width, height=args.height,
                      camera=args.camera, time=args.time, variant=args.variant or "auto",
                      integrator=args.integrator, progress=sys.stderr.isatty(),
                      headlight=args.headlight)
    print(f"wrote {args.output} ({res.image.shape[1]}x{res.image.shape[0]}, {res.spp} spp, {res.integrator}, "
          f"{res.variant}; compile {res.compile_seconds:.2f} s, render {res.render_seconds:.2f} s)")
    return 0
