"""The textured dome of the physical reference: the radiance of a latlong environment texture
(docs/model.md §4.2, the DomeLight), and what an escaping ray sees.

:func:`environment_lookup` is scale * texel(w) with v = R^T w, u = atan2(v.x, -v.z) / 2 pi (column
u W - 0.5, periodic) and row acos(v.y) / pi (H - 1) from the top, bilinear; :func:`escaped_radiance`
is A + that lookup (the dome's constant radiance A plus its texture, when readable).
"""
from __future__ import annotations

import functools
import math
import os

import numpy as np

from ..util.errors import SceneError
from ..model import Environment, Scene, Texture
from . import texture
from .hdr_images import is_hdr_image, read_hdr_rgb


def _env_texels(env: Environment) -> np.ndarray:
    """(H, W, 3) linear texels, row 0 = the image's top row (the +Y pole of the dome); EXR and HDR by
    :mod:`.hdr_images` (OpenEXR's reader, our RGBE decoder), other formats by Pillow."""
    if is_hdr_image(env.file):
        try:
            stamp = os.path.getmtime(env.file)
        except OSError:
            stamp = None   # read_hdr_rgb names the file
        return _hdr_texels(env.file, stamp)
    return texture.texels(Texture(file=env.file, color_space=env.color_space))[::-1]


@functools.lru_cache(maxsize=8)
def _hdr_texels(path: str, _stamp) -> np.ndarray:
    a = read_hdr_rgb(path)
    a.setflags(write=False)
    return a


def environment_readable(env: Environment) -> bool:
    """Whether the reference can decode the dome's image (Pillow's formats, EXR, HDR)."""
    try:
        _env_texels(env)
    except SceneError:
        return False
    return True


def environment_lookup(env: Environment, dirs: np.ndarray) -> np.ndarray:
    """scale * texel(w) for world directions ``dirs`` (..., 3): the latlong lookup of model.Environment
    (u = atan2(v.x, -v.z) / 2 pi, column u W - 0.5 periodic; row acos(v.y) / pi (H - 1) from the top;
    bilinear), v = R^T w."""
    tex = _env_texels(env)
    h, w = tex.shape[:2]
    R = np.asarray(env.to_world, np.float64)
    d = np.asarray(dirs, np.float64)
    lead = d.shape[:-1]
    v = d.reshape(-1, 3) @ R                                   # R^T w, row vectors
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    u = np.arctan2(v[:, 0], -v[:, 2]) / (2.0 * math.pi)
    u = u - np.floor(u)
    x = u * w - 0.5
    y = np.arccos(np.clip(v[:, 1], -1.0, 1.0)) / math.pi * (h - 1)
    x0 = np.floor(x)
    fx = (x - x0)[:, None]
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 1)
    fy = np.clip(y - y0, 0.0, 1.0)[:, None]
    y1 = np.minimum(y0 + 1, h - 1)
    val = ((1 - fx) * (1 - fy) * tex[y0, x0] + fx * (1 - fy) * tex[y0, x1]
           + (1 - fx) * fy * tex[y1, x0] + fx * fy * tex[y1, x1])
    return (val * np.asarray(env.scale, np.float64)).reshape(lead + (3,))


def escaped_radiance(scene: Scene, dirs: np.ndarray) -> np.ndarray:
    """What a ray escaping the scene along ``dirs`` (K, 3) sees in physical mode: the dome (A + texture)."""
    out = np.broadcast_to(np.asarray(scene.light_model.ambient, np.float64), np.shape(dirs)).copy()
    env = scene.light_model.environment
    if env is not None and environment_readable(env):
        out += environment_lookup(env, dirs)
    return out
