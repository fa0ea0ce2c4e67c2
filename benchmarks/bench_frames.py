"""Frames per second of a 35-frame animation: one process with ``render --frames`` against 35 processes
(``render --time T`` each), both in one run, and the in-process comparison of ``bench --frames``.

    PYTHONPATH=. python benchmarks/bench_frames.py [--width 256] [--frames 1:35] [--scene FILE]

The scene (``scenes_usd/anim/moving_light.usda``) animates the point light's intensity and position
and the camera over frames 1..35.  Each way is run from a fresh process, as a user runs it: the wall
clock of ``python -m scenecompiler render ...`` includes interpreter start-up, importing Mitsuba,
Dr.Jit, USD, opening the stage and the JIT compilation; Dr.Jit's on-disk kernel cache is warm for
both (a warm-up run of each way comes first, untimed), so the per-process way is not charged for
compiling kernels the one-process way found cached.  The images of both ways are compared (they
must be identical: same scene, same time codes).  Then ``bench --frames`` (in one process, after a
warm-up, ``dr.sync_thread()`` after each frame) compares the stage kept open with the Mitsuba scene
updated in place against re-reading and rebuilding at every frame.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "scenes_usd", "anim", "moving_light.usda")


def _run(args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "scenecompiler", *args], check=True, env=env, cwd=ROOT,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _frames(spec: str) -> list[float]:
    sys.path.insert(0, ROOT)
    from scenecompiler.runs.frames import parse_frame_spec
    return list(parse_frame_spec(spec).frames)


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=SCENE)
    ap.add_argument("--frames", default="1:35")
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=3, help="timed passes of the in-process comparison")
    a = ap.parse_args()
    frames = _frames(a.frames)
    size = ["--width", str(a.width), "--height", str(a.width)]
    with tempfile.TemporaryDirectory() as tmp:
        one = os.path.join(tmp, "one.####.exr")

        def one_process() -> float:
            return _run(["render", a.scene, "-o", one, "--frames", a.frames, *size])

        def per_frame() -> float:
            return sum(_run(["render", a.scene, "-o", os.path.join(tmp, f"sep.{f:04.0f}.exr"), "--time", repr(f),
                             *size]) for f in frames)

        one_process(); _run(["render", a.scene, "-o", os.path.join(tmp, "warm.exr"), "--time", repr(frames[0]), *size])
        t_one = one_process()
        t_sep = per_frame()
        import mitsuba as mi
        mi.set_variant("scalar_rgb")
        diff = max(float(np.max(np.abs(np.array(mi.Bitmap(os.path.join(tmp, f"one.{f:04.0f}.exr")))
                                       - np.array(mi.Bitmap(os.path.join(tmp, f"sep.{f:04.0f}.exr"))))))
                   for f in frames)
    n = len(frames)
    print(f"machine: {_cpu()}, {os.cpu_count()} CPU threads; "
          f"{os.path.basename(a.scene)}, {n} frames, {a.width}x{a.width}, classic, 1 spp")
    print("| way | wall s | frames/s | ratio |")
    print("|---|---|---|---|")
    print(f"| one process, `render --frames {a.frames}` | {t_one:.2f} | {n / t_one:.2f} | {t_sep / t_one:.1f}x |")
    print(f"| {n} processes, `render --time T` each | {t_sep:.2f} | {n / t_sep:.2f} | 1 (baseline) |")
    print(f"max |one process - separate processes| over every pixel of every frame = {diff:.3g}")
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run([sys.executable, "-m", "scenecompiler", "bench", a.scene, "--frames", a.frames, "--width",
                    str(a.width), "--repeats", str(a.repeats)], check=True, env=env, cwd=ROOT)


if __name__ == "__main__":
    main()
