"""Which face is the front, and what a face shows from behind (docs/model.md §2, §3, §6).

- Mirrors: USD's effective orientation is ``orientation`` flipped by a world transform of negative
  determinant, so a mirrored mesh is its un-mirrored twin (the mirrored points authored directly,
  ``leftHanded``): the same model, the same front face under one-sided lighting, in classic and
  physical mode, with a delta light and with a DomeLight (closed forms at the image centre).
- Two-sided physical scenes: an emissive surface emits from both sides (docs/model.md §6), in the
  render (``phong_area`` with ``two_sided``) and the reference; one-sided it is dark from behind.
- Creases of flat-shaded meshes are edges for the statistical check (reference/pixels.py): a cube
  under a dome validates.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from scenecompiler.load import load_scene
from scenecompiler.validation.scene import ValidateOptions, validate_scene

# A quad in the z = 0 plane whose counter-clockwise (right-handed) front faces -Z: away from a camera
# on +Z.  Odd image sizes put the centre pixel's ray exactly through the origin.
AWAY = "[(-1, -1, 0), (-1, 1, 0), (1, 1, 0), (1, -1, 0)]"
W, H = 33, 25
SMALL = ValidateOptions(width=W, height=H)


def _scene(tmp_path, *, points=AWAY, scale=(1, 1, 1), orientation=None, mode="classic", light="point",
           two_sided=False, emission=None, normals=None, geometry=None, name="s.usda", rotate=(0, 0, 0),
           specular="(0, 0, 0)", shininess=20):
    orient = f'\n        uniform token orientation = "{orientation}"' if orientation else ""
    nl = f'\n        normal3f[] normals = [{normals}] (interpolation = "constant")' if normals else ""
    emis = f"\n            color3f inputs:emissiveColor = {emission}" if emission else ""
    geo = geometry or (f'def Mesh "G" (prepend apiSchemas = ["MaterialBindingAPI"]) {{\n'
                       f'        int[] faceVertexCounts = [4]\n        int[] faceVertexIndices = [0, 1, 2, 3]\n'
                       f'        point3f[] points = {points}{orient}{nl}\n'
                       f'        uniform token subdivisionScheme = "none"')
    if light == "point":
        lt = ('def SphereLight "L" {\n        float inputs:intensity = 0.8\n        bool treatAsPoint = 1\n'
              '        double3 xformOp:translate = (0, 0, 5)\n'
              '        uniform token[] xformOpOrder = ["xformOp:translate"]\n    }')
    else:
        lt = 'def DomeLight "L" {\n        float inputs:intensity = 0.8\n    }'
    text = f'''#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World" {{
    {geo}
        rel material:binding = </Looks/M>
        float3 xformOp:rotateXYZ = ({rotate[0]}, {rotate[1]}, {rotate[2]})
        float3 xformOp:scale = ({scale[0]}, {scale[1]}, {scale[2]})
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ", "xformOp:scale"]
    }}
    {lt}
    def Camera "Cam" {{
        float2 clippingRange = (0.01, 1000)
        double3 xformOp:translate = (0, 0, 5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
}}
def Scope "Looks" {{
    def Material "M" {{
        token outputs:surface.connect = </Looks/M/S.outputs:surface>
        def Shader "S" {{
            uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
            color3f inputs:ambientColor = (0, 0, 0)
            color3f inputs:specularColor = {specular}
            float inputs:shininess = {shininess}{emis}
            token outputs:surface
        }}
    }}
}}
def Scope "Render" {{
    def RenderSettings "Settings" {{
        rel camera = </World/Cam>
        token phong:mode = "{mode}"
        bool phong:twoSided = {int(two_sided)}
        bool phong:clamp = 0
    }}
}}
'''
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _validate(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return validate_scene(path, SMALL)


def _centre(r) -> np.ndarray:
    return np.asarray(r.render, np.float64)[H // 2, W // 2]


def _lit_value(mode: str) -> float:
    """The centre pixel of a front face toward the camera and the light (L = N = E, d = 5): classic
    C kd (docs/model.md §2); physical kd/pi * C/d^2 (§3: radiant intensity C, inverse square)."""
    return 0.8 * 0.5 if mode == "classic" else 0.5 / math.pi * 0.8 / 25.0


# (scale, orientation) -> does the effective front face the camera?  A mirror (det < 0) flips the
# orientation of the transformed winding, leftHanded flips it, both together cancel (USD's rule), so
# the front's normal is the authored one transformed as a normal (M^-T): (0, 0, -1) stays away from
# the camera under a mirror in x, turns toward it under a mirror in z or through the origin.
FRONTS = [((1, 1, 1), None, False), ((1, 1, -1), None, True), ((1, 1, 1), "leftHanded", True),
          ((1, 1, -1), "leftHanded", False), ((-1, 1, 1), None, False), ((-1, -1, -1), None, True)]


@pytest.mark.parametrize("mode", ["classic", "physical"])
@pytest.mark.parametrize("scale,orientation,toward", FRONTS)
def test_one_sided_lighting_picks_the_effective_front(variant, tmp_path, mode, scale, orientation, toward):
    r = _validate(_scene(tmp_path, scale=scale, orientation=orientation, mode=mode))
    assert r.status == "PASS", r.record.notes
    expect = _lit_value(mode) if toward else 0.0
    assert np.allclose(_centre(r), expect, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("scale,orientation,toward", FRONTS[:4])
def test_the_model_front_follows_the_effective_orientation(tmp_path, scale, orientation, toward):
    """The model's geometric normal (counter-clockwise winding) and the authored normal, transformed
    by the inverse transpose, both face the camera exactly when the effective front does."""
    # authored normal: the authored front's, (0, 0, -1); leftHanded's front is +Z in object space
    n = "(0, 0, 1)" if orientation == "leftHanded" else "(0, 0, -1)"
    for normals in (None, n):
        s = load_scene(_scene(tmp_path, scale=scale, orientation=orientation, normals=normals), width=W, height=H)
        m = s.shapes[0]
        p = np.asarray(m.positions)[np.asarray(m.indices)]
        g = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        assert np.all((g[:, 2] > 0) == toward)
        if normals:
            assert np.all((np.asarray(m.normals)[:, 2] > 0) == toward)


def _twin(tmp_path, mode, light, kind):
    """A mirrored mesh and its twin: the same world points authored without the mirror, leftHanded."""
    # off the pixel centres' rays: no ray meets a vertex or an edge exactly
    pts = np.array([(-1.03, -0.97, 0.3), (1.01, -1.02, -0.2), (0.98, 1.04, 0.1), (-1.02, 0.99, 0.0),
                    (0.031, -0.017, 0.8)])
    sc = np.array([-1.2, 0.8, 1.0])
    fmt = lambda P: "[" + ", ".join("(" + ", ".join(repr(float(c)) for c in q) + ")" for q in P) + "]"
    smooth = kind == "smooth"
    geo = lambda P, o: (f'def Mesh "G" (prepend apiSchemas = ["MaterialBindingAPI"]) {{\n'
                        f'        int[] faceVertexCounts = [3, 3, 3, 3]\n'
                        f'        int[] faceVertexIndices = [0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4]\n'
                        f'        point3f[] points = {fmt(P)}' + (f'\n        uniform token orientation = "{o}"' if o else "")
                        + ("" if smooth else '\n        uniform token subdivisionScheme = "none"'))
    a = _scene(tmp_path, geometry=geo(pts, None), scale=tuple(sc), mode=mode, light=light, name="mirrored.usda")
    b = _scene(tmp_path, geometry=geo(pts * sc, "leftHanded"), mode=mode, light=light, name="twin.usda")
    return a, b


@pytest.mark.parametrize("kind", ["flat", "smooth"])
def test_a_mirrored_mesh_is_its_twin_in_the_model(tmp_path, kind):
    a, b = (load_scene(p, width=W, height=H).shapes[0] for p in _twin(tmp_path, "classic", "point", kind))
    assert np.allclose(a.positions, b.positions, atol=1e-6) and np.array_equal(a.indices, b.indices)
    assert (a.normals is None) == (b.normals is None) == (kind == "flat")
    if kind == "smooth":
        assert np.allclose(a.normals, b.normals, atol=1e-6)
        # smooth normals on the front: the pyramid's apex normal points to the camera (+Z)
        assert a.normals[4][2] > 0.9


@pytest.mark.parametrize("mode,light", [("classic", "point"), ("physical", "point"), ("physical", "dome")])
@pytest.mark.slow
def test_a_mirrored_mesh_validates_and_renders_as_its_twin(variant, tmp_path, mode, light):
    ra, rb = (_validate(p) for p in _twin(tmp_path, mode, light, "smooth"))
    assert ra.status == rb.status == "PASS", (ra.record.notes, rb.record.notes)
    assert np.asarray(ra.render).max() > 1e-3
    # float32 points from two float64 products: the same to rounding, not bit for bit
    np.testing.assert_allclose(ra.render, rb.render, rtol=1e-6, atol=1e-7)


@pytest.mark.slow
def test_a_mirrored_cube_under_a_dome_validates(variant, tmp_path):
    """A flat-shaded closed mesh, mirrored, under a dome: its creases are left out of the statistical
    check like silhouettes (before, pixels straddling two faces failed it); outward faces stay outward."""
    geo = 'def Cube "G" (prepend apiSchemas = ["MaterialBindingAPI"]) {\n        double size = 1.5'
    # a specular lobe: the faces' radiances under the uniform dome differ, so creases show
    p = _scene(tmp_path, geometry=geo, scale=(-1.2, 0.8, 1), mode="physical", light="dome", rotate=(20, 30, 0),
               specular="(0.5, 0.5, 0.5)", shininess=3)
    s = load_scene(p, width=W, height=H).shapes[0]
    P = np.asarray(s.positions)[np.asarray(s.indices)]
    g = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    assert np.all(np.einsum("ki,ki->k", g, P.mean(axis=1)) > 0)  # every face normal points outward
    r = _validate(p)
    assert r.status == "PASS", r.record.notes


# -- two-sided emission ------------------------------------------------------------------------------

@pytest.mark.parametrize("two_sided", [False, True])
def test_emission_seen_from_behind(variant, tmp_path, two_sided):
    """The quad's back faces the camera; the light is behind the camera.  Two-sided (docs/model.md §6):
    the back is a front, it is lit and emits e; one-sided it is black (§3: lit from the front only, a
    one-sided emitter is dark from behind)."""
    e = (0.3, 0.2, 0.1)
    r = _validate(_scene(tmp_path, mode="physical", two_sided=two_sided, emission=str(e)))
    assert r.status == "PASS", r.record.notes
    expect = np.asarray(e) + _lit_value("physical") if two_sided else np.zeros(3)
    assert np.allclose(_centre(r), expect, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("integrator", ["direct", "path", "ptracer"])
@pytest.mark.slow
def test_phong_area_two_sided_is_both_one_sided_emitters(variant, integrator):
    """A vertical two-sided panel lights the floor on both of its sides: the image is the sum of
    Mitsuba's own one-sided ``area`` on the panel and on the panel turned round (emitter sampling,
    MIS with BSDF sampling, and light tracing each use another method of the emitter)."""
    import mitsuba as mi
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)
    T = mi.ScalarTransform4f

    def scene(emitter, flip):
        integ = {"type": integrator} if integrator == "direct" else {"type": integrator, "max_depth": 2}
        rot = T().rotate([0, 1, 0], 90 + (180 if flip else 0))
        return mi.load_dict({
            "type": "scene", "integrator": integ,
            "sensor": {"type": "perspective", "fov": 40,
                       "to_world": T().look_at(origin=[0, 6, 8], target=[0, 0, 0], up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": 16, "height": 12, "rfilter": {"type": "box"}}},
            "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(6),
                      "bsdf": {"type": "diffuse"}},
            "panel": {"type": "rectangle", "emitter": emitter, "bsdf": {"type": "diffuse", "reflectance": 0.0},
                      "to_world": T().translate([0, 0.8, 0]) @ rot @ T().scale(0.5)}})

    spp = 8192 if integrator == "ptracer" else 2048
    ours = np.array(mi.render(scene({"type": "phong_area", "radiance": 2.0, "two_sided": True}, False),
                              spp=spp, seed=3), np.float64)
    ref = sum(np.array(mi.render(scene({"type": "area", "radiance": 2.0}, f), spp=spp, seed=5), np.float64)
              for f in (False, True))
    one = np.array(mi.render(scene({"type": "phong_area", "radiance": 2.0}, False), spp=spp, seed=3), np.float64)
    assert ref.mean() > 0.005
    assert abs(ours.mean() - ref.mean()) <= 0.02 * ref.mean()
    assert one.mean() < 0.7 * ours.mean()  # the default stays one-sided


# -- area lights under mirrors -------------------------------------------------------------------

def _light_scene(tmp_path, kind: str, ops: list[tuple[str, str]], name: str) -> str:
    """A grey floor (z = 0, up Z) seen straight down by an orthographic camera, lit by one RectLight
    (2 x 1 m) or DiskLight (r 0.6 m) of intensity 3 with the xformOps ``ops`` ((op, value) in order)."""
    size = "float inputs:width = 2\n    float inputs:height = 1" if kind == "RectLight" else "float inputs:radius = 0.6"
    ops_text = "\n    ".join(f"{'float' if 'rotate' in op else 'double3'} xformOp:{op} = {v}" for op, v in ops)
    order = ", ".join(f'"xformOp:{op}"' for op, _ in ops)
    text = f'''#usda 1.0
(
    upAxis = "Z"
    metersPerUnit = 1
)
def Camera "Cam" {{
    token projection = "orthographic"
    float horizontalAperture = 60
    float verticalAperture = 60
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Mesh "Floor" {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)]
    color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
}}
def {kind} "Panel" {{
    {size}
    float inputs:intensity = 3
    {ops_text}
    uniform token[] xformOpOrder = [{order}]
}}
def RenderSettings "Settings" {{
    token phong:mode = "physical"
    int2 resolution = (24, 24)
}}
'''
    p = tmp_path / name
    p.write_text(text)
    return str(p)


# A light shines along the -Z axis of its own transform (docs/model.md §4.1), mirrors included: its
# world emission direction is M (0, 0, -1).  Each mirrored light against its twin authored without a
# mirror: a mirror in local x or y of a rect or disk (both symmetric) leaves it as it was; a mirror in
# local z turns it to shine up (the twin: rotateX 180, which maps the shape onto itself and -Z to +Z);
# a world mirror in x or y (the scale first in xformOpOrder) moves the light to the mirrored position
# and conjugates its rotation (rotateY 30 -> -30 under x, unchanged under y), emission still down.
MIRRORED_LIGHTS = [
    ([("translate", "(0.4, 0.2, 1)"), ("rotateY", "30"), ("scale", "(-1, 1, 1)")],
     [("translate", "(0.4, 0.2, 1)"), ("rotateY", "30")]),
    ([("translate", "(0.4, 0.2, 1)"), ("rotateY", "30"), ("scale", "(1, 1, -1)")],
     [("translate", "(0.4, 0.2, 1)"), ("rotateY", "30"), ("rotateX", "180")]),
    ([("translate", "(0.4, 0.2, 1)"), ("rotateY", "30"), ("scale", "(-1, -1, -1)")],
     [("translate", "(0.4, 0.2, 1)"), ("rotateY", "30"), ("rotateX", "180")]),
    ([("scale", "(-1, 1, 1)"), ("translate", "(0.4, 0.2, 1)"), ("rotateY", "30")],
     [("translate", "(-0.4, 0.2, 1)"), ("rotateY", "-30")]),
    ([("scale", "(1, -1, 1)"), ("translate", "(0.4, 0.2, 1)"), ("rotateY", "30")],
     [("translate", "(0.4, -0.2, 1)"), ("rotateY", "30")]),
]


@pytest.mark.parametrize("kind", ["RectLight", "DiskLight"])
@pytest.mark.parametrize("mirrored,twin", MIRRORED_LIGHTS)
def test_a_mirrored_area_light_is_its_twin_in_the_reference(tmp_path, kind, mirrored, twin):
    from scenecompiler.reference import reference_image
    from scenecompiler.usd import read_stage
    a = reference_image(read_stage(_light_scene(tmp_path, kind, mirrored, "m.usda")), mode="physical")
    b = reference_image(read_stage(_light_scene(tmp_path, kind, twin, "t.usda")), mode="physical")
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    if any(op == "rotateX" for op, _ in twin):   # shining up: the floor is dark, the camera sees L
        assert a[:, :3].max() == 0.0              # the left columns see only floor
        assert a.max() == pytest.approx(3.0)
    else:                                         # shining down: its back is black, the floor lit
        assert a.mean() > 1e-3 and a.max() < 1.0


@pytest.mark.parametrize("mirrored,twin", [MIRRORED_LIGHTS[1], MIRRORED_LIGHTS[3]])
@pytest.mark.slow
def test_a_mirrored_area_light_renders_as_its_twin(variant, tmp_path, mirrored, twin):
    """Mitsuba's emitter (the light's transform as built) against the reference, and the render against
    the twin's: the same image to the Monte Carlo noise of Mitsuba's direct integrator."""
    opts = ValidateOptions(width=24, height=24)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rm = validate_scene(_light_scene(tmp_path, "RectLight", mirrored, "m.usda"), opts)
        rt = validate_scene(_light_scene(tmp_path, "RectLight", twin, "t.usda"), opts)
    assert rm.status == rt.status == "PASS", (rm.record.notes, rt.record.notes)
    a, b = np.asarray(rm.render, np.float64), np.asarray(rt.render, np.float64)
    np.testing.assert_allclose(a.mean(), b.mean(), rtol=0.02)
