"""The arbiter's own texel lookup of a textured RectLight (docs/model.md §4.2), float64.

The emitted radiance at a point q of the light is L times the texel there.  With (x, y) = q in the
light's frame (its centre at 0; width w along its X, height h along its Y), the image's first texel
(column 0 of its top row) at the light's (+X, +Y) corner:

    col = (0.5 - x / w) W - 0.5,   row = (0.5 - y / h) H - 0.5 from the top row,

bilinear between texel centres, clamped at the edges.  Texels by Pillow: 8-bit images decoded with
the sRGB transfer function (the Texture's color_space), 16-bit ones as they are.  EXR and HDR images
are not read here (:mod:`.coverage` leaves such scenes undecided).
"""
from __future__ import annotations

import os
from typing import Optional

import numpy as np

from ..model import AreaSource, Texture
from ..util.errors import SceneError

__all__ = ["rect_texel", "readable", "read_texels"]

_TEXELS: dict[tuple[str, str], np.ndarray] = {}
_HDR = (".exr", ".hdr")


def _srgb_decode(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def readable(tex: Texture) -> bool:
    """Whether this module reads the texture's image (not an EXR or HDR file)."""
    return os.path.splitext(tex.file)[1].lower() not in _HDR


def read_texels(file: str, color_space: str, what: str, prim: Optional[str] = None) -> np.ndarray:
    """(H, W, 3) linear texels of an 8- or 16-bit image (Pillow), row 0 its top row, cached per file and
    colour space; an unreadable file is a SceneError naming ``what`` (the rect light's texture, the
    dome image).  The one decoder of the arbiter's textured lights and domes."""
    key = (file, color_space)
    if key not in _TEXELS:
        from PIL import Image
        try:
            with Image.open(file) as im:
                bits16 = im.mode in ("I;16", "I;16B", "I", "I;16L")
                a = np.asarray(im if bits16 else im.convert("RGB"), float)
        except (OSError, ValueError) as e:
            raise SceneError(f"the arbiter cannot read {what} ({e})", file=file, prim=prim) from e
        a = a / (65535.0 if bits16 else 255.0)
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
        _TEXELS[key] = _srgb_decode(a) if color_space == "sRGB" else a
    return _TEXELS[key]


def _texels(tex: Texture) -> np.ndarray:
    return read_texels(tex.file, tex.color_space, "the rect light's texture")


def rect_texel(area: AreaSource, q: np.ndarray) -> np.ndarray:
    """(..., 3) the texel of ``area``'s texture at points q (..., 3) of the light (module docstring)."""
    tex = _texels(area.texture)
    H, W = tex.shape[:2]
    M = np.asarray(area.to_world, float)
    X, Y = M[:3, 0] / np.linalg.norm(M[:3, 0]), M[:3, 1] / np.linalg.norm(M[:3, 1])
    d = np.asarray(q, float) - M[:3, 3]
    col = (0.5 - (d @ X) / area.width) * W - 0.5
    row = (0.5 - (d @ Y) / area.height) * H - 0.5
    col, row = np.clip(col, 0.0, W - 1.0), np.clip(row, 0.0, H - 1.0)
    c0, r0 = np.minimum(np.floor(col).astype(np.int64), W - 1), np.minimum(np.floor(row).astype(np.int64), H - 1)
    c1, r1 = np.minimum(c0 + 1, W - 1), np.minimum(r0 + 1, H - 1)
    fc, fr = (col - c0)[..., None], (row - r0)[..., None]
    return ((1 - fc) * (1 - fr) * tex[r0, c0] + fc * (1 - fr) * tex[r0, c1] + (1 - fc) * fr * tex[r1, c0]
            + fc * fr * tex[r1, c1])
