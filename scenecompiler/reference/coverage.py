"""What the float64 reference does not model: the ``left_out`` list of a validation (docs/model.md §5).

- :func:`left_out` -- one line per light, emissive surface, environment or light feature that lights
  the image but that the reference cannot evaluate; empty when the reference covers everything.

A validation with anything left out is INCOMPLETE, never PASS (:mod:`scenecompiler.record`).
This module is the one place that knows what the reference covers: the validation renders only the
covered part (:func:`scenecompiler.validate.physical_validation_scene`) and the status names the rest.
"""
from __future__ import annotations

from ..model import Scene

__all__ = ["left_out", "LIGHT_FEATURES_NOT_MODELLED"]

#: USD light attributes whose light the model does not represent in either mode: a light
#: carrying one of them is not fully in the reference.
LIGHT_FEATURES_NOT_MODELLED = {
    "inputs:shaping:ies:file": "IES profile",
    "inputs:texture:file": "light texture",
    "DomeLight": "textured DomeLight",
    "DomeLight_1": "textured DomeLight",
    "inputs:angle": "DistantLight angular size",
}


def left_out(scene: Scene, mode: str) -> list[str]:
    """What lights ``scene`` in ``mode`` but is not in the float64 reference (one readable line each).

    Both modes: light features the model ignores (an IES profile, a light texture, a textured
    DomeLight, a DistantLight's angle). Physical mode also: USD area lights and the DomeLight
    environment (the direct-lighting reference sums delta lights only) and the light emissive
    surfaces cast on other surfaces (emission is compared where the camera sees it).
    """
    out = [f"{i.prim_path}: {LIGHT_FEATURES_NOT_MODELLED[i.feature]} ({i.feature}): {i.reason}"
           for i in scene.ignored if i.feature in LIGHT_FEATURES_NOT_MODELLED]
    if mode == "physical":
        out += [f"{l.prim_path}: {l.area.kind} area light (the reference sums delta lights only)"
                for l in scene.lights if l.area is not None]
        if any(c != 0 for c in scene.light_model.ambient):
            out.append("DomeLight environment (not in the direct-lighting reference)")
        if any(m.has_emission for m in scene.materials):
            out.append("light cast by emissive surfaces on other surfaces (emission is compared where the "
                       "camera sees it)")
    return out
