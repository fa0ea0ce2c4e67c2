"""scenecompiler.usd geometry: meshes, analytic prims, transforms, instancing, units, time.

Expectations are computed by hand (closed form) in each test, never read back from the reader.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdUtils

from scenecompiler.model import Rectangle, Sphere, TriangleMesh
from scenecompiler.usd import read_stage
from scenecompiler.usd.topology import ear_clip, triangulate

from helpers.usd_text import compact, write  # noqa: E402  (tests/helpers/usd_text.py)


def shapes_by_path(scene):
    return {s.prim_path: s for s in scene.shapes}


def tri_normals(mesh: TriangleMesh) -> np.ndarray:
    p = mesh.positions[mesh.indices]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def tri_areas(P2: np.ndarray, T: np.ndarray) -> np.ndarray:
    a, b, c = P2[T[:, 0]], P2[T[:, 1]], P2[T[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def shoelace(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def point_in_polygon(pt, poly) -> bool:
    x, y = pt
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


# --------------------------------------------------------------------------------------------- triangulation

L_SHAPE = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)  # area 3, reflex vertex at index 3
ARROW = np.array([[0, 0], [4, 2], [0, 4], [1, 2]], float)  # concave quad (dart), reflex vertex at index 3


@pytest.mark.parametrize("poly,rot", [(L_SHAPE, 0), (L_SHAPE, 3), (ARROW, 0), (ARROW, 1),
                                      (np.array([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]],
                                                float), 5)])
def test_concave_polygon_triangulation_covers_exactly_the_polygon(poly, rot):
    poly = np.roll(poly, rot, axis=0)
    k = len(poly)
    pts = np.column_stack([poly, np.zeros(k)])
    tri, face = triangulate(np.array([k]), np.arange(k), pts)
    assert tri.shape == (k - 2, 3) and (face == 0).all()
    areas = tri_areas(poly, tri)
    assert np.all(areas > 0), "every triangle keeps the polygon's counter-clockwise winding"
    assert math.isclose(areas.sum(), shoelace(poly), rel_tol=1e-12)
    for t in tri:  # no triangle outside: its centroid is inside the polygon (with positive areas summing to
        assert point_in_polygon(poly[t].mean(axis=0), poly)  # the polygon area this rules out overlaps)


def test_ear_clip_in_3d_plane():
    # the L shape in the plane x + y + z = const, tilted: projection must not matter
    u, v = np.array([1.0, -1.0, 0.0]) / math.sqrt(2), np.array([1.0, 1.0, -2.0]) / math.sqrt(6)
    pts = L_SHAPE[:, :1] * u + L_SHAPE[:, 1:] * v + 5.0
    t = ear_clip(pts)
    p = pts[t]
    cr = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(cr, axis=1)
    assert math.isclose(area.sum(), 3.0, rel_tol=1e-12)
    nrm = np.cross(u, v)
    assert np.all(cr @ nrm > 0)


def test_concave_ngon_mesh_from_usd(tmp_path):
    pts = ", ".join(f"({x}, {y}, 0)" for x, y in L_SHAPE)
    p = write(tmp_path, f"""
def Mesh "L" {{
    point3f[] points = [{pts}]
    int[] faceVertexCounts = [6]
    int[] faceVertexIndices = [0, 1, 2, 3, 4, 5]
    uniform token subdivisionScheme = "none"
}}""")
    m = read_stage(p).shapes[0]
    assert isinstance(m, TriangleMesh) and m.triangle_count == 4 and m.normals is None
    areas = tri_areas(m.positions[:, :2], m.indices)
    assert np.all(areas > 0) and math.isclose(areas.sum(), 3.0, rel_tol=1e-12)


def test_concave_quad_among_other_faces(tmp_path):
    # a triangle and the dart quad with its reflex vertex at index 3 (diagonal 0-2 would fold): mixed-face path
    p = write(tmp_path, """
