"""A lone emissive cube in a two-sided physical scene (docs/model.md §4.2 "Emissive surfaces", §6): a
convex emitter does not light itself, so every point of its surface receives nothing from it and the
camera sees exactly its emission e.

Reduced from the fuzzer's physical FAILs (a scaled emissive Cube with shaped DiskLights and a point light,
two-sided): the lights did not reach the faces the camera sees; the reference's closed form of the
mesh source (:func:`scenecompiler.reference.emissive.mesh_closed_form`) counted, at a point of a face,
that face's own triangle as filling its hemisphere (Lambert's formula at a point in the triangle's plane
is pi or 0 by the rounding of the point's height), adding kd * e at about half the pixels; and with a
glossy lobe, the rays of the lobe's own nodes (:func:`scenecompiler.reference.emissive.hits`) met the
point's own face at t ~ 0 and received e.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from scenecompiler.reference import emissive, reference_image
from scenecompiler.reference.area import sources
from scenecompiler.usd import read_stage

from helpers.usd_text import write

E = (0.0998, 0.3615, 0.0)
KD = (0.0, 0.7215, 0.3333)

CUBE = f'''def Xform "World" {{
    def Cube "G0" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
        double size = 1.5
        rel material:binding = </Looks/M0>
        double3 xformOp:translate = (-0.3, 0.3201, 0.0327)
        uniform token[] xformOpOrder = ["xformOp:translate"] }}
    def Camera "Cam" {{
        float2 clippingRange = (0.01, 1000)
        double3 xformOp:translate = (0, 0, 7.1597)
        uniform token[] xformOpOrder = ["xformOp:translate"] }}
}}
def Scope "Looks" {{
    def Material "M0" {{
        token outputs:surface.connect = </Looks/M0/S.outputs:surface>
        def Shader "S" {{
            uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = {KD}
            color3f inputs:specularColor = (0, 0, 0)
            float inputs:shininess = 0
            color3f inputs:emissiveColor = {E}
            token outputs:surface }} }}
}}
def Scope "Render" {{
    def RenderSettings "Settings" {{
        rel camera = </World/Cam>
        token phong:mode = "physical"
        int2 resolution = (16, 12)
        bool phong:twoSided = 1 }}
}}'''


#: the cube with a glossy lobe (the specular integral on the lobe's own nodes, n >= 4)
GLOSSY = CUBE.replace("specularColor = (0, 0, 0)", "specularColor = (0.5, 0.5, 0.5)").replace(
    "shininess = 0", "shininess = 60")


def _mesh_source(tmp_path, body: str = CUBE):
    sc = read_stage(write(tmp_path, body, up="Z", mpu=0.1))
    (s,) = [x for x in sources(sc) if x.kind == "mesh"]
    return sc, s


def _brute(s, P: np.ndarray, N: np.ndarray, m: int = 300) -> np.ndarray:
    """E/L at P (K, 3) with normals N by the midpoint rule over every triangle of the mesh (m x m cells of
    its bounding parallelogram, the half beyond the diagonal dropped): sum max(0, N.w) |n_t.w| dA / d^2
    (two-sided emission)."""
    out = np.zeros(P.shape[0])
    g = (np.arange(m) + 0.5) / m
    U, V = (x.ravel() for x in np.meshgrid(g, g, indexing="ij"))
    keep = U + V < 1.0
    U, V = U[keep], V[keep]
    for a, b, c in s.triangles:
        n = np.cross(b - a, c - a)
        dA = 0.5 * np.linalg.norm(n) / keep.sum()
        n = n / np.linalg.norm(n)
        Y = a + U[:, None] * (b - a) + V[:, None] * (c - a)
        v = Y[None] - P[:, None]
        d2 = np.einsum("kmi,kmi->km", v, v)
        w = v / np.sqrt(d2)[..., None]
        cos_p = np.maximum(np.einsum("kmi,ki->km", w, N), 0.0)
        out += np.sum(cos_p * np.abs(w @ n) / d2, axis=1) * dA
    return out


def test_a_point_of_an_emissive_face_gets_nothing_from_its_own_triangle(tmp_path):
    _, s = _mesh_source(tmp_path)
    top = s.triangles[:, :, 2].min(axis=1) > s.triangles[:, :, 2].max() - 1e-12     # the +Z face's two
    a, b, c = s.triangles[np.nonzero(top)[0][0]]
    u = np.array([[0.2, 0.3], [0.6, 0.1], [0.25, 0.25], [0.1, 0.7]])
    P0 = a + u[:, :1] * (b - a) + u[:, 1:] * (c - a)
    N = np.tile([0.0, 0.0, 1.0], (P0.shape[0], 1))
    # a ray's hit lies in the face's plane up to rounding: on it, 1e-15 outside, 1e-15 inside
    for h in (0.0, 1e-15, -1e-15):
        P = P0 + [0.0, 0.0, h]
        brute = _brute(s, P, N)
        assert np.all(np.abs(brute) < 1e-9), (h, brute)
        got = emissive.mesh_closed_form(s, P, N)
        assert np.allclose(got, brute, atol=1e-9), (h, got)


def test_a_point_off_the_face_plane_still_sees_it(tmp_path):
    # inside the cube, facing +Z: the five other faces and the top fill its hemisphere (pi), and a point
    # 1e-4 of the size below the top still sees the top face (the on-plane rule drops nothing real)
    _, s = _mesh_source(tmp_path)
    pts = s.triangles.reshape(-1, 3)
    ctr, half = pts.mean(axis=0), 0.5 * float(np.ptp(pts[:, 2]))     # in the scene's units
    P = np.array([ctr, ctr + [0.1 * half, -0.2 * half, 0.6 * half], ctr + [0.0, 0.0, (1.0 - 2e-4) * half]])
    N = np.tile([0.0, 0.0, 1.0], (3, 1))
    got = emissive.mesh_closed_form(s, P, N)
    assert np.allclose(got, np.pi, rtol=1e-9), got
    assert np.allclose(_brute(s, P[:2], N[:2]), np.pi, rtol=2e-3)


def test_a_ray_from_a_point_of_the_emitter_does_not_meet_its_own_face(tmp_path):
    _, s = _mesh_source(tmp_path)
    pts = s.triangles.reshape(-1, 3)
    ctr, half = pts.mean(axis=0), 0.5 * float(np.ptp(pts[:, 2]))
    top = ctr + [0.1 * half, 0.2 * half, half]
    o = np.array([top, top + [0.0, 0.0, -1e-15], top, ctr])
    d = np.array([[0.0, 0.6, 0.8], [0.6, 0.0, 0.8], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    t, rad = emissive.hits(s, o, d)
    # away from the face: nothing (convex); into the cube: the bottom face at 2 half; from the centre: the top
    assert np.all(np.isinf(t[:2])) and np.all(rad[:2] == 0.0), (t, rad)
    np.testing.assert_allclose(t[2:], [2.0 * half, half], rtol=1e-9)
    np.testing.assert_allclose(rad[2:], [E, E], rtol=1e-12)


@pytest.mark.parametrize("glossy", [False, True])
def test_the_reference_sees_exactly_the_emission_of_a_lone_convex_emitter(tmp_path, glossy):
    sc, _ = _mesh_source(tmp_path, GLOSSY if glossy else CUBE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        img = np.asarray(reference_image(sc))
    seen = np.any(img > 0, axis=-1)
    assert 40 < seen.sum() < 16 * 12          # the cube covers part of the image
    assert np.allclose(img[seen], E, atol=1e-12), np.unique(img[seen][:, 1])


@pytest.mark.parametrize("glossy", [False, True])
def test_the_lone_emissive_cube_validates(variant, tmp_path, glossy):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = write(tmp_path, GLOSSY if glossy else CUBE, up="Z", mpu=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = validate_scene(str(p), ValidateOptions(width=16, height=12))
    assert r.extended is not None                       # the emitter is checked as an extended source
    assert r.status == "PASS", r.criterion
