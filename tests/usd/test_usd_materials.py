"""scenecompiler.usd materials: PhongSurface, UsdPreviewSurface, displayColor, bindings (docs/model.md §4)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.model import DEFAULT_MATERIAL, Material
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)


def material(name: str, shader_id: str, inputs: str) -> str:
    return f"""
def Material "{name}" {{
    token outputs:surface.connect = </Looks/{name}/S.outputs:surface>
    def Shader "S" {{
        uniform token info:id = "{shader_id}"
        {inputs}
        token outputs:surface
    }}
}}"""


def bound_sphere(name: str, mat: str) -> str:
    return f"""
def Sphere "{name}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    rel material:binding = </Looks/{mat}>
}}"""


def read_materials(tmp_path, looks: str, prims: str):
    sc = read_stage(write(tmp_path, f'def Scope "Looks" {{{looks}\n}}\n{prims}'))
    return {s.prim_path: s.material for s in sc.shapes}, sc


def test_phong_surface_values_and_defaults(tmp_path):
    looks = material("Full", "PhongSurface", """color3f inputs:ambientColor = (0.1, 0, 0)
        color3f inputs:diffuseColor = (1, 0, 0)
        color3f inputs:specularColor = (1, 1, 1)
        float inputs:shininess = 50
        color3f inputs:emissiveColor = (0, 0, 0.5)
        token inputs:lobe = "blinn" """) + material("Sparse", "PhongSurface", "color3f inputs:diffuseColor = (0.2, 0.4, 0.6)")
    m, _ = read_materials(tmp_path, looks, bound_sphere("A", "Full") + bound_sphere("B", "Sparse"))
    assert m["/A"] == Material(name="/Looks/Full", ka=(0.1, 0.0, 0.0), kd=(1.0, 0.0, 0.0), ks=(1.0, 1.0, 1.0),
                               exponent=50.0, emission=(0.0, 0.0, 0.5), lobe="blinn")
    # defaults: ambientColor = diffuseColor, specularColor 0, shininess 32, emission 0, lobe phong
    assert m["/B"] == Material(name="/Looks/Sparse", ka=(0.2, 0.4, 0.6), kd=(0.2, 0.4, 0.6), ks=(0.0, 0.0, 0.0),
                               exponent=32.0, emission=(0.0, 0.0, 0.0), lobe="phong")


def test_preview_surface_metalness_workflow(tmp_path):
    looks = material("M", "UsdPreviewSurface", """color3f inputs:diffuseColor = (0.8, 0.4, 0.2)
        float inputs:metallic = 0.5
        float inputs:roughness = 0.5
        float inputs:ior = 2
        color3f inputs:emissiveColor = (0.1, 0.1, 0.1)""") + material("D", "UsdPreviewSurface", "")
    m, _ = read_materials(tmp_path, looks, bound_sphere("A", "M") + bound_sphere("B", "D"))
    a = m["/A"]
    f0 = ((2 - 1) / (2 + 1)) ** 2
    np.testing.assert_allclose(a.ks, [0.5 * f0 + 0.5 * c for c in (0.8, 0.4, 0.2)], rtol=1e-12)
    np.testing.assert_allclose(a.kd, [0.5 * c for c in (0.8, 0.4, 0.2)], rtol=1e-12)
    assert a.ka == a.kd
    assert math.isclose(a.exponent, 2 / 0.5 ** 4 - 2)  # 30
    assert a.emission == (0.1, 0.1, 0.1)
    # all defaults: diffuse 0.18, dielectric ior 1.5 -> F0 = 0.04, roughness 0.5
    b = m["/B"]
    np.testing.assert_allclose(b.kd, [0.18] * 3)
    np.testing.assert_allclose(b.ks, [0.04] * 3, rtol=1e-12)
    assert math.isclose(b.exponent, 30.0)


def test_preview_surface_specular_workflow_and_roughness_limits(tmp_path):
    looks = (material("S", "UsdPreviewSurface", """int inputs:useSpecularWorkflow = 1
        color3f inputs:diffuseColor = (0.3, 0.3, 0.3)
        color3f inputs:specularColor = (0.9, 0.8, 0.7)
        float inputs:metallic = 1
        float inputs:roughness = 1""")
             + material("Mirror", "UsdPreviewSurface", "float inputs:roughness = 0"))
    m, _ = read_materials(tmp_path, looks, bound_sphere("A", "S") + bound_sphere("B", "Mirror"))
    a = m["/A"]
    assert a.kd == (0.3, 0.3, 0.3) and a.ks == (0.9, 0.8, 0.7)  # metallic has no effect in this workflow
    assert a.exponent == 0.0  # roughness 1 -> 2/1 - 2
    assert m["/B"].exponent == 1e6  # roughness 0 clamped: n finite


def test_texture_connection_is_ignored_with_fallback(tmp_path):
    looks = """
