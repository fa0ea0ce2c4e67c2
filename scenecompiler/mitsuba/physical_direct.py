"""Physical validation renders (docs/model.md §3, §5): every delta light in one deterministic render.

- :func:`render_all_delta_lights` -- one ``phong_direct`` render: the exact direct lighting of every
  point, spot and directional light (no light sampling) plus the emission camera rays see; its
  kernel does not grow with the number of lights.  ``phong_direct`` is checked against Mitsuba's
  own ``direct`` light by light (tests/plugin/test_phong_direct.py).
- :func:`render_light_by_light` -- the former method, kept as the independent baseline: one Mitsuba
  ``direct`` render per delta light (exact with one delta light at pixel centres), summed, plus a
  ``path`` (``max_depth = 1``) pass for the emission seen directly.
"""
from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..model import BLACK, Scene

if TYPE_CHECKING:  # imported lazily at run time: Mitsuba needs a variant first
    from .build import BuildOptions
    from .render import RenderResult

__all__ = ["render_all_delta_lights", "render_light_by_light"]


def render_all_delta_lights(scene: Scene, opts: "BuildOptions") -> "RenderResult":
    """Physical mode, deterministically, in one render: ``phong_direct`` over every delta light."""
    from .render import render_scene
    r = render_scene(scene, replace(opts, integrator="phong_direct"), warmup=True)
    n = len(scene.lights)
    emission = " + emission" if any(m.has_emission for m in scene.materials) else ""
    return replace(r, integrator=f"phong_direct (all {n} delta light{'s' if n != 1 else ''}{emission})")


def render_light_by_light(scene: Scene, opts: "BuildOptions") -> "RenderResult":
    """The sum of one ``direct`` render per delta light (every material's emission off), plus one
    ``path`` pass with ``max_depth = 1`` for the emission seen directly (module docstring)."""
    from .render import RenderResult, render_scene
    dark = tuple(replace(s, material=replace(s.material, emission=BLACK)) for s in scene.shapes)
    passes = [(replace(scene, shapes=dark, lights=(light,)), opts) for light in scene.lights]
    if any(m.has_emission for m in scene.materials):
        passes.append((replace(scene, lights=()), replace(opts, integrator="path", max_depth=1)))
    if not passes:
        passes = [(replace(scene, lights=()), opts)]
    total = None
    compile_s = render_s = 0.0
    for i, (one, o) in enumerate(passes):
        r = render_scene(one, o, warmup=(i == 0))
        total = r.image.astype(np.float64) if total is None else total + r.image
        compile_s += r.compile_seconds
        render_s += r.render_seconds
    n = len(scene.lights)
    return RenderResult(image=total.astype(np.float32), variant=r.variant, integrator=f"{r.integrator} (sum over "
                        f"{n} light{'s' if n != 1 else ''}{' + emission' if len(passes) > n else ''})", spp=r.spp,
                        compile_seconds=compile_s, render_seconds=render_s)
