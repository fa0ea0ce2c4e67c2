"""Model materials -> Mitsuba BSDFs: the ``phong`` dict of a material and its ``bitmap`` textures
(docs/model.md §2, §4.2 "Textures")."""
from __future__ import annotations

from typing import Any, Optional

import numpy as np

from ..model import Material, Texture
from .values import rgb_dict


_MI_WRAP = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror", "black": "clamp"}
_CHANNEL = {"r": 0, "g": 1, "b": 2, "a": 3}


def texture_texels(tex: Texture) -> np.ndarray:
    """(H', W', 3) float32 linear texels of ``tex`` as Mitsuba's bitmap gets them (``raw=True``).

    Decoded by Mitsuba's own image reader and sRGB conversion (``mi.Bitmap``; the float64 reference
    uses Pillow and its own transfer function: two independent decoders), then: the channel read,
    value = texel * scale + bias (baked in: the bitmap has no bias; bilinear weights sum to 1, so
    baking before filtering equals applying after), rows flipped (USD's t = 0 is the image's bottom
    row, Mitsuba's v = 0 the bitmap's first row), and for a 'black' axis one border texel of value
    ``bias`` on both sides (clamp then reaches 0 * scale + bias outside, as OpenGL's clamp-to-border;
    :func:`texture_dict` shifts the uvs onto the inner texels).
    """
    import mitsuba as mi
    bmp = mi.Bitmap(tex.file)
    bmp.set_srgb_gamma(tex.color_space == "sRGB")
    # RGBA keeps alpha linear (Mitsuba never gamma-decodes alpha) and broadcasts greyscale to RGB
    a = np.array(bmp.convert(mi.Bitmap.PixelFormat.RGBA, mi.Struct.Type.Float32, srgb_gamma=False),
                 dtype=np.float32).reshape(bmp.height(), bmp.width(), 4)
    a = a * np.asarray(tex.scale, np.float32) + np.asarray(tex.bias, np.float32)
    bias = np.asarray(tex.bias, np.float32)
    if tex.channel == "rgb":
        a, bias = a[..., :3], bias[:3]
    else:
        c = _CHANNEL[tex.channel]
        a, bias = np.repeat(a[..., c:c + 1], 3, axis=2), np.repeat(bias[c:c + 1], 3)
    a = a[::-1]
    pad = ((1 if tex.wrap_t == "black" else 0,) * 2, (1 if tex.wrap_s == "black" else 0,) * 2, (0, 0))
    if any(p[0] for p in pad):
        out = np.empty((a.shape[0] + 2 * pad[0][0], a.shape[1] + 2 * pad[1][0], 3), np.float32)
        out[:] = bias
        out[pad[0][0]:out.shape[0] - pad[0][0], pad[1][0]:out.shape[1] - pad[1][0]] = a
        a = out
    return np.ascontiguousarray(a, dtype=np.float32)


def texture_dict(tex: Texture, cache: Optional[dict] = None) -> dict:
    """A Mitsuba ``bitmap`` texture for ``tex``: linear float32 data (:func:`texture_texels`),
    ``raw``, bilinear, the wrap mode ('black' = clamp on a border texel, ``to_uv`` mapping [0, 1]
    onto the inner texels: u' = (u W + 1) / (W + 2)).  ``cache``: texels per Texture, shared."""
    import mitsuba as mi
    if cache is not None and tex in cache:
        data = cache[tex]
    else:
        data = texture_texels(tex)
        if cache is not None:
            cache[tex] = data
    h, w = data.shape[:2]
    d: dict[str, Any] = {"type": "bitmap", "bitmap": mi.Bitmap(data), "raw": True, "filter_type": "bilinear",
                         "wrap_mode": _MI_WRAP[tex.wrap_s]}
    ps, pt = tex.wrap_s == "black", tex.wrap_t == "black"
    if ps or pt:
        iw, ih = w - 2 * ps, h - 2 * pt
        sx, sy = iw / w, ih / h
        m = [[sx, 0.0, ps / w], [0.0, sy, pt / h], [0.0, 0.0, 1.0]]
        d["to_uv"] = mi.ScalarTransform3f(m)
    return d


def material_dict(m: Material, *, two_sided: bool = False, textures: Optional[dict] = None) -> dict:
    """A ``phong`` BSDF; zero coefficients are left out (the plugin's default is 0).  A textured kd /
    ka becomes a ``bitmap`` texture (:func:`texture_dict`); ka following the same texture is left to
    the plugin's default (ambient_reflectance = diffuse_reflectance)."""
    d: dict[str, Any] = {"type": "phong", "diffuse_reflectance": rgb_dict(m.kd)}
    if m.kd_texture is not None:
        d["diffuse_reflectance"] = texture_dict(m.kd_texture, textures)
    if m.ka_texture is not None:
        if m.ka_texture != m.kd_texture:
            d["ambient_reflectance"] = texture_dict(m.ka_texture, textures)
    elif m.kd_texture is not None or tuple(m.ka) != tuple(m.kd):
        d["ambient_reflectance"] = rgb_dict(m.ka)
    if m.has_specular:
        d["specular_reflectance"] = rgb_dict(m.ks)
        d["exponent"] = float(m.exponent)
        d["lobe"] = m.lobe
    if m.has_emission:
        d["emission"] = rgb_dict(m.emission)
    if two_sided:
        d["two_sided"] = True
    return d
