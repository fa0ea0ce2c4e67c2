"""scenecompiler.usd lights: UsdLux -> model.Light / ambient A (docs/model.md §4), hand-computed expectations."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.usd import read_stage
from scenecompiler.usd.lights import blackbody_rgb

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)


def lights(tmp_path, body, **kw):
    sc = read_stage(write(tmp_path, body), **kw)
    return {l.prim_path: l for l in sc.lights}, sc


def test_point_light_from_treat_as_point_and_radius_zero(tmp_path):
    L, sc = lights(tmp_path, """
def SphereLight "P" { bool treatAsPoint = true
    color3f inputs:color = (1, 0.5, 0.25)
    float inputs:intensity = 8
    double3 xformOp:translate = (1, 2, 3)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
def SphereLight "R0" { float inputs:radius = 0 }
""")
    p = L["/P"]
    assert p.kind == "point" and p.area is None
    assert p.color == (8.0, 4.0, 2.0)
    assert p.position == (1.0, 2.0, 3.0)
    assert p.attenuation == "none" and p.diffuse is None and p.specular is None and p.ambient == (0, 0, 0)
    r0 = L["/R0"]
    assert r0.kind == "point" and r0.area is None and r0.color == (1.0, 1.0, 1.0)
    assert sc.approximations == ()


def test_exposure_one_doubles_color(tmp_path):
    L, _ = lights(tmp_path, """
def SphereLight "A" { float inputs:radius = 0
    float inputs:intensity = 3 }
def SphereLight "B" { float inputs:radius = 0
    float inputs:intensity = 3
    float inputs:exposure = 1 }
def SphereLight "C" { float inputs:radius = 0
    float inputs:intensity = 3
    float inputs:exposure = -2 }
""")
    assert L["/A"].color == (3.0, 3.0, 3.0)
    assert L["/B"].color == (6.0, 6.0, 6.0)
    assert L["/C"].color == (0.75, 0.75, 0.75)


def test_spot_from_shaping_api(tmp_path):
    L, _ = lights(tmp_path, """
def SphereLight "S" (prepend apiSchemas = ["ShapingAPI"]) {
    bool treatAsPoint = true
    float inputs:shaping:cone:angle = 30
    float inputs:shaping:focus = 5
    float inputs:shaping:cone:softness = 0.25
    double3 xformOp:translate = (0, 4, 0)
    float xformOp:rotateX = -90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"] }
""")
    s = L["/S"]
    assert s.kind == "spot"
    assert s.cutoff_angle == 30.0 and s.spot_exponent == 5.0 and s.softness == 0.25
    # -Z rotated by -90 degrees about X: (0, 0, -1) -> (0, -1, 0), straight down
    np.testing.assert_allclose(s.direction, (0, -1, 0), atol=1e-12)
    assert s.position == (0.0, 4.0, 0.0)


def test_distant_light_direction(tmp_path):
    L, _ = lights(tmp_path, """
def DistantLight "D" { float inputs:intensity = 2
    float inputs:angle = 0
    float xformOp:rotateY = 90
    uniform token[] xformOpOrder = ["xformOp:rotateY"] }
""")
    d = L["/D"]
    assert d.kind == "directional" and d.color == (2.0, 2.0, 2.0)
    # R_y(90) (0,0,-1) = (-sin 90, 0, -cos 90) = (-1, 0, 0)
    np.testing.assert_allclose(d.direction, (-1, 0, 0), atol=1e-12)


def test_dome_lights_sum_into_ambient_and_textured_dome_is_ignored(tmp_path):
    with pytest.warns(UserWarning, match="/Tex"):
        L, sc = lights(tmp_path, """
def DomeLight "A" { float inputs:intensity = 0.5
    color3f inputs:color = (1, 0.5, 0) }
def DomeLight "B" { float inputs:intensity = 0.25
    float inputs:exposure = 1 }
def DomeLight "Tex" { asset inputs:texture:file = @sky.exr@ }
""")
    assert L == {}
    np.testing.assert_allclose(sc.light_model.ambient, (0.5 + 0.5, 0.25 + 0.5, 0.0 + 0.5))
    assert any(i.prim_path == "/Tex" for i in sc.ignored)


def test_color_temperature(tmp_path):
    L, _ = lights(tmp_path, """
def SphereLight "W" { float inputs:radius = 0
    bool inputs:enableColorTemperature = true
    float inputs:colorTemperature = 6500 }
def SphereLight "Warm" { float inputs:radius = 0
    float inputs:intensity = 2
    bool inputs:enableColorTemperature = true
    float inputs:colorTemperature = 3000 }
def SphereLight "Off" { float inputs:radius = 0
    bool inputs:enableColorTemperature = false
    float inputs:colorTemperature = 3000 }
""")
    np.testing.assert_allclose(L["/W"].color, (1, 1, 1), atol=1e-12)
    r, g, b = L["/Warm"].color
    assert r > g > b > 0
    assert L["/Off"].color == (1.0, 1.0, 1.0)
    # independent check of the chromaticity: Planck's law against CIE 1931 (colour-science), then sRGB
    import colour
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    def rgb_of(T):
        xyz = colour.sd_to_XYZ(colour.sd_blackbody(T, cmfs.shape), cmfs, method="Integration")
        return colour.XYZ_to_RGB(xyz / xyz[1], "sRGB", apply_cctf_encoding=False, chromatic_adaptation_transform=None)
    expected = 2 * rgb_of(3000) / rgb_of(6500)
    np.testing.assert_allclose((r, g, b), expected, rtol=1e-3)
    # cooler than 6500 K is blue-ish
    r9, g9, b9 = blackbody_rgb(9000.0)
    assert b9 > g9 > r9


def test_phong_light_attributes(tmp_path):
    L, _ = lights(tmp_path, """
def SphereLight "A" { float inputs:radius = 0
    token phong:attenuation = "smooth"
    float phong:attenuationRadius = 7
    color3f phong:ambientColor = (0.1, 0.2, 0.3)
    color3f phong:diffuseColor = (1, 0, 0)
    color3f phong:specularColor = (0, 0, 1)
    float inputs:intensity = 100 }
def SphereLight "G" { float inputs:radius = 0
    token phong:attenuation = "gl"
    float3 phong:glAttenuation = (1, 0.5, 0.25) }
""")
    a = L["/A"]
    assert a.attenuation == "smooth" and a.radius == 7.0
    assert a.ambient == (0.1, 0.2, 0.3) and a.diffuse == (1.0, 0.0, 0.0) and a.specular == (0.0, 0.0, 1.0)
    assert a.color == (100.0, 100.0, 100.0)  # intensity is not applied to the phong:* colours
    g = L["/G"]
    assert g.attenuation == "gl" and g.gl_attenuation == (1.0, 0.5, 0.25)


def test_area_lights_are_point_approximations_with_area_source(tmp_path):
    L, sc = lights(tmp_path, """
def RectLight "Rect" { float inputs:width = 2
    float inputs:height = 0.5
    float inputs:intensity = 4
    bool inputs:normalize = true
    double3 xformOp:translate = (0, 3, 0)
    float3 xformOp:scale = (2, 2, 2)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"] }
def SphereLight "Ball" { float inputs:radius = 0.5
    float inputs:intensity = 2 }
def DiskLight "Disk" { float inputs:radius = 1
    bool inputs:normalize = true }
def CylinderLight "Cyl" { float inputs:radius = 0.5
    float inputs:length = 2
    bool inputs:normalize = true }
""")
    rect = L["/Rect"]
    assert rect.kind == "point" and rect.position == (0.0, 3.0, 0.0) and rect.color == (4.0, 4.0, 4.0)
    a = rect.area
    assert a.kind == "rect" and math.isclose(a.width, 4.0) and math.isclose(a.height, 1.0)
    np.testing.assert_allclose(a.radiance, [4.0 / (4.0 * 1.0)] * 3)  # normalize: divided by the world area
    np.testing.assert_allclose(np.array(a.to_world), [[1, 0, 0, 0], [0, 1, 0, 3], [0, 0, 1, 0], [0, 0, 0, 1]],
                               atol=1e-12)
    ball = L["/Ball"].area
    assert ball.kind == "sphere" and ball.radius == 0.5 and ball.radiance == (2.0, 2.0, 2.0)  # normalize off
    np.testing.assert_allclose(L["/Disk"].area.radiance, [1 / math.pi] * 3)
    np.testing.assert_allclose(L["/Cyl"].area.radiance, [1 / (2 * math.pi * 0.5 * 2)] * 3)
    assert {i.prim_path for i in sc.approximations} == {"/Rect", "/Ball", "/Disk", "/Cyl"}
    assert "area_light" in sc.features


def test_a_round_light_scaled_unevenly_or_sheared_is_listed_as_approximated(tmp_path):
    """docs/model.md §6: a sized light keeps its own shape; what of the transform it cannot follow is listed."""
    L, sc = lights(tmp_path, """
def SphereLight "Egg" { float inputs:radius = 0.5
    float3 xformOp:scale = (1, 2, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"] }
def CylinderLight "Long" { float inputs:radius = 0.5
    float inputs:length = 2
    float3 xformOp:scale = (3, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"] }
def RectLight "Skew" { float inputs:width = 1
    float inputs:height = 1
    matrix4d xformOp:transform = ( (1, 0, 0, 0), (0.5, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )
    uniform token[] xformOpOrder = ["xformOp:transform"] }
def RectLight "Wide" { float inputs:width = 1
    float inputs:height = 1
    float3 xformOp:scale = (4, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"] }
""")
    kept = {(a.prim_path, a.feature): a.reason for a in sc.approximations}
    assert "scales 1, 2, 1 on its XYZ axes" in kept[("/Egg", "xformOp")]
    assert math.isclose(L["/Egg"].area.radius, 0.5 * 2 ** (1 / 3))
    # a cylinder's length follows its X scale: nothing lost
    assert ("/Long", "xformOp") not in kept and math.isclose(L["/Long"].area.length, 6.0)
    assert "a sheared transform" in kept[("/Skew", "xformOp")]
    assert ("/Wide", "xformOp") not in kept and math.isclose(L["/Wide"].area.width, 4.0)


def test_legacy_unprefixed_light_attributes(tmp_path):
    L, _ = lights(tmp_path, """
def SphereLight "Old" { float radius = 0
    float intensity = 5
    color3f color = (0, 1, 0)
    float exposure = 1 }
""")
    assert L["/Old"].color == (0.0, 10.0, 0.0) and L["/Old"].area is None


def test_usdlux_diffuse_specular_multipliers(tmp_path):
    L, _ = lights(tmp_path, """
def SphereLight "M" { float inputs:radius = 0
    float inputs:intensity = 2
    float inputs:diffuse = 0.5
    float inputs:specular = 0 }
""")
    assert L["/M"].diffuse == (1.0, 1.0, 1.0) and L["/M"].specular == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("attrs,attribute,fragment", [
    ("float inputs:intensity = nan", "inputs:intensity", "NaN"),
    ("float inputs:exposure = inf", "inputs:exposure", "finite"),
    ("color3f inputs:color = (1, nan, 0)", "inputs:color", "NaN"),
    ("float inputs:radius = -1", "inputs:radius", ">= 0"),
    ('token phong:attenuation = "cubic"', "phong:attenuation", "cubic"),
    ('token phong:attenuation = "linear"\n    float phong:attenuationRadius = 0', "phong:attenuationRadius", "> 0"),
    ('token phong:attenuation = "gl"\n    float3 phong:glAttenuation = (0, 0, 0)', "phong:glAttenuation", "not all 0"),
    ("bool inputs:enableColorTemperature = true\n    float inputs:colorTemperature = -5",
     "inputs:colorTemperature", "> 0"),
])
def test_invalid_light_values(tmp_path, attrs, attribute, fragment):
    p = write(tmp_path, f'def Xform "W" {{\n def SphereLight "L" {{\n    {attrs}\n}}\n}}')
    with pytest.raises(SceneError) as ei:
        read_stage(p)
    e = ei.value
    assert e.file == str(p) and e.prim == "/W/L" and e.attribute == attribute
    assert fragment in e.message
    assert "\n" not in str(e)


def test_invalid_spot_values(tmp_path):
    p = write(tmp_path, """
def SphereLight "S" (prepend apiSchemas = ["ShapingAPI"]) { float inputs:radius = 0
    float inputs:shaping:cone:angle = -10 }""")
    with pytest.raises(SceneError) as ei:
        read_stage(p)
    assert ei.value.prim == "/S" and ei.value.attribute == "inputs:shaping:cone:angle"


def test_distant_light_angle_and_normalize_usdlux(tmp_path):
    """docs/model.md §4.2: E = L * sizeFactor (normalize off), E = intensity (normalize on), angle 0: E = L."""
    L, _ = lights(tmp_path, """
def DistantLight "Off" { float inputs:intensity = 300
    float inputs:angle = 5 }
def DistantLight "On" { float inputs:intensity = 3
    float inputs:angle = 5
    bool inputs:normalize = 1 }
def DistantLight "Zero" { float inputs:intensity = 2
    float inputs:angle = 0 }
def DistantLight "Default" { float inputs:intensity = 1 }
def DistantLight "Wide" { float inputs:intensity = 1
    float inputs:angle = 240 }
""")
    # hand-computed: pi * sin^2(2.5 deg) = 0.0059774; 240 deg: theta_max 120, pi (2 - sin^2 120) = 1.25 pi
    assert L["/Off"].color[0] == pytest.approx(300 * math.pi * math.sin(math.radians(2.5)) ** 2, rel=1e-12)
    assert L["/Off"].color[0] == pytest.approx(1.79321, rel=1e-5)  # 300 / 1.7932 = 167: the old rule's excess
    assert L["/Off"].angle == 5.0
    assert L["/On"].color == (3.0, 3.0, 3.0)
    assert L["/Zero"].color == (2.0, 2.0, 2.0) and L["/Zero"].angle == 0.0
    assert L["/Default"].angle == pytest.approx(0.53)  # the UsdLux fallback
    assert L["/Default"].color[0] == pytest.approx(math.pi * math.sin(math.radians(0.265)) ** 2, rel=1e-6)
    assert L["/Wide"].color[0] == pytest.approx(1.25 * math.pi, rel=1e-12)


def test_light_attributes_read_at_time(tmp_path):
    """Time-sampled intensity, angle, normalize and shaping are read at --time (docs/model.md §6, Time)."""
    body = """
def DistantLight "Sun" {
    float inputs:intensity.timeSamples = { 1: 2, 10: 20 }
    float inputs:angle.timeSamples = { 1: 0, 10: 10 }
    bool inputs:normalize.timeSamples = { 1: 0, 10: 1 }
}
def RectLight "Panel" (prepend apiSchemas = ["ShapingAPI"]) {
    float inputs:intensity = 1
    float inputs:shaping:cone:angle.timeSamples = { 1: 170, 10: 10 }
    float inputs:shaping:focus.timeSamples = { 1: 0, 10: 5 }
    bool inputs:normalize.timeSamples = { 1: 0, 10: 1 }
    float inputs:width = 2
}
"""
    L1, sc1 = lights(tmp_path, body, time=1.0)
    L10, sc10 = lights(tmp_path, body, time=10.0)
    assert sc1.time_code == 1.0 and sc10.time_code == 10.0
    assert L1["/Sun"].color == (2.0, 2.0, 2.0) and L1["/Sun"].angle == 0.0
    assert L10["/Sun"].color == (20.0, 20.0, 20.0) and L10["/Sun"].angle == 10.0  # normalize on: E = 20
    assert L1["/Panel"].cutoff_angle == 170.0 and L10["/Panel"].cutoff_angle == 10.0
    assert L1["/Panel"].spot_exponent == 0.0 and L10["/Panel"].spot_exponent == 5.0
    assert L1["/Panel"].area.radiance == (1.0, 1.0, 1.0)
    assert L10["/Panel"].area.radiance == (0.5, 0.5, 0.5)  # normalized by its area 2 x 1


def test_textured_dome_environment_and_pole_axis(tmp_path):
    """A latlong DomeLight is an Environment (C = colour * intensity * 2^exposure, the light's rotation);
    DomeLight_1 with poleAxis Z (or 'scene' on a Z-up stage) turns +Y onto +Z."""
    from PIL import Image
    Image.new("RGB", (8, 4), (255, 128, 0)).save(tmp_path / "sky.png")
    _, sc = lights(tmp_path, """
def DomeLight "Sky" { asset inputs:texture:file = @sky.png@
    float inputs:intensity = 3
    float inputs:exposure = 1 }
""")
    env = sc.light_model.environment
    assert env.prim_path == "/Sky" and env.scale == (6.0, 6.0, 6.0) and env.color_space == "sRGB"
    np.testing.assert_allclose(env.to_world, np.eye(3), atol=1e-12)
    assert sc.light_model.ambient == (0.0, 0.0, 0.0)
    z = read_stage(write(tmp_path, 'def DomeLight_1 "Sky" { asset inputs:texture:file = @sky.png@ }', up="Z",
                         name="z.usda"))
    np.testing.assert_allclose(np.asarray(z.light_model.environment.to_world) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    y = read_stage(write(tmp_path, 'def DomeLight_1 "Sky" { asset inputs:texture:file = @sky.png@\n'
                                   ' uniform token poleAxis = "Y" }', up="Z", name="y.usda"))
    np.testing.assert_allclose(y.light_model.environment.to_world, np.eye(3), atol=1e-12)


def test_shaping_and_phong_inputs_found_without_the_api(tmp_path):
    """The reader asks a light only about names some layer authors (ReadContext.has_opinion): shaping inputs
    without ShapingAPI applied (new and pre-UsdLux-21 names), focus tint, phong:* attributes, a blocked
    attenuation radius, and a light that authors none of them must all read as before."""
    L, _ = lights(tmp_path, """
def SphereLight "New" { bool treatAsPoint = true
    float inputs:shaping:cone:angle = 25
    color3f inputs:shaping:focusTint = (1, 0, 0) }
def SphereLight "Old" { bool treatAsPoint = true
    float shaping:focus = 3 }
def SphereLight "Att" { bool treatAsPoint = true
    token phong:attenuation = "linear"
    float phong:attenuationRadius = 4
    color3f phong:specularColor = (0.5, 0.5, 0.5) }
def SphereLight "Blocked" { bool treatAsPoint = true
    token phong:attenuation = "none"
    float phong:attenuationRadius = None }
def SphereLight "Plain" { bool treatAsPoint = true }
""")
    assert L["/New"].kind == "spot" and L["/New"].cutoff_angle == 25.0 and L["/New"].focus_tint == (1.0, 0.0, 0.0)
    assert L["/Old"].kind == "spot" and L["/Old"].spot_exponent == 3.0 and L["/Old"].cutoff_angle == 90.0
    assert L["/Att"].attenuation == "linear" and L["/Att"].radius == 4.0 and L["/Att"].specular == (0.5, 0.5, 0.5)
    assert L["/Blocked"].attenuation == "none" and L["/Blocked"].radius == 1.0
    p = L["/Plain"]
    assert (p.kind, p.attenuation, p.radius, p.focus_tint, p.ies_file, p.diffuse) == ("point", "none", 1.0, None,
                                                                                      None, None)


_RESOLUTION_CASES = {
    # a new name with only metadata authored (its value is the fallback) beside an authored legacy value
    "meta": ('color3f inputs:color (doc = "x")\n color3f color = (1, 0, 0)\n float intensity = 2',
             {"inputs:color": (1.0, 0.0, 0.0), "inputs:intensity": 2.0}),
    # a blocked new name beside an authored legacy value, and a blocked name alone
    "blocked": ("float inputs:intensity = None\n float intensity = 3\n float inputs:exposure = None",
                {"inputs:intensity": 3.0, "inputs:exposure": 0.0}),
    # a connection on the new name (no value) beside a legacy value
    "connected": ("float inputs:intensity.connect = </L.foo>\n float intensity = 4\n float foo = 1",
                  {"inputs:intensity": 4.0}),
    # the new name wins over the legacy one; float32 values widened to the decimal typed, also a double
    # authored on a float schema attribute (the schema's type decides, as USD composes it)
    "both": ("float inputs:intensity = 0.2\n float intensity = 9\n double inputs:exposure = 0.2000000029802322",
             {"inputs:intensity": 0.2, "inputs:exposure": 0.2}),
    # nothing authored: the schema fallbacks (the same for a second light of the same definition)
    "none": ("", {"inputs:intensity": 1.0, "inputs:color": (1.0, 1.0, 1.0), "inputs:radius": 0.5}),
}


@pytest.mark.parametrize("case", sorted(_RESOLUTION_CASES))
def test_get_by_name_resolves_as_usd_does(tmp_path, case):
    """ReadContext.get by name (the light reader's path: a prim's authored attributes fetched once, schema
    fallbacks held per prim definition) against the expected values and against get with USD's own
    attribute objects on a fresh context (no record held), for every name and its legacy name."""
    from pxr import Usd
    from scenecompiler.usd.context import ReadContext

    body, expected = _RESOLUTION_CASES[case]
    p = write(tmp_path, f'def SphereLight "L" {{ {body} }}\ndef SphereLight "M" {{ float inputs:intensity = 5 }}')
    stage = Usd.Stage.Open(str(p))
    names = ("inputs:color", "inputs:intensity", "inputs:exposure", "inputs:radius", "inputs:diffuse",
             "inputs:enableColorTemperature", "treatAsPoint", "inputs:shaping:cone:angle")

    def ctx():
        return ReadContext(stage=stage, file=str(p), time=Usd.TimeCode.EarliestTime(), mpu=1.0, up="Y")
    fast = ctx()
    for prim_path in ("/L", "/M", "/L"):  # a second light between: the records and fallbacks held per prim
        prim = stage.GetPrimAtPath(prim_path)
        for name in names:
            legacy = name.split(":", 1)[1] if name.startswith("inputs:") else None
            slow = ctx().get(prim, prim.GetAttribute(name), legacy=legacy)
            assert fast.get(prim, name, legacy=legacy) == slow, (prim_path, name)
            assert fast.authored(prim, name, legacy=legacy) == ctx().authored(prim, prim.GetAttribute(name),
                                                                               legacy=legacy), (prim_path, name)
    prim = stage.GetPrimAtPath("/L")
    for name, want in expected.items():
        legacy = name.split(":", 1)[1]
        assert fast.get(prim, name, legacy=legacy) == pytest.approx(want, rel=0, abs=0), name
    assert fast.get(stage.GetPrimAtPath("/M"), "inputs:intensity", legacy="intensity") == 5.0


def test_get_by_name_keeps_a_double_on_a_non_schema_attribute(tmp_path):
    """phong:attenuationRadius is not a UsdLux attribute: its authored type decides per prim, a double kept
    exactly and a float widened (the float32-ness held per prim definition is only a schema attribute's)."""
    from pxr import Usd
    from scenecompiler.usd.context import ReadContext

    p = write(tmp_path, 'def SphereLight "A" { double phong:attenuationRadius = 0.2000000029802322 }\n'
                        'def SphereLight "B" { float phong:attenuationRadius = 0.2 }')
    stage = Usd.Stage.Open(str(p))
    ctx = ReadContext(stage=stage, file=str(p), time=Usd.TimeCode.EarliestTime(), mpu=1.0, up="Y")
    assert ctx.get(stage.GetPrimAtPath("/A"), "phong:attenuationRadius") == 0.2000000029802322
    assert ctx.get(stage.GetPrimAtPath("/B"), "phong:attenuationRadius") == 0.2
    assert ctx.get(stage.GetPrimAtPath("/A"), "phong:attenuationRadius") == 0.2000000029802322
