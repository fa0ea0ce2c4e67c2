"""UsdLux MeshLightAPI: a mesh that is a light (docs/model.md §4.2, "Emissive surfaces").

A Mesh with MeshLightAPI emits the UsdLux radiance L = color * intensity * 2^exposure (times the
blackbody colour when on, :func:`.lights.light_color`) from its surface, divided by its world-space
area when ``inputs:normalize`` is on (docs/model.md §4.2).  It is read as an emissive surface: the
emission of its material becomes e + L, so that it is seen where the camera sees it and, in physical
mode, lights other surfaces as every emissive surface does (on its front; both sides in a two-sided
scene, docs/model.md §6).

- :func:`emitting` -- the mesh's shapes (its GeomSubset pieces) with that emission.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np
from pxr import Usd

from ..model import TriangleMesh
from . import lights
from .context import ReadContext

__all__ = ["emitting", "area"]


def area(shapes: Sequence) -> float:
    """World-space area (m^2) of the triangles of ``shapes`` (TriangleMesh pieces of one mesh)."""
    total = 0.0
    for s in shapes:
        if isinstance(s, TriangleMesh) and s.indices.size:
            t = s.positions[s.indices]
            total += 0.5 * float(np.sum(np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=-1)))
    return total


def emitting(ctx: ReadContext, prim: Usd.Prim, shapes: list) -> list:
    """``shapes`` (read from the MeshLightAPI mesh ``prim``) with L added to their emission (module docstring)."""
    L = lights.light_color(ctx, prim)
    if not np.any(L != 0.0) or not shapes:
        return shapes
    if ctx.get(prim, "inputs:normalize", legacy="normalize"):
        a = area(shapes)
        if not a > 0.0:
            raise ctx.error("a normalized mesh light has no area", prim, "inputs:normalize")
        L = L / a
    out = []
    for s in shapes:
        e = np.asarray(s.material.emission, np.float64) + L
        out.append(replace(s, material=replace(s.material, emission=tuple(float(x) for x in e))))
    return out
