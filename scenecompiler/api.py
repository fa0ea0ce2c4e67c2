"""The Python API behind every CLI command (the CLI only parses arguments).

- :func:`load_scene` -- read a USD file into the scene model (:mod:`scenecompiler.load`).
- :func:`render_file` -- USD -> image file (EXR linear / PNG sRGB); :func:`render_model` the same
  from a loaded scene model (:mod:`scenecompiler.runs.render`).
- :func:`compile_file` -- USD -> Mitsuba XML (+ PLY meshes) and the compile summary.
- :func:`validate_paths` -- USD files -> validation records (+ report directory).

Each function imports the stages it runs when it is called, so that a render does not pay for
importing the validation pipeline and a validation not for the XML writer (a few tenths of a
second each); Dr.Jit and Mitsuba come last, after :func:`.mitsuba.variants.set_variant`.
"""
from __future__ import annotations

import os
import sys
from typing import Optional, Sequence

from tqdm import tqdm

from .options import check_spp, check_validate_spp, check_variant
from .runs.render import render_model
from .util.errors import SceneError
from .load import load_scene
from .model import Scene
from .validation.record import ValidationRecord


def render_file(path: str, output: str, *, mode: Optional[str] = None, spp: Optional[int] = None,
                width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
                time: Optional[float] = None, variant: str = "auto", integrator: Optional[str] = None,
                progress: bool = False, headlight: bool = False):
    """Render ``path`` to ``output``; classic mode uses ``phong_local``, physical mode ``path`` by default."""
    out_dir = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(out_dir):
        raise SceneError("output directory does not exist", file=output)
    scene = load_scene(path, mode=mode, width=width, height=height, camera=camera, time=time, headlight=headlight)
    return render_model(scene, output, spp=spp, variant=variant, integrator=integrator, progress=progress)


def compile_file(path: str, output: str, *, mode: Optional[str] = None, spp: Optional[int] = None,
                 width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
                 time: Optional[float] = None, variant: str = "auto"):
    """Write the Mitsuba XML for ``path``; returns (files written, ``--explain`` lines)."""
    from .report.explain import compile_summary
    from .mitsuba.sampling import render_options
    from .mitsuba.variants import set_variant
    from .mitsuba.xml import write_xml
    check_spp(spp)
    check_variant(variant)
    if os.path.splitext(os.fspath(output))[1].lower() != ".xml":
        raise SceneError("the output must end in .xml", file=os.fspath(output))
    scene = load_scene(path, mode=mode, width=width, height=height, camera=camera, time=time)
    set_variant(variant)
    m = scene.light_model.mode
    # render's options (physical: the independent sampler, 64 spp, path), so a plain mi.load_file renders
    # the estimate render writes
    written = write_xml(scene, output, render_options(m, spp))
    return written, compile_summary(scene, m)


def validate_paths(paths: Sequence[str], *, report: Optional[str] = None, mode: Optional[str] = None,
                   spp: Optional[int] = None, tol: Optional[float] = None, width: Optional[int] = None,
                   height: Optional[int] = None, camera: Optional[str] = None, time: Optional[float] = None,
                   variant: str = "auto", global_: bool = False, workers: Optional[int] = None,
                   scheduler: Optional[str] = None, resume: bool = False,
                   headlight: bool = False, terms: bool = False, per_light: bool = False,
                   arbiter: bool = False) -> list[ValidationRecord]:
    """Validate the USD files ``paths`` (:func:`scenecompiler.validation.pipeline.validate_paths`): one record each;
    ``terms``: per-term images and metrics, ``per_light``: one image per light (docs/model.md §9);
    ``arbiter``: the arbiter's verdict on physical scenes (docs/arbiter.md; always on a physical FAIL)."""
    from .validation.pipeline import validate_paths as run
    from .validation.scene import ValidateOptions
    if tol is not None and not (tol >= 0):
        raise SceneError(f"--tol must be >= 0, got {tol}")
    check_spp(spp)
    check_validate_spp(spp)
    check_variant(variant)
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]   # one scene, not one path per character
    if workers is not None and workers < 1:
        raise SceneError(f"--workers must be >= 1, got {workers}")
    opts = ValidateOptions(mode=mode, spp=spp, tol=tol, variant=variant, width=width, height=height,
                           camera=camera, time=time, global_=global_, headlight=headlight, terms=terms,
                           per_light=per_light, arbiter=arbiter)
    return run(list(paths), opts, report=report, workers=workers, scheduler=scheduler, resume=resume)
