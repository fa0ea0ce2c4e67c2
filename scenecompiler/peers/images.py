"""Reading another renderer's images as linear radiance (docs/peers.md "Units").

- :func:`read_linear` -- an image file as (H, W, 3) float64, no tonemapping: OpenEXR through the
  ASWF ``OpenEXR`` bindings (the ``peers`` extra), else (and for Radiance HDR and PFM) through
  Mitsuba's ``Bitmap``; 8-bit PNG/JPEG are decoded from sRGB to linear (a display image: a weak
  basis for a comparison, said by the caller).

A file that cannot be read is a :class:`~scenecompiler.util.errors.SceneError` naming it.
"""
from __future__ import annotations

import os

import numpy as np

from ..util.errors import SceneError

__all__ = ["read_linear", "DISPLAY_FORMATS"]

#: Formats that hold display-referred (sRGB-encoded, 8-bit) values, not linear radiance.
DISPLAY_FORMATS = (".png", ".jpg", ".jpeg")


def _rgb(a: np.ndarray, path: str) -> np.ndarray:
    a = np.asarray(a, np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] < 1:
        raise SceneError(f"image has shape {a.shape}, not (H, W, C)", file=path)
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    return a[..., :3]


def _read_exr(path: str) -> np.ndarray:
    import OpenEXR
    with OpenEXR.File(path) as f:
        ch = f.channels()
        for name in ("RGBA", "RGB"):
            if name in ch:
                return _rgb(ch[name].pixels, path)
        if all(c in ch for c in "RGB"):
            return np.stack([np.asarray(ch[c].pixels, np.float64) for c in "RGB"], axis=-1)
        if "Y" in ch:
            return _rgb(ch["Y"].pixels, path)
    raise SceneError(f"EXR without R, G, B (or Y) channels: {', '.join(sorted(ch))}", file=path)


def _read_bitmap(path: str) -> np.ndarray:
    from ..mitsuba.variants import set_variant
    set_variant("auto")
    import mitsuba as mi
    bmp = mi.Bitmap(path)
    linear = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    return _rgb(np.array(linear), path)


def read_linear(path: str | os.PathLike) -> np.ndarray:
    """``path`` as (H, W, 3) float64 linear values, row 0 at the top (module docstring)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SceneError("image file not found", file=path)
    try:
        if path.lower().endswith(".exr"):
            try:
                return _read_exr(path)
            except ImportError:
                pass   # without the peers extra: Mitsuba reads EXR too
        return _read_bitmap(path)
    except SceneError:
        raise
    except Exception as e:   # a corrupt or unsupported file: one line, naming it
        raise SceneError(f"cannot read image: {' '.join(str(e).split())[:200]}", file=path) from None
