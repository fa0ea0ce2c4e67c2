"""Every command over frames (``--frames``): the stage opened once, the Mitsuba scene updated in place.

- :func:`open_frames` -- open the stage once, parse the FrameSpec against its authored range
  (:mod:`scenecompiler.runs.frames`), refuse frames outside it.
- :func:`render_frames` -- one image per frame (``out.####.exr``).  In this process: each frame read
  from the opened stage (:func:`scenecompiler.load.load_frame`), the loaded ``mi.Scene`` changed in
  place through ``mi.traverse`` where the topology allows, else rebuilt
  (:class:`scenecompiler.mitsuba.live.LiveScene`); with ``workers``/``scheduler``: a Dask job per frame
  (:func:`render_frame_job`, the job dict carries the frame's ``time``).
- :func:`compile_frames` -- one Mitsuba XML per frame, and the ``--explain`` lines of each frame whose
  summary differs from the previous frame's.
- :func:`validate_frames` -- one :class:`~scenecompiler.validation.record.ValidationRecord` per frame (named
  ``scene@0001``) through the one pipeline (:func:`scenecompiler.validation.pipeline.run_validations`): in this
  process with one LiveScene (classic mode: the AOV reference renders the same loaded scene with
  Mitsuba's ``aov`` integrator), or a Dask job per frame; then the frames report
  (:mod:`scenecompiler.report.frames`).

Everything the model reads is read again at each frame (docs/model.md §6 "Frames": transforms of lights,
camera and geometry, light and material attributes, camera parameters, mesh points), because each
frame is a full :func:`scenecompiler.usd.read_opened` at that time code.
"""
from __future__ import annotations

import functools
import os
import sys
import time as _time
from dataclasses import dataclass, replace
from typing import Any, Optional, Sequence

import numpy as np
from tqdm import tqdm

from . import batch
from .render import render_model
from ..util.errors import SceneError
from .frames import FrameSpec, check_frames, frame_label, frame_paths, parse_frame_spec
from ..load import load_frame, load_scene, open_scene
from ..options import check_spp
from ..mitsuba.build import BuildOptions
from ..mitsuba import sampling
from ..mitsuba.live import LiveScene
from ..mitsuba.render import write_image
from ..mitsuba.variants import set_variant
from ..mitsuba.xml import write_xml
from ..model import Scene
from ..validation.pipeline import run_validations, validate_job, validate_options
from ..validation.record import ValidationRecord
from ..report.explain import compile_summary
from ..report.frames import write_frames_report
from ..usd import OpenedStage
from ..validation.scene import ValidationResult, validate_scene

__all__ = ["open_frames", "FrameRender", "render_options", "render_frames", "render_frame_job", "compile_frames",
           "validate_frames", "frame_name"]


def open_frames(path: str, spec: str, overrides: Sequence[tuple[str, str, Any]] = ()) -> tuple[OpenedStage, FrameSpec]:
    """The opened stage and the frames of ``spec`` (``all``: the stage's range); SceneError for a bad
    spec or a frame outside the authored range."""
    opened = open_scene(path, overrides)
    fs = parse_frame_spec(spec, opened.time_range, opened.file)
    check_frames(fs.frames, opened.time_range, opened.file)
    return opened, fs


def frame_name(path: str, frame: float, precision: int = 0) -> str:
    """A frame's record name: the file name without extension, ``@`` and the frame (``anim@0001``)."""
    return f"{os.path.splitext(os.path.basename(path))[0]}@{frame_label(frame, precision)}"


@dataclass(frozen=True)
class FrameRender:
    """One rendered frame: time code, output file, what the Mitsuba scene needed (``built``, ``updated``,
    ``unchanged``, or ``job`` on Dask), the model features, and the seconds spent."""

    frame: float
    path: str
    action: str
    features: tuple[str, ...] = ()
    seconds: float = 0.0


def render_options(scene: Scene, spp: Optional[int], integrator: Optional[str]) -> BuildOptions:
    """render's options for ``scene`` (:func:`scenecompiler.mitsuba.sampling.render_options`)."""
    return sampling.render_options(scene.light_model.mode, spp, integrator)


def render_frames(path: str, output: str, frames: str, *, mode: Optional[str] = None, spp: Optional[int] = None,
                  width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
                  variant: str = "auto", integrator: Optional[str] = None, headlight: bool = False,
                  workers: Optional[int] = None, scheduler: Optional[str] = None,
                  progress: Optional[bool] = None) -> list[FrameRender]:
    """Render ``path`` at every frame of ``frames`` into ``output`` (a ``#`` pattern); one result per frame."""
    check_spp(spp)
    out_dir = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(out_dir):
        raise SceneError("output directory does not exist", file=output)
    opened, fs = open_frames(path, frames)
    paths = frame_paths(output, fs)
    kw = dict(mode=mode, width=width, height=height, camera=camera, headlight=headlight)
    if workers is not None or scheduler is not None:
        opts = dict(kw, spp=spp, variant=variant, integrator=integrator)
        jobs = []
        for f, p in zip(fs.frames, paths):
            job = batch.make_job(path, (), dict(opts, time=f), name=frame_name(path, f, fs.precision))
            jobs.append(dict(job, time=f, output=os.path.abspath(p)))
        res = batch.run_jobs(jobs, render_frame_job, workers=workers, scheduler=scheduler, progress=progress,
                             retries=0)
        by_key = res.by_key
        out = []
        for job in jobs:
            rec = by_key.get(job["key"])
            if rec is None or rec.get("error"):
                why = rec["error"] if rec else res.failures.get(job["key"], "no result")
                raise SceneError(f"frame {job['time']:g}: {why}", file=path)
            out.append(FrameRender(job["time"], job["output"], "job", tuple(rec["features"]), rec["seconds"]))
        return out

    set_variant(variant)
    live = LiveScene()
    out = []
    for f, p in tqdm(list(zip(fs.frames, paths)), desc="render", unit="frame", file=sys.stderr,
                     disable=(None if progress is None else not progress), dynamic_ncols=True):
        t0 = _time.perf_counter()
        scene = load_frame(opened, f, **kw)
        opts = render_options(scene, spp, integrator)
        action = live.set(scene, opts)
        img = np.array(live.render(), dtype=np.float32)
        write_image(p, np.ascontiguousarray(img[..., :3]))
        out.append(FrameRender(f, p, action, tuple(sorted(scene.features)), _time.perf_counter() - t0))
    return out


