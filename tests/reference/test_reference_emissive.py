"""Emissive surfaces as lights (docs/model.md §4.2, physical mode): the float64 reference against
brute-force quadrature and closed forms written here, and the render (Mitsuba ``direct``) against the
reference statistically.

Set-up as tests/reference/test_reference_area.py: a grey diffuse floor z = 0 (kd 0.5) seen straight down by an
orthographic camera over [-2, 2]^2, so every pixel centre p = (x, y, 0) with N = +Z is known exactly.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.reference import reference_image, shade, shade_points
from scenecompiler.reference.coverage import extended_sources, left_out
from scenecompiler.usd import read_stage

from helpers.area_scenes import HEAD as AREA_HEAD
from helpers.usd_text import write

KD = 0.5
RES = 16
L = 2.0
HEAD = AREA_HEAD + '''def Material "Glow" { token outputs:surface.connect = </Glow/P.outputs:surface>
    def Shader "P" { uniform token info:id = "PhongSurface"
        color3f inputs:diffuseColor = (0, 0, 0)
        color3f inputs:emissiveColor = (2, 2, 2)
        token outputs:surface } }
'''

#: A vertical unit square in the plane x = 0.5, z in [-0.5, 0.5], emitting toward -X (wound so that its
#: normal is -X): it pierces the floor, so the floor points at x < 0.5 see only its upper half (the
#: horizon clipping of Lambert's formula).
SQUARE = '''def Mesh "Lamp" (prepend apiSchemas = ["MaterialBindingAPI"]) { int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0.5, -0.5, -0.5), (0.5, -0.5, 0.5), (0.5, 0.5, 0.5), (0.5, 0.5, -0.5)]
    rel material:binding = </Glow> }'''

SPHERE = '''def Sphere "Lamp" (prepend apiSchemas = ["MaterialBindingAPI"]) { double radius = 0.4
    double3 xformOp:translate = (0.3, -0.2, 1.5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Glow> }'''


def _scene(tmp_path, body: str):
    return read_stage(write(tmp_path, HEAD + body, up="Z"))


def _floor_points():
    c = -2.0 + (np.arange(RES) + 0.5) * 4.0 / RES
    x, y = np.meshgrid(c, -c)            # row 0 at the top (+Y)
    return np.stack([x, y, np.zeros_like(x)], axis=-1).reshape(-1, 3)


def _brute_square(P: np.ndarray, m: int = 600) -> np.ndarray:
    """E/L of the square SQUARE at floor points P by the midpoint rule on an m x m grid of the square:
    sum max(0, N.w) max(0, -n_l.w) dA / d^2 over the part of the square above each point's horizon."""
    t = (np.arange(m) + 0.5) / m - 0.5
    yy, zz = np.meshgrid(t, t)
    Y = np.stack([np.full(yy.size, 0.5), yy.ravel(), zz.ravel()], axis=-1)
    dA = 1.0 / (m * m)
    out = np.zeros(P.shape[0])
    for k, p in enumerate(P):
        v = Y - p
        d2 = np.einsum("ij,ij->i", v, v)
        w = v / np.sqrt(d2)[:, None]
        cos_p = np.maximum(w[:, 2], 0.0)            # the floor's normal +Z: zero below its horizon
        cos_l = np.maximum(w[:, 0], 0.0)            # the lamp's normal -X: -n_l.w = w.x
        out[k] = np.sum(cos_p * cos_l / d2) * dA
    return out


@pytest.mark.slow
def test_an_emissive_square_lights_the_floor_as_lambert_with_horizon_clipping(tmp_path):
    sc = _scene(tmp_path, SQUARE)
    assert left_out(sc, "physical") == []
    assert extended_sources(sc, "physical") == ["emissive surface </Lamp>"]
    P = _floor_points()
    floor = sc.materials.index(next(s.material for s in sc.shapes if s.prim_path == "/Floor"))
    lit = P[:, 0] < 0.45                            # in front of the lamp, off its own footprint
    Pl = P[lit]
    got = shade_points(sc, Pl, np.tile([0.0, 0.0, 1.0], (Pl.shape[0], 1)), np.full(Pl.shape[0], floor))
    expected = KD / math.pi * L * _brute_square(Pl)
    # the midpoint rule's error is O(1/m^2) (a few 1e-6 relative at m = 600 this far from the lamp)
    np.testing.assert_allclose(got[:, 0], expected, rtol=2e-4, atol=1e-9)
    assert np.all(got[:, 0] > 0)
    # behind the lamp (x > 0.5) the floor sees its back: one-sided emission, nothing
    behind = P[P[:, 0] > 0.55]
    back = shade_points(sc, behind, np.tile([0.0, 0.0, 1.0], (behind.shape[0], 1)), np.full(behind.shape[0], floor))
    assert np.all(back == 0.0)


