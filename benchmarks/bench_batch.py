"""Benchmark: batch validation throughput on Dask, 1 worker (serial, in-process) against 2 (LocalCluster).

A 64-point sweep of the default scene at 48x36 (``--points`` values of the key
light's ``inputs:intensity`` times values of the red material's
``inputs:shininess``, classic mode, 1 spp, both references), each point a
session-layer override, run through :func:`scenecompiler.runs.sweep.run_sweep`
exactly as ``scenecompiler sweep`` does (images written into a report
directory, report built), once with ``--workers 1`` and once with ``--workers 2``.

What is timed: the wall clock of the whole run, cluster start and each
worker's first-job warm-up (imports, variant probe cache, kernel compilation)
included, because that is what a user waits for.  Reported: jobs per second
for each (best of ``--repeats`` runs, alternating the order), the ratio
(2 workers / 1 worker), a steady-state rate that leaves out each worker's
first job, and the median per-job time inside the workers.  The numbers of the two runs are checked to be identical.

The ratio is bounded by the cores: on a 2-core machine shared with other work
(``os.getloadavg`` is printed) it cannot reach 2.

    python benchmarks/bench_batch.py [--res 48x36] [--intensities 8] [--shininess 8] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_scene(directory: str, width: int, height: int) -> str:
    text = open(os.path.join(ROOT, "scenes_usd", "default.usda")).read()
    assert "resolution = (320, 240)" in text
    path = os.path.join(directory, "bench.usda")
    with open(path, "w") as f:
        f.write(text.replace("resolution = (320, 240)", f"resolution = ({width}, {height})"))
    return path


def run(scene: str, params: list[str], workers: int, report: str) -> dict:
    from scenecompiler.runs.sweep import run_sweep
    t0 = time.perf_counter()
    res = run_sweep(scene, params, report=report, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    recs = [p["record"] for p in res.points]
    # Steady state: leave out each worker process's first job (imports, kernel compilation) and time
    # from the last of those first finishes to the last finish.
    by_worker: dict[str, list[float]] = {}
    for r in recs:
        by_worker.setdefault(r["worker"], []).append(r["finished_at"])
    start = max(min(ts) for ts in by_worker.values())
    later = [t for r in recs for t in [r["finished_at"]] if t > start]
    steady = len(later) / (max(later) - start) if later else float("nan")
    return {"workers": workers, "jobs": len(recs), "wall_s": wall, "jobs_per_s": len(recs) / wall,
            "steady_jobs_per_s": steady,
            "median_job_s": statistics.median(r["job_seconds"] for r in recs),
            "passed": res.passed, "metrics": [r["metrics"] for r in recs],
            "processes": len({r["worker"] for r in recs}),
            # where a job's time goes, median over jobs (the rest of job_seconds: variant set-up, images)
            "median_phase_s": {k: statistics.median(r["timings"].get(k, 0.0) for r in recs)
                               for k in recs[0]["timings"]}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", default="48x36")
    ap.add_argument("--intensities", type=int, default=8)
    ap.add_argument("--shininess", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=2, help="runs of each, alternating order; the best is kept")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.res.lower().split("x"))
    inten = ",".join(f"{0.25 * 1.5 ** i:.6g}" for i in range(args.intensities))
    shin = ",".join(f"{2 ** (i + 1)}" for i in range(args.shininess))
    params = [f"/World/Key.inputs:intensity={inten}", f"/World/Looks/RedPlastic/Phong.inputs:shininess={shin}"]
    with tempfile.TemporaryDirectory() as d:
        scene = make_scene(d, w, h)
        load_before = os.getloadavg()
        runs: dict[int, list[dict]] = {1: [], 2: []}
        for rep in range(args.repeats):
            for n in ((1, 2) if rep % 2 == 0 else (2, 1)):  # alternate: the machine's load drifts
                runs[n].append(run(scene, params, n, os.path.join(d, f"w{n}-{rep}")))
        load_after = os.getloadavg()
    one = max(runs[1], key=lambda r: r["jobs_per_s"])
    two = max(runs[2], key=lambda r: r["jobs_per_s"])
    same = all(r["metrics"] == one["metrics"] for r in runs[1] + runs[2])
    all_rates = {n: [round(r["jobs_per_s"], 3) for r in rs] for n, rs in runs.items()}
    out = {"resolution": f"{w}x{h}", "points": one["jobs"], "cpu_count": os.cpu_count(),
           "loadavg_before": load_before, "loadavg_after": load_after,
           "serial": {k: v for k, v in one.items() if k != "metrics"},
           "two_workers": {k: v for k, v in two.items() if k != "metrics"},
           "speedup": two["jobs_per_s"] / one["jobs_per_s"],
           "steady_speedup": two["steady_jobs_per_s"] / one["steady_jobs_per_s"],
           "all_jobs_per_s": all_rates, "identical_metrics": same}
    print(f"{one['jobs']} sweep points at {w}x{h} on {os.cpu_count()} cores "
          f"(load average before {load_before[0]:.2f}, after {load_after[0]:.2f})")
    for label, r in (("1 worker (serial, in-process)", one), ("2 workers (LocalCluster)", two)):
        print(f"  {label:32s} {r['wall_s']:7.2f} s  {r['jobs_per_s']:6.2f} jobs/s "
              f"(steady state {r['steady_jobs_per_s']:6.2f} jobs/s)  "
              f"median job {r['median_job_s']:.3f} s  ({r['processes']} process(es))")
        print("    median per phase: " + ", ".join(f"{k} {v:.3f}" for k, v in r["median_phase_s"].items()))
    print(f"  ratio 2/1: {out['speedup']:.2f}x wall clock, {out['steady_speedup']:.2f}x steady state; "
          f"every run's jobs/s {all_rates}; metrics identical: {same}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
