"""A specular lobe of exponent 0 under an emissive surface (docs/model.md §2 x^0 = 1, §3): the lobe is 1
wherever the light is above the horizon, so f = (kd + ks) / pi and the reflected radiance is
(kd + ks) / pi * e * E/L, E/L of the whole emitter by Lambert's formula (written here).

A large lamp close to the floor is where the source's own quadrature nodes are poor (the 1/d^2 of the
nearest part): an 8 x 8 m square 0.4 m above the floor, facing it."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.reference import shade_points
from scenecompiler.usd import read_stage

from helpers.area_scenes import HEAD as AREA_HEAD
from helpers.lambert import polygon_irradiance
from helpers.usd_text import write

UP = np.array([0.0, 0.0, 1.0])
KD, KS, E = 0.3, 0.4, 2.0
SQUARE = np.array([[-4.0, -4.0, 0.4], [4.0, -4.0, 0.4], [4.0, 4.0, 0.4], [-4.0, 4.0, 0.4]])


def _floor(lobe: str) -> str:
    return AREA_HEAD.replace(
        'color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] }',
        'rel material:binding = </M> }\ndef Material "M" { token outputs:surface.connect = </M/P.outputs:surface>\n'
        f' def Shader "P" {{ uniform token info:id = "PhongSurface"\n color3f inputs:diffuseColor = ({KD}, {KD}, {KD})\n'
        f' color3f inputs:specularColor = ({KS}, {KS}, {KS})\n float inputs:shininess = 0\n'
        f' token inputs:lobe = "{lobe}"\n token outputs:surface }} }}\n') + f'''
def Material "Glow" {{ token outputs:surface.connect = </Glow/P.outputs:surface>
    def Shader "P" {{ uniform token info:id = "PhongSurface"
        color3f inputs:diffuseColor = (0, 0, 0)
        color3f inputs:emissiveColor = ({E}, {E}, {E})
        token outputs:surface }} }}
def Mesh "Lamp" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [3, 2, 1, 0]
    point3f[] points = [(-4, -4, 0.4), (4, -4, 0.4), (4, 4, 0.4), (-4, 4, 0.4)]
    rel material:binding = </Glow> }}
'''


@pytest.mark.parametrize("lobe", ["phong", "blinn"])
def test_a_lobe_of_exponent_zero_reflects_the_emitter_as_a_second_diffuse_lobe(tmp_path, lobe):
    sc = read_stage(write(tmp_path, _floor(lobe), up="Z"))
    c = np.linspace(-1.9, 1.9, 7)
    x, y = np.meshgrid(c, c)
    P = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=-1)
    floor = sc.materials.index(next(s.material for s in sc.shapes if s.prim_path == "/Floor"))
    got = shade_points(sc, P, np.tile([0.0, 0.0, 1.0], (P.shape[0], 1)), np.full(P.shape[0], floor))[:, 0]
    expected = (KD + KS) / math.pi * E * np.array([polygon_irradiance(p, UP, SQUARE) for p in P])
    np.testing.assert_allclose(got, expected, rtol=1e-9)
