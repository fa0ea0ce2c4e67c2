"""A UsdLux light's IES profile and a RectLight's texture (docs/model.md §4.2).

:func:`read_ies_shaping`: ShapingAPI's IES inputs -> :class:`scenecompiler.ies.IESShaping`.

Reads ``inputs:shaping:ies:file`` (an IESNA LM-63 file, parsed by :func:`scenecompiler.ies.read_ies`),
``inputs:shaping:ies:angleScale`` (> -1: the profile's vertical angle is
180 - (180 - theta) / (1 + angleScale), UsdLux's rule as hdEmbree applies it)
and ``inputs:shaping:ies:normalize``, and keeps the light's rotation, whose -Z is vertical angle 0
and whose +X is horizontal angle 0 (+Y: 90 degrees).  A file that does not resolve is a warning (as
a missing texture is; the light is listed as left out of the reference); a file that cannot be read
or parsed is a one-line :class:`SceneError` naming the USD file, the prim, the attribute and the file.
Type B files arrive as the type C grid converted from them (:mod:`scenecompiler.ies_type_b`); type A
is recorded as ignored (left out: docs/ies.md "Type A").
"""
from __future__ import annotations

import os
from typing import Optional

import numpy as np
from pxr import Usd

from ..util.errors import SceneError
from ..ies import TYPE_A, IESShaping, read_ies
from ..model import Texture
from .context import ReadContext

__all__ = ["read_ies_shaping", "rect_texture", "IES_FILE"]

IES_FILE = "inputs:shaping:ies:file"
_SCALE, _NORMALIZE = "inputs:shaping:ies:angleScale", "inputs:shaping:ies:normalize"


def read_ies_shaping(ctx: ReadContext, prim: Usd.Prim, value, rotation: np.ndarray) -> Optional[IESShaping]:
    """The light's IES shaping, or None when ``value`` (the authored asset) is empty.

    ``rotation``: the light's 3x3 rotation (light -> world, column-vector convention)."""
    if not value or not str(getattr(value, "path", "") or ""):
        return None
    resolved = str(getattr(value, "resolvedPath", "") or "")
    if not resolved or not os.path.isfile(resolved):
        # as a missing texture: a warning, and the light without its profile (listed as left out)
        ctx.ignore(prim, IES_FILE, f"IES file @{value.path}@ not found; the light has no profile")
        return None
    try:
        profile = read_ies(resolved)
    except SceneError as e:
        raise ctx.error(f"{e.file}: {e.message}", prim, IES_FILE) from None
    scale = ctx.get(prim, _SCALE, legacy=_SCALE[len("inputs:"):])
    scale = 0.0 if scale is None else float(scale)
    if not (scale > -1.0 and np.isfinite(scale)):
        raise ctx.error(f"angleScale must be > -1 (1 + angleScale divides the angle from the vertical 180), got {scale:g}",
                        prim, _SCALE)
    normalize = bool(ctx.get(prim, _NORMALIZE, legacy=_NORMALIZE[len("inputs:"):]) or False)
    if profile.photometric_type == TYPE_A:
        ctx.ignore(prim, IES_FILE, "photometric type A profiles are not modelled (types B and C only)")
        return None
    frame = tuple(tuple(float(x) for x in row) for row in np.asarray(rotation, np.float64)[:3, :3])
    return IESShaping(profile, angle_scale=scale, normalize=normalize, frame=frame)


_EIGHT_BIT = (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".gif")


def rect_texture(ctx: ReadContext, prim: Usd.Prim, value, shaped: bool = False) -> Optional[Texture]:
    """A RectLight's ``inputs:texture:file`` as a :class:`Texture` (clamped; 8-bit images sRGB, others
    raw), or None: not authored, not found (a warning), or on a shaped light (ShapingAPI cone or IES:
    the texture is ignored with a note, the render's shaped emitter has no texture)."""
    if not value or not str(getattr(value, "path", "") or ""):
        return None
    resolved = str(getattr(value, "resolvedPath", "") or "")
    if not resolved or not os.path.isfile(resolved):
        ctx.ignore(prim, "inputs:texture:file", f"textured rect light: @{value.path}@ not found; the light is "
                   "untextured")
        return None
    if shaped:
        ctx.ignore(prim, "inputs:texture:file", "textured rect light with ShapingAPI: the texture is ignored")
        return None
    space = "sRGB" if os.path.splitext(resolved)[1].lower() in _EIGHT_BIT else "raw"
    return Texture(file=os.path.abspath(resolved), wrap_s="clamp", wrap_t="clamp", color_space=space)