def test_an_emissive_sphere_lights_the_floor_as_its_cone(tmp_path):
    sc = _scene(tmp_path, SPHERE)
    ref, err = reference_image(sc, with_error=True)
    P = _floor_points()
    c, r = np.array([0.3, -0.2, 1.5]), 0.4
    v = c - P
    d = np.linalg.norm(v, axis=-1)
    # wholly above the horizon everywhere here (beta <= 90 - alpha): E/L = pi sin^2(alpha) cos(beta)
    assert np.all(np.arccos(v[:, 2] / d) <= math.pi / 2 - np.arcsin(r / d))
    E = math.pi * (r / d) ** 2 * (v[:, 2] / d)
    expected = (KD / math.pi * L * E).reshape(RES, RES)
    seen = np.hypot(P[:, 0] - c[0], P[:, 1] - c[1]).reshape(RES, RES) < r + 1e-9   # the camera sees the lamp
    np.testing.assert_allclose(ref[..., 0][~seen], expected[~seen], rtol=1e-9)
    assert np.all(ref[..., 0][seen] == L)           # its own emission where seen (kd = 0: nothing else)
    assert err.max() == 0.0                          # closed form, nothing occludes


def test_a_blocker_shadows_an_emissive_surface(tmp_path):
    """Visibility as for area lights: an opaque plate between the square and the floor points at x < 0
    near y = 0 removes what it hides (brute force with the plate's shadow test in the test)."""
    plate = '''def Mesh "Plate" { int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0.2, -2, 0.0001), (0.3, -2, 0.0001), (0.3, 2, 0.6), (0.2, 2, 0.6)]
    color3f[] primvars:displayColor = [(0, 0, 0)] }'''
    sc = _scene(tmp_path, SQUARE + "\n" + plate)
    P = np.array([[-0.5, 0.0, 0.0], [-1.0, 0.7, 0.0], [0.0, -0.3, 0.0]])
    floor = sc.materials.index(next(s.material for s in sc.shapes if s.prim_path == "/Floor"))
    got, err = shade(sc, P, np.tile([0.0, 0.0, 1.0], (3, 1)), np.full(3, floor), with_error=True)
    unshadowed = KD / math.pi * L * _brute_square(P)
    assert np.all(got[:, 0] < 0.95 * unshadowed)     # partly shadowed
    # brute force with the shadow: the segment from p to each node against the plate's quadrilateral
    m = 400
    t = (np.arange(m) + 0.5) / m - 0.5
    yy, zz = np.meshgrid(t, t)
    Y = np.stack([np.full(yy.size, 0.5), yy.ravel(), zz.ravel()], axis=-1)
    for k, p in enumerate(P):
        v = Y - p
        # the segment p -> Y crosses x in [0.2, 0.3]; the plate is the plane through its 4 corners
        a, b, c4 = np.array([0.2, -2, 0.0001]), np.array([0.3, -2, 0.0001]), np.array([0.2, 2, 0.6])
        n = np.cross(b - a, c4 - a)
        s = ((a - p) @ n) / (v @ n)
        hit = p + s[:, None] * v
        blocked = (s > 0) & (s < 1) & (hit[:, 0] >= 0.2) & (hit[:, 0] <= 0.3) & (np.abs(hit[:, 1]) <= 2)
        d2 = np.einsum("ij,ij->i", v, v)
        w = v / np.sqrt(d2)[:, None]
        e = np.sum(np.where(blocked, 0.0, np.maximum(w[:, 2], 0) * np.maximum(w[:, 0], 0) / d2)) / (m * m)
        exp = KD / math.pi * L * e
        # the quadrature's own estimate |I_2n - I_n| bounds it (a shadow edge crosses the lamp), within 3x,
        # plus the brute force's O(1/m) error at the plate's edge
        assert abs(got[k, 0] - exp) <= 3.0 * err[k, 0] + 2e-3 * exp, (k, got[k, 0], exp, err[k, 0])