def Mesh "M" {
    point3f[] points = [(10,0,0),(11,0,0),(10,1,0), (0,0,0),(4,2,0),(0,4,0),(1,2,0)]
    int[] faceVertexCounts = [3, 4]
    int[] faceVertexIndices = [0,1,2, 3,4,5,6]
    uniform token subdivisionScheme = "none"
}""")
    m = read_stage(p).shapes[0]
    areas = tri_areas(m.positions[:, :2], m.indices)
    assert m.triangle_count == 3 and np.all(areas > 0)
    assert math.isclose(areas.sum(), 0.5 + shoelace(ARROW), rel_tol=1e-12)


def test_mixed_faces_and_holes(tmp_path):
    # a triangle, a convex pentagon, a quad; the quad is a hole
    p = write(tmp_path, """
def Mesh "M" {
    point3f[] points = [(0,0,0),(1,0,0),(0,1,0), (2,0,0),(3,0,0),(3.5,1,0),(2.5,2,0),(1.5,1,0), (4,0,0),(5,0,0),(5,1,0),(4,1,0)]
    int[] faceVertexCounts = [3, 5, 4]
    int[] faceVertexIndices = [0,1,2, 3,4,5,6,7, 8,9,10,11]
    int[] holeIndices = [2]
    uniform token subdivisionScheme = "none"
}""")
    m = read_stage(p).shapes[0]
    assert m.triangle_count == 1 + 3
    pent = np.array([[2, 0], [3, 0], [3.5, 1], [2.5, 2], [1.5, 1]], float)
    areas = tri_areas(m.positions[:, :2], m.indices)
    assert np.all(areas > 0)
    assert math.isclose(areas.sum(), 0.5 + shoelace(pent), rel_tol=1e-12)
    assert not np.isin(m.indices, [8, 9, 10, 11]).any()


# --------------------------------------------------------------------------------------------- normals

CUBE_PTS = "[(-1,-1,-1),(1,-1,-1),(1,1,-1),(-1,1,-1),(-1,-1,1),(1,-1,1),(1,1,1),(-1,1,1)]"
# outward counter-clockwise quads: -z, +z, -y, +y, -x, +x
CUBE_IDX = "[0,3,2,1, 4,5,6,7, 0,1,5,4, 3,7,6,2, 0,4,7,3, 1,2,6,5]"
CUBE_N = [(0, 0, -1), (0, 0, 1), (0, -1, 0), (0, 1, 0), (-1, 0, 0), (1, 0, 0)]


def test_facevarying_normal_cube(tmp_path):
    fv = ", ".join(f"({x},{y},{z})" for n in CUBE_N for (x, y, z) in [n] * 4)
    p = write(tmp_path, f"""
def Mesh "Cube" {{
    point3f[] points = {CUBE_PTS}
    int[] faceVertexCounts = [4,4,4,4,4,4]
    int[] faceVertexIndices = {CUBE_IDX}
    normal3f[] primvars:normals = [{fv}] (interpolation = "faceVarying")
}}""")
    m = read_stage(p).shapes[0]
    assert m.positions.shape == (24, 3) and m.triangle_count == 12  # split: one vertex per face corner
    geo = tri_normals(m)
    expected = np.repeat(np.array(CUBE_N, float), 2, axis=0)
    np.testing.assert_allclose(geo, expected, atol=1e-12)  # winding agrees with the authored normals
    np.testing.assert_allclose(m.normals[m.indices[:, 0]], expected, atol=1e-7)
    # every vertex of a face carries that face's normal
    for t, n in zip(m.indices, expected):
        np.testing.assert_allclose(m.normals[t], np.tile(n, (3, 1)), atol=1e-7)


def test_uniform_and_constant_and_vertex_normals(tmp_path):
    un = ", ".join(f"({x},{y},{z})" for (x, y, z) in CUBE_N)
    p = write(tmp_path, f"""
