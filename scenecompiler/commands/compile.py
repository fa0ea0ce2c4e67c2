"""``scenecompiler compile SCENE -o scene.xml [--explain]``."""
from __future__ import annotations

import argparse

from .render import frames_given
from ..options import check_output, check_variant
from ..util.errors import EXIT_OK


def run(args: argparse.Namespace) -> int:
    from ..api import compile_file
    check_output(args.output, (".xml",))
    check_variant(args.variant)
    if frames_given(args):
        from ..runs.animation import compile_frames
        res = compile_frames(args.scene, args.output, args.frames, mode=args.mode, spp=args.spp, width=args.width,
                             height=args.height, camera=args.camera, variant=args.variant or "auto")
        for f, _, _, lines in res:
            if args.explain and lines:  # the first frame's summary, then each frame's where it changes
                print(f"-- frame {f:g}\n" + "\n".join(lines))
        print(f"wrote {len(res)} frame(s) {res[0][1]} .. {res[-1][1]} (meshes as PLY beside each)")
        return EXIT_OK
    written, summary = compile_file(args.scene, args.output, mode=args.mode, spp=args.spp, width=args.width,
                                    height=args.height, camera=args.camera, time=args.time,
                                    variant=args.variant or "auto")
    if args.explain:
        print("\n".join(summary))
    meshes = sum(1 for w in written[1:] if str(w).lower().endswith(".ply"))
    others = len(written) - 1 - meshes
    print(f"wrote {args.output}" + (f" and {meshes} mesh file(s)" if meshes else "")
          + (f" and {others} texture file(s)" if others else ""))
    return EXIT_OK
