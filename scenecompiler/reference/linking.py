"""UsdLux light and shadow linking in the float64 reference (docs/model.md §4.2, "Light linking").

A light j with ``light_link`` (indices into ``Scene.shapes``) adds nothing at the points of the shapes
it does not light: neither its direct term nor its ambient part ka*Ca_j (the light is not there for
them).  A light with ``shadow_link`` is blocked only by the shapes listed (and by the surfaces of the
other area lights, which are lights, not shapes).  Both modes are sums over lights before the classic
clamp (docs/model.md §2, §3), so :func:`shade_linked` evaluates the model as that sum:

    I = clamp( base + sum_j [j lights the point's shape] * term_j(occluders_j) )

- base: :func:`.shading.shade` of the scene without its lights but the area lights, dark (their
  radiance 0, so that their surfaces still block): the emission e, ka*A (classic), the DomeLight and
  the emissive surfaces (physical);
- term_j: ``shade`` of the scene with light j and the other area lights dark, no ambient, no
  environment, no emission
  (materials and shapes), the shapes cut to light j's shadow_link, at the points of the shapes it
  lights; the unclamped parts of docs/model.md §9 (classic: ambient, diffuse, specular; physical:
  diffuse, specular, extended) are summed.

The shadow epsilon is the whole scene's (a cut shape list would change ``scene_scale``).  Without
linking it is ``shade`` itself.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

import numpy as np

from ..model import BLACK, Light, Scene
from .caster import scene_scale
from .classic import TERMS
from .constants import SHADOW_EPS_REL
from .physical import PHYSICAL_TERMS
from .shading import shade

__all__ = ["has_links", "shade_linked", "dark_light"]


def has_links(scene: Scene) -> bool:
    """Whether a light of ``scene`` lights, or is shadowed by, fewer than every shape."""
    return any(l.light_link is not None or l.shadow_link is not None for l in scene.lights)


def dark_light(light: Light) -> Light:
    """``light`` with nothing to add: colours and radiance 0 (its surface, if any, still blocks)."""
    area = None if light.area is None else replace(light.area, radiance=BLACK)
    return replace(light, color=BLACK, ambient=BLACK, diffuse=None, specular=None, area=area)


def _dark_material(m):
    return replace(m, emission=BLACK) if m.has_emission else m


def shade_linked(scene: Scene, P: np.ndarray, N: np.ndarray, mat: np.ndarray, shape_ids: Optional[np.ndarray], *,
                 mode: str, with_error: bool = False, terms: bool = False, shadow_epsilon: Optional[float] = None,
                 **kw):
    """:func:`.shading.shade` at points P (K, 3), normals N, material ids ``mat`` (into
    ``scene.materials``) on the shapes ``shape_ids`` (K,) (into ``scene.shapes``), with the lights'
    links honoured (module docstring).  Returns what ``shade`` returns for ``with_error`` / ``terms``."""
    if not has_links(scene) or shape_ids is None:
        return shade(scene, P, N, mat, mode=mode, with_error=with_error, terms=terms,
                     shadow_epsilon=shadow_epsilon, **kw)
    eps = SHADOW_EPS_REL * scene_scale(scene) if shadow_epsilon is None else float(shadow_epsilon)
    mats = scene.materials
    names = TERMS if mode == "classic" else PHYSICAL_TERMS
    # a dark delta light adds nothing and blocks nothing: only the area lights stay, dark, as occluders
    dark = [dark_light(l) if l.area is not None else None for l in scene.lights]
    base = shade(replace(scene, lights=tuple(d for d in dark if d is not None)), P, N, mat, materials=mats,
                 mode=mode, terms=True, with_error=True, shadow_epsilon=eps, **kw)
    parts = {k: np.array(base[k]) for k in base if k not in ("total", "error")}
    err = np.array(base["error"])
    dark_mats = tuple(_dark_material(m) for m in mats)
    dark_shapes = tuple(replace(s, material=_dark_material(s.material)) for s in scene.shapes)
    lm = replace(scene.light_model, ambient=BLACK, environment=None)
    sid = np.asarray(shape_ids, np.int64).reshape(-1)
    for j, light in enumerate(scene.lights):
        at = np.arange(P.shape[0]) if light.light_link is None else \
            np.nonzero(np.isin(sid, np.fromiter(light.light_link, np.int64, len(light.light_link))))[0]
        if at.size == 0:
            continue
        shapes = dark_shapes if light.shadow_link is None else \
            tuple(s for i, s in enumerate(dark_shapes) if i in light.shadow_link)
        others = tuple(d for k, d in enumerate(dark) if d is not None and k != j)
        one = replace(scene, lights=(light,) + others, shapes=shapes, light_model=lm)
        sub = {k: (v[at] if isinstance(v, np.ndarray) and v.shape[:1] == (P.shape[0],) else v) for k, v in kw.items()}
        res = shade(one, P[at], N[at], mat[at], materials=dark_mats, mode=mode, terms=True, with_error=True,
                    shadow_epsilon=eps, **sub)
        for k in res:
            if k in ("total", "error", "emission"):
                continue
            parts.setdefault(k, np.zeros_like(err))[at] += res[k]
        err[at] += res["error"]
    total = sum(parts[k] for k in parts)
    if mode == "classic" and scene.light_model.clamp:
        total = np.clip(total, 0.0, 1.0)
    if terms:
        out = {"total": total, **{k: parts[k] for k in names if k in parts},
               **{k: v for k, v in parts.items() if k not in names}}
        return {**out, "error": err} if with_error else out
    return (total, err) if with_error else total
