"""A closed convex emitter leaves its own shadow rays out (scenecompiler/reference/convex.py, emissive.py,
area.direct): the same reference as with them, on an emissive ellipsoid (a Sphere scaled non-uniformly:
a 4,096-triangle mesh with smooth normals) and an emissive Cube over a floor, a ball casting a shadow.

Found by the physical fuzz campaigns of 2026-12-25: such an ellipsoid's reference took 40 s at 16 x 12
(10 to 30 minutes in random scenes), every quadrature node's shadow ray traced through its own BVH."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scenecompiler.load import load_scene
from scenecompiler.reference import area, reference_image
from scenecompiler.reference.emissive import emitting_shapes
from scenecompiler.validation.montecarlo import extended_scene

from helpers import usd_text  # noqa: E402  (tests/helpers/usd_text.py)


def write(tmp_path, body: str) -> str:
    """``body`` as a Y-up stage in metres whose default prim is /World (tests/helpers/usd_text.py)."""
    return str(usd_text.write(tmp_path, body, up="Y", mpu=1, extra='defaultPrim = "World"\n'))


SCENE = '''def Xform "World" {
    def SHAPE "Glow" (prepend apiSchemas = ["MaterialBindingAPI"]) {
        SIZE
        rel material:binding = </Looks/E>
        double3 xformOp:translate = (0, 1.2, 0)
        float3 xformOp:scale = (1.5, 0.8, 1.0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    }
    def Sphere "Ball" {
        double radius = 0.3
        double3 xformOp:translate = (1.2, 0.3, 0.8)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Mesh "Floor" {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]
        color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
    }
    def Camera "Cam" {
        double3 xformOp:translate = (0, 2, 6)
        float3 xformOp:rotateXYZ = (-15, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
}
def Scope "Looks" {
    def Material "E" {
        token outputs:surface.connect = </Looks/E/S.outputs:surface>
        def Shader "S" {
            uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = (0.2, 0.2, 0.2)
            color3f inputs:emissiveColor = (1, 0.8, 0.6)
            token outputs:surface
        }
    }
}
def Scope "Render" {
    def RenderSettings "Settings" {
        rel camera = </World/Cam>
        token phong:mode = "physical"
    }
}
'''


@pytest.mark.parametrize("shape, size", [pytest.param("Sphere", "double radius = 0.5", marks=pytest.mark.slow),
                                         ("Cube", "double size = 0.8")])
def test_a_convex_emitter_without_its_own_shadow_rays_is_the_same_reference(tmp_path, monkeypatch, shape, size):
    path = write(tmp_path, SCENE.replace("SHAPE", shape).replace("SIZE", size))
    scene = extended_scene(load_scene(path, mode="physical", width=16, height=12))
    [src] = [s for s in area.sources(scene) if s.prim_path == "/World/Glow"]
    assert src.kind == "mesh" and src.convex
    fast, fast_err = reference_image(scene, spp=1, mode="physical", with_error=True, signed_error=True)
    sources = area.sources
    monkeypatch.setattr(area, "sources", lambda sc: [dataclasses.replace(s, convex=False) for s in sources(sc)])
    slow, slow_err = reference_image(scene, spp=1, mode="physical", with_error=True, signed_error=True)
    # the same integral: where a triangle's shading normals vary, the shadow-ray path cancels its faces
    # turned away by quadrature (against their closed form, emissive.mesh_closed_form), the convex one
    # leaves them out, so the two agree within their error estimates; with flat normals bitwise
    assert np.all(np.abs(fast - slow) <= np.abs(fast_err) + np.abs(slow_err) + 1e-12 * max(1.0, np.abs(slow).max()))
    if shape == "Cube":
        assert np.abs(fast - slow).max() <= 1e-12 * max(1.0, np.abs(slow).max())
        assert np.abs(fast_err - slow_err).max() <= 1e-12
    assert slow[..., 0].mean() > 0.05          # the floor is lit, the ball's shadow on it
    assert "/World/Glow" in [s.prim_path for s in emitting_shapes(scene)]


def test_an_open_or_two_sided_emitter_keeps_its_shadow_rays(tmp_path):
    text = SCENE.replace("SHAPE", "Cube").replace("SIZE", "double size = 0.8")
    two = text.replace('token phong:mode = "physical"', 'token phong:mode = "physical"\n        bool phong:twoSided = 1')
    scene = extended_scene(load_scene(write(tmp_path, two), mode="physical", width=16, height=12))
    assert not [s for s in area.sources(scene) if s.prim_path == "/World/Glow"][0].convex
