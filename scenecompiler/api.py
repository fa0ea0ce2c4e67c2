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
import time as _time
from dataclasses import replace
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from .commands.options import check_validate_spp, check_variant
from .errors import SceneError
from .load import load_scene
from .model import Scene
from .record import ValidationRecord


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
    """Render a loaded scene model to ``output`` as :func:`render_file` does (one frame of a Dask render)."""
    from .mitsuba.build import BuildOptions
    from .mitsuba.render import RENDER_DEFAULT_SPP, render_scene, write_image
    from .mitsuba.variants import set_variant
    _check_spp(spp)
    check_variant(variant)
    set_variant(variant)
    m = scene.light_model.mode
    spp = spp or RENDER_DEFAULT_SPP[m]
    if integrator == "phong_local" and m == "physical":
        m = "classic"
    # Physical renders are Monte Carlo estimates: a jittered sampler (an unjittered one would put the
    # integrator's light choice on fixed strata: biased with several lights). Classic: pixel centres.
    opts = BuildOptions(mode=m, integrator=integrator, spp=spp, jitter=(m == "physical"))
    passes = _passes(spp) if m == "physical" else 1
    if passes == 1:
        if progress:
            print(f"rendering {scene.camera.width}x{scene.camera.height} at {spp} spp ...", file=sys.stderr, flush=True)
        res = render_scene(scene, opts)
    else:
        res = _render_in_passes(scene, opts, passes, progress)
    write_image(output, res.image)
    return res


PASS_SPP = 16


def _check_spp(spp) -> None:
    """The CLI's --spp rule for API callers too: an integer >= 1 (a negative one was 'math domain error')."""
    if spp is not None and (isinstance(spp, bool) or not isinstance(spp, int) or spp < 1):
        raise SceneError(f"--spp must be an integer >= 1, got {spp!r}")


def _passes(spp: int) -> int:
    """Long Monte Carlo renders go in passes of 16 spp (a progress bar can then move); 1 otherwise."""
    return spp // PASS_SPP if spp >= 4 * PASS_SPP and spp % PASS_SPP == 0 else 1


def _render_in_passes(scene: Scene, opts, passes: int, progress: bool):
    """The mean of ``passes`` independent renders of 16 spp each (seeds seed, seed+1, ...): the same
    estimator as one render of passes*16 spp, with a progress bar."""
    from .mitsuba.render import RenderResult, load_checked
    import drjit as dr
    import mitsuba as mi
    t0 = _time.perf_counter()
    ms = load_checked(scene, replace(opts, spp=PASS_SPP))  # the size guard, then load
    t1 = _time.perf_counter()
    acc = None
    for i in tqdm(range(passes), desc=f"rendering {opts.spp} spp", unit="pass", disable=not progress):
        img = np.array(mi.render(ms, spp=PASS_SPP, seed=opts.seed + i), dtype=np.float64)[..., :3]
        acc = img if acc is None else acc + img
    dr.sync_thread()
    t2 = _time.perf_counter()
    return RenderResult(image=(acc / passes).astype(np.float32), variant=mi.variant(),
                        integrator=opts.integrator or "path", spp=opts.spp, compile_seconds=t1 - t0,
                        render_seconds=t2 - t1)


def compile_file(path: str, output: str, *, mode: Optional[str] = None, spp: Optional[int] = None,
                 width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
                 time: Optional[float] = None, variant: str = "auto"):
    """Write the Mitsuba XML for ``path``; returns (files written, ``--explain`` lines)."""
    from .mitsuba.build import compile_summary
    from .mitsuba.render import render_options
    from .mitsuba.variants import set_variant
    from .mitsuba.xml import write_xml
    _check_spp(spp)
    check_variant(variant)
    if os.path.splitext(os.fspath(output))[1].lower() != ".xml":
        raise SceneError("the output must end in .xml", file=os.fspath(output))
    scene = load_scene(path, mode=mode, width=width, height=height, camera=camera, time=time)
    set_variant(variant)
    m = scene.light_model.mode
    # render's defaults (physical: jittered sampler, 64 spp, path), so a plain mi.load_file renders it right
    written = write_xml(scene, output, render_options(m, spp))
    return written, compile_summary(scene, m)


def validate_paths(paths: Sequence[str], *, report: Optional[str] = None, mode: Optional[str] = None,
                   spp: Optional[int] = None, tol: Optional[float] = None, width: Optional[int] = None,
                   height: Optional[int] = None, camera: Optional[str] = None, time: Optional[float] = None,
                   variant: str = "auto", global_: bool = False, workers: Optional[int] = None,
                   scheduler: Optional[str] = None, resume: bool = False,
                   headlight: bool = False, terms: bool = False, per_light: bool = False,
                   arbiter: bool = False) -> list[ValidationRecord]:
    """Validate the USD files ``paths`` (:func:`scenecompiler.pipeline.validate_paths`): one record each;
    ``terms``: per-term images and metrics, ``per_light``: one image per light (docs/model.md §9);
    ``arbiter``: the arbiter's verdict on physical scenes (docs/arbiter.md; always on a physical FAIL)."""
    from .pipeline import validate_paths as run
    from .validate import ValidateOptions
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