def render_frame_job(job: dict) -> dict:
    """One frame of a Dask render: the scene at ``job['time']`` rendered as ``render`` does into
    ``job['output']``; bad input comes back as ``error`` (not retried)."""
    o = dict(job["options"])
    t0 = _time.perf_counter()
    try:
        scene = load_scene(job["scene"], time=job["time"], mode=o.get("mode"), width=o.get("width"),
                           height=o.get("height"), camera=o.get("camera"), headlight=bool(o.get("headlight")))
        res = render_model(scene, job["output"], spp=o.get("spp"), variant=o.get("variant") or "auto",
                           integrator=o.get("integrator"))
    except SceneError as e:
        return {"frame": job["time"], "error": str(e), "error_type": "SceneError"}
    return {"frame": job["time"], "path": job["output"], "features": sorted(scene.features), "variant": res.variant,
            "seconds": _time.perf_counter() - t0}


def compile_frames(path: str, output: str, frames: str, *, mode: Optional[str] = None, spp: Optional[int] = None,
                   width: Optional[int] = None, height: Optional[int] = None, camera: Optional[str] = None,
                   variant: str = "auto", progress: Optional[bool] = None) -> list[tuple[float, str, list[str], list[str]]]:
    """Write one Mitsuba XML per frame (``scene.####.xml``); returns (frame, XML path, files written,
    ``--explain`` lines) per frame, the lines only for a frame whose summary differs from the previous
    frame's."""
    opened, fs = open_frames(path, frames)
    paths = frame_paths(output, fs)
    set_variant(variant)
    out = []
    last: Optional[list[str]] = None
    for f, p in tqdm(list(zip(fs.frames, paths)), desc="compile", unit="frame", file=sys.stderr,
                     disable=(None if progress is None else not progress), dynamic_ncols=True):
        scene = load_frame(opened, f, mode=mode, width=width, height=height, camera=camera)
        m = scene.light_model.mode
        written = write_xml(scene, p, sampling.render_options(m, spp))
        summary = compile_summary(scene, m)
        out.append((f, p, list(written), summary if summary != last else []))
        last = summary
    return out


class _FrameValidator:
    """``validate_job``'s validation of one frame from the opened stage, with one LiveScene for all frames."""

    def __init__(self, opened: OpenedStage) -> None:
        self.opened = opened
        self.live = LiveScene()

    def __call__(self, job: dict, opts) -> ValidationResult:
        t0 = _time.perf_counter()
        scene = load_frame(self.opened, job["time"], mode=opts.mode, width=opts.width, height=opts.height,
                           camera=opts.camera, headlight=opts.headlight)
        return validate_scene(job["scene"], opts, name=job["name"], scene=scene, live=self.live,
                              read_seconds=_time.perf_counter() - t0)


def validate_frames(paths: Sequence[str], frames: str, options: Any = None, *, report: Optional[str] = None,
                    workers: Optional[int] = None, scheduler: Optional[str] = None, resume: bool = False,
                    progress: Optional[bool] = None) -> list[ValidationRecord]:
    """Validate every frame of every scene: one record per frame (``scene@0001``), in frame order; the
    frames report in ``report`` (worst frame first, the status over all frames)."""
    opts = validate_options(options)
    if opts.tol is not None and not (opts.tol >= 0):
        raise SceneError(f"--tol must be >= 0, got {opts.tol}")
    check_spp(opts.spp)
    if workers is not None and workers < 1:
        raise SceneError(f"--workers must be >= 1, got {workers}")
    jobs = []
    validators: dict[str, _FrameValidator] = {}
    for path in paths:
        opened, fs = open_frames(path, frames)
        for f in fs.frames:
            job = batch.make_job(path, (), replace(opts, time=f), name=frame_name(path, f, fs.precision),
                                 report_dir=report)
            jobs.append(dict(job, time=f))
        validators[jobs[-1]["scene"]] = _FrameValidator(opened)
    if workers is not None or scheduler is not None:
        fn = validate_job  # each Dask worker opens the stage itself and reads its job's time
    else:
        fn = functools.partial(validate_job, validate=lambda job, o: validators[job["scene"]](job, o))
        workers = 1
    records, _ = run_validations(jobs, workers=workers, scheduler=scheduler, results_dir=report, resume=resume,
                                 progress=progress, job_fn=fn)
    if report:
        write_frames_report(records, report)
    return records