def Material "T" {
    token outputs:surface.connect = </Looks/T/S.outputs:surface>
    color3f inputs:tint = (0, 0.5, 1)
    def Shader "S" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (0.7, 0.6, 0.5)
        color3f inputs:diffuseColor.connect = </Looks/T/Tex.outputs:rgb>
        color3f inputs:emissiveColor.connect = </Looks/T.inputs:tint>
        token outputs:surface
    }
    def Shader "Tex" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @wood.png@
        float3 outputs:rgb
    }
}"""
    with pytest.warns(UserWarning, match="diffuseColor"):
        m, sc = read_materials(tmp_path, looks, bound_sphere("A", "T"))
    a = m["/A"]
    assert a.kd == (0.7, 0.6, 0.5)          # the input's own value is the fallback
    assert a.emission == (0.0, 0.5, 1.0)    # an interface connection is followed
    assert any(i.prim_path == "/Looks/T/S" and "diffuseColor" in i.feature for i in sc.ignored)


def test_display_color_fallback(tmp_path):
    prims = """
def Sphere "Const" { color3f[] primvars:displayColor = [(0.9, 0.1, 0.1)] }
def Mesh "Vary" { point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0,1,2]
    color3f[] primvars:displayColor = [(1,0,0),(0,1,0),(0,0,1)] (interpolation = "vertex") }
def Sphere "Plain" {}
def Sphere "Bound" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    color3f[] primvars:displayColor = [(0.9, 0.1, 0.1)]
    rel material:binding = </Looks/P> }
"""
    m, sc = read_materials(tmp_path, material("P", "PhongSurface", "color3f inputs:diffuseColor = (0, 0, 1)"), prims)
    assert m["/Const"].kd == (0.9, 0.1, 0.1) and m["/Const"].ka == (0.9, 0.1, 0.1)
    np.testing.assert_allclose(m["/Vary"].kd, [1 / 3] * 3, rtol=1e-6)
    assert any(i.prim_path == "/Vary" for i in sc.ignored)
    assert m["/Plain"] == DEFAULT_MATERIAL
    assert m["/Bound"].kd == (0.0, 0.0, 1.0)  # a bound material wins over displayColor


def test_inherited_binding_and_geom_subsets(tmp_path):
    looks = (material("Red", "PhongSurface", "color3f inputs:diffuseColor = (1, 0, 0)")
             + material("Blue", "PhongSurface", "color3f inputs:diffuseColor = (0, 0, 1)"))
    prims = """