def Mesh "U" {{
    point3f[] points = {CUBE_PTS}
    int[] faceVertexCounts = [4,4,4,4,4,4]
    int[] faceVertexIndices = {CUBE_IDX}
    normal3f[] normals = [{un}] (interpolation = "uniform")
}}
def Mesh "C" {{
    point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0,1,2,3]
    normal3f[] primvars:normals = [(0, 0, 2)] (interpolation = "constant")
}}
def Mesh "V" {{
    point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0,1,2,3]
    normal3f[] normals = [(0,0,1),(1,0,1),(0,0,1),(0,1,1)] (interpolation = "vertex")
}}""")
    s = shapes_by_path(read_stage(p))
    u = s["/U"]
    assert u.positions.shape == (24, 3)
    np.testing.assert_allclose(u.normals[u.indices[:, 0]], np.repeat(np.array(CUBE_N, float), 2, axis=0), atol=1e-7)
    np.testing.assert_allclose(s["/C"].normals, np.tile([0, 0, 1.0], (4, 1)))
    r = 1 / math.sqrt(2)
    np.testing.assert_allclose(s["/V"].normals, [[0, 0, 1], [r, 0, r], [0, 0, 1], [0, r, r]], atol=1e-7)


def test_normals_use_inverse_transpose_and_zero_normal_is_replaced(tmp_path):
    p = write(tmp_path, """
def Mesh "M" {
    float3 xformOp:scale = (2, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
    point3f[] points = [(0,0,0),(1,0,-1),(1,1,-1),(0,1,0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0,1,2,3]
    normal3f[] normals = [(1,0,1),(1,0,1),(0,0,0),(1,0,1)] (interpolation = "vertex")
}""")
    m = read_stage(p).shapes[0]
    # plane x + z = 0 scaled by 2 in x: world plane x/2 + z = 0, normal (1/2, 0, 1) normalised
    n_exp = np.array([0.5, 0.0, 1.0]) / math.hypot(0.5, 1.0)
    for i in (0, 1, 3):
        np.testing.assert_allclose(m.normals[i], n_exp, atol=1e-7)
    # the zero-length normal is replaced by the geometric (area-weighted) normal, the same plane normal here
    np.testing.assert_allclose(m.normals[2], n_exp, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-12)


def test_normals_absent_flat_or_smooth(tmp_path):
    body = """
def Mesh "{name}" {{
    point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,1)]
    int[] faceVertexCounts = [3, 3]
    int[] faceVertexIndices = [0,1,2, 0,2,3]
    {scheme}
}}"""
    p = write(tmp_path, body.format(name="Flat", scheme='uniform token subdivisionScheme = "none"')
              + body.format(name="Smooth", scheme=""))
    s = shapes_by_path(read_stage(p))
    assert s["/Flat"].normals is None
    sm = s["/Smooth"]
    # area-weighted: vertex 1 touches only triangle 0 (normal +z); vertex 0 and 2 touch both triangles
    n0 = np.cross([1, 0, 0], [1, 1, 0])      # 2 * area * normal of triangle (0,1,2)
    n1 = np.cross([1, 1, 0], [0, 1, 1])      # of triangle (0,2,3)
    both = (n0 + n1) / np.linalg.norm(n0 + n1)
    np.testing.assert_allclose(sm.normals[1], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(sm.normals[0], both, atol=1e-12)
    np.testing.assert_allclose(sm.normals[3], n1 / np.linalg.norm(n1), atol=1e-12)


def test_left_handed_orientation_flips_winding(tmp_path):
    body = """
def Mesh "{n}" {{
    uniform token orientation = "{o}"
    point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0,1,2,3]
    uniform token subdivisionScheme = "none"
}}"""
    p = write(tmp_path, body.format(n="R", o="rightHanded") + body.format(n="L", o="leftHanded"))
    s = shapes_by_path(read_stage(p))
    np.testing.assert_allclose(tri_normals(s["/R"]), [[0, 0, 1]] * 2, atol=1e-12)
    np.testing.assert_allclose(tri_normals(s["/L"]), [[0, 0, -1]] * 2, atol=1e-12)


def test_mirror_transform_keeps_front_face(tmp_path):
    p = write(tmp_path, """
