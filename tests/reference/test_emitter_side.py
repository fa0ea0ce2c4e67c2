"""The emitting side of a mesh with an authored normal (docs/model.md §6): the side its shading normal
faces, in the float64 reference, the arbiter and the render, against a brute-force integral written here.

A unit square at z = 1 over the grey floor of tests/helpers/area_scenes.py, wound so that its faces'
own normal is +Z (away from the floor), with an authored constant normal n = (sin 60, 0, -cos 60): a
point y of it emits toward a floor point p where n.(p - y) > 0, i.e. where y_x < p_x + cot 60, so the
floor points with p_x in (-1.08, -0.08) see part of the square emitting, those with larger p_x all
of it; the solid angle it covers is the geometric one, |cos_g| dA / d^2 with cos_g the faces' +Z.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.reference import shade_points
from scenecompiler.reference.area_sources import Source
from scenecompiler.reference.emissive import mesh_closed_form, source_fields
from scenecompiler.reference.emitter_side import clipped_polygon
from scenecompiler.usd import read_stage

from helpers.area_scenes import HEAD as AREA_HEAD
from helpers.lambert import polygon_irradiance
from helpers.usd_text import write

UP = np.array([0.0, 0.0, 1.0])
KD = 0.5
E = 2.0
TILT = math.radians(60.0)
NA = np.array([math.sin(TILT), 0.0, -math.cos(TILT)])
HEAD = AREA_HEAD + f'''def Material "Glow" {{ token outputs:surface.connect = </Glow/P.outputs:surface>
    def Shader "P" {{ uniform token info:id = "PhongSurface"
        color3f inputs:diffuseColor = (0, 0, 0)
        color3f inputs:emissiveColor = ({E}, {E}, {E})
        token outputs:surface }} }}
'''
LAMP = f'''def Mesh "Lamp" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-0.5, -0.5, 1), (0.5, -0.5, 1), (0.5, 0.5, 1), (-0.5, 0.5, 1)]
    normal3f[] normals = [({float(NA[0])!r}, 0, {float(NA[2])!r})] (interpolation = "constant")
    rel material:binding = </Glow> }}'''


def _scene(tmp_path):
    return read_stage(write(tmp_path, HEAD + LAMP, up="Z"))


def _floor_points(res: int = 16) -> np.ndarray:
    c = -2.0 + (np.arange(res) + 0.5) * 4.0 / res
    x, y = np.meshgrid(c, -c)
    return np.stack([x, y, np.zeros_like(x)], axis=-1).reshape(-1, 3)


def _expected(P: np.ndarray) -> np.ndarray:
    """E/L at floor points P: Lambert's formula on the part of the square the authored normal faces
    from each point, the rectangle y_x < p_x + cot 60 (module docstring)."""
    out = np.zeros(P.shape[0])
    for k, p in enumerate(P):
        x1 = min(0.5, p[0] + 1.0 / math.tan(TILT))
        if x1 > -0.5:
            out[k] = polygon_irradiance(p, UP, np.array([[-0.5, -0.5, 1.0], [x1, -0.5, 1.0], [x1, 0.5, 1.0], [-0.5, 0.5, 1.0]]))
    return out


def test_the_reference_lights_the_floor_from_the_side_the_authored_normal_faces(tmp_path):
    sc = _scene(tmp_path)
    P = _floor_points()
    floor = sc.materials.index(next(s.material for s in sc.shapes if s.prim_path == "/Floor"))
    N = np.tile([0.0, 0.0, 1.0], (P.shape[0], 1))
    got = shade_points(sc, P, N, np.full(P.shape[0], floor))[:, 0]
    expected = KD / math.pi * E * _expected(P)
    part = (P[:, 0] > -1.08) & (P[:, 0] < -0.08)
    assert part.sum() >= 16 and np.all(expected[P[:, 0] > -0.9] > 0)   # the clipped and the whole square
    # the authored normal is float32 (normal3f): the clipping line moves by ~1e-8
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-12)


def test_a_constant_normal_clips_each_triangle_at_the_plane_through_the_point():
    """clipped_polygon against the brute-force integral: the emitting part of one triangle, from points
    that see none, part and all of it."""
    tri = np.array([[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.5, 0.5, 1.0]])
    P = np.array([[-2.0, 0.0, 0.0], [-0.6, 0.1, 0.0], [-0.3, -0.2, 0.0], [0.4, 0.3, 0.0], [1.5, 0.0, 0.0]])
    N = np.tile([0.0, 0.0, 1.0], (P.shape[0], 1))
    got = clipped_polygon(P, N, tri, NA)
    ref = []
    for p in P:   # the triangle y_y <= y_x cut at y_x = x1 is the triangle below
        x1 = min(0.5, p[0] + 1.0 / math.tan(TILT))
        ref.append(0.0 if x1 <= -0.5 else polygon_irradiance(p, UP, np.array([[-0.5, -0.5, 1.0], [x1, -0.5, 1.0], [x1, x1, 1.0]])))
    assert got[0] == 0.0 and np.all(got[1:] > 0.0)   # none; part (p_x = -0.6, -0.3); all of it
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


def test_smooth_normals_leave_the_closed_form_to_the_quadrature(tmp_path):
    """A triangle whose shading normal varies has an emitting part bounded by a quadric: no closed form."""
    sc = _scene(tmp_path)
    lamp = next(s for s in sc.shapes if s.prim_path == "/Lamp")
    from dataclasses import replace
    nrm = np.array(lamp.normals, float)
    nrm[0] = [0.0, 0.0, -1.0]
    src = Source(**source_fields(replace(lamp, normals=nrm), two_sided=False))
    assert mesh_closed_form(src, np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])) is None
    flat = Source(**source_fields(lamp, two_sided=False))
    assert mesh_closed_form(flat, np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))[0] > 0


def test_the_arbiter_lights_the_floor_from_the_side_the_authored_normal_faces(tmp_path):
    from scenecompiler.arbiter.estimate import prepare, sample
    sc = _scene(tmp_path)
    rows, cols = np.array([8, 8, 3, 12, 7]), np.array([4, 5, 6, 9, 13])
    px = prepare(sc, rows, cols)
    n = 1 << 15
    s1, s2 = sample(sc, px, n, np.random.default_rng(3))
    mean = s1 / n
    se = np.sqrt(np.maximum(s2 / n - mean * mean, 0.0) / (n - 1))
    expected = KD / math.pi * E * _expected(px.position)
    assert np.all(expected > 0)
    assert np.all(np.abs(px.exact[:, 0] + mean[:, 0] - expected) < 4.5 * se[:, 0] + 1e-9)


@pytest.mark.parametrize("two_sided", [False, True], ids=["one_sided", "two_sided"])
def test_the_render_lights_the_floor_as_the_reference(variant, tmp_path, two_sided):
    """Mitsuba's emitter samples of a mesh with shading normals carry the density of the shading
    normal's cosine (phong_plugin/area.py): with them the floor under the lamp was up to 2x too bright
    or dark; phong_area weights its own samples by the geometric normal's density
    (phong_plugin/mesh_sampling.py)."""
    from dataclasses import replace

    from scenecompiler.validation import montecarlo
    sc = _scene(tmp_path)
    sc = replace(sc, light_model=replace(sc.light_model, two_sided=two_sided))
    ext = montecarlo.extended_scene(sc)
    st = montecarlo.check_extended(ext, seed=1).stat
    assert st.passed, st.reasons


def test_the_arbiter_does_not_block_a_lamp_seen_at_a_grazing_angle_by_the_lamp_itself(tmp_path):
    """The arbiter's shadow ray leaves the floor eps above it: along wi from there it met the lamp's plane
    eps / cos early, within its 2 eps margin below 60 degrees (half the samples blocked at x = 1.9)."""
    from scenecompiler.arbiter.estimate import prepare, sample
    down = "\n".join(ln for ln in LAMP.replace("[0, 1, 2, 3]", "[3, 2, 1, 0]").split("\n") if "normal3f" not in ln)
    sc = read_stage(write(tmp_path, HEAD + down, up="Z"))
    rows, cols = np.array([7, 7, 2]), np.array([13, 15, 15])
    px = prepare(sc, rows, cols)
    n = 1 << 14
    s1, s2 = sample(sc, px, n, np.random.default_rng(4))
    mean = s1 / n
    se = np.sqrt(np.maximum(s2 / n - mean * mean, 0.0) / (n - 1))
    square = np.array([[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.5, 0.5, 1.0], [-0.5, 0.5, 1.0]])
    expected = np.array([KD / math.pi * E * polygon_irradiance(p, UP, square) for p in px.position])
    assert np.all(np.abs(mean[:, 0] - expected) < 4.5 * se[:, 0] + 1e-9)


def test_a_face_of_varying_normals_millimetres_from_the_point_is_integrated_in_closed_form():
    """A 2 m triangle 4 mm above a point, its vertex normals tilted toward the point's foot (every point of
    it emits toward the point: checked on a grid), so that E/L is Lambert's formula on the whole triangle.
    Its nodes alone (4 x 4 and 7 x 7 on the triangle, 50 cm apart) cannot see the near field; the closed
    form of the foot's normal plus the nodes' difference does (emissive.mesh_closed_form with an order;
    physical fuzz seed 3604377567, cases 1552 and 1851)."""
    from scenecompiler.model import Material, TriangleMesh
    h = 0.004
    tri = np.array([[-1.0, -0.8, h], [1.2, -0.6, h], [0.1, 1.1, h]])
    foot = np.array([0.05, -0.05, h])
    nv = np.array([np.append(-0.3 * (v - foot)[:2], -1.0) for v in tri])
    nv /= np.linalg.norm(nv, axis=1, keepdims=True)
    glow = TriangleMesh("/Glow", tri, np.array([[0, 2, 1]]), normals=nv, material=Material(emission=(1.0, 1.0, 1.0)))
    src = Source(**source_fields(glow, two_sided=False))
    assert src.triangle_normals is not None
    p, n = np.array([[0.05, -0.05, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    # every point of the triangle emits toward p (the shading normal there faces it)
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = u + v <= 1
    b = np.stack([1 - u[keep] - v[keep], u[keep], v[keep]], axis=1)
    y, ns = b @ tri, b @ nv
    assert np.all(np.einsum("ki,ki->k", ns, p - y) > 0)
    want = polygon_irradiance(p[0], n[0], tri)
    assert want > 0.9 * math.pi
    for order in (8, 16):
        got = mesh_closed_form(src, p, n, order)[0]
        assert abs(got - want) <= 1e-9 * want, (order, got, want)
    # the nodes alone, what the reference used to integrate here: far off
    from scenecompiler.reference.emissive import mesh_nodes
    w, _, wgt = mesh_nodes(src, p, 16)
    nodes = float(np.sum(np.maximum(np.einsum("kmi,ki->km", w, n), 0.0) * wgt))
    assert abs(nodes - want) > 0.5 * want
