"""The one validation pipeline: scenes -> jobs -> records -> images and report, for one scene or many.

- :func:`validate_job` -- one job (a scene, its overrides and options) -> a record dict; runs in this
  process or on any Dask worker.
- :func:`run_validations` -- jobs through :func:`scenecompiler.runs.batch.run_jobs` ->
  :class:`~scenecompiler.validation.record.ValidationRecord` objects, one per job, in order (:func:`records_of`: a
  job that could not run is an ERROR record, so nothing is lost).
- :func:`validate_paths` -- USD files -> records, and ``report.html`` / ``report.json`` in ``report``.

Whether there is one scene or many, whether the jobs run serially here or on Dask, every validation
goes through :func:`validate_job`: the same record, the same image files
(:func:`scenecompiler.report.images.write_images`), the same report section
(:func:`scenecompiler.report.html.record_section`).  Dask only decides where records are computed.
"""
from __future__ import annotations

import dataclasses
import os
import socket
import time
from typing import Any, Callable, Optional, Sequence

from ..runs.batch import DEFAULT_RETRIES, BatchResult, JobFn, make_job, options_dict, run_jobs
from ..util.errors import SceneError
from ..mitsuba.variants import set_variant
from .record import ValidationRecord
from ..report.html import write_report
from ..report.images import safe_name, write_images
from .scene import ValidateOptions, ValidationResult, validate_scene

__all__ = ["validate_job", "run_validations", "records_of", "validate_paths", "validate_options"]


def validate_options(options: Any = None) -> ValidateOptions:
    """``options`` (ValidateOptions, a mapping of its fields, or None) as ValidateOptions; unknown keys are
    a ValueError."""
    if options is None:
        return ValidateOptions()
    if isinstance(options, ValidateOptions):
        return options
    names = {f.name for f in dataclasses.fields(ValidateOptions)}
    unknown = set(options) - names
    if unknown:
        raise ValueError(f"unknown validate options: {', '.join(sorted(unknown))}")
    return ValidateOptions(**options)


def validate_job(job: dict, validate: Optional[Callable[[dict, ValidateOptions], ValidationResult]] = None) -> dict:
    """Validate one job (a dict of :func:`scenecompiler.runs.batch.make_job`): its record as a dict.

    ``validate(job, options)``: how the scene is validated (default :func:`validate_scene` of the file;
    frames in one process pass a validator holding the opened stage, :mod:`scenecompiler.runs.animation`).

    Sets the process's Mitsuba variant first (phong_plugin registered: a fresh Dask worker needs no
    set-up), writes the images into ``job['report_dir']`` when given, and adds the job's key,
    options, worker (host:pid), ``job_seconds`` and ``finished_at`` (epoch seconds).  A SceneError
    (bad input) is not retried: it comes back as an ERROR record.
    """
    t0 = time.perf_counter()
    base = {"key": job["key"], "options": job["options"], "worker": f"{socket.gethostname()}:{os.getpid()}",
            "overrides": tuple(tuple(o) for o in job["overrides"])}
    try:
        opts = validate_options(job["options"])
        set_variant(opts.variant or "auto")  # per process: Mitsuba's variant is process state
        if validate is not None:
            result = validate(job, opts)
        else:
            result = validate_scene(job["scene"], opts, overrides=[tuple(o) for o in job["overrides"]],
                                    name=job["name"])
    except SceneError as e:
        rec = ValidationRecord.for_error(job["name"], job["scene"], str(e), "SceneError", **base,
                                         job_seconds=time.perf_counter() - t0)
        return rec.to_dict()
    images = {}
    if job.get("report_dir"):
        images = write_images(result, job["report_dir"], f"{safe_name(job['name'])}-{job['key'][:8]}",
                              job.get("images", "full"))
    rec = result.record.replace(images=images, **base, job_seconds=time.perf_counter() - t0,
                                finished_at=time.time())  # wall clock: throughput without warm-up
    return rec.to_dict()


def run_validations(jobs: Sequence[dict], *, workers: Optional[int] = None, scheduler: Optional[str] = None,
                    results_dir: Optional[str] = None, resume: bool = False, retries: int = DEFAULT_RETRIES,
                    progress: Optional[bool] = None,
                    job_fn: Optional[JobFn] = None) -> tuple[list[ValidationRecord], BatchResult]:
    """Run validation jobs; one record per distinct job, in the order given, and the batch's account.

    A job with no record (it raised after its retries, or its worker kept dying) becomes an ERROR
    record whose ``error_type`` names the failure.
    """
    res = run_jobs(jobs, job_fn or validate_job, workers=workers, scheduler=scheduler, results_dir=results_dir,
                   resume=resume, retries=retries, progress=progress)
    return records_of(jobs, res), res


def records_of(jobs: Sequence[dict], res: BatchResult) -> list[ValidationRecord]:
    """One record per distinct job of a batch, in order; a job with no record is an ERROR record."""
    by_key = res.by_key
    records: list[ValidationRecord] = []
    seen: set[str] = set()
    for job in jobs:
        k = job["key"]
        if k in seen:
            continue
        seen.add(k)
        if k in by_key:
            records.append(ValidationRecord.from_dict(by_key[k]))
        else:
            reason = res.failures.get(k, "no record")
            records.append(ValidationRecord.for_error(job["name"], job["scene"], f"the job failed to run: {reason}",
                                                      reason.split(":", 1)[0], key=k, options=job["options"],
                                                      overrides=tuple(tuple(o) for o in job["overrides"])))
    return records


def validate_paths(paths: Sequence[str], options: Any = None, *, report: Optional[str] = None,
                   workers: Optional[int] = None, scheduler: Optional[str] = None, resume: bool = False,
                   retries: int = DEFAULT_RETRIES, progress: Optional[bool] = None,
                   job_fn: Optional[JobFn] = None) -> list[ValidationRecord]:
    """Validate the USD files ``paths``: one record each, in order; the report into ``report``.

    One scene runs in this process; several run as Dask jobs (``workers`` processes of a local
    cluster, default the machine's cores; ``workers=1`` serially here; ``scheduler``: an existing
    cluster).  ``resume``: keep the records of ``report``'s results.jsonl and run only the rest.
    """
    opts = options_dict(validate_options(options))
    jobs = [make_job(p, (), opts, report_dir=report) for p in paths]
    records, _ = run_validations(jobs, workers=workers, scheduler=scheduler, results_dir=report, resume=resume,
                                 retries=retries, progress=progress, job_fn=job_fn)
    if report:
        write_report(records, report)
    return records
