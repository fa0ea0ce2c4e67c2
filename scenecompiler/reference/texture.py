"""Image textures in float64 (numpy and Pillow; never Mitsuba): decoding and the bilinear lookup.

Decoding (:func:`texels`): the file is read with Pillow; 8-bit channels are c / 255, 16-bit
greyscale c / 65535; greyscale is broadcast to RGB, a missing alpha is 1.  color_space 'sRGB'
applies the sRGB electro-optical transfer function (IEC 61966-2-1) to R, G, B (never alpha)::

    c <= 0.04045:  c / 12.92        else:  ((c + 0.055) / 1.055) ^ 2.4

then value = texel * scale + bias per RGBA channel, and the channel read ('rgb', or one of
r/g/b/a broadcast to RGB).  Rows are reordered so row 0 is the image's *bottom* row: USD's
texture coordinate t = 0 is the lower edge of the image.

Lookup (:func:`lookup`), the bilinear filter of Mitsuba's ``bitmap`` texture (drjit's
``Texture.eval``, texture_impl.h ``tex_eval``) written out for texture coordinates (s, t)::

    x = s * W - 0.5,  y = t * H - 0.5        (texel centres at integer + 0.5 in s * W)
    i = floor(x), j = floor(y), a = x - i, b = y - j
    value = (1-a)(1-b) T[j, i] + a(1-b) T[j, i+1] + (1-a) b T[j+1, i] + a b T[j+1, i+1]

with every integer texel index wrapped per axis first: repeat i mod W; clamp min(max(i, 0), W-1);
mirror m = i mod 2W, m if m < W else 2W - 1 - m (each period reflected, edge texels repeated);
black: texels outside [0, W) are 0 before scale and bias, i.e. the value ``bias`` after them
(OpenGL's clamp-to-border with a black border, what Hydra Storm shows for 'black').
"""
from __future__ import annotations

import threading
from typing import Optional

import numpy as np
from PIL import Image

from ..util.errors import SceneError
from ..model import Texture

_CHANNEL = {"r": 0, "g": 1, "b": 2, "a": 3}
_cache: dict[Texture, np.ndarray] = {}
_lock = threading.Lock()


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1), float64."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _read_rgba(path: str) -> np.ndarray:
    """(H, W, 4) float64 in [0, 1], row 0 at the top of the file, straight from Pillow."""
    try:
        with Image.open(path) as im:
            mode = im.mode
            if mode.startswith("I;16"):
                g = np.asarray(im, dtype=np.float64) / 65535.0
                return np.dstack([g, g, g, np.ones_like(g)])
            if mode in ("P", "PA", "1"):
                im = im.convert("RGBA")
                mode = "RGBA"
            a = np.asarray(im, dtype=np.float64) / 255.0
    except (OSError, ValueError) as e:
        raise SceneError(f"texture cannot be read: {e}", file=path) from None
    if mode == "L":
        return np.dstack([a, a, a, np.ones_like(a)])
    if mode == "LA":
        return np.dstack([a[..., 0], a[..., 0], a[..., 0], a[..., 1]])
    if mode == "RGB":
        return np.dstack([a, np.ones(a.shape[:2])])
    if mode == "RGBA":
        return a
    raise SceneError(f"texture image mode {mode!r} is not supported", file=path)


def texels(tex: Texture) -> np.ndarray:
    """(H, W, 3) float64 values of ``tex`` (module docstring), row 0 = the image's bottom row; cached."""
    with _lock:
        hit = _cache.get(tex)
    if hit is not None:
        return hit
    a = _read_rgba(tex.file)
    if tex.color_space == "sRGB":
        a = np.concatenate([srgb_to_linear(a[..., :3]), a[..., 3:]], axis=-1)
    a = a * np.asarray(tex.scale, np.float64) + np.asarray(tex.bias, np.float64)
    if tex.channel == "rgb":
        out = a[..., :3]
    else:
        c = _CHANNEL[tex.channel]
        out = np.repeat(a[..., c:c + 1], 3, axis=-1)
    out = np.ascontiguousarray(out[::-1])
    out.setflags(write=False)
    with _lock:
        _cache[tex] = out
    return out


def border_value(tex: Texture) -> np.ndarray:
    """The value outside a 'black' axis: 0 * scale + bias for the channel read."""
    b = np.asarray(tex.bias, np.float64)
    return b[:3] if tex.channel == "rgb" else np.repeat(b[_CHANNEL[tex.channel]], 3)


def _wrap(i: np.ndarray, n: int, mode: str) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """(wrapped index in [0, n), inside mask for 'black' else None)."""
    if mode == "repeat":
        return np.mod(i, n), None
    if mode == "clamp":
        return np.clip(i, 0, n - 1), None
    if mode == "mirror":
        m = np.mod(i, 2 * n)
        return np.where(m < n, m, 2 * n - 1 - m), None
    if mode == "black":
        inside = (i >= 0) & (i < n)
        return np.clip(i, 0, n - 1), inside
    raise SceneError(f"unknown texture wrap mode {mode!r}")


def bilinear(T: np.ndarray, x: np.ndarray, y: np.ndarray, wrap_s: str = "clamp", wrap_t: str = "clamp",
             border: Optional[np.ndarray] = None) -> np.ndarray:
    """Bilinear value (K, 3) of the texels ``T`` (H, W, 3) at continuous texel coordinates x (columns)
    and y (rows), each (K,), texel centres at integers: the four nearest centres weighted by
    (1 - a)(1 - b), ..., a b with a = x - floor(x), b = y - floor(y); indices outside the image follow
    ``wrap_s`` / ``wrap_t`` (:func:`_wrap`), ``border`` where a 'black' axis leaves the image."""
    h, w = T.shape[:2]
    i0 = np.floor(x)
    j0 = np.floor(y)
    a = (x - i0)[:, None]
    b = (y - j0)[:, None]
    i0 = i0.astype(np.int64)
    j0 = j0.astype(np.int64)
    out = np.zeros((np.shape(x)[0], 3))
    for di, wi in ((0, 1.0 - a), (1, a)):
        ii, ins_i = _wrap(i0 + di, w, wrap_s)
        for dj, wj in ((0, 1.0 - b), (1, b)):
            jj, ins_j = _wrap(j0 + dj, h, wrap_t)
            v = T[jj, ii]
            inside = ins_i if ins_j is None else (ins_j if ins_i is None else ins_i & ins_j)
            if inside is not None:
                v = np.where(inside[:, None], v, border)
            out += wi * wj * v
    return out


def lookup(tex: Texture, uv: np.ndarray) -> np.ndarray:
    """Bilinear value of ``tex`` at texture coordinates ``uv`` (K, 2) -> (K, 3) float64 (module docstring)."""
    T = texels(tex)
    h, w = T.shape[:2]
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(uv)):
        raise SceneError("texture coordinates are NaN or infinite at a textured hit (no texcoords there?)")
    return bilinear(T, uv[:, 0] * w - 0.5, uv[:, 1] * h - 0.5, tex.wrap_s, tex.wrap_t, border_value(tex))
