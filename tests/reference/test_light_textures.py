"""Light textures (docs/model.md §4.2): EXR and HDR DomeLights in the reference, textured RectLights."""
from __future__ import annotations

import os

import numpy as np
import pytest
from helpers.paths import ROOT  # noqa: E402



def test_exr_dome_scene_passes(variant):
    """The shipped EXR dome (docs/model.md §4.2): PASS by the statistical rule, nothing left out."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "dome_exr.usda"), ValidateOptions(width=32))
    st = r.metrics.get("statistical", {})
    assert r.status == "PASS" and not r.left_out, (r.criterion, st.get("reasons"), r.left_out)
    assert float(np.max(r.reference)) > 0.05


def _png(path, rgb8):
    from PIL import Image
    Image.fromarray(np.asarray(rgb8, np.uint8), "RGB").save(path)


def _srgb(c8):
    c = np.asarray(c8, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


VIEW = '''#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Camera "Cam"
{{
    token projection = "orthographic"
    float horizontalAperture = 20
    float verticalAperture = 10
    double3 xformOp:translate = (0, 0, -3)
    float xformOp:rotateY = 180
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]
}}
def RectLight "Panel"
{{
    float inputs:width = 2
    float inputs:height = 1
    float inputs:intensity = 2
    {tex}
}}
def RenderSettings "S"
{{
    token phong:mode = "physical"
    int2 resolution = (32, 16)
}}
'''


def test_textured_rect_seen_from_its_emitting_side_shows_the_image_upright(variant, tmp_path):
    """The camera faces the light's emitting side (its -Z) and frames the rectangle exactly: the image's
    min corner (column 0, row 0) is at the light's (+X, +Y), which this camera sees top left, so the
    picture is the image itself (nearest texel at the centre of each 4 x 4 block of pixels), times L;
    the render (Mitsuba's bitmap) and the reference (its own lookup) agree pixel for pixel."""
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.render import render_scene
    from scenecompiler.reference import reference_image
    from scenecompiler.reference.coverage import left_out
    from scenecompiler.usd import read_stage
    img8 = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0], [0, 255, 255], [255, 0, 255],
                      [128, 128, 128], [255, 255, 255]],
                     [[10, 20, 30], [200, 100, 50], [50, 100, 200], [0, 0, 0], [90, 180, 90], [180, 90, 180],
                      [30, 200, 30], [255, 128, 0]],
                     [[64, 0, 0], [0, 64, 0], [0, 0, 64], [64, 64, 0], [0, 64, 64], [64, 0, 64],
                      [220, 220, 220], [5, 5, 5]],
                     [[255, 200, 150], [150, 200, 255], [1, 2, 3], [100, 0, 100], [0, 100, 0], [33, 66, 99],
                      [99, 66, 33], [250, 250, 10]]], np.uint8)
    _png(tmp_path / "t.png", img8)
    (tmp_path / "v.usda").write_text(VIEW.format(tex='asset inputs:texture:file = @t.png@'))
    sc = read_stage(str(tmp_path / "v.usda"))
    assert left_out(sc, "physical") == []
    ref = reference_image(sc)
    r = render_scene(sc, BuildOptions(mode="physical", integrator="direct", spp=1)).image
    np.testing.assert_allclose(r, ref, atol=2e-5, rtol=1e-5)
    # 32 x 16 pixels over 8 x 4 texels: pixel (j, i) at texel (row, col) = ((j + 0.5) / 4 - 0.5, (i + 0.5) / 4 - 0.5)
    # from the image's top-left corner, bilinear, clamped at the edges
    lin = _srgb(img8)
    rows = np.clip((np.arange(16) + 0.5) / 4.0 - 0.5, 0.0, 3.0)
    cols = np.clip((np.arange(32) + 0.5) / 4.0 - 0.5, 0.0, 7.0)
    r0, c0 = np.minimum(rows.astype(int), 2), np.minimum(cols.astype(int), 6)
    fr, fc = (rows - r0)[:, None, None], (cols - c0)[None, :, None]
    expect = ((1 - fr) * (1 - fc) * lin[r0][:, c0] + (1 - fr) * fc * lin[r0][:, c0 + 1]
              + fr * (1 - fc) * lin[r0 + 1][:, c0] + fr * fc * lin[r0 + 1][:, c0 + 1])
    np.testing.assert_allclose(ref, 2.0 * expect, rtol=1e-9, atol=1e-12)

def _floor_scene(tmp_path, name, extra):
    import sys
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    from helpers.area_scenes import HEAD, RECT
    from helpers.usd_text import write
    from scenecompiler.usd import read_stage
    return read_stage(write(tmp_path, HEAD + RECT.replace("{extra}", extra), up="Z", name=name))


def test_constant_texture_equals_the_untextured_light(variant, tmp_path):
    """A texture of one colour c on the RectLight over the floor is the untextured light of colour c
    (the reference's panel quadrature of the textured light against its closed form for the plain one)."""
    from scenecompiler.reference import reference_image
    _png(tmp_path / "c.png", np.full((3, 5, 3), (200, 150, 100), np.uint8))
    c = [float(x) for x in _srgb([200, 150, 100])]
    a = reference_image(_floor_scene(tmp_path, "a.usda", "asset inputs:texture:file = @c.png@"))
    b = reference_image(_floor_scene(tmp_path, "b.usda", f"color3f inputs:color = ({c[0]!r}, {c[1]!r}, {c[2]!r})"))
    assert float(b.max()) > 0.1
    # the quadrature's own error (the reference's estimate is below 1e-5 here) and the float3 colour
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-9)