def test_a_two_sided_sphere_does_not_light_itself(variant):
    """Regression (render): a two-sided ``phong_area`` sphere seen from outside with emitter samples only
    gave 0.0253 for its emission 0.02 (kd 0.5): Mitsuba's sphere sampled points beside the shading point
    whose back face, two-sided, counted.  A convex emitter cannot light itself: exactly e."""
    import mitsuba as mi
    e = 0.02
    sc = mi.load_dict({
        "type": "scene", "integrator": {"type": "direct", "bsdf_samples": 0, "emitter_samples": 1},
        "sensor": {"type": "perspective", "fov": 30,
                   "to_world": mi.ScalarTransform4f().look_at([0, 0, 6], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": 16}},
        "s": {"type": "sphere", "radius": 1.0,
              "bsdf": {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]},
                       "two_sided": True},
              "emitter": {"type": "phong_area", "radiance": {"type": "rgb", "value": [e, e, e]}, "two_sided": True,
                          "sphere_center": [0, 0, 0], "sphere_radius": 1.0}}})
    img = np.array(mi.render(sc))
    np.testing.assert_allclose(img[6:10, 6:10], e, rtol=1e-5)


#: SQUARE as a UsdLux mesh light of intensity 2 (no material): the same radiance as the Glow material.
MESH_LIGHT = SQUARE.replace('(prepend apiSchemas = ["MaterialBindingAPI"])', '(prepend apiSchemas = ["MeshLightAPI"])') \
    .replace("rel material:binding = </Glow> }", "float inputs:intensity = 1\n    float inputs:exposure = 1 }")


@pytest.mark.parametrize("body", [SQUARE, SPHERE, MESH_LIGHT], ids=["square", "sphere", "mesh_light"])
def test_the_render_of_an_emissive_surface_matches_the_reference(variant, tmp_path, body):
    from scenecompiler.validation import montecarlo
    sc = _scene(tmp_path, body)
    ext = montecarlo.extended_scene(sc)
    assert ext is not None
    st = montecarlo.check_extended(ext, seed=1).stat
    assert st.passed, st.reasons


@pytest.mark.slow
def test_a_mesh_light_lights_the_floor_as_its_emissive_surface(tmp_path):
    """UsdLux MeshLightAPI (docs/model.md §4.2): L = intensity * 2^exposure = 2 from the mesh, as the emissive
    square: the same brute force, not left out."""
    sc = _scene(tmp_path, MESH_LIGHT)
    assert left_out(sc, "physical") == [] and extended_sources(sc, "physical") == ["emissive surface </Lamp>"]
    P = _floor_points()
    Pl = P[P[:, 0] < 0.45]
    floor = sc.materials.index(next(s.material for s in sc.shapes if s.prim_path == "/Floor"))
    got = shade_points(sc, Pl, np.tile([0.0, 0.0, 1.0], (Pl.shape[0], 1)), material_ids=np.full(Pl.shape[0], floor))
    np.testing.assert_allclose(got[:, 0], KD / math.pi * L * _brute_square(Pl), rtol=2e-4, atol=1e-9)


def test_a_normalized_mesh_light_divides_by_its_world_area(tmp_path):
    body = '''def Mesh "Lamp" (prepend apiSchemas = ["MeshLightAPI"]) { int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 1), (2, 0, 1), (0, 1, 1)]
    float inputs:intensity = 3
    bool inputs:normalize = 1
    float3 xformOp:scale = (2, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"] }'''
    sc = _scene(tmp_path, body)
    lamp = {s.prim_path: s for s in sc.shapes}["/Lamp"]
    assert lamp.material.emission == pytest.approx((1.5, 1.5, 1.5), rel=1e-12)   # area 1/2 * 4 * 1 = 2 m^2