def Mesh "M" {
    float3 xformOp:scale = (-1, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
    point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0,1,2,3]
    uniform token subdivisionScheme = "none"
}
def Plane "P" {
    float3 xformOp:scale = (-1, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}""")
    s = shapes_by_path(read_stage(p))
    # mirroring x keeps the +z normal (inverse transpose of diag(-1,1,1) maps +z to +z)
    np.testing.assert_allclose(tri_normals(s["/M"]), [[0, 0, 1]] * 2, atol=1e-12)
    np.testing.assert_allclose(s["/P"].normal, [0, 0, 1], atol=1e-12)


# --------------------------------------------------------------------------------------------- analytic prims

def test_nested_transforms_sphere(tmp_path):
    p = write(tmp_path, """
def Xform "A" {
    double3 xformOp:translate = (1, 0, 0)
    float xformOp:rotateZ = 90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]
    def Xform "B" {
        double3 xformOp:translate = (2, 0, 0)
        float3 xformOp:scale = (3, 3, 3)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
        def Sphere "S" {
            double radius = 0.5
            double3 xformOp:translate = (0, 1, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }
    }
}""")
    s = read_stage(p).shapes[0]
    assert isinstance(s, Sphere)
    # local (0,1,0) -> scale 3 -> (0,3,0) -> +(2,0,0) -> (2,3,0) -> rotZ 90 -> (-3,2,0) -> +(1,0,0) -> (-2,2,0)
    np.testing.assert_allclose(s.center, (-2, 2, 0), atol=1e-12)
    assert math.isclose(s.radius, 1.5, rel_tol=1e-12)


def test_non_uniform_sphere_becomes_ellipsoid_mesh(tmp_path):
    p = write(tmp_path, """
def Sphere "E" {
    double radius = 2
    float3 xformOp:scale = (1, 2, 0.5)
    double3 xformOp:translate = (1, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
}""")
    m = read_stage(p).shapes[0]
    assert isinstance(m, TriangleMesh) and m.normals is not None
    q = m.positions - 1.0
    np.testing.assert_allclose((q[:, 0] / 2) ** 2 + (q[:, 1] / 4) ** 2 + (q[:, 2] / 1) ** 2, 1.0, atol=1e-9)
    # analytic ellipsoid normal: gradient (x/a^2, y/b^2, z/c^2)
    g = q / np.array([4.0, 16.0, 1.0])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    np.testing.assert_allclose(m.normals, g, atol=1e-6)
    P = m.positions[m.indices]
    cr = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    ok = np.linalg.norm(cr, axis=1) > 1e-9  # degenerate pole triangles are kept but have no direction
    assert np.all(np.einsum("ij,ij->i", cr[ok], P[ok].mean(axis=1) - 1.0) > 0)  # outward winding


def test_cube_plane_cylinder_cone_capsule(tmp_path):
    p = write(tmp_path, """
def Cube "Cube" { double size = 3 }
def Plane "PZ" { double width = 4
    double length = 2 }
def Plane "PY" { double width = 4
    double length = 2
    uniform token axis = "Y" }
def Plane "PX" { double width = 4
    double length = 2
    uniform token axis = "X" }
def Cylinder "Cyl" { double radius = 0.5
    double height = 3
    uniform token axis = "X" }
def Cone "Cone" { double radius = 1
    double height = 2
    uniform token axis = "Y" }
def Capsule "Cap" { double radius = 0.5
    double height = 1 }
""")
    s = shapes_by_path(read_stage(p))
    cube = s["/Cube"]
    assert cube.normals is None and cube.triangle_count == 12
    np.testing.assert_allclose(cube.positions.min(0), -1.5)
    np.testing.assert_allclose(cube.positions.max(0), 1.5)
    c = cube.positions[cube.indices].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", tri_normals(cube), c) > 0)  # outward winding
    area = 0.5 * np.linalg.norm(np.cross(*(np.diff(cube.positions[cube.indices], axis=1).transpose(1, 0, 2))), axis=1)
    assert math.isclose(area.sum(), 6 * 9.0, rel_tol=1e-12)

    for name, normal, w_axis, l_axis in (("/PZ", 2, 0, 1), ("/PY", 1, 0, 2), ("/PX", 0, 2, 1)):
        r = s[name]
        assert isinstance(r, Rectangle)
        n = np.zeros(3); n[normal] = 1
        np.testing.assert_allclose(r.normal, n, atol=1e-12)
        extent = 2 * np.abs(np.array(r.u)) + 2 * np.abs(np.array(r.v))
        assert math.isclose(extent[w_axis], 4) and math.isclose(extent[l_axis], 2)

    cyl = s["/Cyl"]
    np.testing.assert_allclose(cyl.positions.min(0), [-1.5, -0.5, -0.5], atol=1e-12)
    np.testing.assert_allclose(cyl.positions.max(0), [1.5, 0.5, 0.5], atol=1e-12)
    side = np.abs(cyl.normals[:, 0]) < 1e-12
    np.testing.assert_allclose(np.hypot(cyl.positions[side, 1], cyl.positions[side, 2]), 0.5, atol=1e-12)
    np.testing.assert_allclose(cyl.normals[side][:, 1:], cyl.positions[side][:, 1:] / 0.5, atol=1e-12)

    cone = s["/Cone"]
    np.testing.assert_allclose(cone.positions.min(0), [-1, -1, -1], atol=1e-12)
    np.testing.assert_allclose(cone.positions.max(0), [1, 1, 1], atol=1e-12)
    apex = cone.positions[:, 1] > 1 - 1e-12
    assert apex.any()
    # side normal of a cone of radius 1, height 2: (2 cos, 1, 2 sin)/sqrt(5) with the axis along +Y
    base_side = (cone.positions[:, 1] < -1 + 1e-12) & (np.abs(cone.normals[:, 1] + 1) > 1e-9)
    np.testing.assert_allclose(cone.normals[base_side][:, 1], 1 / math.sqrt(5), atol=1e-12)

    cap = s["/Cap"]
    np.testing.assert_allclose(cap.positions.min(0), [-0.5, -0.5, -1.0], atol=1e-9)
    np.testing.assert_allclose(cap.positions.max(0), [0.5, 0.5, 1.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(cap.normals, axis=1), 1.0, atol=1e-12)


def test_cylinder_1_and_capsule_1_radii(tmp_path):
    p = write(tmp_path, """
def Cylinder_1 "F" { double radiusBottom = 1
    double radiusTop = 0.5
    double height = 2 }
def Capsule_1 "C" { double radiusBottom = 0.5
    double radiusTop = 0.5
    double height = 2
    uniform token axis = "Y" }""")
    s = shapes_by_path(read_stage(p))
    f = s["/F"]
    r = np.hypot(f.positions[:, 0], f.positions[:, 1])
    assert math.isclose(r[f.positions[:, 2] < -0.999].max(), 1.0) and math.isclose(r[f.positions[:, 2] > 0.999].max(), 0.5)
    c = s["/C"]
    np.testing.assert_allclose(c.positions.min(0), [-0.5, -1.5, -0.5], atol=1e-9)
    np.testing.assert_allclose(c.positions.max(0), [0.5, 1.5, 0.5], atol=1e-9)


# --------------------------------------------------------------------------------------------- instancing

def test_instanceable_references(tmp_path):
    p = write(tmp_path, """
class Xform "Proto" {
    def Sphere "Ball" { double radius = 0.25
        double3 xformOp:translate = (0, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"] }
}
def Xform "I1" (instanceable = true
    references = </Proto>) {
    double3 xformOp:translate = (5, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "I2" (instanceable = true
    references = </Proto>) {
    double3 xformOp:translate = (-5, 0, 0)
    float3 xformOp:scale = (2, 2, 2)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
}""")
    stage = Usd.Stage.Open(str(p))
    assert stage.GetPrimAtPath("/I1").IsInstance()
    s = shapes_by_path(read_stage(p))
    assert set(s) == {"/I1/Ball", "/I2/Ball"}
    np.testing.assert_allclose(s["/I1/Ball"].center, (5, 1, 0))
    np.testing.assert_allclose(s["/I2/Ball"].center, (-5, 2, 0))
    assert math.isclose(s["/I2/Ball"].radius, 0.5)


def test_point_instancer(tmp_path):
    p = write(tmp_path, """
def PointInstancer "PI" {
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    point3f[] positions = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)]
    int[] protoIndices = [0, 1, 0, 0]
    float3[] scales = [(1, 1, 1), (1, 1, 1), (2, 2, 2), (1, 1, 1)]
    int64[] invisibleIds = [3]
    rel prototypes = [</PI/Protos/Ball>, </PI/Protos/Tri>]
    def Scope "Protos" {
        def Sphere "Ball" { double radius = 0.5
            double3 xformOp:translate = (0, 1, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"] }
        def Mesh "Tri" { point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]
            int[] faceVertexCounts = [3]
            int[] faceVertexIndices = [0,1,2] }
    }
}""")
    sc = read_stage(p)
    spheres = sorted((s for s in sc.shapes if isinstance(s, Sphere)), key=lambda s: s.center[0])
    meshes = [s for s in sc.shapes if isinstance(s, TriangleMesh)]
    assert len(spheres) == 2 and len(meshes) == 1  # instance 3 invisible; prototypes are not drawn by themselves
    # instance 0: (0,0,0) + proto translate (0,1,0) + instancer (0,0,10)
    np.testing.assert_allclose(spheres[0].center, (0, 1, 10))
    assert math.isclose(spheres[0].radius, 0.5)
    # instance 2: scale 2 applies to the prototype's xform too: proto (0,1,0)*2 + (2,0,0) + (0,0,10)
    np.testing.assert_allclose(spheres[1].center, (2, 2, 10))
    assert math.isclose(spheres[1].radius, 1.0)
    np.testing.assert_allclose(meshes[0].positions, [[1, 0, 10], [2, 0, 10], [1, 1, 10]])


# --------------------------------------------------------------------------------------------- stage-level

def test_visibility_and_purpose(tmp_path):
    p = write(tmp_path, """
def Xform "Hidden" { token visibility = "invisible"
    def Sphere "A" {} }
def Sphere "Guide" { uniform token purpose = "guide" }
def Sphere "Proxy" { uniform token purpose = "proxy" }
def Sphere "Render" { uniform token purpose = "render" }
def Sphere "Default" {}
def Xform "G" { uniform token purpose = "guide"
    def Sphere "Inherited" {}
    def Sphere "Own" { uniform token purpose = "render" } }
def SphereLight "HiddenLight" { token visibility = "invisible" }
""")
    sc = read_stage(p)
    assert {s.prim_path for s in sc.shapes} == {"/Render", "/Default", "/G/Own"}
    assert sc.lights == ()


def test_z_up_twin(tmp_path):
    body = """
def Sphere "S" {{ double radius = 0.5
    double3 xformOp:translate = {c}
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
def Mesh "M" {{ point3f[] points = {pts}
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0,1,2]
    uniform token subdivisionScheme = "none" }}
def SphereLight "L" {{ bool treatAsPoint = true
    double3 xformOp:translate = {lc}
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
"""
    # Y-up -> Z-up: rotate +90 degrees about X: (x, y, z) -> (x, -z, y)
    R = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    c, lc = np.array([1.0, 2.0, 3.0]), np.array([-1.0, 4.0, 0.5])
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1]], float)
    fmt = lambda a: "(" + ", ".join(map(str, a)) + ")"
    fmtp = lambda P: "[" + ", ".join(fmt(q) for q in P) + "]"
    y = write(tmp_path, body.format(c=fmt(c), pts=fmtp(pts), lc=fmt(lc)), up="Y", name="y.usda")
    z = write(tmp_path, body.format(c=fmt(R @ c), pts=fmtp(pts @ R.T), lc=fmt(R @ lc)), up="Z", name="z.usda")
    sy, sz = read_stage(y), read_stage(z)
    assert sy.up_axis == "Y" and sz.up_axis == "Z"
    ay, az = shapes_by_path(sy), shapes_by_path(sz)
    np.testing.assert_allclose(R @ np.array(ay["/S"].center), az["/S"].center, atol=1e-12)
    np.testing.assert_allclose(ay["/M"].positions @ R.T, az["/M"].positions, atol=1e-12)
    np.testing.assert_allclose(R @ np.array(sy.lights[0].position), sz.lights[0].position, atol=1e-12)
    # the default camera is the same view, rotated
    for f in ("position", "forward", "up"):
        np.testing.assert_allclose(R @ np.array(getattr(sy.camera, f)), getattr(sz.camera, f), atol=1e-9)
    assert sz.camera.up == (0.0, 0.0, 1.0) or abs(sz.camera.up[2]) > 0.5


def test_meters_per_unit_scales_everything(tmp_path):
    body = """
def Sphere "S" { double radius = 50
    double3 xformOp:translate = (100, 200, 300)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Mesh "M" { point3f[] points = [(0,0,0),(100,0,0),(0,100,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0,1,2] }
def Plane "P" { double width = 200
    double length = 100 }
def SphereLight "L" { float inputs:radius = 10
    token phong:attenuation = "linear"
    float phong:attenuationRadius = 500
    float3 phong:glAttenuation = (1, 0.5, 0.25)
    double3 xformOp:translate = (0, 1000, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Camera "C" { float2 clippingRange = (1, 10000)
    token projection = "orthographic"
    float horizontalAperture = 200 }
"""
    sc = read_stage(write(tmp_path, body, mpu=0.01), width=64, height=32)
    assert sc.meters_per_unit == 0.01
    s = shapes_by_path(sc)
    np.testing.assert_allclose(s["/S"].center, (1, 2, 3), atol=1e-12)
    assert math.isclose(s["/S"].radius, 0.5)
    np.testing.assert_allclose(s["/M"].positions, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(s["/P"].u, (1, 0, 0), atol=1e-12)
    L = sc.lights[0]
    np.testing.assert_allclose(L.position, (0, 10, 0), atol=1e-12)
    assert math.isclose(L.radius, 5.0)
    np.testing.assert_allclose(L.gl_attenuation, (1, 0.5 / 0.01, 0.25 / 0.01 ** 2))
    assert math.isclose(L.area.radius, 0.1)
    cam = sc.camera
    assert math.isclose(cam.near, 0.01) and math.isclose(cam.far, 100.0)
    # orthographic: 200 tenths of a unit = 20 cm = 0.2 m wide; horizontal fit, 2:1 film
    assert math.isclose(cam.ortho_width, 0.2) and math.isclose(cam.ortho_height, 0.1)


def test_unauthored_meters_per_unit_is_metres(tmp_path):
    sc = read_stage(write(tmp_path, 'def Sphere "S" { double radius = 2 }', mpu=None))
    assert sc.meters_per_unit == 1.0 and sc.shapes[0].radius == 2.0


def test_time_samples(tmp_path):
    body = """
def Sphere "S" {
    double radius.timeSamples = { 1: 1, 3: 3 }
    double3 xformOp:translate.timeSamples = { 1: (0, 0, 0), 3: (4, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}"""
    p = write(tmp_path, body)
    s2 = read_stage(p, time=2.0)
    assert s2.time_code == 2.0
    np.testing.assert_allclose(s2.shapes[0].center, (2, 0, 0))  # linear interpolation
    assert math.isclose(s2.shapes[0].radius, 2.0)
    s0 = read_stage(p)  # no time range authored: each attribute's first sample
    assert s0.time_code is None
    np.testing.assert_allclose(s0.shapes[0].center, (0, 0, 0))
    assert math.isclose(s0.shapes[0].radius, 1.0)
    p3 = write(tmp_path, body, extra="startTimeCode = 3\nendTimeCode = 3\n", name="t3.usda")
    s3 = read_stage(p3)
    assert s3.time_code == 3.0
    np.testing.assert_allclose(s3.shapes[0].center, (4, 0, 0))


def _model_summary(sc):
    out = []
    for s in sc.shapes:
        if isinstance(s, TriangleMesh):
            out.append((s.prim_path, s.positions.round(12).tolist(), s.indices.tolist(),
                        None if s.normals is None else s.normals.round(7).tolist(), s.material))
        else:
            out.append(s)
    return out, sc.lights, sc.camera, sc.light_model


def test_usdc_and_usdz_round_trip(tmp_path):
    src = write(tmp_path, """
def Xform "World" {
    def Mesh "M" (prepend apiSchemas = ["MaterialBindingAPI"]) {
        point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,0),(0.5,1.5,0)]
        int[] faceVertexCounts = [5]
        int[] faceVertexIndices = [0,1,2,4,3]
        normal3f[] normals = [(0,0,1),(0,0,1),(0,0,1),(0,0,1),(0,0,1)] (interpolation = "vertex")
        rel material:binding = </World/Mat>
    }
    def Sphere "S" { double radius = 0.3 }
    def SphereLight "L" { float inputs:radius = 0
        float inputs:intensity = 3 }
    def Material "Mat" {
        token outputs:surface.connect = </World/Mat/P.outputs:surface>
        def Shader "P" { uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = (0.1, 0.2, 0.3)
            token outputs:surface }
    }
}""", extra='defaultPrim = "World"\n')
    ref = _model_summary(read_stage(src))
    layer = Sdf.Layer.FindOrOpen(str(src))
    usdc = tmp_path / "s.usdc"
    assert layer.Export(str(usdc))
    usdz = tmp_path / "s.usdz"
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(usdc)), str(usdz))
    for f in (usdc, usdz):
        got = _model_summary(read_stage(f))
        assert got[0] == ref[0] and got[1] == ref[1] and got[3] == ref[3]
        assert got[2].position == ref[2].position and got[2].forward == ref[2].forward


def test_reference_and_payload_and_variant(tmp_path):
    (tmp_path / "asset.usda").write_text(compact("""#usda 1.0
( defaultPrim = "Asset" )
def Xform "Asset" (variants = { string size = "big" }
    prepend variantSets = "size") {
    variantSet "size" = {
        "small" { def Sphere "Ball" { double radius = 1 } }
        "big" { def Sphere "Ball" { double radius = 4 } }
    }
}
"""))
    p = write(tmp_path, """
def Xform "R" (prepend references = @./asset.usda@) {}
def Xform "P" (prepend payload = @./asset.usda@
    variants = { string size = "small" }) {
    double3 xformOp:translate = (10, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}""")
    s = shapes_by_path(read_stage(p))
    assert s["/R/Ball"].radius == 4.0
    assert s["/P/Ball"].radius == 1.0 and s["/P/Ball"].center == (10.0, 0.0, 0.0)


def test_unsupported_prims_warn_and_are_listed(tmp_path):
    p = write(tmp_path, """
def BasisCurves "Hair" { int[] curveVertexCounts = [2]
    point3f[] points = [(0,0,0),(1,1,1)] }
def Points "Dots" { point3f[] points = [(0,0,0)] }
def Volume "Fog" {}
def NurbsPatch "Patch" {}
def PortalLight "Portal" {}
def FancyLight "Unknown" {}
def Sphere "S" {}
""")
    with pytest.warns(UserWarning) as rec:
        sc = read_stage(p)
    paths = {i.prim_path for i in sc.ignored}
    assert {"/Hair", "/Dots", "/Fog", "/Patch", "/Portal", "/Unknown"} <= paths
    msgs = " ".join(str(w.message) for w in rec)
    for n in ("/Hair", "/Dots", "/Fog", "/Patch", "/Portal", "/Unknown"):
        assert n in msgs
    assert [s.prim_path for s in sc.shapes] == ["/S"]
