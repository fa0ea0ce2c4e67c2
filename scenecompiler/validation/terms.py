"""Per-term validation: the parts of the classic model, rendered and referenced apart (docs/model.md §9).

- :data:`TERMS` -- the parts (classic: emission, ambient, diffuse, specular; physical: emission,
  diffuse, specular of the delta lights, rendered by ``phong_direct``), in order.
- :func:`term_metrics` -- each part of the render against the same part of the float64 reference,
  with :func:`scenecompiler.validation.compare.compare` as the total is: part -> metrics dict.
- :class:`TermImages` -- what a validation with ``terms`` keeps: part -> (render, reference).
- :func:`one_light_scenes`, :func:`per_light_images` -- ``--per-light``: each light's own contribution
  (up to :data:`MAX_PER_LIGHT` lights), rendered and referenced as a scene with that light alone.

The render's parts are ``phong_local``'s AOVs (``BuildOptions(terms=True)``: traced only when asked,
in the same render as the total); the reference's parts are
:func:`scenecompiler.reference.shade_points` with ``terms=True`` at the same hit points
(the AOV reference of :mod:`scenecompiler.validation.scene`), written from docs/model.md §9 independently.
The pass rule reads the total only; the parts say *which* term disagrees.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Mapping

import numpy as np

from ..model import BLACK, Scene
from .passrule import compared
from ..reference.classic import TERMS

__all__ = ["TERMS", "TermImages", "term_metrics", "terms_supported", "MAX_PER_LIGHT", "one_light_scenes",
           "per_light_images"]

#: ``--per-light``: images for at most this many lights (the first ones, in the scene's order).
MAX_PER_LIGHT = 16


@dataclass(frozen=True)
class TermImages:
    """part -> render (H, W, 3) float32 and part -> reference (H, W, 3) float64 (docs/model.md §9)."""

    render: Mapping[str, np.ndarray]
    reference: Mapping[str, np.ndarray]


def terms_supported(mode: str, spp: int) -> bool:
    """Parts are compared at 1 spp (the AOV reference's hit points): classic ``phong_local`` and the
    physical ``phong_direct`` render (emission, diffuse, specular of the delta lights)."""
    return mode in ("classic", "physical") and spp == 1


def term_metrics(render: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
                 tol: float) -> dict[str, dict]:
    """part -> the metrics of the render's part against the reference's (the total's metrics, per part)."""
    out: dict[str, dict] = {}
    for t in list(TERMS) + ["extended"] + [k for k in render if k.startswith("light_")]:
        if t in render and t in reference:
            out[t] = compared(render[t], reference[t], tol)
    return out


def one_light_scenes(scene: Scene, limit: int = MAX_PER_LIGHT) -> list[tuple[str, str, Scene]]:
    """(key ``light_<i>``, prim path, scene) for the first ``limit`` lights: the scene with that light
    alone, no scene ambient A, no emission, no clamp, so its image is exactly the light's own sum term
    att*spot*[ka*Ca + Cd*kd*(L.N) + Cs*ks*S] (classic) or f (wi.N) Li V (physical) (docs/model.md §9)."""
    dark = tuple(replace(sh, material=replace(sh.material, emission=BLACK)) for sh in scene.shapes)
    lm = replace(scene.light_model, ambient=BLACK, clamp=False)
    return [(f"light_{i + 1}", light.prim_path, replace(scene, shapes=dark, lights=(light,), light_model=lm))
            for i, light in enumerate(scene.lights[:limit])]


def per_light_images(scene: Scene, render: Callable[[Scene], np.ndarray],
                     reference: Callable[[Scene], np.ndarray], limit: int = MAX_PER_LIGHT
                     ) -> tuple[TermImages, dict[str, str]]:
    """Each light's image from ``render(one_light_scene)`` and ``reference(one_light_scene)`` (the
    validation's own render and AOV reference): (images keyed ``light_<i>``, key -> prim path)."""
    ren: dict[str, np.ndarray] = {}
    ref: dict[str, np.ndarray] = {}
    names: dict[str, str] = {}
    for key, prim, one in one_light_scenes(scene, limit):
        ren[key], ref[key], names[key] = render(one), reference(one), prim
    return TermImages(render=ren, reference=ref), names
