"""Light linking in the Mitsuba scene: link classes of shapes and link masks of lights (docs/model.md §4.2).

``phong_local`` and ``phong_direct`` honour ``Light.light_link`` per shape: the shapes that the same
linked lights light form one *link class* c (0, 1, ...), whose BSDF (a copy of the shape's material
per class) carries ``link_class`` = c; a linked light's emitter carries ``link_mask`` = sum of 2^c over
the classes it lights, so the kernels test one bit (:func:`phong_plugin.light_loop.linked_here`).
A mask's bits are float32-exact integers: at most :data:`phong_plugin.light_params.LINK_CLASSES`
classes.

- :func:`link_classes` -- classes per shape and masks per light, or None when no light is linked or the
  classes do not fit (the render then lights every shape with every light: coverage names it).
  Shadow linking the same way: ``shadow_class`` on the BSDF, ``shadow_mask`` on the light; the
  kernels' shadow rays pass through the shapes whose bit is clear
  (:func:`phong_plugin.light_loop.linked_occluded`).
"""
from __future__ import annotations

from typing import Optional

from ..model import Scene

__all__ = ["link_classes", "bsdf_fields", "light_fields", "LINK_CLASSES", "LINKABLE", "renders_links"]

#: Link classes a light's link_mask can address (phong_plugin.light_params.LINK_CLASSES).
LINK_CLASSES = 24
#: The emitters that take a link_mask: the delta lights of phong_local and phong_direct (an area light's
#: or a DistantLight cone's Monte Carlo render through Mitsuba's integrators has no per-shape mask).
LINKABLE = ("phong_point", "phong_spot", "phong_directional")


def _classes(sets: list, n_shapes: int):
    """(class per shape, mask per light or None) for one kind of link; ``sets`` per light (None: all)."""
    linked = [j for j, x in enumerate(sets) if x is not None]
    if not linked:
        return None, [None] * len(sets)
    signature = [tuple(j for j in linked if i in sets[j]) for i in range(n_shapes)]
    classes: dict[tuple, int] = {}
    for sig in signature:
        classes.setdefault(sig, len(classes))
    if len(classes) > LINK_CLASSES:
        raise OverflowError
    masks: list[Optional[float]] = [None] * len(sets)
    for j in linked:
        masks[j] = float(sum(1 << c for sig, c in classes.items() if j in sig))
    return [classes[s] for s in signature], masks


def link_classes(scene: Scene) -> Optional[dict]:
    """The link data of ``scene`` for the build, or None when no light is linked or the classes do not
    fit in :data:`LINK_CLASSES` bits: ``link_class`` / ``shadow_class`` (per shape, or None when no
    light has that kind of link) and ``link_mask`` / ``shadow_mask`` (per light, None for a light
    without it).  Shadow classes are formed as link classes, from ``Light.shadow_link``."""
    n = len(scene.shapes)
    try:
        lc, lm = _classes([l.light_link for l in scene.lights], n)
        sc, sm = _classes([l.shadow_link for l in scene.lights], n)
    except OverflowError:
        return None
    if lc is None and sc is None:
        return None
    return {"link_class": lc, "shadow_class": sc, "link_mask": lm, "shadow_mask": sm}


def bsdf_fields(links: dict, i: int) -> dict:
    """The BSDF parameters of shape ``i`` (its classes), for :func:`link_classes`'s ``links``."""
    return {k: float(links[k][i]) for k in ("link_class", "shadow_class") if links[k] is not None}


def light_fields(links: dict, j: int) -> dict:
    """The emitter parameters of light ``j`` (its masks), for :func:`link_classes`'s ``links``."""
    return {k: links[k][j] for k in ("link_mask", "shadow_mask") if links[k][j] is not None}


def renders_links(scene: Scene) -> bool:
    """Whether the build gives the kernels the scene's light links (:func:`link_classes` is not None)."""
    return link_classes(scene) is not None
