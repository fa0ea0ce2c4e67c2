"""Validation at scale: independent jobs on Dask.

A *job* is self-contained and JSON-able, so any Dask worker can run it::

    {"key": "3f9c...", "name": "default", "scene": "/abs/path/default.usda",
     "overrides": [["/World/Key", "inputs:intensity", 2.0]],   # session-layer overrides
     "options": {"mode": None, "spp": None, ...},             # ValidateOptions as a plain dict
     "report_dir": "/abs/report" or None,                     # where the worker writes images
     "images": "full"}                                        # or "quick" (sweeps): not part of the key

and returns a small JSON-able *record* (a dict: for validations the
:class:`scenecompiler.validation.record.ValidationRecord` of :func:`scenecompiler.validation.pipeline.validate_job`).
:func:`run_jobs` takes any picklable function of that shape, so the scheduling
can be tested without rendering; this module knows nothing of validation.

Where jobs run (:func:`run_jobs`):

- ``workers == 1`` and no scheduler: serially in this process (no cluster),
  so results can be compared with the parallel runs.
- otherwise, with ``scheduler``: ``Client(scheduler)`` on an existing cluster.
- otherwise: an embedded ``distributed.LocalCluster(processes=True,
  n_workers=workers or os.cpu_count(), threads_per_worker=1)`` (never more
  workers than jobs; a single job left runs in-process): one process
  per worker because Mitsuba/Dr.Jit state (variant, registered plugins, JIT
  kernels) is per process.  Each job sets its variant itself
  (:func:`scenecompiler.mitsuba.variants.set_variant`, which also registers
  phong_plugin), so a fresh or restarted worker needs no set-up.  Dr.Jit's
  own thread pool is left at its default (all cores) in every worker:
  ``dr.set_thread_count(1)`` makes Mitsuba's EXR writer (``Bitmap.write``,
  OpenEXR's thread pool) deadlock in Mitsuba 3.9.1, seen here.

Dask does the scheduling, the retries (``client.submit(..., retries=N)``; a
worker process that dies is restarted by its nanny and its task rescheduled)
and the progress (``as_completed`` with a tqdm bar on stderr).

Results are written incrementally: one JSON line per finished job, flushed
and fsynced, in ``DIR/results.jsonl``, so an interrupted run keeps what
finished.  Without ``resume`` a run starts a new results.jsonl.  With
``resume=True`` every record already in the file is kept (also those of jobs
that are not part of this run: resuming with fewer scenes loses nothing), and
the jobs whose key already has a record without ``error`` are not run again;
records of jobs that raised a SceneError are rerun.  :attr:`BatchResult.records`
holds this run's jobs only.

Ctrl-C: the worker processes of an embedded LocalCluster are started with
SIGINT ignored, so only this process sees the interrupt; it closes the cluster
quietly and raises :class:`Interrupted` (what finished is in results.jsonl).  Job keys are deterministic: a SHA-256 of the absolute scene path, the
scene file's contents, the overrides and the options (:func:`job_key`), so the
same job has the same key in every run, on every machine, and a scene file
edited since the results were written is validated again on ``resume`` (an
edit only in a layer it references or sublayers is not seen: run without
``resume`` then).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Optional, Sequence

from tqdm import tqdm

from ..util.errors import SceneError, output_error
from ..util.fsutil import write_text_atomically
from ..util.jsonio import dumps, plain

RESULTS_FILE = "results.jsonl"
DEFAULT_RETRIES = 2

JobFn = Callable[[dict], dict]


class Interrupted(SceneError):
    """Ctrl-C during a batch: the records finished so far are in results.jsonl."""


# ---------------------------------------------------------------------------- jobs and keys

def options_dict(options: Any = None) -> dict[str, Any]:
    """Job options (a dataclass such as ``ValidateOptions``, a mapping, or None) as a plain JSON-able dict."""
    if options is None:
        return {}
    if dataclasses.is_dataclass(options):
        return plain(dataclasses.asdict(options))
    return plain(dict(options))


def job_key(scene: str | os.PathLike, overrides: Sequence[Sequence[Any]] = (), options: Any = None) -> str:
    """Deterministic key of a job: SHA-256 (first 20 hex digits) of its canonical JSON.

    The canonical form is ``[absolute normalised scene path, SHA-256 of the file's bytes ("" when it
    cannot be read: the job then fails with its own error), overrides as lists, options dict]`` with
    sorted keys, so it does not depend on the run, the process or dict order, and changes when the file
    does.
    """
    path = os.path.abspath(os.fspath(scene))
    canon = json.dumps([path, _file_digest(path), plain([list(o) for o in overrides]), options_dict(options)],
                       sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(canon.encode("utf-8")).hexdigest()[:20]


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return ""
    return h.hexdigest()


def make_job(scene: str | os.PathLike, overrides: Sequence[Sequence[Any]] = (), options: Any = None, *,
             name: Optional[str] = None, report_dir: Optional[str | os.PathLike] = None,
             images: str = "full") -> dict[str, Any]:
    """A self-contained job dict (see the module docstring).

    ``images``: "full" writes the error map as a figure with a colour bar (the
    per-scene report sections); "quick" as a bare colour-mapped PNG, about 50x
    cheaper, for sweeps of many points.  It does not change any number, so it
    is not part of the key.
    """
    if images not in ("full", "quick"):
        raise ValueError(f"images must be 'full' or 'quick', got {images!r}")
    path = os.path.abspath(os.fspath(scene))
    ov = plain([list(o) for o in overrides])
    opts = options_dict(options)
    return {"key": job_key(path, ov, opts), "name": name or os.path.splitext(os.path.basename(path))[0],
            "scene": path, "overrides": ov, "options": opts,
            "report_dir": os.path.abspath(os.fspath(report_dir)) if report_dir else None, "images": images}


# ---------------------------------------------------------------------------- the results file

def read_results(path: str | os.PathLike) -> dict[str, dict]:
    """Records in a results.jsonl by key (the last one wins); a torn last line is ignored."""
    out: dict[str, dict] = {}
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # an interrupted write: that job simply counts as not done
                if isinstance(rec, dict) and rec.get("key"):
                    out[rec["key"]] = rec
    except FileNotFoundError:
        pass
    return out


class ResultsLog:
    """Append-only results.jsonl: one line per record, flushed and fsynced at once."""

    def __init__(self, path: str, keep: Iterable[dict] = ()) -> None:
        self.path = path
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            # Start from exactly the records kept (a fresh run keeps none), written atomically.
            write_text_atomically(path, "".join(_dumps(rec) + "\n" for rec in keep))
            self._f = open(path, "a", encoding="utf-8")
        except OSError as e:
            raise output_error(path, e) from None

    def write(self, rec: dict) -> None:
        self._f.write(_dumps(rec) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def _dumps(rec: dict) -> str:
    return dumps(rec, separators=(",", ":"))


# ---------------------------------------------------------------------------- running

@dataclass
class BatchResult:
    """What :func:`run_jobs` did.

    ``records``: one per distinct job key, in the order of the jobs given (resumed ones
    included); ``failures``: key -> one-line reason for jobs with no record;
    ``ran`` / ``resumed``: how many jobs ran now / were taken from results.jsonl.
    """

    records: list[dict]
    failures: dict[str, str] = field(default_factory=dict)
    ran: int = 0
    resumed: int = 0
    where: str = "serial"
    seconds: float = 0.0
    results_path: Optional[str] = None

    @property
    def by_key(self) -> dict[str, dict]:
        return {r["key"]: r for r in self.records}


def _complete(rec: Any, job: dict) -> dict:
    if not isinstance(rec, dict):
        raise TypeError(f"a job function must return a dict, got {type(rec).__name__}")
    rec = dict(rec)
    rec["key"] = job["key"]  # the runner's key is the truth, whatever the function says
    rec.setdefault("name", job["name"])
    rec.setdefault("scene", job["scene"])
    rec.setdefault("overrides", job["overrides"])
    rec.setdefault("options", job["options"])
    return plain(rec)


def _reason(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"


def local_workers(workers: Optional[int]) -> int:
    return int(workers) if workers else max(1, os.cpu_count() or 1)


def run_jobs(jobs: Sequence[dict], job_fn: JobFn, *, workers: Optional[int] = None,
             scheduler: Optional[str] = None, results_dir: Optional[str | os.PathLike] = None,
             resume: bool = False, retries: int = DEFAULT_RETRIES, progress: Optional[bool] = None) -> BatchResult:
    """Run ``job_fn(job)`` for every job (see the module docstring for where and how).

    ``results_dir``: where results.jsonl goes (required for ``resume``).
    ``progress``: None shows a tqdm bar only when stderr is a terminal.
    Jobs with the same key run once.  Exceptions inside jobs do not stop the
    run: they are retried by Dask and, when still failing, reported in
    :attr:`BatchResult.failures` (the caller decides what that means).
    Ctrl-C raises :class:`Interrupted` after the cluster is closed.
    """
    if workers is not None and int(workers) < 1:
        raise SceneError(f"--workers must be >= 1, got {workers}")
    if retries < 0:
        raise SceneError(f"retries must be >= 0, got {retries}")
    if resume and not results_dir:
        raise SceneError("--resume needs --report DIR (the results.jsonl of the run to resume)")
    t_start = time.perf_counter()
    order: list[str] = []
    unique: dict[str, dict] = {}
    for job in jobs:
        if job["key"] not in unique:
            unique[job["key"]] = job
            order.append(job["key"])

    results_path = os.path.join(os.fspath(results_dir), RESULTS_FILE) if results_dir else None
    done: dict[str, dict] = {}
    earlier: dict[str, dict] = {}
    if resume and results_path:
        earlier = read_results(results_path)
        done = {k: r for k, r in earlier.items() if k in unique and not r.get("error")}
    # Resuming keeps every earlier record, this run's jobs or not (a rerun job's new record is appended).
    log = ResultsLog(results_path, keep=[r for k, r in earlier.items() if k not in unique or k in done]) \
        if results_path else None
    todo = [unique[k] for k in order if k not in done]
    records: dict[str, dict] = dict(done)
    failures: dict[str, str] = {}

    def finish(job: dict, rec: Any) -> None:
        rec = _complete(rec, job)
        records[job["key"]] = rec
        if log:
            log.write(rec)

    bar = tqdm(total=len(todo), unit="job", file=sys.stderr, disable=(None if progress is None else not progress),
               desc="validate", dynamic_ncols=True)
    where = "serial"
    try:
        n_local = min(local_workers(workers), len(todo))  # no idle worker processes for a few jobs
        if todo and (scheduler or n_local > 1):
            where = _run_dask(todo, job_fn, n_local, scheduler, retries, finish, failures, bar)
        else:
            for job in todo:
                last: Optional[BaseException] = None
                for _attempt in range(retries + 1):
                    try:
                        rec = job_fn(job)
                    except Exception as e:  # the same policy as Dask's retries, in-process
                        last = e
                        continue
                    last = None
                    try:
                        finish(job, rec)
                    except Exception as e:  # the record itself was unusable: not worth a retry
                        last = e
                    break
                if last is not None:
                    failures[job["key"]] = _reason(last)
                bar.update(1)
    except KeyboardInterrupt:
        saved = f"; the {len(records)} finished are in {results_path}" if results_path else ""
        raise Interrupted(f"interrupted after {len(records) - len(done)} of {len(todo)} jobs{saved}") from None
    finally:
        bar.close()
        if log:
            log.close()
    return BatchResult(records=[records[k] for k in order if k in records], failures=failures,
                       ran=len(todo), resumed=len(done), where=where,
                       seconds=time.perf_counter() - t_start, results_path=results_path)


def _run_dask(todo: list[dict], job_fn: JobFn, workers: Optional[int], scheduler: Optional[str], retries: int,
              finish: Callable[[dict, Any], None], failures: dict[str, str], bar) -> str:
    # Dask is imported only for parallel runs: it costs about a second, and a serial run never needs it.
    import dask
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise SceneError(f"cannot connect to the Dask scheduler at {scheduler}: {_reason(e)}") from None
        where = f"scheduler {scheduler}"
    else:
        n = int(workers)
        # dashboard_address=":0": a free port; the scheduler serves HTTP anyway, and 8787 may be taken by
        # another cluster on the machine (a warning, and a conflict, otherwise).
        # worker-saturation 1.0: a worker holds only the job it runs, so a job that kills its worker
        # does not take a queued neighbour with it (a task queued on a dying worker counts as suspect).
        # SIGINT ignored while the worker processes start: they inherit it (Python keeps an ignored
        # SIGINT ignored), so Ctrl-C reaches only this process, not every worker with a traceback.
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
        finally:
            signal.signal(signal.SIGINT, previous)
        client = Client(cluster)
        where = f"LocalCluster of {n} processes"
    try:
        futures = {}
        for job in todo:
            # Deterministic task key; the report directory is part of it because the task writes there.
            tkey = "scenecompiler-job-" + job["key"] + "-" + hashlib.sha256(
                str(job.get("report_dir")).encode()).hexdigest()[:8]
            futures[client.submit(job_fn, job, key=tkey, retries=retries, pure=False)] = job
        for fut in as_completed(futures):
            job = futures[fut]
            if fut.status == "finished":
                try:
                    finish(job, fut.result())
                except Exception as e:  # the record itself was unusable
                    failures[job["key"]] = _reason(e)
            else:
                exc = fut.exception()
                failures[job["key"]] = _reason(exc) if exc is not None else f"task {fut.status}"
            fut.release()
            bar.update(1)
    finally:
        _quietly(client.close)
        if cluster is not None:
            _quietly(cluster.close)
    return where


def _quietly(close: Callable[[], Any]) -> None:
    """Close a Dask client or cluster without its shutdown chatter (an interrupted run prints one line)."""
    logging.disable(logging.CRITICAL)
    try:
        close()
    except Exception:  # a cluster torn down by Ctrl-C may fail to close cleanly: nothing to report
        pass
    finally:
        logging.disable(logging.NOTSET)
