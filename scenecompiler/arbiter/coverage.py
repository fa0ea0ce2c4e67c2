"""The features of a scene the arbiter does not model (docs/arbiter.md "What it leaves undecided").

Where a scene has one, the arbiter's estimate leaves part of the light out, so its disagreement
with a side would blame that side for the arbiter's own omission: its verdict is then
``undecided`` and its notes name the feature (docs/model.md §4.2):

- an IES profile (``shaping:ies:file``) of photometric type A (the model holds no table; type B arrives as a type C grid);
- a textured RectLight whose image is an EXR or HDR file (:mod:`.light_texture` reads the others).
"""
from __future__ import annotations

from ..model import Scene
from .light_texture import readable

__all__ = ["unmodelled", "unmodelled_notes"]


def unmodelled(scene: Scene) -> list[str]:
    """The names of the features of ``scene`` that the arbiter does not model (module docstring)."""
    out: list[str] = []
    if any(l.ies_file and l.ies is None for l in scene.lights):
        out.append("IES profiles of photometric type A")
    if any(l.area is not None and l.area.texture is not None and not readable(l.area.texture) for l in scene.lights):
        out.append("textured RectLights of EXR or HDR images")
    return out


def unmodelled_notes(scene: Scene) -> list[str]:
    """One note per feature of :func:`unmodelled`: "the arbiter does not model <feature>: ..."."""
    return [f"the arbiter does not model {f}: undecided, it blames neither side" for f in unmodelled(scene)]
