"""scenecompiler.usd camera and render settings / light model (docs/model.md §4)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)


CAMS = """
def Camera "Cam" {
    float focalLength = 50
    float horizontalAperture = 36
    float verticalAperture = 24
    float2 clippingRange = (0.5, 200)
    double3 xformOp:translate = (1, 2, 10)
    float xformOp:rotateY = 90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]
}
def Camera "Ortho" {
    token projection = "orthographic"
    float horizontalAperture = 40
    float verticalAperture = 20
}
def Sphere "S" {}
"""


def test_perspective_camera(tmp_path):
    sc = read_stage(write(tmp_path, CAMS))
    c = sc.camera
    assert c.prim_path == "/Cam"  # the first camera when nothing chooses one
    assert c.projection == "perspective"
    assert math.isclose(c.fov_x, math.degrees(2 * math.atan(36 / (2 * 50))), rel_tol=1e-12)
    assert c.position == (1.0, 2.0, 10.0)
    # -Z rotated 90 degrees about Y: (0,0,-1) -> (-1, 0, 0); +Y stays up
    np.testing.assert_allclose(c.forward, (-1, 0, 0), atol=1e-12)
    np.testing.assert_allclose(c.up, (0, 1, 0), atol=1e-12)
    assert c.near == 0.5 and c.far == 200.0
    # no resolution anywhere: width 256, the aperture's 3:2 aspect
    assert (c.width, c.height) == (256, round(256 / 1.5))


def test_orthographic_camera_and_arguments(tmp_path):
    sc = read_stage(write(tmp_path, CAMS), camera="/Ortho", width=100, height=25)
    c = sc.camera
    assert c.projection == "orthographic" and c.prim_path == "/Ortho"
    assert (c.width, c.height) == (100, 25)
    # 40 x 20 tenths of a unit = a 4 m x 2 m aperture on a 4:1 film: UsdRender's fallback policy
    # expandAperture keeps the height (2 m) and widens the window to 8 m (the old horizontal fit gave 4 x 1)
    assert math.isclose(c.ortho_width, 8.0) and math.isclose(c.ortho_height, 2.0)
    # one dimension given: the other follows the aperture aspect (40/20)
    c2 = read_stage(write(tmp_path, CAMS), camera="/Ortho", width=64).camera
    assert (c2.width, c2.height) == (64, 32)


def test_render_settings_resolution_camera_and_light_model(tmp_path):
    body = CAMS + """
def Scope "Render" {
    def RenderSettings "Settings" {
        rel camera = </Ortho>
        uniform int2 resolution = (320, 240)
        bool phong:localViewer = false
        bool phong:twoSided = true
        bool phong:shadows = true
        bool phong:clamp = false
        token phong:mode = "physical"
        color3f phong:background = (0.1, 0.2, 0.3)
    }
}"""
    p = write(tmp_path, body)
    sc = read_stage(p)
    assert sc.camera.prim_path == "/Ortho" and (sc.camera.width, sc.camera.height) == (320, 240)
    lm = sc.light_model
    assert (lm.local_viewer, lm.two_sided, lm.shadows, lm.clamp, lm.mode) == (False, True, True, False, "physical")
    assert lm.background == (0.1, 0.2, 0.3)
    # arguments win
    sc2 = read_stage(p, camera="/Cam", width=32, mode="classic")
    assert sc2.camera.prim_path == "/Cam" and (sc2.camera.width, sc2.camera.height) == (32, 24)
    assert sc2.light_model.mode == "classic"
    # physical mode: the viewer model and clamping are classic-only, so not features of this scene
    assert {"two_sided", "shadows"} <= sc.features and not {"clamp", "infinite_viewer"} & sc.features


def test_light_model_from_root_prim_and_custom_layer_data(tmp_path):
    p = write(tmp_path, """
def Xform "World" {
    bool phong:twoSided = true
    def Sphere "S" {}
}""", extra='defaultPrim = "World"\ncustomLayerData = {\n    string "phong:mode" = "physical"\n'
             '    bool "phong:twoSided" = false\n}\n')
    lm = read_stage(p).light_model
    assert lm.two_sided is True     # the root prim wins over the layer data
    assert lm.mode == "physical"    # from customLayerData
    assert lm.local_viewer is True and lm.shadows is False and lm.clamp is True  # defaults


def test_default_camera_frames_the_scene(tmp_path):
    p = write(tmp_path, """
def Sphere "A" { double radius = 1
    double3 xformOp:translate = (-3, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Cube "B" { double size = 2
    double3 xformOp:translate = (4, 1, -2)
    uniform token[] xformOpOrder = ["xformOp:translate"] }""")
    c = read_stage(p, width=64, height=48).camera
    assert c.prim_path is None and c.projection == "perspective"
    f, up = np.array(c.forward), np.array(c.up)
    assert math.isclose(np.linalg.norm(f), 1) and abs(f @ up) < 1e-12 and up[1] > 0
    right = np.cross(f, up)
    tx = math.tan(math.radians(c.fov_x) / 2)
    ty = tx * c.height / c.width
    # every corner of both bounding boxes projects inside the image and in front of the camera
    corners = [np.array([-3, 0, 0]) + np.array(s) for s in np.ndindex(2, 2, 2)] + \
              [np.array([4, 1, -2]) + 2 * (np.array(s) - 0.5) for s in np.ndindex(2, 2, 2)]
    for q in corners:
        d = np.array(q, float) - np.array(c.position)
        z = d @ f
        assert z > c.near
        assert abs(d @ right) / z <= tx and abs(d @ up) / z <= ty


@pytest.mark.parametrize("body,kw,prim,attribute", [
    (CAMS, {"camera": "/Nope"}, "/Nope", None),
    (CAMS, {"camera": "/S"}, "/S", None),
    (CAMS + 'def RenderSettings "R" {\n    rel camera = </Missing>\n}', {}, "/R", "camera"),
    ('def RenderSettings "R" {\n    token phong:mode = "fancy"\n}', {}, "/R", "phong:mode"),
    ('def Camera "C" {\n    float focalLength = -5\n}', {}, "/C", "focalLength"),
    ('def Camera "C" {\n    float2 clippingRange = (5, 1)\n}', {}, "/C", "clippingRange"),
])
def test_camera_and_settings_errors(tmp_path, body, kw, prim, attribute):
    p = write(tmp_path, body)
    with pytest.raises(SceneError) as ei:
        read_stage(p, **kw)
    assert ei.value.file == str(p) and ei.value.prim == prim and ei.value.attribute == attribute


def test_bad_arguments(tmp_path):
    p = write(tmp_path, CAMS)
    with pytest.raises(SceneError, match="mode"):
        read_stage(p, mode="photoreal")
    with pytest.raises(SceneError, match="width"):
        read_stage(p, width=0)
    with pytest.raises(SceneError, match="finite"):
        read_stage(p, time=float("nan"))
