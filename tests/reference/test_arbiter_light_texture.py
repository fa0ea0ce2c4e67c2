"""The arbiter's textured RectLight (scenecompiler/arbiter/light_texture.py, docs/model.md §4.2): the texel
(0, 0) (column 0 of the file's top row) at the light's (+X, +Y) corner, L times the texel both where the
camera sees the light and in the light it casts."""
from __future__ import annotations

import numpy as np
import pytest

from scenecompiler.arbiter.estimate import prepare, sample
from scenecompiler.arbiter.light_texture import rect_texel
from scenecompiler.model import AreaSource, Camera, Light, LightModel, Material, Rectangle, Scene, Texture

KD = 0.5
FLOOR = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(KD, KD, KD)))
# top row: red, green; bottom row: blue, white (8-bit: sRGB-decoded)
PIXELS = np.array([[[255, 0, 0], [0, 128, 0]], [[0, 0, 64], [255, 255, 255]]], np.uint8)
FRAME = ((1.0, 0, 0, 0.0), (0, 1.0, 0, 0.0), (0, 0, 1.0, 1.0), (0, 0, 0, 1.0))   # at z = 1, emitting down (-Z)


def _decode(c):
    c = np.asarray(c, float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _png(tmp_path, pixels) -> Texture:
    from PIL import Image
    path = str(tmp_path / "tex.png")
    Image.fromarray(pixels).save(path)
    return Texture(file=path, wrap_s="clamp", wrap_t="clamp", color_space="sRGB")


def _area(tex) -> AreaSource:
    return AreaSource("rect", (2.0, 2.0, 2.0), FRAME, width=1.0, height=0.5, texture=tex)


@pytest.mark.parametrize("x, y, texel", [(0.25, 0.125, (0, 0)), (-0.25, 0.125, (0, 1)), (0.25, -0.125, (1, 0)),
                                         (-0.25, -0.125, (1, 1))])
def test_the_first_texel_lies_at_the_lights_plus_x_plus_y(tmp_path, x, y, texel):
    """Texel centres at (x, y) = (+-w/4, +-h/4): col = (0.5 - x/w) W - 0.5, row = (0.5 - y/h) H - 0.5 exactly."""
    got = rect_texel(_area(_png(tmp_path, PIXELS)), np.array([x, y, 1.0]))
    assert np.allclose(got, _decode(PIXELS[texel]), rtol=1e-12, atol=0)


def test_between_texel_centres_it_is_bilinear_and_clamped_at_the_edges(tmp_path):
    area = _area(_png(tmp_path, PIXELS))
    mid = rect_texel(area, np.array([0.0, 0.0, 1.0]))
    assert np.allclose(mid, _decode(PIXELS.reshape(4, 3)).mean(axis=0), rtol=1e-12)
    corner = rect_texel(area, np.array([0.5, 0.25, 1.0]))   # beyond the first texel's centre: clamped
    assert np.allclose(corner, _decode(PIXELS[0, 0]), rtol=1e-12)


def test_the_camera_sees_l_times_the_texel(tmp_path):
    """From below, looking up at the emitting side: the pixel centre ray meets the light at local (x, y)."""
    tex = _png(tmp_path, PIXELS)
    light = Light("/R", "point", position=(0.0, 0.0, 1.0), area=_area(tex))
    cam = Camera(position=(0.0, 0.0, 0.5), forward=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
                 ortho_width=1.0, ortho_height=0.5, width=4, height=4)
    sc = Scene(camera=cam, shapes=(), lights=(light,), light_model=LightModel(mode="physical"))
    px = prepare(sc, np.array([1]), np.array([0]))
    x, y = px.position[0, 0], px.position[0, 1]
    W, H = 2, 2
    col, row = np.clip((0.5 - x / 1.0) * W - 0.5, 0, 1), np.clip((0.5 - y / 0.5) * H - 0.5, 0, 1)
    c0, r0 = int(col), int(row)
    c1, r1 = min(c0 + 1, 1), min(r0 + 1, 1)
    fc, fr = col - c0, row - r0
    t = _decode(PIXELS)
    want = 2.0 * ((1 - fc) * (1 - fr) * t[r0, c0] + fc * (1 - fr) * t[r0, c1] + (1 - fc) * fr * t[r1, c0]
                  + fc * fr * t[r1, c1])
    assert np.allclose(px.exact[0], want, rtol=1e-12, atol=0)


def test_a_uniform_texture_scales_the_light_it_casts_by_its_texel(tmp_path):
    """The same samples with and without a texture of one colour: the ratio is that colour, to rounding."""
    v = np.array([200, 100, 30], np.uint8)
    tex = _png(tmp_path, np.broadcast_to(v, (3, 5, 3)).copy())
    cam = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
                 ortho_width=4.0, ortho_height=4.0, width=8, height=8)
    out = []
    for t in (None, tex):
        light = Light("/R", "point", position=(0.0, 0.0, 1.0), area=_area(t))
        sc = Scene(camera=cam, shapes=(FLOOR,), lights=(light,), light_model=LightModel(mode="physical"))
        px = prepare(sc, np.array([0, 7]), np.array([1, 6]))
        out.append(sample(sc, px, 512, np.random.default_rng(4))[0])
    assert np.all(out[0] > 0)
    assert np.allclose(out[1], out[0] * _decode(v), rtol=1e-12, atol=0)
