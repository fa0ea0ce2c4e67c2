"""The camera as USD frames it (docs/model.md §6 "Camera"): conform policies, pixel aspect, lens shift,
data window, the automatic camera.

Expected windows are computed here by hand from the policies' definitions in the UsdRender schema
(usd-core ships no CameraUtil, so its ConformWindow is not available here); the aperture window
before conforming (offsets, units) is checked against usd-core's ``Gf.Camera`` frustum; render
tests check that Mitsuba's sensor (principal point offset, film crop) sees what the float64
reference's rays see.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf

from scenecompiler.util.errors import SceneError
from scenecompiler.reference.camera import camera_rays
from scenecompiler.reference.caster import cast
from scenecompiler.usd import read_stage
from scenecompiler.usd.camera import conform_window, data_window_pixels

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)
from helpers.paths import ROOT  # noqa: E402

# a 36 x 24 aperture (3:2), focal length 50, both in tenths of a unit
CAM = """
def Camera "Cam" {{
    token projection = "{proj}"
    float focalLength = 50
    float horizontalAperture = 36
    float verticalAperture = 24
    float horizontalApertureOffset = {hoff}
    float verticalApertureOffset = {voff}
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 0.5, 6)
    float xformOp:rotateX = {tilt}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}}
def RenderSettings "R" {{
    rel camera = </Cam>
    uniform int2 resolution = ({w}, {h})
{settings}
}}
def Sphere "Ball" {{ double radius = 0.5
    double3 xformOp:translate = (0, 0.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
def Cube "Floor" {{ double size = 1
    double3 xformOp:scale = (20, 0.02, 20)
    uniform token[] xformOpOrder = ["xformOp:scale"] }}
def SphereLight "Key" {{ bool treatAsPoint = 1
    double3 xformOp:translate = (2, 3, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
"""

WIDE, TALL = (320, 120), (120, 240)  # image aspects 8/3 and 1/2 against the aperture's 3/2
# (width, height) of the conformed window in aperture units (tenths of a unit), by hand from the
# schema's definitions: expand grows the short side, crop shrinks the long one, adjustApertureWidth
# sets width = height * A, adjustApertureHeight height = width / A, adjustPixelAspectRatio keeps the
# aperture and makes the pixels (36 / W) / (24 / H) wide.
HAND = {
    ("expandAperture", WIDE): (64.0, 24.0), ("expandAperture", TALL): (36.0, 72.0),
    ("cropAperture", WIDE): (36.0, 13.5), ("cropAperture", TALL): (12.0, 24.0),
    ("adjustApertureWidth", WIDE): (64.0, 24.0), ("adjustApertureWidth", TALL): (12.0, 24.0),
    ("adjustApertureHeight", WIDE): (36.0, 13.5), ("adjustApertureHeight", TALL): (36.0, 72.0),
    ("adjustPixelAspectRatio", WIDE): (36.0, 24.0), ("adjustPixelAspectRatio", TALL): (36.0, 24.0),
}
POLICIES = ["expandAperture", "cropAperture", "adjustApertureWidth", "adjustApertureHeight",
            "adjustPixelAspectRatio"]


def scene_file(tmp_path, proj="perspective", size=WIDE, settings="", hoff=0.0, voff=0.0, tilt=0.0):
    return write(tmp_path, CAM.format(proj=proj, w=size[0], h=size[1], settings=settings, hoff=hoff, voff=voff,
                                      tilt=tilt))


def gf_window(proj, hoff=0.0, voff=0.0):
    """usd-core's own aperture window (GfCamera's frustum: at distance 1, or in scene units)."""
    c = Gf.Camera()
    c.focalLength, c.horizontalAperture, c.verticalAperture = 50, 36, 24
    c.horizontalApertureOffset, c.verticalApertureOffset = hoff, voff
    c.projection = Gf.Camera.Orthographic if proj == "orthographic" else Gf.Camera.Perspective
    w = c.frustum.window
    return (w.GetMin()[0], w.GetMin()[1], w.GetMax()[0], w.GetMax()[1])


@pytest.mark.parametrize("size", [WIDE, TALL], ids=["wide", "tall"])
@pytest.mark.parametrize("policy", POLICIES)
def test_orthographic_window_per_policy(tmp_path, policy, size):
    sc = read_stage(scene_file(tmp_path, "orthographic", size, f'    uniform token aspectRatioConformPolicy = "{policy}"'))
    c = sc.camera
    ww, wh = HAND[policy, size]
    # orthographic: aperture units are tenths of a metre here (metersPerUnit 1)
    np.testing.assert_allclose(c.screen_window, (-ww / 20, -wh / 20, ww / 20, wh / 20), rtol=1e-12)
    if policy == "adjustPixelAspectRatio":
        np.testing.assert_allclose(c.screen_window, gf_window("orthographic"), rtol=1e-12)
    assert (c.width, c.height) == size and c.film_size is None and c.conform_policy == policy
    assert math.isclose(c.pixel_aspect, (ww / size[0]) / (wh / size[1]), rel_tol=1e-12)


@pytest.mark.parametrize("size", [WIDE, TALL], ids=["wide", "tall"])
@pytest.mark.parametrize("policy", POLICIES)
def test_perspective_frustum_per_policy(tmp_path, policy, size):
    sc = read_stage(scene_file(tmp_path, "perspective", size, f'    uniform token aspectRatioConformPolicy = "{policy}"'))
    c = sc.camera
    ww, wh = HAND[policy, size]
    if policy == "adjustPixelAspectRatio":
        # non-square pixels: Mitsuba's perspective sensor cannot; the width is kept and noted
        wh = ww * size[1] / size[0]
        assert any(a.feature == "pixelAspectRatio" for a in sc.approximations)
        np.testing.assert_allclose(c.screen_window[0::2], gf_window("perspective")[0::2], rtol=1e-12)
    # the frustum: tangents of the half angles = half the window / focal length
    np.testing.assert_allclose(c.screen_window, (-ww / 100, -wh / 100, ww / 100, wh / 100), rtol=1e-12)
    assert math.isclose(c.fov_x, math.degrees(2 * math.atan(ww / 100)), rel_tol=1e-12)
    # the rays through the film's left/right and top edges (pixel edges, reached at u = 0 / 1)
    r = camera_rays(c, 1)
    d = r.directions
    tx = -d[0, 0, 0, 0] / d[0, 0, 0, 2]  # centre of the first pixel, looking down -Z
    assert math.isclose(tx, -(ww / 100) * (1 - 1 / size[0]), rel_tol=1e-9)
    ty = -d[0, 0, 0, 1] / d[0, 0, 0, 2]
    assert math.isclose(ty, (wh / 100) * (1 - 1 / size[1]), rel_tol=1e-9)


def test_issue_example_default_filmback_wide_image(tmp_path):
    """USD's default filmback 20.955 x 15.2908 with focal length 35 on 256 x 144: expandAperture gives a
    42.4 degree horizontal view (the old horizontal fit gave 33.3)."""
    p = write(tmp_path, 'def Camera "C" { float focalLength = 35 }\n'
                        'def RenderSettings "R" { rel camera = </C>\n uniform int2 resolution = (256, 144) }\n'
                        'def Sphere "S" {}')
    c = read_stage(p).camera
    assert round(c.fov_x, 1) == 42.4
    assert math.isclose(c.screen_window[3], 15.2908 / 2 / 35, rel_tol=1e-6)


def test_pixel_aspect_ratio_from_the_render_product(tmp_path):
    """pixelAspectRatio 2 on the RenderProduct (it wins over the settings' 1): image aspect A = 2 W / H."""
    body = CAM.format(proj="orthographic", w=120, h=120, hoff=0, voff=0, tilt=0, settings="""
    uniform float pixelAspectRatio = 1
    rel products = </Prod>""") + """
def RenderProduct "Prod" {
    uniform float pixelAspectRatio = 2
    uniform token aspectRatioConformPolicy = "cropAperture"
}"""
    c = read_stage(write(tmp_path, body)).camera
    # A = 2 W / H = 2 > a = 1.5: cropAperture shrinks the height to width / A = 36 / 2 = 18
    np.testing.assert_allclose(c.screen_window, (-1.8, -0.9, 1.8, 0.9), rtol=1e-12)
    assert math.isclose(c.pixel_aspect, 2.0, rel_tol=1e-12) and c.conform_policy == "cropAperture"


@pytest.mark.parametrize("proj", ["perspective", "orthographic"])
def test_aperture_offset_shifts_the_window(tmp_path, proj):
    sc = read_stage(scene_file(tmp_path, proj, WIDE, hoff=6.0, voff=-3.0))
    c = sc.camera
    if proj == "perspective":
        # Gf.Camera's window (-0.24, -0.3)..(0.48, 0.18); expandAperture to A = 8/3 about its centre
        # x = 0.12: width := 0.48 * 8/3 = 1.28
        np.testing.assert_allclose(gf_window(proj, 6.0, -3.0), (-0.24, -0.3, 0.48, 0.18), rtol=1e-12)
        np.testing.assert_allclose(c.screen_window, (0.12 - 0.64, -0.3, 0.12 + 0.64, 0.18), rtol=1e-12)
        assert c.position == (0.0, 0.5, 6.0)
    else:
        # the same rays as a centred window with the camera moved by the offset (0.6, -0.3) m
        np.testing.assert_allclose(c.screen_window, (-3.2, -1.2, 3.2, 1.2), rtol=1e-12)
        np.testing.assert_allclose(c.position, (0.6, 0.2, 6.0), atol=1e-12)


def test_data_window_pixel_rule():
    # centres (i + 0.5) / 10: 0.25 <= c < 0.75 keeps columns 2..6 (c = 0.25 .. 0.65)
    assert data_window_pixels((0.25, 0.0, 0.75, 1.0), 10, 4) == (2, 0, 5, 4)
    # y from the bottom: 0.5 <= (k + 0.5) / 4 < 1 keeps rows k = 2, 3 from the bottom = rows 0, 1 from the top
    assert data_window_pixels((0.0, 0.5, 1.0, 1.0), 10, 4) == (0, 0, 10, 2)
    assert data_window_pixels((-0.1, 0.0, 1.1, 1.0), 10, 4) == (-1, 0, 12, 4)  # overscan
    assert data_window_pixels((0.41, 0.0, 0.44, 1.0), 10, 4) is None          # no centre inside


def test_conform_window_keeps_the_centre():
    w = conform_window((1.0, 2.0, 4.0, 4.0), "expandAperture", 3.0)
    np.testing.assert_allclose(w, (-0.5, 2.0, 5.5, 4.0))


@pytest.mark.parametrize("proj", ["perspective", "orthographic"])
def test_data_window_reference_is_the_block_of_the_full_render(tmp_path, proj):
    full = read_stage(scene_file(tmp_path, proj, (40, 30))).camera
    ndc = (0.2, 0.1, 0.7, 0.55)
    crop = read_stage(scene_file(tmp_path, proj, (40, 30), f"    uniform float4 dataWindowNDC = {ndc}")).camera
    i0, j0, cw, ch = data_window_pixels(ndc, 40, 30)
    assert (crop.width, crop.height) == (cw, ch) and crop.crop_offset == (i0, j0) and crop.film_size == (40, 30)
    a, b = camera_rays(full, 4), camera_rays(crop, 4)
    np.testing.assert_allclose(b.origins, a.origins[j0:j0 + ch, i0:i0 + cw], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.directions, a.directions[j0:j0 + ch, i0:i0 + cw], rtol=0, atol=1e-12)


def test_overscan_extends_the_window_by_whole_pixels(tmp_path):
    full = read_stage(scene_file(tmp_path, "perspective", (40, 30))).camera
    c = read_stage(scene_file(tmp_path, "perspective", (40, 30),
                              "    uniform float4 dataWindowNDC = (-0.1, 0, 1, 1.2)")).camera
    # 4 columns left of the image, 6 rows above it: the film grows by 4 / 6 on both sides
    assert (c.width, c.height) == (44, 36) and c.film_size == (48, 42) and c.crop_offset == (0, 0)
    x0, y0, x1, y1 = full.screen_window
    pw, ph = (x1 - x0) / 40, (y1 - y0) / 30
    np.testing.assert_allclose(c.screen_window, (x0 - 4 * pw, y0 - 6 * ph, x1 + 4 * pw, y1 + 6 * ph), rtol=1e-12)
    # the pixel that was (0, 0) is now (4, 6): the same ray
    a, b = camera_rays(full, 1), camera_rays(c, 1)
    np.testing.assert_allclose(b.directions[6, 4], a.directions[0, 0], atol=1e-12)


@pytest.mark.parametrize("body,attribute", [
    ('    uniform token aspectRatioConformPolicy = "stretch"', "aspectRatioConformPolicy"),
    ("    uniform float pixelAspectRatio = 0", "pixelAspectRatio"),
    ("    uniform float4 dataWindowNDC = (0.5, 0, 0.5, 1)", "dataWindowNDC"),
    ("    uniform float4 dataWindowNDC = (0.41, 0, 0.411, 1)", "dataWindowNDC")  # no pixel centre,
])
def test_framing_errors_name_the_attribute(tmp_path, body, attribute):
    p = scene_file(tmp_path, "perspective", (40, 30), body)
    with pytest.raises(SceneError) as ei:
        read_stage(p)
    assert ei.value.prim == "/R" and ei.value.attribute == attribute


def test_vertical_aperture_must_be_positive(tmp_path):
    p = write(tmp_path, 'def Camera "C" { float verticalAperture = 0 }\ndef Sphere "S" {}')
    with pytest.raises(SceneError) as ei:
        read_stage(p)
    assert ei.value.attribute == "verticalAperture"


def test_automatic_camera_is_announced(tmp_path):
    p = write(tmp_path, 'def Sphere "S" {}')
    with pytest.warns(UserWarning, match="automatic camera"):
        sc = read_stage(p)
    assert sc.camera.prim_path is None
    assert any("automatic perspective camera" in n for n in sc.notes) and not sc.approximations
    from scenecompiler.report.explain import compile_summary
    lines = compile_summary(sc)
    assert any(l.startswith("camera   automatic camera") for l in lines)
    assert any(l.startswith("note     no UsdGeom.Camera: automatic perspective camera") for l in lines)


# ---------------------------------------------------------------------------------------------
# Mitsuba renders the same framing (principal point offset sign and unit, film crop)
# ---------------------------------------------------------------------------------------------

def mitsuba_positions(scene):
    import mitsuba as mi
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.loading import load_built
    b = build_scene(scene)
    b.plugins["integrator"] = {"type": "aov", "aovs": "pp:position"}
    ms = load_built(b)
    mi.render(ms)
    ch = dict(ms.sensors()[0].film().bitmap().split())
    return np.array(ch["pp"], np.float64)


def reference_positions(scene):
    c = scene.camera
    r = camera_rays(c, 1)
    h = cast(scene, r.origins.reshape(-1, 3), r.directions.reshape(-1, 3), t_max=r.t_max.reshape(-1))
    pos = np.where(h.hit[:, None], h.position, 0.0)
    return pos.reshape(c.height, c.width, 3), h.hit.reshape(c.height, c.width)


@pytest.mark.parametrize("proj,settings,hoff,voff", [
    ("perspective", "", 6.0, -3.0),                                      # lens shift: principal point
    ("perspective", "    uniform float4 dataWindowNDC = (0.2, 0.1, 0.7, 0.55)", 0.0, 0.0),   # film crop
    ("perspective", "    uniform float4 dataWindowNDC = (-0.1, 0, 1, 1.2)", 4.0, 2.0),      # overscan + shift
    ("perspective", '    uniform token aspectRatioConformPolicy = "cropAperture"', 0.0, 5.0),
    ("orthographic", "    uniform float4 dataWindowNDC = (0.3, 0.2, 0.9, 0.8)", 5.0, -2.0),
    ("orthographic", "    uniform float pixelAspectRatio = 1.5", 0.0, 0.0),
])
def test_mitsuba_sees_the_reference_framing(tmp_path, variant, proj, settings, hoff, voff):
    # tilted 12 degrees down: an orthographic view sees the floor too
    sc = read_stage(scene_file(tmp_path, proj, (48, 30), settings, hoff=hoff, voff=voff, tilt=-12.0))
    got = mitsuba_positions(sc)
    want, hit = reference_positions(sc)
    assert got.shape == want.shape
    assert hit.sum() > 100  # the hit positions differ from pixel to pixel: a wrong framing moves them
    seen = np.abs(got).sum(axis=-1) > 0
    assert (seen != hit).sum() <= 3  # silhouette pixels may decide differently in float32
    both = seen & hit
    assert np.abs(got[both] - want[both]).max() < 1e-4


@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_framed_scene_validates(tmp_path, variant, mode):
    """Lens shift + cropAperture + a data window: the render and the float64 reference frame the same
    pixels, so validation passes (and the image is the data window's size)."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    settings = ('    uniform token aspectRatioConformPolicy = "cropAperture"\n'
                "    uniform float4 dataWindowNDC = (0.1, 0.05, 0.8, 0.9)\n"
                f'    token phong:mode = "{mode}"')
    p = scene_file(tmp_path, "perspective", (48, 30), settings, hoff=3.0, voff=2.0, tilt=-8.0)
    res = validate_scene(str(p), ValidateOptions())
    i0, j0, cw, ch = data_window_pixels((0.1, 0.05, 0.8, 0.9), 48, 30)
    assert res.render.shape[:2] == (ch, cw) == res.reference.shape[:2]
    assert res.passed, res.metrics


@pytest.mark.slow
def test_cli_states_the_automatic_camera_and_the_window(tmp_path):
    """The command line: a warning line for the automatic camera, --explain lists it and the window;
    a bad policy is one error line and exit 2, no output file."""
    import os
    import subprocess
    import sys
    root = ROOT
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "scenecompiler", *args], capture_output=True, text=True,
                              cwd=tmp_path, env=env, timeout=300)
    p = write(tmp_path, 'def Sphere "S" {}', name="nocam.usda")
    r = cli("compile", str(p), "-o", str(tmp_path / "nocam.xml"), "--explain")
    assert r.returncode == 0, r.stderr
    assert sum("automatic camera" in l for l in r.stderr.splitlines()) == 1  # one line (also: no lights)
    assert "camera   automatic camera (the stage has none): perspective" in r.stdout
    assert "note     no UsdGeom.Camera: automatic perspective camera" in r.stdout
    p2 = scene_file(tmp_path, "perspective", (40, 30), '    uniform token aspectRatioConformPolicy = "fill"')
    r = cli("compile", str(p2), "-o", str(tmp_path / "bad.xml"), "--explain")
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "/R" in r.stderr and "aspectRatioConformPolicy" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "bad.xml").exists()


def test_report_notes_name_the_automatic_camera(tmp_path, variant):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = write(tmp_path, 'def Sphere "S" {}\ndef DistantLight "Sun" {}')
    with pytest.warns(UserWarning, match="automatic camera"):
        res = validate_scene(str(p), ValidateOptions(width=24, height=16))
    assert res.passed and any("automatic perspective camera" in n for n in res.notes)


def test_default_film_covers_the_aperture_with_non_square_pixels(tmp_path):
    """No resolution anywhere: 256 columns and the height that makes W * pixelAspectRatio / H the
    aperture's 3:2 (to the nearest row: 341, so expandAperture widens by 512/341 / 1.5 - 1 = 0.1%)."""
    p = write(tmp_path, 'def Camera "C" { token projection = "orthographic"\n float horizontalAperture = 36\n'
                        ' float verticalAperture = 24 }\n'
                        'def RenderSettings "R" { rel camera = </C>\n uniform float pixelAspectRatio = 2 }\n'
                        'def Sphere "S" {}')
    c = read_stage(p).camera
    assert (c.width, c.height) == (256, 341)
    half_w = 1.2 * (256 * 2 / 341)
    np.testing.assert_allclose(c.screen_window, (-half_w, -1.2, half_w, 1.2), rtol=1e-12)
    assert math.isclose(c.pixel_aspect, 2.0, rel_tol=1e-12)
