"""Command-line interface: argument parsing and exit codes only.

Each subcommand calls one library function; exit codes: 0 success, 1 a
validation outside tolerance, 2 bad input or an unusable option (one line on
stderr, never a traceback).
"""
from __future__ import annotations

import argparse
import sys
import warnings
from typing import Callable, Optional, Sequence

from .batch import Interrupted
from .errors import SceneError

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: exit 2, one line
        self.print_usage(sys.stderr)
        print(f"scenecompiler: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _cmd_doctor(args: argparse.Namespace) -> int:
    from .doctor import doctor
    return doctor(args.variant, sys.stdout)


def _command(name: str) -> Callable[[argparse.Namespace], int]:
    """The ``run`` function of ``scenecompiler.commands.<name>``; imported on demand, so that
    ``--help`` and argument errors do not pay for importing Mitsuba, USD and Dask."""
    import importlib
    return importlib.import_module(f".commands.{name}", __package__).run


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="scenecompiler",
                description="Compile USD scenes with lights and Phong materials into Mitsuba 3 scenes, render "
                            "them, and validate them against the analytic local-illumination model.")
    p.add_argument("--variant", default=None,
                   help="Mitsuba variant: auto (default: cuda_ad_rgb, else llvm_ad_rgb, else scalar_rgb) or a name")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--variant", default=argparse.SUPPRESS, help="Mitsuba variant (overrides the global option)")

    def scene_opts(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--mode", choices=("classic", "physical"), default=None,
                        help="lighting model (default: the scene's phong:mode, else classic)")
        sp.add_argument("--spp", type=int, default=None, help="samples per pixel")
        sp.add_argument("--width", type=int, default=None)
        sp.add_argument("--height", type=int, default=None)
        sp.add_argument("--camera", default=None, help="USD camera prim path")
        sp.add_argument("--time", type=float, default=None, help="USD time code (default: the stage's default)")
        frames_opt(sp)

    def frames_opt(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--frames", default=None, metavar="FRAMESPEC",
                        help="frames as usdrecord takes them: 1:35, 1:35x2, 1,5,9, or all (the stage's range); "
                             "output paths with a #### placeholder (out.####.exr)")

    sp = sub.add_parser("render", help="render a USD scene to EXR (linear) or PNG (sRGB)")
    sp.add_argument("scene")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--integrator", default=None, help="phong_local (classic default), direct, path, prb, ...")
    sp.add_argument("--headlight", action="store_true",
                    help="a stage without lights gets a directional light along the view (as USD viewers do)")
    sp.add_argument("--workers", type=int, default=None, help="with --frames: Dask workers, a job per frame")
    sp.add_argument("--scheduler", default=None, help="with --frames: address of an existing Dask scheduler")
    scene_opts(sp); common(sp)

    sp = sub.add_parser("validate", help="render and compare with the float64 reference; write a report")
    sp.add_argument("scenes", nargs="+")
    sp.add_argument("--report", default=None, help="report directory (report.html, report.json)")
    sp.add_argument("--tol", type=float, default=None, help="per-channel absolute tolerance")
    sp.add_argument("--global", dest="global_", action="store_true",
                    help="add a path-traced physical render: what global illumination adds")
    sp.add_argument("--terms", action="store_true", help="per-term images and metrics: emission, ambient, "
                    "diffuse, specular (1 spp; docs/model.md §9)")
    sp.add_argument("--per-light", action="store_true", help="one image per light (the first 16), render and "
                    "reference (1 spp)")
    sp.add_argument("--workers", type=int, default=None, help="Dask workers (default: the machine's cores)")
    sp.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    sp.add_argument("--resume", action="store_true", help="skip scenes whose result is already in the report")
    sp.add_argument("--allow-incomplete", action="store_true",
                    help="exit 0 when the only shortfall is INCOMPLETE (something lights the image that the "
                         "reference does not model; still reported)")
    sp.add_argument("--headlight", action="store_true",
                    help="a stage without lights gets a directional light along the view (as USD viewers do)")
    scene_opts(sp); common(sp)

    sp = sub.add_parser("compile", help="write a Mitsuba XML scene (meshes as PLY beside it)")
    sp.add_argument("scene")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--explain", action="store_true", help="list features used and USD features ignored")
    scene_opts(sp); common(sp)

    sp = sub.add_parser("bench", help="speed against error: spp sweeps, integrators and variants")
    sp.add_argument("scenes", nargs="*")
    sp.add_argument("--report", default=None)
    sp.add_argument("--lights", default=None, metavar="N1,N2,...",
                    help="instead of SCENEs: cost against the number of lights on a generated scene")
    sp.add_argument("--physical-max", type=int, default=512,
                    help="--lights: validate in physical mode up to this many lights (default 512)")
    sp.add_argument("--raycast-width", type=int, default=1024,
                    help="--lights: phong_local (8 lights) against a bare ray cast at this width squared (0: skip)")
    sp.add_argument("--quick", action="store_true", help="a small sweep for tests (well under a minute)")
    sp.add_argument("--width", type=int, default=None, help="image width of the JIT variants (default 64; quick 32)")
    sp.add_argument("--spp", default=None, help="spp sweep, comma-separated squares (default 1,4,16,64,256,1024)")
    sp.add_argument("--scalar-width", type=int, default=None, help="scalar_rgb image width (default 32; quick 8)")
    sp.add_argument("--scalar-spp", default=None, help="scalar_rgb spp sweep (default 1,4,16; quick 1,4)")
    sp.add_argument("--sampler", default=None, help="stratified,independent (default both)")
    sp.add_argument("--config", default=None,
                    help="phong_local,direct,path,direct_builtin,path_builtin (default all)")
    sp.add_argument("--repeats", type=int, default=None, help="timed renders per point, median (default 3; quick 1)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    frames_opt(sp)
    common(sp)

    sp = sub.add_parser("sweep", help="validate over the cartesian product of parameter values")
    sp.add_argument("scene")
    sp.add_argument("--param", action="append", default=[], metavar="PRIM.ATTR=V1,V2,...")
    sp.add_argument("--report", default=None)
    sp.add_argument("--mode", choices=("classic", "physical"), default=None)
    sp.add_argument("--spp", type=int, default=None, help="samples per pixel")
    sp.add_argument("--tol", type=float, default=None, help="per-channel tolerance")
    sp.add_argument("--width", type=int, default=None)
    sp.add_argument("--height", type=int, default=None)
    sp.add_argument("--workers", type=int, default=None)
    sp.add_argument("--scheduler", default=None)
    sp.add_argument("--resume", action="store_true")
    sp.add_argument("--allow-incomplete", action="store_true", help="exit 0 when points are only INCOMPLETE")
    common(sp)

    sp = sub.add_parser("doctor", help="versions, libLLVM found, and which variants work here")
    common(sp)
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_BAD_INPUT
    warnings.simplefilter("default")
    # colour-science announces optional SciPy features at import; nothing we use needs them.
    warnings.filterwarnings("ignore", message=r'.*"SciPy" related API features')
    warnings.formatwarning = lambda msg, cat, *a, **k: f"scenecompiler: warning: {msg}\n"
    run = _cmd_doctor if args.command == "doctor" else _command(args.command)
    try:
        return int(run(args) or 0)
    except Interrupted as e:  # Ctrl-C during a batch: one line, what finished is kept
        print(f"scenecompiler: {e}", file=sys.stderr)
        return 130
    except SceneError as e:
        print(f"scenecompiler: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("scenecompiler: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug, not bad input: still one line unless asked for the traceback
        import os
        if os.environ.get("SCENECOMPILER_DEBUG"):
            raise
        msg = " ".join(str(e).split())
        print(f"scenecompiler: internal error: {type(e).__name__}: {msg} (SCENECOMPILER_DEBUG=1 shows the traceback)",
              file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
