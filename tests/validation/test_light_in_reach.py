"""A point light within float32 reach of an occluder's surface (docs/model.md §7 "Visibility ambiguity").

A point light 0.174 mm inside a sphere of radius 0.18 m centred at x = 2.24 m: Mitsuba's shadow ray from
the light skips delta(x_l) = (1 + 2.29) * 1500 * 2^-24 = 0.29 mm, so every direction within about 53
degrees of the nearest surface normal leaves the sphere unseen and lights a wedge of the floor, where the
float64 reference (the light is inside: nothing outside is lit) is black.  At 16 x 12 that wedge is 7.3%
of the pixels: a whole area, not a shadow-edge band, which the visibility explanation used to refuse to
look at (more than 5% over tol).  The float32 re-evaluation explains every one of those pixels; a light
2 mm deeper, beyond the renderer's reach, is dark in both.  Found by the CI fuzzer (hundreds of lights).
"""
from __future__ import annotations

import numpy as np
import pytest

from helpers.usd_text import write

SCENE = """
def Xform "World" {
    def Mesh "Floor" {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-5, -1.5, 5), (5, -1.5, 5), (5, -1.5, -5), (-5, -1.5, -5)]
        color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
    }
    def Sphere "Ball" {
        double radius = 0.18
        double3 xformOp:translate = (2.2447, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def SphereLight "Inside" {
        float inputs:intensity = 1
        bool treatAsPoint = 1
        double3 xformOp:translate = %(light)s
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Camera "Cam" {
        float2 clippingRange = (0.01, 1000)
        double3 xformOp:translate = (0, 0, 9.0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
def Scope "Render" {
    def RenderSettings "Settings" {
        rel camera = </World/Cam>
        token phong:mode = "%(mode)s"
        bool phong:shadows = 1
        bool phong:twoSided = 1
    }
}
"""
CENTRE = np.array([2.2447, 0.0, 0.0])
#: 0.174 mm under the surface, and 2 mm under it along the same radius
IN_REACH = (2.28724, -0.04679, -0.16834)
_U = (np.array(IN_REACH) - CENTRE) / np.linalg.norm(np.array(IN_REACH) - CENTRE)
DEEPER = tuple(round(float(x), 6) for x in CENTRE + 0.178 * _U)


def _validate(tmp_path, mode: str, light: tuple):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = write(tmp_path, SCENE % {"mode": mode, "light": str(light)})
    return validate_scene(str(p), ValidateOptions(width=16, height=12))


@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_a_light_in_float32_reach_of_a_surface_is_explained_not_failed(variant, tmp_path, mode):
    d = float(np.linalg.norm(np.subtract(IN_REACH, CENTRE)))
    assert 0.18 - d == pytest.approx(1.74e-4, abs=2e-6)
    res = _validate(tmp_path, mode, IN_REACH)
    for kind in ("aov", "analytic"):
        m = res.metrics[kind]
        over = round(m["fraction_over_tol"] * 16 * 12)
        assert m["fraction_over_tol"] > 0.05            # an area, beyond the old 5% share
        assert m["visibility_explained_pixels"] == over > 0
        assert m["fraction_unexplained_over_tol"] == 0.0
    assert res.status == "PASS", res.criterion


@pytest.mark.parametrize("mode", ["classic"])
def test_a_light_beyond_float32_reach_is_dark_in_both(variant, tmp_path, mode):
    res = _validate(tmp_path, mode, DEEPER)
    assert res.metrics["aov"]["fraction_over_tol"] == 0.0
    assert float(np.max(res.render)) == 0.0             # nothing outside the sphere is lit
    assert res.status == "PASS", res.criterion


def test_a_wrong_render_over_most_of_a_large_image_is_not_reevaluated():
    """The re-evaluation costs what the reference costs: beyond half of the pixels and 4,096 of them it
    is not paid, and nothing is excused; under either bound it runs on the pixels over tol only."""
    from scenecompiler.validation.visibility_check import explain_visibility
    calls = []

    def reevaluate(cand):
        calls.append(cand.size)
        return np.zeros((cand.size, 3))

    ref = np.zeros((100, 100, 3))
    wrong = ref.copy()
    wrong[:60] = 1.0                                      # 60% of 10,000 pixels
    out = explain_visibility(wrong, ref, 1e-4, reevaluate)
    assert calls == [] and out["visibility_explained_pixels"] == 0
    assert out["fraction_unexplained_over_tol"] == pytest.approx(0.6)
    wrong = ref.copy()
    wrong[:30] = 1.0                                      # 30%: re-evaluated, agrees with the float32 model
    out = explain_visibility(wrong, ref, 1e-4, lambda c: np.ones((c.size, 3)))
    assert out["visibility_explained_pixels"] == 3000 and out["fraction_unexplained_over_tol"] == 0.0
    small = np.zeros((12, 16, 3))
    bad = small + 1.0                                     # every pixel of a small image: re-evaluated
    out = explain_visibility(bad, small, 1e-4, reevaluate)
    assert calls == [192] and out["visibility_explained_pixels"] == 0