@pytest.mark.slow
def test_two_colour_texture_is_the_two_halves_closed_forms(variant, tmp_path):
    """Columns 0-31 of a 64-column image (the light's +X half) colour A, 32-63 colour B: the floor's
    irradiance is Lambert's formula for each half times its colour (the bilinear ramp between the two
    middle texel centres is antisymmetric about x = 0); the render agrees statistically (validate)."""
    import math
    import sys
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    from helpers.area_scenes import KD, _lambert_rect, _xy
    from scenecompiler.reference import reference_image
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    img = np.zeros((2, 64, 3), np.uint8)
    img[:, :32] = (255, 64, 0)
    img[:, 32:] = (0, 128, 255)
    _png(tmp_path / "split.png", img)
    sc = _floor_scene(tmp_path, "s.usda", "asset inputs:texture:file = @split.png@")
    ref = reference_image(sc)
    A, B = _srgb([255, 64, 0]), _srgb([0, 128, 255])
    x, y = _xy()
    plus = _lambert_rect(x, y, [(0, -0.5, 1), (1, -0.5, 1), (1, 0.5, 1), (0, 0.5, 1)])
    minus = _lambert_rect(x, y, [(-1, -0.5, 1), (0, -0.5, 1), (0, 0.5, 1), (-1, 0.5, 1)])
    halves = KD / math.pi * 3.0 * (plus[..., None] * A + minus[..., None] * B)
    seen = (np.abs(x) < 1) & (np.abs(y) < 0.5)
    # the two halves' closed forms, to the ramp's first moment (1e-3)
    np.testing.assert_allclose(ref[~seen], halves[~seen], rtol=1e-3, atol=1e-7)
    # brute force: the midpoint rule on 1024 x 256 cells of the light, texel by the rule of the docstring
    col = np.clip((np.arange(1024) + 0.5) / 1024 * 64 - 0.5, 0.0, 63.0)
    c0 = np.minimum(col.astype(int), 62)
    f = (col - c0)[:, None]
    lin = _srgb(img[0])
    tex = (1 - f) * lin[c0] + f * lin[c0 + 1]                # (1024, 3), column 0 at +X
    xs = 1.0 - (np.arange(1024) + 0.5) / 1024 * 2.0          # a = 0.5 - x / w
    ys = -0.5 + (np.arange(256) + 0.5) / 256
    dA = (2.0 / 1024) * (1.0 / 256)
    brute = np.zeros(x.shape + (3,))
    for j, yy in enumerate(ys):
        dx = xs[None, None, :] - x[..., None]
        dy = yy - y[..., None]
        r2 = dx * dx + dy * dy + 1.0
        g = 1.0 / (r2 * r2)                                  # cos * cos' / r^2 with both cosines 1 / r
        brute += np.einsum("ijk,kc->ijc", g, tex) * dA
    brute *= KD / math.pi * 3.0
    np.testing.assert_allclose(ref[~seen], brute[~seen], rtol=1e-4, atol=1e-8)
    assert np.abs(ref[..., 0] - ref[:, ::-1, 0]).max() > 0.05    # the halves differ: orientation matters
    r = validate_scene(str(tmp_path / "s.usda"), ValidateOptions())
    st = r.metrics.get("statistical", {})
    assert r.status == "PASS" and not r.left_out, (r.criterion, st.get("reasons"), r.left_out)


@pytest.mark.slow
def test_textured_rect_scene_passes(variant):
    """The shipped textured RectLight (8 x 4 tiles): PASS by the statistical rule, nothing left out."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "rect_textured.usda"), ValidateOptions(width=32))
    st = r.metrics.get("statistical", {})
    assert r.status == "PASS" and not r.left_out, (r.criterion, st.get("reasons"), r.left_out)
    assert float(np.max(r.reference)) > 0.05


@pytest.mark.slow
def test_tiled_texture_passes_at_full_size(variant, tmp_path):
    """A 32 x 16 tiled texture (tiles with dark leading) at the scene's 64 x 48: PASS.  The render once
    put the image on the light with a bitmap ``to_uv`` of 1 - uv, which Mitsuba's area emitter does
    not apply when it samples positions from the bitmap: 2.92% of pixels beyond noise (2.62% allowed),
    image-mean bias +0.16%; with the image itself turned by 180 degrees, 0.86% and -0.03%."""
    from PIL import Image
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    cols = [(230, 60, 40), (250, 200, 40), (60, 160, 230), (80, 200, 90), (200, 80, 200), (240, 240, 230)]
    img = np.array([[(20, 20, 20) if (r % 4 == 0 or c % 4 == 0) else cols[(r // 4 * 3 + c // 4) % 6]
                     for c in range(32)] for r in range(16)], np.uint8)
    Image.fromarray(img, "RGB").save(tmp_path / "tiles.png")
    text = open(os.path.join(ROOT, "scenes_usd", "rect_textured.usda")).read()
    (tmp_path / "t.usda").write_text(text.replace("@textures/stained_glass.png@", "@tiles.png@"))
    r = validate_scene(str(tmp_path / "t.usda"), ValidateOptions())
    st = r.metrics.get("statistical", {})
    assert r.status == "PASS" and not r.left_out, (r.criterion, st.get("reasons"), r.left_out)
