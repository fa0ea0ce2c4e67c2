"""What the float64 reference models, and what it leaves out (docs/model.md §5).

docs/model.md §5: a validation compares the render with the reference over everything that lights
the image; whatever contributes light but is not in the reference makes the result INCOMPLETE and
must be named.  This module is the one place that knows the reference's coverage:

- :func:`left_out` -- one human-readable item per light, emissive surface, environment or light
  feature that lights the image but that the reference does not model (empty: it models all).
- :func:`extended_sources` -- the lights the reference integrates (area lights, DistantLights with
  angle > 0, the DomeLight environment and the emissive surfaces in physical mode): modelled, but a render of them is a
  Monte Carlo estimate, to be compared statistically (docs/model.md §5).

Modelled (docs/model.md §2-§4): point, spot (cone angle, focus, softness), directional lights;
in physical mode RectLight, DiskLight, SphereLight (radius > 0), CylinderLight, DistantLight with
angle, a DomeLight (constant, or a latlong image: Pillow's formats, EXR, HDR), textured RectLights, the emitting surfaces of area lights and emissive materials as the
camera sees them, the light emissive surfaces cast on other surfaces (:mod:`.emissive`), ShapingAPI cone, focus, softness and focusTint on every light, type C IES profiles and type B ones (as the type C grid hdEmbree converts them to).
Not modelled: IES profiles of photometric type A, textured RectLights with a cone or an IES profile, light links the render cannot honour
(:func:`unrendered_links`: the reference honours them, the render does not), DomeLights whose image the
reference cannot decode or in another layout than latlong, textured domes in classic mode, and the lights the compiler
itself leaves out (mesh and volume lights, unsupported light types that emit: ``Ignored.emits``).  Classic mode models area lights as point
lights at their centre by definition (docs/model.md §4.1), so they are not left out there.
"""
from __future__ import annotations

import os

from ..model import Light, Scene
from .environment import environment_readable
from .emissive import emitting_shapes

__all__ = ["left_out", "extended_sources", "unrendered_links", "LINK_CLASSES"]

_KIND_NAMES = {"sphere": "SphereLight", "rect": "RectLight", "disk": "DiskLight", "cylinder": "CylinderLight"}


def _name(light: Light) -> str:
    if light.area is not None:
        return f"{_KIND_NAMES.get(light.area.kind, 'area light')} <{light.prim_path}>"
    if light.kind == "directional":
        return f"DistantLight <{light.prim_path}>"
    return f"{'spot' if light.kind == 'spot' else 'point'} light <{light.prim_path}>"


def left_out(scene: Scene, mode: str) -> list[str]:
    """Items that light the image in ``mode`` ('classic' or 'physical') but are not in the reference."""
    items: list[str] = []
    physical = mode == "physical"
    for light in scene.lights:
        if light.ies_file and light.ies is None and light.kind != "directional":
            # type C and B profiles are modelled (docs/model.md §4.2); type A is not (a DistantLight's
            # shaping has no meaning at infinity: the reader notes it, nothing lights the image)
            items.append(f"{_name(light)} with an IES profile (shaping:ies:file {light.ies_file})")
    env = scene.light_model.environment
    if env is not None and (not physical or not environment_readable(env)):
        why = ("the classic model has no environment" if not physical else
               f"the reference cannot decode {os.path.basename(env.file)}")
        items.append(f"DomeLight <{env.prim_path}> with a latlong texture ({why})")
    for ig in scene.ignored:
        if ig.emits:
            # a light neither the render nor the reference has (a mesh light, an unsupported light type)
            items.append(f"{ig.feature} <{ig.prim_path}> ({ig.reason.split(';')[0]}: neither the render nor "
                         "the reference has its light)")
        elif ig.feature in ("DomeLight", "DomeLight_1"):
            items.append(f"DomeLight <{ig.prim_path}> with a latlong texture (inputs:texture:file)")
        elif ig.feature == "inputs:texture:file":
            items.append(f"RectLight <{ig.prim_path}> with a texture (inputs:texture:file)")
    items += unrendered_links(scene, mode)
    return items


#: Link classes the render's kernels can tell apart (a float32-exact bit mask: docs/model.md §4.2).
LINK_CLASSES = 24


def unrendered_links(scene: Scene, mode: str) -> list[str]:
    """The light and shadow links the reference honours but the render does not (docs/model.md §4.2):
    in physical mode those of the extended sources (area lights, DistantLights with an angle), whose
    Monte Carlo render goes through Mitsuba's integrators; shadow links only where shadows are traced;
    and every link when the shapes fall into more than :data:`LINK_CLASSES` classes."""
    physical = mode == "physical"
    shadows = physical or scene.light_model.shadows
    out: list[str] = []
    kinds = [("lightLink", "light_link")] + ([("shadowLink", "shadow_link")] if shadows else [])
    for light in scene.lights:
        extended = physical and (light.area is not None or (light.kind == "directional" and light.angle > 0.0))
        for usd, attr in kinds:
            if extended and getattr(light, attr) is not None:
                out.append(f"light linking of {_name(light)} (collection:{usd}): the Monte Carlo render of an "
                           "extended source lights and shadows every shape")
    for usd, attr in kinds:
        sets = [getattr(l, attr) for l in scene.lights]
        linked = [x for x in sets if x is not None]
        if linked:
            classes = {tuple(k for k, x in enumerate(linked) if i in x) for i in range(len(scene.shapes))}
            if len(classes) > LINK_CLASSES:
                out.append(f"light linking (collection:{usd}): {len(classes)} classes of shapes, more than the "
                           f"render's {LINK_CLASSES}")
    return out


def extended_sources(scene: Scene, mode: str) -> list[str]:
    """The modelled lights whose render is a Monte Carlo estimate (physical mode only)."""
    if mode != "physical":
        return []
    out = [_name(l) for l in scene.lights if l.area is not None or (l.kind == "directional" and l.angle > 0.0)]
    env = scene.light_model.environment
    if env is not None and environment_readable(env):
        out.append(f"DomeLight <{env.prim_path}> (latlong texture)")
    elif any(c != 0 for c in scene.light_model.ambient):
        out.append("DomeLight environment (constant)")
    out += [f"emissive surface <{s.prim_path}>" for s in emitting_shapes(scene)]
    return out
