"""Textured RectLights in the float64 reference (docs/model.md §4.2): L times the texel.

The image lies on the rectangle with its min corner (column 0, row 0: the first row of the file,
the image's top) at the light's (+X, +Y) corner and its max corner at (-X, -Y), so that the image
reads the right way round from the side the light emits to (its -Z).  At a point q of the light,
with (x, y) = q in the light's frame (metres, the centre at 0; width w along X, height h along Y)::

    a = 0.5 - x / w,   b = 0.5 - y / h        (0..1 across the image, b from the top row)
    col = a * W - 0.5, row = b * H - 0.5      bilinear between texel centres, clamped at the edges

Texels: 8-bit images decoded with the sRGB transfer function (the reader's color_space), 16-bit and
float images as they are; EXR and HDR by :mod:`.hdr_images`, the rest by :mod:`.texture` (Pillow).
"""
from __future__ import annotations

import functools
import os

import numpy as np

from ..model import Texture
from . import texture as _texture
from .hdr_images import is_hdr_image, read_hdr_rgb

__all__ = ["light_texels", "rect_texture_at", "textured_rect_nodes", "PANELS_PER_ORDER"]


@functools.lru_cache(maxsize=16)
def _cached(file: str, color_space: str, _stamp) -> np.ndarray:
    if is_hdr_image(file):
        a = read_hdr_rgb(file)
    else:
        a = np.ascontiguousarray(_texture.texels(Texture(file=file, color_space=color_space))[::-1])
    a.setflags(write=False)
    return a


def light_texels(tex: Texture) -> np.ndarray:
    """(H, W, 3) float64 linear texels, row 0 = the image's top row."""
    try:
        stamp = os.path.getmtime(tex.file)
    except OSError:
        stamp = None
    return _cached(tex.file, tex.color_space, stamp)


def rect_texture_at(tex: Texture, frame: np.ndarray, width: float, height: float, q: np.ndarray) -> np.ndarray:
    """The texel (..., 3) at the points q (..., 3) of the RectLight with 4x4 ``frame`` (module docstring)."""
    img = light_texels(tex)
    H, W = img.shape[:2]
    q = np.asarray(q, np.float64)
    lead = q.shape[:-1]
    F = np.asarray(frame, np.float64)
    loc = (q.reshape(-1, 3) - F[:3, 3]) @ F[:3, :3]    # R^T (q - c): R's columns are the light's axes
    a = 0.5 - loc[:, 0] / width
    b = 0.5 - loc[:, 1] / height
    # clamped at the edges: the texel centres nearest the rectangle's border hold to its edge
    val = _texture.bilinear(img, a * W - 0.5, b * H - 0.5)
    return val.reshape(lead + (3,))


#: at most PANELS_PER_ORDER * n panels per axis at order n (:func:`textured_rect_nodes`)
PANELS_PER_ORDER = 4


def _panels(img: np.ndarray, axis: int, max_panels: int) -> np.ndarray:
    """Breaks in [0, 1] across one axis of the image (axis 1: columns, 0: rows): the texel centres
    where the bilinear interpolant has a kink (its slope changes: a non-zero second difference, and
    the first and last centres, past which it is clamped), merged to at most ``max_panels`` panels."""
    n = img.shape[axis]
    centres = (np.arange(n) + 0.5) / n
    if n > 2:
        d2 = np.abs(np.diff(img, n=2, axis=axis))
        other = tuple(k for k in range(img.ndim) if k != axis)
        kink = np.concatenate([[True], np.max(d2, axis=other) > 0.0, [True]])
    else:
        kink = np.ones(n, bool)
    b = np.unique(np.concatenate([[0.0], centres[kink], [1.0]]))
    if b.size - 1 > max_panels:
        b = b[np.unique(np.round(np.linspace(0, b.size - 1, max_panels + 1)).astype(int))]
    return b


def textured_rect_nodes(tex: Texture, width: float, height: float, n: int):
    """(pos (M, 3), normal (M, 3), dA (M,)) on the light's rectangle (its frame, -Z normal): Gauss-Legendre
    on every panel between the texel centres where the interpolant has a kink (a = 0.5 - x / w across
    X, b = 0.5 - y / h across Y: :func:`_panels`), so that they fall on panel edges: n // 2 nodes per
    panel with up to n panels on an axis, else 2 (at most PANELS_PER_ORDER * n panels, neighbours
    merged beyond); the rule at 2n refines the rule at n, as :func:`.quadrature.rect`'s does."""
    img = light_texels(tex)
    n = int(n)

    def axis(k: int, size: float):
        b = _panels(img, k, PANELS_PER_ORDER * n)
        q = max(2, n // 2) if b.size - 1 <= n else 2
        g, gw = np.polynomial.legendre.leggauss(q)
        g, gw = 0.5 * (g + 1.0), 0.5 * gw
        t = (b[:-1, None] + (b[1:] - b[:-1])[:, None] * g[None, :]).ravel()
        wt = ((b[1:] - b[:-1])[:, None] * gw[None, :]).ravel()
        return (0.5 - t) * size, wt * size    # a = 0.5 - x / size  ->  x = (0.5 - a) size
    xs, wx = axis(1, width)
    ys, wy = axis(0, height)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pos = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=-1)
    nrm = np.broadcast_to(np.array([0.0, 0.0, -1.0]), pos.shape)
    return pos, nrm, np.outer(wx, wy).ravel()
