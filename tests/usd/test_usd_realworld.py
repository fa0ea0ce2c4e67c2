"""USD files written elsewhere: situations found sweeping a public asset collection (usd-wg/assets).

Each test is a minimal hand-written stage reproducing one situation; none reads those assets.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from scenecompiler import cli
from scenecompiler.model import DEFAULT_MATERIAL, TriangleMesh
from scenecompiler.usd import read_stage
from scenecompiler.usd.materials import preview_exponent

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)

TRI = """point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0,1,2]"""


def read_quiet(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_stage(path, **kw)


def notes(scene) -> list[tuple[str, str, str]]:
    return [(i.prim_path, i.feature, i.reason) for i in scene.ignored]


# -- composition: an arc to a file no installed file-format plugin reads ---------------------------

def test_arc_to_unreadable_format_is_noted_not_fatal(tmp_path):
    # usd-core has no usdMtlx: a reference to an existing .mtlx file is a composition error in USD,
    # but the rest of the stage is intact.  An extension no plugin claims reproduces it anywhere.
    (tmp_path / "looks.scfmt").write_text("<materialx/>\n")
    p = write(tmp_path, f"""def Xform "Asset" {{
    def Scope "Materials" (prepend references = @./looks.scfmt@) {{}}
    def Mesh "M" {{ {TRI} }}
}}""")
    with pytest.warns(UserWarning, match="looks.scfmt"):
        sc = read_stage(p)
    assert [s.prim_path for s in sc.shapes] == ["/Asset/M"]
    # (the stage has no camera: the automatic camera's note is left out here)
    (prim, feature, reason), = [n for n in notes(sc) if n[1] != "automatic camera"]
    assert prim == "/Asset/Materials" and "scfmt" in feature and "no file-format plugin" in reason


def test_arc_to_missing_file_of_unknown_format_is_still_an_error(tmp_path, capsys):
    # Changed expectation: a missing target is a composition error, which is now a warning naming the prim
    # (the rest of the stage is compiled, as USD viewers do); --strict keeps it an error (exit 2).
    p = write(tmp_path, 'def Scope "Materials" (prepend references = @./absent.scfmt@) {}')
    with pytest.warns(UserWarning, match="/Materials: composition error"):
        assert cli.main(["compile", str(p), "-o", str(tmp_path / "x.xml")]) == 0
    assert cli.main(["compile", str(p), "-o", str(tmp_path / "y.xml"), "--strict"]) == 2
    assert "absent.scfmt" in capsys.readouterr().err and not (tmp_path / "y.xml").exists()


# -- attributes authored with a type the schema does not allow -------------------------------------

def test_mistyped_points_skip_the_mesh_with_a_note(tmp_path):
    p = write(tmp_path, f"""def Mesh "Ints" {{ int[] points = [0, 1, 2]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0,1,2] }}
