"""scenecompiler.runs.batch: deterministic keys, incremental results, resume, retries on Dask, and equal numbers
serial / local parallel / distributed.

The scheduling tests use small job functions defined here (Dask pickles them by reference; the worker
processes inherit sys.path, so this module imports there).  The end-to-end tests render tiny scenes
(32x24) with the real validate job.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from scenecompiler.runs import batch
from scenecompiler.validation.pipeline import records_of, validate_options
from scenecompiler.util.errors import SceneError
from helpers.paths import ROOT  # noqa: E402

DEFAULT = os.path.join(ROOT, "scenes_usd", "default.usda")


# ---------------------------------------------------------------------------- job functions (run on workers)

def _value(job: dict) -> float:
    return float(job["overrides"][0][2])


def square_job(job: dict) -> dict:
    """A deterministic stand-in for a render: numbers that depend only on the job."""
    v = _value(job)
    x = np.linspace(0.0, 1.0, 97) * v
    return {"passed": v < 5, "metrics": {"m": {"sum_sq": float(np.sum(x * x)), "max_abs": float(np.max(np.abs(x)))}},
            "primary": "m", "pid": os.getpid()}


def die_once_job(job: dict) -> dict:
    """Kills its own worker process on the first attempt of the job with value 1 (marker file)."""
    marker = os.path.join(job["report_dir"], "died.pid")
    if _value(job) == 1.0 and not os.path.exists(marker):
        with open(marker, "w") as f:
            f.write(str(os.getpid()))
        time.sleep(0.2)
        os._exit(17)  # no exception, no cleanup: the process is gone, as with an OOM kill
    time.sleep(0.3)  # keep the other jobs in flight while the worker dies
    return square_job(job)


def always_die_job(job: dict) -> dict:
    if _value(job) == 1.0:
        os._exit(17)
    return square_job(job)


def counting_job(job: dict) -> dict:
    """Appends to a per-job counter file; fails deliberately for odd values while FAIL exists."""
    d = job["report_dir"]
    with open(os.path.join(d, f"count-{job['key']}"), "a") as f:
        f.write("x")
    if os.path.exists(os.path.join(d, "FAIL")) and int(_value(job)) % 2 == 1:
        raise RuntimeError("deliberate failure")
    return square_job(job)


def _jobs(values, report_dir=None, scene=DEFAULT):
    return [batch.make_job(scene, [("/World/Key", "inputs:intensity", float(v))], {"width": 32, "height": 24},
                           name=f"j{i}", report_dir=report_dir) for i, v in enumerate(values)]


def _lines(path):
    with open(path) as f:
        return [json.loads(l) for l in f if l.strip()]


# ---------------------------------------------------------------------------- keys and the results file

def test_job_key_is_deterministic_and_sensitive(tmp_path, monkeypatch):
    k = batch.job_key(DEFAULT, [("/World/Key", "inputs:intensity", 2.0)], {"width": 32})
    # The same job computed in another process, from another directory, with a relative path.
    code = ("import sys; from scenecompiler.runs import batch; "
            "print(batch.job_key(sys.argv[1], [['/World/Key', 'inputs:intensity', 2.0]], {'width': 32}))")
    rel = os.path.relpath(DEFAULT, ROOT)
    out = subprocess.run([sys.executable, "-c", code, rel], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == k
    assert batch.job_key(DEFAULT, [("/World/Key", "inputs:intensity", 2.5)], {"width": 32}) != k
    assert batch.job_key(DEFAULT, [("/World/Key", "inputs:intensity", 2.0)], {"width": 48}) != k
    assert batch.job_key(DEFAULT, [("/World/Key", "inputs:exposure", 2.0)], {"width": 32}) != k
    assert batch.job_key(str(tmp_path / "other.usda"), [("/World/Key", "inputs:intensity", 2.0)], {"width": 32}) != k
    # the file's contents are part of the key: an edited scene is validated again on --resume
    f = tmp_path / "s.usda"
    f.write_text("#usda 1.0\n")
    k1 = batch.job_key(str(f), [], {})
    assert batch.job_key(str(f), [], {}) == k1
    f.write_text("#usda 1.0\n# edited\n")
    assert batch.job_key(str(f), [], {}) != k1
    with pytest.raises(ValueError, match="unknown validate options"):
        validate_options({"widht": 3})


def test_read_results_ignores_a_torn_last_line(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text(json.dumps({"key": "a", "passed": True}) + "\n" + json.dumps({"key": "b", "passed": False})
                 + "\n" + '{"key": "c", "pass')
    recs = batch.read_results(p)
    assert sorted(recs) == ["a", "b"]


def test_serial_run_writes_one_line_per_job_in_job_order(tmp_path):
    jobs = _jobs([3, 1, 2, 3], tmp_path)  # the duplicate runs once
    res = batch.run_jobs(jobs, square_job, workers=1, results_dir=tmp_path)
    assert res.where == "serial" and not res.failures and res.ran == 3
    assert [r["name"] for r in res.records] == ["j0", "j1", "j2"]
    assert all(r["pid"] == os.getpid() for r in res.records)  # in-process, no cluster
    lines = _lines(tmp_path / "results.jsonl")
    assert sorted(l["key"] for l in lines) == sorted({j["key"] for j in jobs})
    x = np.linspace(0, 1, 97) * 3.0
    assert lines[0]["metrics"]["m"]["sum_sq"] == float(np.sum(x * x))


def test_bad_arguments_are_scene_errors(tmp_path):
    with pytest.raises(SceneError, match="--workers"):
        batch.run_jobs(_jobs([1]), square_job, workers=0)
    with pytest.raises(SceneError, match="--resume needs --report"):
        batch.run_jobs(_jobs([1]), square_job, resume=True)


# ---------------------------------------------------------------------------- resume

def test_resume_runs_only_the_missing_jobs(tmp_path):
    (tmp_path / "FAIL").write_text("")
    jobs = _jobs(range(6), tmp_path)
    first = batch.run_jobs(jobs, counting_job, workers=1, results_dir=tmp_path, retries=0)
    assert len(first.records) == 3 and len(first.failures) == 3  # odd values failed, the run went on
    assert len(_lines(tmp_path / "results.jsonl")) == 3
    os.remove(tmp_path / "FAIL")
    second = batch.run_jobs(jobs, counting_job, workers=1, results_dir=tmp_path, resume=True, retries=0)
    assert second.ran == 3 and second.resumed == 3 and not second.failures
    counts = {j["key"]: len((tmp_path / f"count-{j['key']}").read_text()) for j in jobs}
    # even values ran once (first run only), odd values twice (failed, then resumed)
    assert [counts[j["key"]] for j in jobs] == [1, 2, 1, 2, 1, 2]
    lines = _lines(tmp_path / "results.jsonl")
    assert sorted(l["key"] for l in lines) == sorted(j["key"] for j in jobs)  # each once
    assert [r["name"] for r in second.records] == [f"j{i}" for i in range(6)]


def test_resume_skips_prewritten_records_and_reruns_error_records(tmp_path):
    jobs = _jobs(range(4), tmp_path)
    pre = [{"key": jobs[0]["key"], "passed": True, "metrics": {}, "note": "from before"},
           {"key": jobs[1]["key"], "passed": False, "error": "a.usda: bad input"}]
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in pre) + '{"key": "torn')
    res = batch.run_jobs(jobs, counting_job, workers=1, results_dir=tmp_path, resume=True)
    assert res.resumed == 1 and res.ran == 3
    assert res.records[0]["note"] == "from before"
    assert not (tmp_path / f"count-{jobs[0]['key']}").exists()
    assert (tmp_path / f"count-{jobs[1]['key']}").exists()
    assert sorted(l["key"] for l in _lines(tmp_path / "results.jsonl")) == sorted(j["key"] for j in jobs)


# ---------------------------------------------------------------------------- Dask

@pytest.fixture(scope="module")
def cluster():
    import dask
    from distributed import LocalCluster
    # As batch.py does for its own clusters: no job queued behind the one a worker runs.
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    yield c
    c.close()


@pytest.mark.slow
def test_local_and_distributed_equal_serial_for_stand_in_jobs(tmp_path, cluster):
    jobs = _jobs([0.5, 1, 2, 3, 4, 6])
    serial = batch.run_jobs(jobs, square_job, workers=1)
    local = batch.run_jobs(jobs, square_job, workers=2)
    dist = batch.run_jobs(jobs, square_job, scheduler=cluster.scheduler_address)
    assert local.where.startswith("LocalCluster of 2") and dist.where.startswith("scheduler")
    strip = lambda res: [{k: v for k, v in r.items() if k != "pid"} for r in res.records]
    assert strip(serial) == strip(local) == strip(dist)
    assert {r["pid"] for r in local.records} & {os.getpid()} == set()  # really elsewhere


@pytest.mark.slow
def test_a_killed_worker_costs_a_retry_not_the_run(tmp_path, cluster):
    jobs = _jobs([0, 1, 2, 3, 4, 5], tmp_path)
    res = batch.run_jobs(jobs, die_once_job, scheduler=cluster.scheduler_address, results_dir=tmp_path, retries=1)
    died = int((tmp_path / "died.pid").read_text())
    assert not res.failures, res.failures
    lines = _lines(tmp_path / "results.jsonl")
    assert sorted(l["key"] for l in lines) == sorted(j["key"] for j in jobs)  # every job, once
    victim = next(l for l in lines if l["name"] == "j1")
    assert victim["pid"] != died  # it finished in another (restarted) process
    assert victim["metrics"] == square_job(jobs[1])["metrics"]


# ---------------------------------------------------------------------------- end to end (real renders, 32x24)

@pytest.fixture(scope="module")
def tiny_scenes(tmp_path_factory):
    d = tmp_path_factory.mktemp("scenes")
    text = open(DEFAULT).read()
    assert "resolution = (320, 240)" in text and "inputs:shininess = 50" in text
    a, b = d / "a.usda", d / "b.usda"
    a.write_text(text.replace("resolution = (320, 240)", "resolution = (32, 24)"))
    b.write_text(text.replace("resolution = (320, 240)", "resolution = (32, 24)")
                 .replace("inputs:shininess = 50", "inputs:shininess = 5"))
    return [str(a), str(b)]


@pytest.mark.slow
def test_validate_numbers_identical_serial_local_distributed(tmp_path, tiny_scenes, cluster):
    from scenecompiler.api import validate_paths
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    runs = {}
    for label, kw in (("serial", {"workers": 1}), ("local", {"workers": 2}),
                      ("distributed", {"scheduler": cluster.scheduler_address})):
        rep = tmp_path / label
        out = validate_paths(tiny_scenes, report=str(rep), **kw)
        assert [r.scene_path for r in out] == tiny_scenes
        runs[label] = out
        data = json.loads((rep / "report.json").read_text())
        assert [s["name"] for s in data["scenes"]] == ["a", "b"] and data["passed"] is True
        page = (rep / "report.html").read_text()
        assert page.count("<section") == 2 and page.count("data:image/png") == 6  # images inlined from files
        for r in out:
            for kind in ("render", "reference", "error", "render_png", "error_png"):
                assert (rep / r.images[kind]).is_file()
    workers = {r.worker for r in runs["local"]}
    assert all(str(os.getpid()) not in w for w in workers)
    for i in range(2):
        s, l, d = (runs[k][i] for k in ("serial", "local", "distributed"))
        assert s.metrics == l.metrics == d.metrics  # exactly, every metric of every comparison
        assert s.passed == l.passed == d.passed
    # ... and the in-process path without Dask gives the same numbers again.
    direct = validate_scene(tiny_scenes[1], ValidateOptions())
    assert direct.metrics == runs["serial"][1].metrics
    # the two scenes differ (shininess 50 vs 5), so equality above is not vacuous
    assert runs["serial"][0].metrics["aov"]["rmse"] != runs["serial"][1].metrics["aov"]["rmse"]


@pytest.mark.slow
def test_cli_validate_several_scenes(tmp_path, tiny_scenes):
    p = subprocess.run([sys.executable, "-m", "scenecompiler", "validate", *tiny_scenes, "--workers", "1",
                        "--report", str(tmp_path / "r")], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("PASS ") == 2 and "report.html" in p.stdout
    keys = [l["key"] for l in _lines(tmp_path / "r" / "results.jsonl")]
    # --resume: nothing left to run, the same records
    p2 = subprocess.run([sys.executable, "-m", "scenecompiler", "validate", *tiny_scenes, "--workers", "1",
                         "--resume", "--report", str(tmp_path / "r")], capture_output=True, text=True, timeout=300,
                        cwd=ROOT)
    assert p2.returncode == 0, p2.stderr
    assert [l["key"] for l in _lines(tmp_path / "r" / "results.jsonl")] == keys
    p3 = subprocess.run([sys.executable, "-m", "scenecompiler", "validate", tiny_scenes[0],
                         str(tmp_path / "missing.usda"), "--workers", "1"], capture_output=True, text=True,
                        timeout=300, cwd=ROOT)
    assert p3.returncode == 2 and "missing.usda" in p3.stderr and "Traceback" not in p3.stderr


@pytest.mark.slow
def test_a_job_that_always_kills_its_worker_fails_alone(tmp_path, cluster):
    """After distributed's allowed-failures the job is a KilledWorker failure; the others finish."""
    jobs = _jobs([0, 1, 2], tmp_path)
    res = batch.run_jobs(jobs, always_die_job, scheduler=cluster.scheduler_address, results_dir=tmp_path)
    assert list(res.failures) == [jobs[1]["key"]] and "KilledWorker" in res.failures[jobs[1]["key"]]
    assert sorted(l["name"] for l in _lines(tmp_path / "results.jsonl")) == ["j0", "j2"]
    # ... and as a validation, that job is an ERROR record between the others (nothing is lost).
    recs = records_of(jobs, res)
    assert [r.status for r in recs] == ["PASS", "ERROR", "PASS"] and "KilledWorker" in recs[1].error


