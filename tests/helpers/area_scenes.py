"""A grey floor under one extended source, seen straight down (tests of the physical reference and
render, docs/model.md §3, §4.2), and Lambert's polygon formula written here as their oracle."""
from __future__ import annotations

import numpy as np

from scenecompiler.usd import read_stage

from helpers.usd_text import write


KD = 0.5


RES = 16


HEAD = '''
def Camera "Cam" { token projection = "orthographic"
    float horizontalAperture = 40
    float verticalAperture = 40
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Mesh "Floor" { int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)]
    color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] }
def RenderSettings "S" { token phong:mode = "physical"
    int2 resolution = (16, 16) }
'''


def _glossy_floor(kd: float, ks: float, n: float, lobe: str = "phong") -> str:
    """HEAD with the floor bound to a PhongSurface of grey kd, ks, shininess n and ``lobe``."""
    return HEAD.replace('color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] }',
                        'rel material:binding = </M> }\ndef Material "M" { token outputs:surface.connect = '
                        '</M/P.outputs:surface>\n def Shader "P" { uniform token info:id = "PhongSurface"\n'
                        f' color3f inputs:diffuseColor = ({kd}, {kd}, {kd})\n color3f inputs:specularColor = ({ks}, {ks}, {ks})\n'
                        f' float inputs:shininess = {n}\n token inputs:lobe = "{lobe}"\n token outputs:surface }} }}')


def _xy():
    c = -2.0 + (np.arange(RES) + 0.5) * 4.0 / RES
    x, y = np.meshgrid(c, -c)            # row 0 at the top (+Y)
    return x, y


def _scene(tmp_path, light: str, name="s.usda"):
    return read_stage(write(tmp_path, HEAD + light, up="Z", name=name))


def _lambert_rect(x, y, corners):
    """Lambert's formula, E/L = 1/2 |sum theta_k Gamma_k.z|, for a polygon wholly above every p."""
    tot = np.zeros_like(x)
    p = np.stack([x, y, np.zeros_like(x)], axis=-1)
    for k in range(len(corners)):
        a = np.asarray(corners[k], float) - p
        b = np.asarray(corners[(k + 1) % len(corners)], float) - p
        a /= np.linalg.norm(a, axis=-1, keepdims=True)
        b /= np.linalg.norm(b, axis=-1, keepdims=True)
        c = np.cross(a, b)
        s = np.linalg.norm(c, axis=-1)
        tot += np.arctan2(s, np.sum(a * b, axis=-1)) * c[..., 2] / s
    return 0.5 * np.abs(tot)


RECT = '''def RectLight "L" { float inputs:width = 2
    float inputs:height = 1
    float inputs:intensity = 3
    {extra}
    double3 xformOp:translate = (0, 0, 1)
    uniform token[] xformOpOrder = ["xformOp:translate"] }'''


SMALL_SPHERE = '''#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "World"
{
    def Mesh "Floor" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-0.01, 0, 0.01), (0.01, 0, 0.01), (0.01, 0, -0.01), (-0.01, 0, -0.01)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/Grey>
    }
    def SphereLight "Sun"
    {
        float inputs:radius = 0.0005
        float inputs:intensity = 300000
        double3 xformOp:translate = (0, 0.0104528, -0.0994522)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Camera "Camera"
    {
        float focalLength = 50
        float2 clippingRange = (0.001, 10)
        float horizontalAperture = 36
        float verticalAperture = 27
        double3 xformOp:translate = (0, 0.045, 0.0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
    def Scope "Looks"
    {
        def Material "Grey"
        {
            token outputs:surface.connect = </World/Looks/Grey/Phong.outputs:surface>
            def Shader "Phong"
            {
                uniform token info:id = "PhongSurface"
                color3f inputs:diffuseColor = (0.7, 0.7, 0.7)
                color3f inputs:specularColor = (0, 0, 0)
                token outputs:surface
            }
        }
    }
}
def Scope "Render"
{
    def RenderSettings "Settings"
    {
        int2 resolution = (64, 48)
        custom token phong:mode = "physical"
    }
}
'''