def Xform "G" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </Looks/Red>
    def Sphere "Child" {}
    def Mesh "Grid" {
        point3f[] points = [(0,0,0),(1,0,0),(2,0,0),(0,1,0),(1,1,0),(2,1,0)]
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0,1,4,3, 1,2,5,4]
        uniform token subsetFamily:materialBind:familyType = "partition"
        def GeomSubset "Right" (prepend apiSchemas = ["MaterialBindingAPI"]) {
            uniform token elementType = "face"
            uniform token familyName = "materialBind"
            int[] indices = [1]
            rel material:binding = </Looks/Blue>
        }
    }
}"""
    sc = read_stage(write(tmp_path, f'def Scope "Looks" {{{looks}\n}}\n{prims}'))
    by = {s.prim_path: s for s in sc.shapes}
    assert by["/G/Child"].material.kd == (1.0, 0.0, 0.0)
    right = by["/G/Grid/Right"]
    rest = by["/G/Grid"]
    assert right.material.kd == (0.0, 0.0, 1.0) and rest.material.kd == (1.0, 0.0, 0.0)
    assert right.triangle_count == 2 and rest.triangle_count == 2
    assert right.positions[np.unique(right.indices)][:, 0].min() == 1.0  # the right-hand quad
    assert rest.positions[np.unique(rest.indices)][:, 0].max() == 1.0


def test_unknown_shader_falls_back_to_display_color(tmp_path):
    looks = material("X", "MyStudioSurface", "")
    prims = """
def Sphere "A" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    color3f[] primvars:displayColor = [(0.3, 0.2, 0.1)]
    rel material:binding = </Looks/X> }"""
    with pytest.warns(UserWarning, match="unsupported surface shader"):
        m, sc = read_materials(tmp_path, looks, prims)
    assert m["/A"].kd == (0.3, 0.2, 0.1)


@pytest.mark.parametrize("inputs,attribute", [
    ("float inputs:shininess = -1", "inputs:shininess"),
    ('token inputs:lobe = "cook-torrance"', "inputs:lobe"),
    ("color3f inputs:diffuseColor = (nan, 0, 0)", "inputs:diffuseColor"),
])
def test_invalid_phong_inputs(tmp_path, inputs, attribute):
    p = write(tmp_path, f'def Scope "Looks" {{{material("Bad", "PhongSurface", inputs)}\n}}\n' + bound_sphere("A", "Bad"))
    with pytest.raises(SceneError) as ei:
        read_stage(p)
    assert ei.value.prim == "/Looks/Bad/S" and ei.value.attribute == attribute and ei.value.file == str(p)


def test_materialx_standard_surface_and_openpbr_map_by_the_metalness_rule(tmp_path):
    looks = (material("SS", "ND_standard_surface_surfaceshader", """
        float inputs:base = 0.5
        color3f inputs:base_color = (1, 0.5, 0.25)
        float inputs:metalness = 0.25
        float inputs:specular_roughness = 0.5
        float inputs:specular_IOR = 2
        float inputs:emission = 2
        color3f inputs:emission_color = (0.1, 0.2, 0.3)""")
             + material("OP", "ND_open_pbr_surface_surfaceshader", ""))
    prims = """
def Sphere "A" (prepend apiSchemas = ["MaterialBindingAPI"]) { rel material:binding = </Looks/SS> }
def Sphere "B" (prepend apiSchemas = ["MaterialBindingAPI"]) { rel material:binding = </Looks/OP> }"""
    m, sc = read_materials(tmp_path, looks, prims)
    albedo = np.array([0.5, 0.25, 0.125])
    f0 = (1.0 / 3.0) ** 2
    np.testing.assert_allclose(m["/A"].kd, albedo * 0.75)
    np.testing.assert_allclose(m["/A"].ka, albedo * 0.75)
    np.testing.assert_allclose(m["/A"].ks, 0.75 * f0 + 0.25 * albedo)
    assert m["/A"].exponent == pytest.approx(2 / 0.5 ** 4 - 2)
    np.testing.assert_allclose(m["/A"].emission, (0.2, 0.4, 0.6))
    # OpenPBR defaults: base 0.8 grey, dielectric IOR 1.5 (F0 = 0.04), roughness 0.3, no emission
    np.testing.assert_allclose(m["/B"].kd, (0.8, 0.8, 0.8))
    np.testing.assert_allclose(m["/B"].ks, (0.04, 0.04, 0.04))
    assert m["/B"].exponent == pytest.approx(2 / 0.3 ** 4 - 2)
    assert any("mapped to Phong" in a.reason for a in sc.approximations)
