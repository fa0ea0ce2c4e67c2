"""``scenecompiler render SCENE -o OUT.exr|OUT.png``.

Options are checked before the scene is read (:mod:`.options`): the output path, an RGB variant, an
integrator Mitsuba has.  ``--integrator NAME`` other than phong_local renders the physical model:
without ``--mode`` the mode becomes physical (said on stderr) with render's physical defaults
(independent sampler, 64 spp unless ``--spp``); with ``--mode classic`` it is an error.
"""
from __future__ import annotations

import argparse
import sys

from ..util.errors import EXIT_OK, SceneError
from ..runs.frames import frame_placeholder
from ..options import check_integrator, check_output, check_variant, physical_integrator_mode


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


def _render_frames(args: argparse.Namespace, mode) -> int:
    from ..runs.animation import render_frames
    res = render_frames(args.scene, args.output, args.frames, mode=mode, spp=args.spp, width=args.width,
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
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    from ..api import render_file
    from ..mitsuba.sampling import RENDER_DEFAULT_SPP
    from ..mitsuba.variants import set_variant
    check_output(args.output, (".exr", ".png"))
    variant = args.variant or "auto"
    check_variant(variant)
    mode = physical_integrator_mode(args.mode, args.integrator)
    if args.integrator is not None:
        set_variant(variant)
        check_integrator(args.integrator)
        if mode == "physical" and args.mode is None:
            spp = (f"{args.spp} spp" if args.spp else
                   f"{RENDER_DEFAULT_SPP['physical']} spp (render's physical default; --spp to change)")
            print(f"scenecompiler: note: --integrator {args.integrator} renders the physical model: mode physical, "
                  f"{spp}", file=sys.stderr)
    if frames_given(args):
        return _render_frames(args, mode)
    res = render_file(args.scene, args.output, mode=mode, spp=args.spp, width=args.width, height=args.height,
                      camera=args.camera, time=args.time, variant=variant,
                      integrator=args.integrator, progress=sys.stderr.isatty(),
                      headlight=args.headlight)
    print(f"wrote {args.output} ({res.image.shape[1]}x{res.image.shape[0]}, {res.spp} spp, {res.integrator}, "
          f"{res.variant}; compile {res.compile_seconds:.2f} s, render {res.render_seconds:.2f} s)")
    return EXIT_OK
