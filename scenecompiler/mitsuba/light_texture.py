"""A textured RectLight's emitter (docs/model.md §4.2): Mitsuba's ``area`` with a bitmap radiance.

The image is decoded by Mitsuba (``mi.Bitmap``; 8-bit files as sRGB, the rest raw), multiplied by L
per channel and handed over as a linear ``bitmap`` (bilinear, clamped).  Mitsuba's ``rectangle``
has uv = ((x + 1) / 2, (y + 1) / 2) over its local [-1, 1]^2 (x along the light's X, y along its Y)
and the bitmap's v = 0 is the image's first (top) row, so the image turned by 180 degrees (the
lookup 1 - uv) puts its min corner (column 0, row 0) at the light's (+X, +Y) and its max corner at
(-X, -Y).  (A ``to_uv`` of 1 - uv would do the same for the lookup, but Mitsuba's ``area`` emitter
samples positions from the bitmap's distribution without it.)
"""
from __future__ import annotations

import numpy as np

from ..model import AreaSource

__all__ = ["textured_rect_emitter"]


def textured_rect_emitter(a: AreaSource) -> dict:
    """The ``area`` emitter dict of the textured RectLight ``a`` (``a.texture`` set)."""
    import mitsuba as mi
    bmp = mi.Bitmap(a.texture.file)
    bmp.set_srgb_gamma(a.texture.color_space == "sRGB")
    img = np.array(bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False),
                   dtype=np.float32).reshape(bmp.height(), bmp.width(), 3)
    # the image turned by 180 degrees stands for to_uv = 1 - uv: the emitter samples positions from the
    # bitmap's own distribution, which does not see a to_uv transform
    img = img[::-1, ::-1] * np.asarray(a.radiance, np.float32)
    return {"type": "area", "radiance": {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(img)),
                                         "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"}}