@pytest.mark.slow
def test_a_scene_validated_alone_and_among_others_gets_the_same_record_and_section(tmp_path, tiny_scenes):
    """One pipeline: the in-process single-scene run and a multi-scene batch give one record and one
    report section (only where and how long the job ran may differ)."""
    from scenecompiler.validation.pipeline import validate_paths
    from scenecompiler.report.html import record_section
    alone = validate_paths(tiny_scenes[:1], report=str(tmp_path / "alone"))
    among = validate_paths(tiny_scenes[::-1], report=str(tmp_path / "among"), workers=1)

    def steady(r):
        return r.replace(timings={}, job_seconds=None, finished_at=None, worker=None)

    a, b = steady(alone[0]), steady(among[1])
    assert a.status == "PASS" and a.scene == b.scene and a.name == "a"
    assert a == b
    sa = record_section(a, "s0", str(tmp_path / "alone"))
    sb = record_section(b, "s0", str(tmp_path / "among"))
    assert sa == sb and sa.count("data:image/png") == 3
    for kind in ("render", "reference", "error"):
        assert (tmp_path / "alone" / a.images[kind]).read_bytes() == (tmp_path / "among" / b.images[kind]).read_bytes()


INTERRUPT_SCRIPT = r"""
import sys, time
from scenecompiler.runs import batch

def slow(job):
    time.sleep(60)
    return {"passed": True}

if __name__ == "__main__":  # the workers are spawned: they import this file
    jobs = [batch.make_job(f"/nonexistent/s{i}.usda", (), {"i": i}) for i in range(4)]
    try:
        batch.run_jobs(jobs, slow, workers=2, results_dir=sys.argv[1])
    except batch.Interrupted as e:
        print(f"scenecompiler: {e}", file=sys.stderr)
        sys.exit(130)
"""


@pytest.mark.slow
def test_ctrl_c_stops_a_local_cluster_run_with_one_line(tmp_path):
    """Ctrl-C reaches the whole process group (as a terminal sends it): the workers ignore it, the
    runner closes the cluster and says one line; no worker tracebacks."""
    import signal
    script = tmp_path / "interrupt.py"
    script.write_text(INTERRUPT_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / "results.jsonl").exists():
        time.sleep(0.2)
    time.sleep(4.0)  # the cluster is up and the jobs are sleeping on the workers
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = [l for l in err.splitlines() if l.strip()]
    assert "Traceback" not in err and len(lines) == 1 and "interrupted after 0 of 4 jobs" in lines[0], err
