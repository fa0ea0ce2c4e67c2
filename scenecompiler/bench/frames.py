"""``scenecompiler bench SCENE --frames SPEC``: the cost of a frame in one process, two ways, in one run.

- ``live``: the stage opened once, each frame read from it (:func:`scenecompiler.load.load_frame`) and
  the loaded Mitsuba scene updated in place through ``mi.traverse`` where the topology allows, else
  rebuilt (:class:`scenecompiler.mitsuba.live.LiveScene`): what ``render --frames`` does.
- ``rebuild``: the baseline, what a per-frame loop over the single-time API does: the file opened
  and read at each frame (:func:`scenecompiler.load.load_scene`), a new Mitsuba scene built and
  loaded, rendered.

Both render every frame at the same spp; the images are written nowhere (file output costs the same
either way).  Method: one untimed warm-up pass over all frames with each (JIT kernels traced and
compiled, caches filled), then ``repeats`` timed passes each, alternating, every frame ended with
``dr.sync_thread()``; the median pass gives frames per second.  The ratio live / rebuild is the gain
of keeping the stage and the scene across frames.  The cost of starting a process per frame is
measured by ``benchmarks/bench_frames.py``, which also runs this.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..runs.animation import open_frames, render_options
from ..load import load_frame, load_scene
from ..mitsuba.loading import build_and_load
from ..mitsuba.live import LiveScene
from ..mitsuba.variants import set_variant

__all__ = ["FramesBench", "bench_frames", "format_frames_table"]


@dataclass(frozen=True)
class FramesBench:
    """frames: the time codes; fps: way -> median frames per second; seconds: way -> every pass's
    seconds; builds / updates: what the live way needed per pass (scene loads, in-place updates);
    max_abs_diff: the largest pixel difference between the two ways (0 when in-place equals rebuilt)."""

    scene: str
    frames: tuple[float, ...]
    width: int
    height: int
    spp: int
    variant: str
    fps: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    builds: int = 0
    updates: int = 0
    max_abs_diff: float = 0.0

    @property
    def ratio(self) -> float:
        return self.fps["live"] / self.fps["rebuild"] if self.fps.get("rebuild") else float("nan")


def bench_frames(path: str, frames: str, *, width: Optional[int] = None, height: Optional[int] = None,
                 spp: Optional[int] = None, variant: str = "auto", repeats: int = 3) -> FramesBench:
    """Measure ``live`` against ``rebuild`` over the frames of ``path`` (module docstring)."""
    v = set_variant(variant)
    import drjit as dr  # after the variant is set (scenecompiler/mitsuba/variants.py)
    import mitsuba as mi
    opened, fs = open_frames(path, frames)

    def live_pass(keep: bool):
        live = LiveScene()
        imgs = []
        for f in fs.frames:
            scene = load_frame(opened, f, width=width, height=height)
            live.set(scene, render_options(scene, spp, None))
            img = live.render()
            dr.sync_thread()
            if keep:
                imgs.append(np.array(img))
        return live, imgs

    def rebuild_pass(keep: bool):
        imgs = []
        for f in fs.frames:
            scene = load_scene(path, time=f, width=width, height=height)
            opts = render_options(scene, spp, None)
            img = mi.render(build_and_load(scene, opts), spp=opts.spp, seed=opts.seed)
            dr.sync_thread()
            if keep:
                imgs.append(np.array(img))
        return imgs

    live, a = live_pass(True)  # warm-up, and the images to compare
    b = rebuild_pass(True)
    diff = max(float(np.max(np.abs(x - y))) for x, y in zip(a, b))
    secs: dict[str, list[float]] = {"live": [], "rebuild": []}
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        live, _ = live_pass(False)
        t1 = time.perf_counter()
        rebuild_pass(False)
        t2 = time.perf_counter()
        secs["live"].append(t1 - t0)
        secs["rebuild"].append(t2 - t1)
    n = len(fs.frames)
    first = load_frame(opened, fs.frames[0], width=width, height=height)
    return FramesBench(scene=path, frames=fs.frames, width=first.camera.width, height=first.camera.height,
                       spp=render_options(first, spp, None).spp, variant=v,
                       fps={k: n / statistics.median(s) for k, s in secs.items()}, seconds=secs,
                       builds=live.builds, updates=live.updates, max_abs_diff=diff)


def format_frames_table(b: FramesBench) -> str:
    """The result as a small text table (frames per second, ratio)."""
    n = len(b.frames)
    rows = [f"{b.scene}: {n} frames, {b.width}x{b.height}, {b.spp} spp, {b.variant}",
            f"{'way':<10} {'frames/s':>9} {'s/frame':>9}",
            *(f"{k:<10} {b.fps[k]:>9.2f} {1.0 / b.fps[k]:>9.4f}" for k in ("live", "rebuild")),
            f"live / rebuild = {b.ratio:.2f}x; live pass: {b.builds} scene load(s), {b.updates} in-place "
            f"update(s); max |live - rebuild| = {b.max_abs_diff:.3g}"]
    return "\n".join(rows)
