"""Light linking in the Mitsuba scene: link classes of shapes and link masks of lights (docs/model.md §4.2).

``phong_local`` and ``phong_direct`` honour ``Light.light_link`` per shape: the shapes that the same
linked lights light form one *link class* c (0, 1, ...), whose BSDF (a copy of the shape's material
per class) carries ``link_class`` = c; a linked light's emitter carries ``link_mask`` = sum of 2^c over
the classes it lights, so the kernels test one bit (:func:`phong_plugin.light_loop.linked_here`).
A mask's bits are float32-exact integers: at most :data:`phong_plugin.light_params.LINK_CLASSES`
classes.

- :func:`link_classes` -- (class per shape, mask per light), or None when no light is linked or the
  classes do not fit (the render then lights every shape with every light: coverage names it).
"""
from __future__ import annotations

from typing import Optional

from ..model import Scene

__all__ = ["link_classes", "LINK_CLASSES", "LINKABLE", "renders_links"]

#: Link classes a light's link_mask can address (phong_plugin.light_params.LINK_CLASSES).
LINK_CLASSES = 24
#: The emitters that take a link_mask: the delta lights of phong_local and phong_direct (an area light's
#: or a DistantLight cone's Monte Carlo render through Mitsuba's integrators has no per-shape mask).
LINKABLE = ("phong_point", "phong_spot", "phong_directional")


def link_classes(scene: Scene) -> Optional[tuple[list[int], list[Optional[float]]]]:
    """(link class of each shape of ``scene.shapes``, link_mask of each light or None for an unlinked
    light), or None when no light has a ``light_link`` or more than :data:`LINK_CLASSES` classes arise."""
    linked = [j for j, l in enumerate(scene.lights) if l.light_link is not None]
    if not linked:
        return None
    signature = [tuple(j for j in linked if i in scene.lights[j].light_link) for i in range(len(scene.shapes))]
    classes: dict[tuple, int] = {}
    for sig in signature:
        classes.setdefault(sig, len(classes))
    if len(classes) > LINK_CLASSES:
        return None
    masks: list[Optional[float]] = [None] * len(scene.lights)
    for j in linked:
        masks[j] = float(sum(1 << c for sig, c in classes.items() if j in sig))
    return [classes[s] for s in signature], masks


def renders_links(scene: Scene) -> bool:
    """Whether the build gives the kernels the scene's light links (:func:`link_classes` is not None)."""
    return link_classes(scene) is not None
