"""Per-term validation: the parts of the classic model, rendered and referenced apart (docs/model.md §9).

- :data:`TERMS` -- the parts (classic: emission, ambient, diffuse, specular; physical: emission,
  diffuse, specular of the delta lights, rendered by ``phong_direct``), in order.
- :func:`term_metrics` -- each part of the render against the same part of the float64 reference,
  with :func:`scenecompiler.compare.compare` as the total is: part -> metrics dict.
- :class:`TermImages` -- what a validation with ``terms`` keeps: part -> (render, reference).

The render's parts are ``phong_local``'s AOVs (``BuildOptions(terms=True)``: traced only when asked,
in the same render as the total); the reference's parts are
:func:`scenecompiler.reference.shade_points` with ``terms=True`` at the same hit points
(the AOV reference of :mod:`scenecompiler.validate`), written from docs/model.md §9 independently.
The pass rule reads the total only; the parts say *which* term disagrees.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .compare import compare
from .passrule import scaled_error
from .reference.shading import TERMS

__all__ = ["TERMS", "TermImages", "term_metrics", "terms_supported"]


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
    for t in TERMS + ("extended",):
        if t in render and t in reference:
            m = compare(render[t], reference[t], tol=tol).to_dict()
            m["max_scaled_error"] = scaled_error(render[t], reference[t])
            out[t] = m
    return out
