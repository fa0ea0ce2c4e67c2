"""A camera far from the origin: Mitsuba's sensor looks exactly where the float64 reference looks.

``ScalarTransform4f().look_at(origin, origin + forward, up)`` forms origin + forward in float32 and
subtracts origin again, so its view direction is off by up to ulp(|origin|) / |forward|: 6.7e-7 rad for
the 4096-light bench camera at (0, 96, 121.6), which moved every hit on its grazing floor by ~0.3 mm
and put 1.06% of the analytic comparison's pixels over tol.  The sensor's to_world is now the float64
frame rounded once (scenecompiler.mitsuba.sensor.look_at); these tests fail with the old one.
"""
from __future__ import annotations

import pytest

import numpy as np

from scenecompiler.reference.camera import camera_frame, camera_rays
from scenecompiler.usd import read_stage
from helpers.usd_text import write

# the 4096-light bench camera (scenecompiler/bench/lights.py): 154.9 m from the origin, 38.3 degrees down
POS = (0.0, 96.0, 121.6)
TILT = -38.2872


def _stage(tmp_path, width=64, height=40):
    h = 64.0
    return write(tmp_path, f"""
def Xform "World" {{
    def Mesh "Floor" {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({-h}, 0, {h}), ({h}, 0, {h}), ({h}, 0, {-h}), ({-h}, 0, {-h})]
        normal3f[] normals = [(0, 1, 0)] (interpolation = "constant")
        uniform token subdivisionScheme = "none" }}
    def Camera "Camera" {{
        float focalLength = 30
        float horizontalAperture = 36
        float verticalAperture = {36.0 * height / width}
        float2 clippingRange = (0.1, 10000)
        double3 xformOp:translate = {POS}
        float3 xformOp:rotateXYZ = ({TILT}, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"] }}
}}
def RenderSettings "Settings" {{
    rel camera = </World/Camera>
    uniform int2 resolution = ({width}, {height}) }}
""")


def test_sensor_frame_is_the_float64_frame_rounded_once(tmp_path, variant):
    """The loaded sensor's to_world columns are the float64 look-at frame to float32 rounding (1 ulp,
    6e-8), not 6.7e-7 rad off as with look_at(origin, origin + forward)."""
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.loading import load_built
    sc = read_stage(str(_stage(tmp_path)))
    right, up, fwd = camera_frame(sc.camera)
    m = np.array(load_built(build_scene(sc)).sensors()[0].world_transform().matrix, np.float64).reshape(4, 4)
    for col, want in ((m[:3, 2], fwd), (m[:3, 1], up), (-m[:3, 0], right)):
        got = col / np.linalg.norm(col)
        assert np.linalg.norm(got - want) < 2.0 ** -23, (got, want)
    np.testing.assert_allclose(m[:3, 3], POS, rtol=2.0 ** -24)


def test_far_camera_rays_are_the_reference_rays(tmp_path, variant):
    """Mitsuba's hit points (the aov integrator) seen from the eye lie along the float64 reference's
    camera rays: no systematic tilt (the old sensor: a mean of 6.7e-7 rad along up', 1.4e-4 pixel) and
    every ray within 4e-7 rad (float32 rounding of the sensor's transforms and of the hit point)."""
    import mitsuba as mi
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.loading import load_built
    sc = read_stage(str(_stage(tmp_path)))
    b = build_scene(sc)
    b.plugins["integrator"] = {"type": "aov", "aovs": "pp:position"}
    ms = load_built(b)
    mi.render(ms)
    got = np.array(dict(ms.sensors()[0].film().bitmap().split())["pp"], np.float64).reshape(-1, 3)
    rays = camera_rays(sc.camera, 1)
    d = rays.directions.reshape(-1, 3)
    _, up, _ = camera_frame(sc.camera)
    seen = np.abs(got).sum(axis=1) > 0
    assert seen.sum() > 1000  # the floor fills most of the 64 x 40 image
    v = got[seen] - np.asarray(POS)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    miss = v - d[seen]               # ~ the angle between the two rays (small)
    tilt = float(np.mean(miss @ up))
    assert abs(tilt) < 5e-8, tilt
    assert np.linalg.norm(miss, axis=1).max() < 4e-7


@pytest.mark.slow
def test_4096_light_bench_scene_validates_classic(tmp_path, variant):
    """The 4096-light bench scene (a 128 m floor, the camera above at 155 m; 64 x 40 pixels here)
    validates classic with no analytic pixel over tol: the render and the float64 reference find the same
    floor points.  With the old sensor 1.09% of the pixels were over tol (max scaled error 4.5e-4): a FAIL
    against the 1% silhouette allowance, although no silhouette was involved."""
    from scenecompiler.bench.lights import lights_scene_usda
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = tmp_path / "lights4096.usda"
    p.write_text(lights_scene_usda(4096, width=64, height=40))
    r = validate_scene(str(p), ValidateOptions(mode="classic"))
    a = r.metrics["analytic"]
    assert r.passed, r.criterion
    assert a["fraction_scaled_over_tol"] == 0.0 and a["max_scaled_error"] < r.tol, a
    assert r.metrics["aov"]["max_scaled_error"] < r.tol
