"""Regression tests for what the fuzzer (scripts/fuzz.py) found, each a minimal scene from a failing case."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from pxr import Tf

import scenecompiler.usd as usd
from scenecompiler.util.errors import SceneError
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)

# A folded mesh (a triangle and a non-planar quad sharing an edge) with computed smooth normals and a light at
# the origin, shadows on (fuzz valid seed 4, case 124, reduced).  Where the smooth shading normal faces the light
# but the point's own triangle has the light behind its plane, the reference used to start its shadow ray at
# p + eps*N: across its own triangle, which then shadowed it; Mitsuba (spawn_ray_to: offset along the geometric
# normal toward the light) rightly says lit.  32 pixels of 96x72 disagreed by up to 0.23.
FOLDED = '''def Mesh "G0" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3, 4]
    int[] faceVertexIndices = [0, 1, 2, 0, 2, 3, 4]
    point3f[] points = [(0.0, 0.8, -0.0001), (0.5577, -0.0, -0.7046), (-0.0, -1.5, -0.2263), (-0.8224, 0.2345, -0.5758), (0.0, 0.4101, -0.0)]
    rel material:binding = </Looks/M0>
    double3 xformOp:translate = (-0.7901, 0.0, 0.4816)
    float3 xformOp:rotateXYZ = (0.0, -0.0, 0.125)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
def SphereLight "L1" {
    color3f inputs:color = (0.9015, 0.4042, 0.05)
    float inputs:intensity = 0.1
    bool treatAsPoint = 1
    color3f phong:ambientColor = (0.0, 0.9953, 0.5831)
    color3f phong:diffuseColor = (0.0, 0.0, 0.0)
    color3f phong:specularColor = (0.5025, 0.4528, 0.8468)
}
def Scope "Looks" {
    def Material "M0" {
        token outputs:surface.connect = </Looks/M0/S.outputs:surface>
        def Shader "S" {
            uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = (0.001, 0.1475, 0.0)
            color3f inputs:specularColor = (0.4162, 0.0, 0.3228)
            float inputs:shininess = 0.2
            token outputs:surface
        }
    }
}
def RenderSettings "Settings" {
    bool phong:shadows = 1
    bool phong:localViewer = 0
}'''


def test_own_triangle_never_shadows_a_point_whose_shading_normal_faces_the_light(variant, tmp_path):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = write(tmp_path, FOLDED, up="Z", mpu=100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = validate_scene(str(p), ValidateOptions(width=96, height=72))
    m = r.metrics["aov"]
    assert r.status == "PASS" and m["fraction_over_tol"] == 0.0, (m["fraction_over_tol"], m["max_abs"])
    # and the specular light of L1 is really there (the case is not trivially dark)
    assert float(np.max(r.render[..., 0])) > 0.1


def _cli(capsys, *argv):
    from scenecompiler import cli
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = cli.main(list(argv))
    return rc, capsys.readouterr().err


def test_a_path_where_a_number_belongs_is_exit_2(tmp_path, capsys):
    # fuzz mutate: `float2 clippingRange = </Nowhere>` parses (USD keeps the path), then the camera reader
    # indexed it: TypeError, exit 3
    p = write(tmp_path, 'def Sphere "S" {}\ndef DistantLight "L" {}\ndef Camera "Cam" {\n'
                        '    float2 clippingRange = </Nowhere>\n}')
    rc, err = _cli(capsys, "compile", str(p), "-o", str(tmp_path / "x.xml"))
    assert rc == 2 and "/Cam: clippingRange: expected float2, got Path '/Nowhere'" in err
    assert not (tmp_path / "x.xml").exists()


def test_layer_metadata_of_the_wrong_type_is_exit_2(tmp_path, capsys):
    # fuzz mutate: `upAxis = </Nowhere>`: USD raised from GetStageUpAxis (exit 3 with pxrInternal text)
    p = write(tmp_path, 'def Sphere "S" {}', up=None, extra="upAxis = </Nowhere>\n")
    rc, err = _cli(capsys, "render", str(p), "-o", str(tmp_path / "x.png"), "--width", "8")
    assert rc == 2 and ": /: upAxis: layer metadata upAxis has the wrong type" in err and "pxrInternal" not in err


def test_an_xform_op_holding_a_path_is_exit_2_in_render_and_validate(variant, tmp_path, capsys):
    # fuzz mutate (long run): `float3 xformOp:rotateXYZ = </Nowhere>`: USD raised from the transform cache;
    # validate turned it into an internal-error record (exit 3)
    p = write(tmp_path, 'def DistantLight "L" {}\ndef Sphere "S" {\n    float3 xformOp:rotateXYZ = </Nowhere>\n'
                        '    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n}')
    for argv in (["render", str(p), "-o", str(tmp_path / "x.png")], ["validate", str(p)]):
        rc, err = _cli(capsys, *argv, "--width", "8", "--height", "6")
        assert rc == 2 and "/S: xformOp:rotateXYZ: invalid transform" in err and "pxrInternal" not in err
    assert not (tmp_path / "x.png").exists()


def test_a_camera_mitsuba_cannot_build_is_exit_2(variant, tmp_path, capsys):
    # fuzz mutate (long run): metersPerUnit = 1e39 puts the automatic camera's clipping planes at float32
    # infinity: Mitsuba refused the sensor (exit 3)
    p = write(tmp_path, 'def Sphere "S" {}\ndef DistantLight "L" {}', mpu=1e39)
    rc, err = _cli(capsys, "render", str(p), "-o", str(tmp_path / "x.png"), "--width", "8", "--height", "6")
    assert rc == 2 and "Mitsuba cannot build the camera" in err and not (tmp_path / "x.png").exists()


def test_usd_errors_while_reading_are_exit_2_in_validate_too(variant, tmp_path, capsys):
    # fuzz mutate (long run): `defaultPrim = </Nowhere>` and a relationship re-authored as an attribute
    # (`rel camera` -> `camera = ...` after a stray byte): USD raised while reading; validate's pipeline
    # made them internal-error records (exit 3)
    bad_default = write(tmp_path, 'def Sphere "S" {}\ndef DistantLight "L" {}', extra="defaultPrim = </Nowhere>\n",
                        name="d.usda")
    rc, err = _cli(capsys, "validate", str(bad_default), "--width", "8", "--height", "6")
    assert rc == 2 and f"{bad_default}: USD cannot read the scene: " in err and "pxrInternal" not in err
    # the relationship case, reduced: USD raises when composing the targets of a property that is not one
    def raising(*a, **k):
        raise Tf.ErrorException("Error in 'PcpComposeTargetPaths' at line 621 in file targetIndex.cpp : "
                                "'@s.usda@</Render/Settings.camera> is not a relationship'")
    orig = usd._read_stage
    usd._read_stage = raising
    try:
        with pytest.raises(SceneError, match="USD cannot read the scene: .*is not a relationship"):
            read_stage(str(bad_default))
    finally:
        usd._read_stage = orig


def _validate_at_16x12(*parts: str):
    """validate_scene of tests/data/PARTS at the fuzz campaigns' 16x12, warnings kept quiet."""
    import os

    from helpers.paths import DATA
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return validate_scene(os.path.join(DATA, *parts), ValidateOptions(width=16, height=12))


