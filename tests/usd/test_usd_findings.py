"""USD as other tools write it, where the reader once disagreed with USD's own rules (each case found by an
independent test that wrote its scenes from USD's semantics; each fails on the code before its fix)."""
from __future__ import annotations

import warnings

import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.reference.coverage import left_out
from scenecompiler.usd import read_stage
from scenecompiler.load import load_scene

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)

CAM = '''def Camera "Cam" { token projection = "orthographic"
    float horizontalAperture = 30
    float verticalAperture = 20
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def DistantLight "Sun" { float inputs:angle = 0 }
'''
QUAD = '''int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]'''


def _read(tmp_path, body, name="s.usda"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sc = read_stage(write(tmp_path, CAM + body, name=name))
    return sc, [str(w.message) for w in caught]


def test_a_constant_display_color_is_inherited_from_an_ancestor(tmp_path):
    """UsdGeom primvar inheritance: a constant displayColor on an Xform colours the gprims below it
    (FindPrimvarWithInheritance); the quad rendered with the default 0.5 instead."""
    sc, _ = _read(tmp_path, f'''def Xform "G" {{ color3f[] primvars:displayColor = [(0.1, 0.7, 0.3)] (interpolation = "constant")
    def Mesh "Quad" {{ {QUAD} }} }}''')
    assert sc.shapes[0].material.kd == pytest.approx((0.1, 0.7, 0.3))


def test_the_full_purpose_binding_wins_for_a_final_render(tmp_path):
    """material:binding:full is the binding for a final render; the all-purpose one is the fallback."""
    mats = "".join(f'''def Material "{n}" {{ token outputs:surface.connect = </Looks/{n}/P.outputs:surface>
        def Shader "P" {{ uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = {c}
            token outputs:surface }} }}
''' for n, c in (("Red", "(1, 0, 0)"), ("Green", "(0, 1, 0)")))
    sc, _ = _read(tmp_path, f'''def Scope "Looks" {{ {mats} }}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ {QUAD}
    rel material:binding = </Looks/Green>
    rel material:binding:full = </Looks/Red> }}
def Mesh "Other" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ {QUAD}
    rel material:binding = </Looks/Green> }}''')
    kd = {s.prim_path: s.material.kd for s in sc.shapes}
    assert kd["/Quad"] == (1.0, 0.0, 0.0) and kd["/Other"] == (0.0, 1.0, 0.0)


def test_a_primvar_reader_of_display_color_is_modelled_and_not_noted(tmp_path):
    sc, said = _read(tmp_path, f'''def Material "M" {{ token outputs:surface.connect = </M/S.outputs:surface>
    def Shader "S" {{ uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </M/DC.outputs:result>
        token outputs:surface }}
    def Shader "DC" {{ uniform token info:id = "UsdPrimvarReader_float3"
        token inputs:varname = "displayColor"
        float3 outputs:result }} }}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ {QUAD}
    color3f[] primvars:displayColor = [(0.1, 0.7, 0.3)]
    rel material:binding = </M> }}''')
    assert sc.shapes[0].material.kd == pytest.approx((0.1, 0.7, 0.3))
    assert not any("not modelled" in m for m in said), said
    assert not any("diffuseColor" in i.feature for i in sc.ignored)


@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_light_linking_is_read_into_shape_sets_and_only_unrenderable_links_are_named(tmp_path, mode):
    """UsdLux light linking (docs/model.md §4.2): collection:lightLink / shadowLink become the indices of
    the shapes a light lights / that shadow it (None: every shape, UsdLux's includeRoot default);
    delta lights' links are rendered, so nothing is named; an extended source's links are named in
    physical mode (its Monte Carlo render lights every shape), shadow links only where shadows are traced."""
    sc, said = _read(tmp_path, f'''def DistantLight "Excl" (prepend apiSchemas = ["CollectionAPI:lightLink"]) {{
    float inputs:angle = 0
    uniform bool collection:lightLink:includeRoot = 1
    rel collection:lightLink:excludes = </Quad> }}
def DistantLight "All" (prepend apiSchemas = ["CollectionAPI:lightLink", "CollectionAPI:shadowLink"]) {{
    float inputs:angle = 0
    uniform bool collection:lightLink:includeRoot = 1
    uniform bool collection:shadowLink:includeRoot = 0
    rel collection:shadowLink:includes = </Other> }}
def DistantLight "Wide" {{
    float inputs:angle = 5
    rel collection:shadowLink:excludes = </Other> }}
def Mesh "Quad" {{ {QUAD} }}
def Mesh "Other" {{ {QUAD} }}''')
    paths = [s.prim_path for s in sc.shapes]
    lights = {l.prim_path: l for l in sc.lights}
    assert lights["/Excl"].light_link == frozenset({paths.index("/Other")}) and lights["/Excl"].shadow_link is None
    assert lights["/All"].light_link is None and lights["/All"].shadow_link == frozenset({paths.index("/Other")})
    assert lights["/Wide"].light_link is None and lights["/Wide"].shadow_link == frozenset({paths.index("/Quad")})
    items = left_out(sc, mode)
    if mode == "physical":
        assert items == ["light linking of DistantLight </Wide> (collection:shadowLink): the Monte Carlo render of "
                         "an extended source lights and shadows every shape"]
    else:
        assert items == []
    assert not any("light linking" in m for m in said)


def test_a_sweep_may_set_a_shader_input_the_file_does_not_author(tmp_path):
    """A PhongSurface or UsdPreviewSurface input the reader reads (inputs:shininess) is a valid override
    target even where the file leaves it to its default; an unknown name is still refused."""
    p = write(tmp_path, CAM + f'''def Material "M" {{ token outputs:surface.connect = </M/P.outputs:surface>
    def Shader "P" {{ uniform token info:id = "PhongSurface"
        color3f inputs:specularColor = (0.5, 0.5, 0.5)
        token outputs:surface }} }}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ {QUAD}
    rel material:binding = </M> }}''')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert load_scene(p).materials[0].exponent == 32.0
        assert load_scene(p, overrides=[("/M/P", "inputs:shininess", 7.0)]).materials[0].exponent == 7.0
        with pytest.raises(SceneError, match="no such attribute"):
            load_scene(p, overrides=[("/M/P", "inputs:shinyness", 7.0)])
    assert "shininess" not in p.read_text()   # the user's file is never edited


def test_an_override_inside_an_instance_is_one_clear_line(tmp_path):
    p = write(tmp_path, CAM + f'''def Xform "Proto" {{ def Mesh "Quad" {{ {QUAD}
    color3f[] primvars:displayColor = [(0.1, 0.2, 0.3)] }} }}
def Xform "Inst" (instanceable = true
    references = </Proto>) {{ }}''')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SceneError) as info:
            load_scene(p, overrides=[("/Inst/Quad", "primvars:displayColor", [[0.5, 0.5, 0.5]])])
    msg = str(info.value)
    assert "instance proxy" in msg and "/Inst/Quad" in msg and "pxrInternal" not in msg
