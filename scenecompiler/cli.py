"""Command-line interface: argument parsing and exit codes only.

Each subcommand calls one library function; exit codes (the ``EXIT_*`` of
:mod:`scenecompiler.util.errors`): 0 success, 1 a validation outside tolerance,
2 bad input or an unusable option (one line on stderr, never a traceback),
3 an internal error, 130 interrupted.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from importlib.metadata import PackageNotFoundError, version
from typing import Callable, Optional, Sequence

from . import __version__
from .util.allocator import keep_freed_memory
from .runs.batch import Interrupted
from .util.errors import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, STRICT_ENV, SceneError
from .usd.notices import VERBOSE_ENV



class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: exit 2, one line (no usage block)
        print(f"scenecompiler: error: {message} ({self.prog} --help lists the options)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _cmd_doctor(args: argparse.Namespace) -> int:
    from .commands.doctor import doctor
    return doctor(args.variant, sys.stdout)


def _command(name: str) -> Callable[[argparse.Namespace], int]:
    """The ``run`` function of ``scenecompiler.commands.<name>``; imported on demand, so that
    ``--help`` and argument errors do not pay for importing Mitsuba, USD and Dask."""
    return importlib.import_module(f".commands.{name}", __package__).run


def package_version() -> str:
    """The installed distribution's version (package metadata), else ``scenecompiler.__version__``."""
    try:
        return version("scenecompiler")
    except PackageNotFoundError:  # pragma: no cover - running from a plain checkout
        return __version__


# Defaults quoted in the help text, kept here so --help imports neither USD nor Mitsuba; tests check them
# against mitsuba.sampling.RENDER_DEFAULT_SPP and usd.camera.DEFAULT_WIDTH.
RENDER_PHYSICAL_SPP = 64
DEFAULT_WIDTH = 256


