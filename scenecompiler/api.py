"""The Python API behind every CLI command (the CLI only parses arguments).

- :func:`load_scene` -- read a USD file into the scene model (:mod:`scenecompiler.load`).
- :func:`render_file` -- USD -> image file (EXR linear / PNG sRGB).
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

from .commands.options import check_validate_spp, check_variant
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


def render_model(scene: Scene, output: str, *, spp: Optional[int] = None, variant: str = "auto",
                 integrator: Optional[str] = None, progress: bool = False):
    """Render a loaded scene model to ``output`` as :func:`render_file` does (one frame of a Dask render):
    the options, passes and seeds of :mod:`scenecompiler.mitsuba.sampling`."""
    from .mitsuba.render import render_scene, write_image
    from .mitsuba.sampling import render_options, render_passes_count
    from .mitsuba.variants import set_variant
    _check_spp(spp)
    check_variant(variant)
    set_variant(variant)
    opts = render_options(scene.light_model.mode, spp, integrator)
    passes = render_passes_count(opts)
    bar = None
    if progress and passes == 1:
        print(f"rendering {scene.camera.width}x{scene.camera.height} at {opts.spp} spp ...", file=sys.stderr, flush=True)
    elif progress:
        bar = tqdm(total=passes, desc=f"rendering {opts.spp} spp", unit="pass")
    try:
        res = render_scene(scene, opts, progress=None if bar is None else (lambda k: bar.update(1)))
    finally:
        if bar is not None:
            bar.close()
    write_image(output, res.image)
    return res


def _check_spp(spp) -> None:
    """The CLI's --spp rule for API callers too: an integer >= 1 (a negative one was 'math domain error')."""
    if spp is not None and (isinstance(spp, bool) or not isinstance(spp, int) or spp < 1):
        raise SceneError(f"--spp must be an integer >= 1, got {spp!r}")


def compile_file(path: str, output: str, *, mode: Optional[str] = None, spp: Optional[int] = None,
                 width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
                 time: Optional[float] = None, variant: str = "auto"):
    """Write the Mitsuba XML for ``path``; returns (files written, ``--explain`` lines)."""
    from .mitsuba.build import compile_summary
    from .mitsuba.sampling import render_options
    from .mitsuba.variants import set_variant
    from .mitsuba.xml import write_xml
    _check_spp(spp)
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
    _check_spp(spp)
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