@pytest.mark.slow
def test_an_emitting_fan_mesh_lights_the_floor_as_the_reference_says(variant):
    """Found by the fuzz campaign of 2026-12-25: a random fan mesh (a repeated vertex, a collinear triple,
    an authored constant normal far from its faces') emitting onto a floor.  Its emitting side is its
    shading normal's (docs/model.md §6), which the reference took from the faces' winding (it lit the
    mesh from its own faces), and Mitsuba's emitter samples of a mesh with shading normals have the
    density of the shading normal's cosine (the floor 5x too dark): tests/reference/test_emitter_side.py."""
    r = _validate_at_16x12("fuzz", "emissive_fan_mesh.usda")
    assert r.status == "PASS", (r.criterion, (r.record.arbiter or {}).get("counts"))


def test_an_emissive_mesh_of_collinear_points_lights_nothing(variant):
    """Found by the physical fuzz campaign of 2026-12-25 (seed 1564450110, case 341): an emissive mesh whose
    four points lie on one line (every triangle degenerate) beside two emissive cubes.  The reference made
    it a source with no quadrature nodes and divided by their count (ZeroDivisionError); a shape of no
    area lights nothing (scenecompiler/reference/emissive.py, emitting_shapes)."""
    import os

    from helpers.paths import DATA
    from scenecompiler.load import load_scene
    from scenecompiler.reference.emissive import emitting_shapes
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = os.path.join(DATA, "fuzz", "degenerate_emitter.usda")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(path, mode="physical", width=16, height=12)
        assert "/World/G2" in [s.prim_path for s in scene.shapes if s.material.has_emission]
        assert "/World/G2" not in [s.prim_path for s in emitting_shapes(scene)]
        r = validate_scene(path, ValidateOptions(width=16, height=12))
    assert r.status == "PASS", r.criterion


