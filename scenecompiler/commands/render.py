"""``scenecompiler render SCENE -o OUT.exr|OUT.png``."""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import SceneError
from ..frames import frame_placeholder


def frames_given(args: argparse.Namespace) -> bool:
    """``--frames`` given (not with ``--time``); without it an output path may not hold a ``#`` placeholder
    (usdrecord's rule)."""
    if getattr(args, "frames", None) is None:
        if getattr(args, "output", None) and frame_placeholder(args.output):
            raise SceneError("the output path has a frame placeholder (#) but no --frames was given", file=args.output)
        return False
    if getattr(args, "time", None) is not None:
        raise SceneError("--time and --frames cannot be used together")
    return True


def _render_frames(args: argparse.Namespace) -> int:
    from ..animation import render_frames
    res = render_frames(args.scene, args.output, args.frames, mode=args.mode, spp=args.spp, width=args.width,
                        height=args.height, camera=args.camera, variant=args.variant or "auto",
                        integrator=args.integrator, headlight=args.headlight, workers=args.workers,
                        scheduler=args.scheduler, progress=None)
    last = None
    for r in res:
        if r.features != last:  # the features of the first frame, then wherever they change
            print(f"frame {r.frame:g}: features {', '.join(r.features) or '(none)'}")
            last = r.features
    counts = {a: sum(r.action == a for r in res) for a in ("built", "updated", "unchanged", "job")}
    how = ", ".join(f"{n} {a}" for a, n in counts.items() if n)
    total = sum(r.seconds for r in res)
    print(f"wrote {len(res)} frame(s) {res[0].path} .. {res[-1].path} ({how}; {total:.2f} s, "
          f"{len(res) / total if total > 0 else float('inf'):.2f} frames/s)")
    return 0


def run(args: argparse.Namespace) -> int:
    from ..api import render_file
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in (".exr", ".png"):
        raise SceneError("output must end in .exr (linear) or .png (sRGB)", file=args.output)
    if frames_given(args):
        return _render_frames(args)
    res = render_file(args.scene, args.output, mode=args.mode, spp=args.spp, width=args.width, height=args.height,
                      camera=args.camera, time=args.time, variant=args.variant or "auto",
                      integrator=args.integrator, progress=sys.stderr.isatty(),
                      headlight=args.headlight)
    print(f"wrote {args.output} ({res.image.shape[1]}x{res.image.shape[0]}, {res.spp} spp, {res.integrator}, "
          f"{res.variant}; compile {res.compile_seconds:.2f} s, render {res.render_seconds:.2f} s)")
    return 0