def Mesh "Scalar" {{ point3f points = (0, 0, 0)
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0,1,2] }}
def Mesh "Good" {{ {TRI} }}""")
    sc = read_quiet(p)
    assert [s.prim_path for s in sc.shapes] == ["/Good"]
    got = {(prim, feature) for prim, feature, reason in notes(sc) if "not drawn" in reason}
    assert got == {("/Ints", "points"), ("/Scalar", "points")}


def test_mistyped_normals_are_ignored_and_computed(tmp_path):
    # a scalar normal3f where normal3f[] is expected: before, "vertex normals need 3 values, got 1"
    p = write(tmp_path, f'def Mesh "M" {{ {TRI}\n normal3f normals = (1, 0, 0) }}')
    sc = read_quiet(p)
    (m,) = sc.shapes
    assert isinstance(m, TriangleMesh)
    # catmullClark (the fallback scheme) without usable normals: smooth vertex normals = face normal here
    np.testing.assert_allclose(m.normals, np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-12)
    assert any(prim == "/M" and feature == "normals" for prim, feature, _ in notes(sc))


def test_faces_without_points_draw_nothing_with_a_note(tmp_path):
    p = write(tmp_path, 'def Mesh "M" { int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0,1,2] }\n'
                        'def Sphere "S" {}')
    sc = read_quiet(p)
    assert [s.prim_path for s in sc.shapes] == ["/S"]
    assert any(prim == "/M" and "no points" in reason for prim, _, reason in notes(sc))


# -- a stage without geometry (material library, camera layer, empty mesh) -------------------------

@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_stage_without_shapes_renders_the_background(variant, tmp_path, mode):
    p = write(tmp_path, 'def Scope "Looks" { def Material "M" {} }\ndef Mesh "Empty" {}\n'
                        'def DistantLight "L" {}')
    out = tmp_path / "bg.exr"
    # before: exit 3 (phong_local's BSDF dispatch fails in a scene without any BSDF)
    assert cli.main(["render", str(p), "-o", str(out), "--width", "8", "--mode", mode, "--spp", "1"]) == 0
    import mitsuba as mi
    img = np.array(mi.Bitmap(str(out)), dtype=np.float64)
    assert img.shape[:2] == (8, 8) and np.all(img[..., :3] == 0.0)
    assert cli.main(["validate", str(p), "--width", "8", "--report", str(tmp_path / "rep")]) == 0


# -- shader networks --------------------------------------------------------------------------------

def _looks(shader_id: str, inputs: str, extra_shaders: str = "") -> str:
    return f"""def Scope "Looks" {{
def Material "M" {{
    token outputs:surface.connect = </Looks/M/S.outputs:surface>
    def Shader "S" {{
        uniform token info:id = "{shader_id}"
        {inputs}
        token outputs:surface
    }}
    {extra_shaders}
}}
}}"""


BOUND = '(prepend apiSchemas = ["MaterialBindingAPI"]) {\n rel material:binding = </Looks/M>'


def test_texture_fallback_is_used_when_authored(tmp_path):
    tex = """def Shader "Tex" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @missing.png@
        float4 inputs:fallback = (0.2, 0.4, 0.6, 1)
        float3 outputs:rgb
        float outputs:g
    }"""
    looks = _looks("UsdPreviewSurface", """color3f inputs:diffuseColor = (0.9, 0.9, 0.9)
        color3f inputs:diffuseColor.connect = </Looks/M/Tex.outputs:rgb>
        float inputs:roughness.connect = </Looks/M/Tex.outputs:g>""", tex)
    sc = read_quiet(write(tmp_path, looks + f'\ndef Sphere "A" {BOUND} }}'))
    m = sc.shapes[0].material
    assert m.kd == (0.2, 0.4, 0.6)                 # the texture's fallback, not the input's own value
    assert m.exponent == preview_exponent(0.4)    # the g channel of the fallback
    assert any("fallback" in reason for _, _, reason in notes(sc))


def test_textured_emission_without_fallback_is_zero(tmp_path):
    tex = """def Shader "Emit" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @emission.png@
        float3 outputs:rgb
    }"""
    looks = _looks("UsdPreviewSurface", """color3f inputs:emissiveColor = (1, 1, 1)
        color3f inputs:emissiveColor.connect = </Looks/M/Emit.outputs:rgb>""", tex)
    sc = read_quiet(write(tmp_path, looks + f'\ndef Sphere "A" {BOUND} }}'))
    assert sc.shapes[0].material.emission == (0.0, 0.0, 0.0)  # before: (1, 1, 1), the whole surface glowed


def test_primvar_reader_of_display_color_gives_each_prim_its_colour(tmp_path):
    reader = """def Shader "Reader" {
        uniform token info:id = "UsdPrimvarReader_float3"
        string inputs:varname = "displayColor"
        float3 outputs:result
    }"""
    looks = _looks("UsdPreviewSurface", """color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
        color3f inputs:diffuseColor.connect = </Looks/M/Reader.outputs:result>
        float inputs:roughness = 0.25""", reader)
    prims = (f'def Sphere "Red" {BOUND}\n color3f[] primvars:displayColor = [(0.8, 0.1, 0.1)] }}\n'
             f'def Sphere "Blue" {BOUND}\n color3f[] primvars:displayColor = [(0.1, 0.1, 0.8)] }}\n'
             f'def Sphere "Plain" {BOUND} }}')
    sc = read_quiet(write(tmp_path, looks + "\n" + prims))
    m = {s.prim_path: s.material for s in sc.shapes}
    assert m["/Red"].kd == (0.8, 0.1, 0.1) and m["/Red"].ka == (0.8, 0.1, 0.1)
    assert m["/Blue"].kd == (0.1, 0.1, 0.8)
    assert m["/Plain"].kd == (0.5, 0.5, 0.5)      # no displayColor on the prim: the input's own value
    assert m["/Red"].exponent == m["/Plain"].exponent == preview_exponent(0.25)  # the rest is the material's


def test_materialx_preview_surface_node_reads_as_usd_preview_surface(tmp_path):
    inputs = """color3f inputs:diffuseColor = (0.3, 0.6, 0.9)
        float inputs:roughness = 0.5
        float inputs:metallic = 0"""
    a = read_quiet(write(tmp_path, _looks("ND_UsdPreviewSurface_surfaceshader", inputs)
                         + f'\ndef Sphere "A" {BOUND} }}', name="a.usda")).shapes[0].material
    b = read_quiet(write(tmp_path, _looks("UsdPreviewSurface", inputs)
                         + f'\ndef Sphere "A" {BOUND} }}', name="b.usda")).shapes[0].material
    assert a == b and a.kd == (0.3, 0.6, 0.9) and a is not DEFAULT_MATERIAL


def test_shaping_inputs_without_shaping_api_make_a_spot(tmp_path):
    """Hand-written files often author inputs:shaping:* without applying ShapingAPI (no schema
    fallbacks then): the spot is read, unauthored inputs take UsdLux's fallbacks (focus 0, softness 0)."""
    from scenecompiler.usd import read_stage
    p = write(tmp_path, '''
def SphereLight "Spot" {
    bool treatAsPoint = true
    float inputs:shaping:cone:angle = 30
}
def SphereLight "Focused" {
    bool treatAsPoint = true
    float inputs:shaping:focus = 2
}''')
    lights = {l.prim_path: l for l in read_stage(p).lights}
    assert lights["/Spot"].kind == "spot" and lights["/Spot"].cutoff_angle == 30.0
    assert lights["/Spot"].spot_exponent == 0.0 and lights["/Spot"].softness == 0.0
    # focus alone, no cone angle: UsdLux's cone fallback (90 degrees) with the focus exponent
    assert (lights["/Focused"].kind, lights["/Focused"].cutoff_angle, lights["/Focused"].spot_exponent) == (
        "spot", 90.0, 2.0)


def test_render_product_resolution_and_camera_override_the_settings(tmp_path):
    from scenecompiler.usd import read_stage
    p = write(tmp_path, '''
def Sphere "S" { double radius = 1 }
def Camera "A" { double3 xformOp:translate = (0, 0, 8)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Camera "B" { double3 xformOp:translate = (0, 0, 9)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def Scope "Render" {
    def RenderSettings "S" {
        rel products = </Render/P>
        rel camera = </A>
        uniform int2 resolution = (64, 64)
    }
    def RenderProduct "P" {
        rel camera = </B>
        uniform int2 resolution = (200, 100)
    }
}''')
    cam = read_stage(p).camera
    assert (cam.width, cam.height, cam.prim_path) == (200, 100, "/B")
    assert cam.position == pytest.approx((0, 0, 9))