@pytest.mark.slow
def test_a_mirrored_floor_under_a_dome_agrees_with_the_reference(variant):
    """Found by the physical fuzz campaign of seed 276708737 (case 249): a mirrored emissive floor above an
    emissive folded quad under a DomeLight.  The quad keeps computed vertex normals, so its emitter had no
    emitter samples (Mitsuba's mesh sampling weights them by the shading normal's cosine): the floor and the
    quad itself were lit by BSDF-sampled rays alone, which find the quad's light in 0.7% of the directions,
    and at 64 spp the render sat below the reference with a tiny standard error (the arbiter named the
    renderer).  Fixed: phong_area samples such meshes by area with the geometric normal's density
    (phong_plugin/mesh_sampling.py), and a failed check is confirmed at 4x the samples (docs/model.md §5)."""
    r = _validate_at_16x12("fuzz", "mirrored_floor_dome.usda")
    assert r.status == "PASS", r.criterion


@pytest.mark.slow
def test_mirrored_emissive_meshes_light_each_other_as_the_reference_says(variant):
    """Found by the physical fuzz campaign of seed 276708737 (cases 509-510): an emissive mirrored cube and an
    emissive mirrored fan mesh with an authored constant normal lighting each other, no light: the fan, a
    mesh with shading normals, was reached by BSDF-sampled rays only (the arbiter named the renderer); fixed
    as the case above."""
    r = _validate_at_16x12("fuzz", "emissive_mirrored_fan.usda")
    assert r.status == "PASS", r.criterion


@pytest.mark.slow
def test_hundreds_of_lights_beside_spheres_with_shadows_classic(variant):
    """Found by the many-light fuzz campaign of 2026-12-25 (scripts/fuzz.py --kind many): 399 delta lights
    with shadows over a floor and spheres, classic mode, 9.9% of the pixels over tol in the aov check (max
    abs 0.0075).  Ten of the lights lie 0.15 mm from a sphere's surface, inside or outside, under the
    0.16-0.19 mm Mitsuba's shadow ray skips from the light: whole shadows flip, areas rather than
    shadow-edge bands, which the visibility explanation refused to look at beyond 5% of the pixels.  The
    float32 re-evaluation explains every one of them (docs/model.md §7 "Visibility ambiguity")."""
    import os

    from helpers.paths import DATA
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = os.path.join(DATA, "many_lights_in_reach.usda")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = validate_scene(path, ValidateOptions(width=16, height=12))
    m = r.metrics["aov"]
    assert m["fraction_over_tol"] > 0.05
    assert m["visibility_explained_pixels"] == round(m["fraction_over_tol"] * 192)
    assert r.status == "PASS", r.criterion


@pytest.mark.slow
def test_an_emissive_fan_lighting_itself_across_concave_edges_agrees_at_metre_scale(variant, tmp_path):
    """Found by the physical fuzz campaign of seed 3604377567 (cases 1062-1066): an emissive fan mesh of
    2 cm (metersPerUnit 0.01) lighting itself across its concave edges.  The reference there is Lambert's
    closed form (no occluder); the render is 1.3% brighter on the fan, from its BSDF-sampled rays, which
    leave 0.09 mm off the surface (Mitsuba's float32 ray offset) and so see the adjacent face under a
    larger solid angle: a FAIL with the renderer's offset as its cause (docs/fuzzing.md).  The same fan at
    metersPerUnit 1 (the offset 100x smaller against it) must PASS: the self-light itself is right."""
    import os

    from helpers.paths import DATA
    text = open(os.path.join(DATA, "fuzz_open", "centimetre_emissive_fan.usda"), encoding="utf-8").read()
    assert "metersPerUnit = 0.01" in text
    p = tmp_path / "metre_fan.usda"
    p.write_text(text.replace("metersPerUnit = 0.01", "metersPerUnit = 1.0"), encoding="utf-8")
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = validate_scene(str(p), ValidateOptions(width=16, height=12))
    assert r.status == "PASS", r.criterion
    assert float(np.max(r.reference[..., 1])) > 0.2   # the fan's own emission and its self-light are there