def build_parser() -> argparse.ArgumentParser:
    """Every option states its default in its help text (tests/cli/test_cli_misuse.py checks it)."""
    p = _Parser(prog="scenecompiler",
                description="Compile USD scenes with lights and Phong materials into Mitsuba 3 scenes, render "
                            "them, and validate them against the analytic local-illumination model.")
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    p.add_argument("--variant", default=None,
                   help="Mitsuba variant: auto or an RGB variant name (default: auto = cuda_ad_rgb, else "
                        "llvm_ad_rgb, else scalar_rgb)")
    loud = p.add_mutually_exclusive_group()
    loud.add_argument("-q", "--quiet", action="store_true",
                      help="no warnings: errors and results only (default: one warning line per cause)")
    loud.add_argument("-v", "--verbose", action="store_true",
                      help="one warning line per prim and feature (default: one line per cause, with a count "
                           "and an example prim; --explain and the report list every prim)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--variant", default=argparse.SUPPRESS,
                        help="Mitsuba variant, overrides the global option (default: the global --variant, auto)")
        g = sp.add_mutually_exclusive_group()
        g.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                       help="no warnings (default: the global -q, off)")
        g.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                       help="one warning line per prim and feature (default: the global -v, off)")

    def strict(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--strict", action="store_true",
                        help="unknown, mistyped or out-of-range attributes and composition errors are errors "
                             "(exit 2), not warnings (default: off)")

    def size_opts(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--width", type=int, default=None,
                        help=f"image width in pixels (default: the render settings', else {DEFAULT_WIDTH}; "
                             "the height alone keeps the aspect)")
        sp.add_argument("--height", type=int, default=None,
                        help="image height in pixels (default: the render settings', else from the width "
                             "and the camera's aspect)")

    def scene_opts(sp: argparse.ArgumentParser, spp_default: str) -> None:
        sp.add_argument("--mode", choices=("classic", "physical"), default=None,
                        help="lighting model (default: the scene's phong:mode, else classic)")
        sp.add_argument("--spp", type=int, default=None, help=f"samples per pixel (default: {spp_default})")
        size_opts(sp)
        sp.add_argument("--camera", default=None,
                        help="USD camera prim path (default: the render settings' camera, else the first "
                             "camera, else an automatic camera)")
        sp.add_argument("--time", type=float, default=None,
                        help="USD time code (default: the stage's start time code when it authors a range, "
                             "else default values)")
        frames_opt(sp)

    def frames_opt(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--frames", default=None, metavar="FRAMESPEC",
                        help="frames as usdrecord takes them: 1:35, 1:35x2, 1,5,9, or all (the stage's range); "
                             "output paths with a #### placeholder, out.####.exr (default: one frame, --time)")

    sp = sub.add_parser("render", help="render a USD scene to EXR (linear) or PNG (sRGB)")
    sp.add_argument("scene", help="USD file (.usd, .usda, .usdc, .usdz)")
    sp.add_argument("-o", "--output", required=True, help="image file, .exr or .png (required: no default)")
    sp.add_argument("--integrator", default=None,
                    help="a Mitsuba integrator: phong_local, direct, path, prb, ...; any but phong_local renders "
                         f"the physical model at {RENDER_PHYSICAL_SPP} spp unless --mode/--spp say otherwise "
                         "(default: phong_local in classic mode, path in physical mode)")
    sp.add_argument("--headlight", action="store_true",
                    help="a stage without lights gets a directional light along the view, as USD viewers do "
                         "(default: off)")
    sp.add_argument("--workers", type=int, default=None,
                    help="with --frames: Dask workers, a job per frame (default: all frames in this process)")
    sp.add_argument("--scheduler", default=None,
                    help="with --frames: address of an existing Dask scheduler (default: none)")
    scene_opts(sp, f"1 in classic mode, {RENDER_PHYSICAL_SPP} in physical mode"); strict(sp); common(sp)

    sp = sub.add_parser("validate", help="render and compare with the float64 reference; write a report")
    sp.add_argument("scenes", nargs="+", help="USD files (several run as Dask jobs)")
    sp.add_argument("--report", default=None,
                    help="report directory for report.html and report.json (default: none written)")
    sp.add_argument("--tol", type=float, default=None,
                    help="per-channel tolerance of the deterministic comparisons (default: 1e-4; Monte Carlo "
                         "parts are judged statistically, docs/model.md §5)")
    sp.add_argument("--global", dest="global_", action="store_true",
                    help="add a path-traced physical render: what global illumination adds (default: off)")
    sp.add_argument("--terms", action="store_true", help="per-term images and metrics: emission, ambient, "
                    "diffuse, specular (1 spp; docs/model.md §9) (default: off)")
    sp.add_argument("--per-light", action="store_true", help="one image per light (the first 16), render and "
                    "reference (1 spp) (default: off)")
    sp.add_argument("--arbiter", action="store_true", help="physical scenes: an independent float64 Monte Carlo "
                    "estimate of the most disputed pixels names the side that is wrong (docs/arbiter.md; always "
                    "run on a physical FAIL) (default: off)")
    sp.add_argument("--workers", type=int, default=None, help="Dask workers (default: the machine's cores)")
    sp.add_argument("--scheduler", default=None,
                    help="address of an existing Dask scheduler (default: an embedded LocalCluster)")
    sp.add_argument("--resume", action="store_true",
                    help="skip scenes whose result is already in the report (default: off)")
    sp.add_argument("--allow-incomplete", action="store_true",
                    help="exit 0 when the only shortfall is INCOMPLETE (something lights the image that the "
                         "reference does not model; still reported; default: off)")
    sp.add_argument("--headlight", action="store_true",
                    help="a stage without lights gets a directional light along the view, as USD viewers do "
                         "(default: off)")
    sp.add_argument("--image", action="append", default=None, metavar="RENDER.exr",
                    help="judge this image of another renderer instead of rendering (repeat for independent "
                         "renders: two or more get the statistical rule; docs/peers.md) (default: none)")
    sp.add_argument("--renderer", default="external",
                    help="with --image: who made the images, for the report (default: external)")
    scene_opts(sp, "1: pixel centres; a perfect square N samples the N stratum centres"); strict(sp); common(sp)

    sp = sub.add_parser("peer", help="render scenes with another renderer (Blender's Cycles) and judge its images")
    sp.add_argument("renderer", choices=("cycles",), help="the peer renderer (Blender's USD importer + Cycles)")
    sp.add_argument("scenes", nargs="*", help="USD files (default: none; or --suite)")
    sp.add_argument("--suite", action="store_true",
                    help="the UsdLux conformance table: one generated scene per light feature (default: off)")
    sp.add_argument("--seeds", type=int, default=16, help="independent renders per scene (default: 16)")
    sp.add_argument("--spp", type=int, default=16, help="Cycles samples per pixel in each (default: 16)")
    sp.add_argument("--out", default="out/peer", help="directory for the scenes and images (default: out/peer)")
    sp.add_argument("--report", default=None, help="report directory (default: none written)")
    sp.add_argument("--mode", choices=("classic", "physical"), default=None,
                    help="the model the images are judged by (default: the scene's phong:mode, else classic; "
                         "physical: Cycles renders direct light only)")
    sp.add_argument("--any-material", action="store_true",
                    help="compare scenes whose surfaces Blender renders differently too (default: only "
                         "Lambertian UsdPreviewSurface scenes are compared)")

    sp = sub.add_parser("compile", help="write a Mitsuba XML scene (meshes as PLY beside it)")
    sp.add_argument("scene", help="USD file (.usd, .usda, .usdc, .usdz)")
    sp.add_argument("-o", "--output", required=True, help="Mitsuba scene file, .xml (required: no default)")
    sp.add_argument("--explain", action="store_true",
                    help="list features used and USD features ignored (default: off)")
    scene_opts(sp, f"as render: 1 in classic mode, {RENDER_PHYSICAL_SPP} in physical mode"); strict(sp); common(sp)

    sp = sub.add_parser("bench", help="speed against error: spp sweeps, integrators and variants")
    sp.add_argument("scenes", nargs="*", help="USD files (none with --lights)")
    sp.add_argument("--report", default=None,
                    help="report directory for report.html and bench.json (default: none written)")
    sp.add_argument("--lights", default=None, metavar="N1,N2,...",
                    help="instead of SCENEs: cost against the number of lights on a generated scene "
                         "(default: off)")
    sp.add_argument("--physical-max", type=int, default=512,
                    help="--lights: validate in physical mode up to this many lights (default: 512)")
    sp.add_argument("--raycast-width", type=int, default=1024,
                    help="--lights: phong_local (8 lights) against a bare ray cast at this width squared, 0 skips "
                         "(default: 1024)")
    sp.add_argument("--quick", action="store_true", help="a small sweep for tests, well under a minute "
                                                         "(default: off)")
    sp.add_argument("--width", type=int, default=None, help="image width of the JIT variants (default: 64; quick 32)")
    sp.add_argument("--spp", default=None,
                    help="spp sweep, comma-separated squares (default: 1,4,16,64,256,1024; quick 1,4,16,64)")
    sp.add_argument("--scalar-width", type=int, default=None, help="scalar_rgb image width (default: 32; quick 8)")
    sp.add_argument("--scalar-spp", default=None, help="scalar_rgb spp sweep (default: 1,4,16; quick 1,4)")
    sp.add_argument("--sampler", default=None, help="stratified,independent (default: both)")
    sp.add_argument("--config", default=None,
                    help="phong_local,direct,path,direct_builtin,path_builtin (default: all)")
    sp.add_argument("--repeats", type=int, default=None,
                    help="timed renders per point, median (default: 3; quick 1)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar (default: a progress bar)")
    frames_opt(sp)
    strict(sp)
    sp.add_argument("--variant", default=argparse.SUPPRESS,
                    help="comma-separated RGB variants to bench (default: every variant that works here)")

    sp = sub.add_parser("sweep", help="validate over the cartesian product of parameter values")
    sp.add_argument("scene", help="USD file")
    sp.add_argument("--param", action="append", default=[], metavar="PRIM.ATTR=V1,V2,...",
                    help="a parameter and its values, repeatable (default: none: the scene as it is)")
    sp.add_argument("--report", default=None,
                    help="report directory: table and plots (default: none written)")
    sp.add_argument("--mode", choices=("classic", "physical"), default=None,
                    help="lighting model (default: the scene's phong:mode, else classic)")
    sp.add_argument("--spp", type=int, default=None, help="samples per pixel (default: 1, as validate)")
    sp.add_argument("--tol", type=float, default=None, help="per-channel tolerance (default: as validate, 1e-4)")
    size_opts(sp)
    sp.add_argument("--workers", type=int, default=None, help="Dask workers (default: the machine's cores)")
    sp.add_argument("--scheduler", default=None,
                    help="address of an existing Dask scheduler (default: an embedded LocalCluster)")
    sp.add_argument("--resume", action="store_true",
                    help="skip points already in the report (default: off)")
    sp.add_argument("--allow-incomplete", action="store_true", help="exit 0 when points are only INCOMPLETE (default: off)")
    strict(sp); common(sp)

    sp = sub.add_parser("doctor", help="versions, libLLVM found, and which variants work here")
    common(sp)
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_BAD_INPUT
    warnings.simplefilter("ignore" if args.quiet else "default")
    warnings.formatwarning = lambda msg, cat, *a, **k: f"scenecompiler: warning: {msg}\n"
    run = _cmd_doctor if args.command == "doctor" else _command(args.command)
    keep_freed_memory()   # the reference's numpy temporaries, not page-faulted again (scenecompiler/util/allocator.py)
    # --strict reaches read_stage through the environment, so Dask worker processes started by this
    # command inherit it; restored afterwards (main() is also called in-process by tests and scripts).
    saved = {k: os.environ.get(k) for k in (STRICT_ENV, VERBOSE_ENV)}
    if getattr(args, "strict", False):
        os.environ[STRICT_ENV] = "1"
    if args.verbose:
        os.environ[VERBOSE_ENV] = "1"
    try:
        return int(run(args) or EXIT_OK)
    except Interrupted as e:  # Ctrl-C during a batch: one line, what finished is kept
        print(f"scenecompiler: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SceneError as e:
        print(f"scenecompiler: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("scenecompiler: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # a bug, not bad input: still one line unless asked for the traceback
        if type(e).__name__ == "ErrorException" and type(e).__module__.startswith("pxr"):
            # USD refusing something in the file that no reader check caught: still the file's problem
            from .usd.messages import usd_message
            print(f"scenecompiler: error: USD cannot read the scene: {usd_message(e)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if os.environ.get("SCENECOMPILER_DEBUG"):
            raise
        msg = " ".join(str(e).split())
        print(f"scenecompiler: internal error: {type(e).__name__}: {msg} (SCENECOMPILER_DEBUG=1 shows the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
