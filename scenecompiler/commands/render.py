"""``scenecompiler render SCENE -o OUT.exr|OUT.png``.

Options are checked before the scene is read (:mod:`.options`): the output path, an RGB variant, an
integrator Mitsuba has.  ``--integrator NAME`` other than phong_local renders the physical model:
without ``--mode`` the mode becomes physical (said on stderr) with render's physical defaults
(jittered sampler, 64 spp unless ``--spp``); with ``--mode classic`` it is an error.
"""
from __future__ import annotations

import argparse
import sys

from .options import check_integrator, check_output, check_variant, physical_integrator_mode


def run(args: argparse.Namespace) -> int:
    from ..api import render_file
    from ..mitsuba.render import RENDER_DEFAULT_SPP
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
    res = render_file(args.scene, args.output, mode=mode, spp=args.spp, width=args.width, height=args.height,
                      camera=args.camera, time=args.time, variant=variant,
                      integrator=args.integrator, progress=sys.stderr.isatty(),
                      headlight=args.headlight)
    print(f"wrote {args.output} ({res.image.shape[1]}x{res.image.shape[0]}, {res.spp} spp, {res.integrator}, "
          f"{res.variant}; compile {res.compile_seconds:.2f} s, render {res.render_seconds:.2f} s)")
    return 0
