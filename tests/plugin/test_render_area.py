"""The physical render of extended sources (Mitsuba ``direct`` with our BSDF; Mitsuba ``area`` and
``constant`` emitters, our ``phong_distant``) against the closed forms of tests/reference/test_reference_area.py
and against the float64 reference: image means within 1% (docs/model.md §3, §4.2).

Pixels whose footprint touches a light's outline are compared apart: there the render averages
coverage over the pixel while both closed form and reference sample its centre.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.mitsuba.build import BuildOptions
from scenecompiler.mitsuba.render import render_scene
from scenecompiler.reference import reference_image

from helpers.area_scenes import KD, RECT, SMALL_SPHERE, _lambert_rect, _scene, _xy  # noqa: E402

SPP = 1024
HALF = 0.125  # half a pixel (4 m / 16 px / 2)


@pytest.fixture(autouse=True)
def _our_variant(variant):
    """Other test modules switch variants (scalar_rgb): render these in the session's variant."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)



def _render(sc, spp=SPP):
    return render_scene(sc, BuildOptions(mode="physical", integrator="direct", spp=spp, seed=3, monte_carlo=True)).image


def _close(render, expected, mask):
    r, e = render[..., 0][mask].astype(np.float64), expected[mask]
    assert abs(r.mean() - e.mean()) <= 0.01 * e.mean(), (r.mean(), e.mean())


def test_rect_disk_sphere_renders_match_closed_forms(variant, tmp_path):
    x, y = _xy()
    rect = _scene(tmp_path, RECT.replace("{extra}", ""), name="r.usda")
    e_rect = KD / math.pi * 3.0 * _lambert_rect(x, y, [(-1, -0.5, 1), (1, -0.5, 1), (1, 0.5, 1), (-1, 0.5, 1)])
    img = _render(rect)
    _close(img, e_rect, (np.abs(x) > 1 + HALF) | (np.abs(y) > 0.5 + HALF))
    inside = (np.abs(x) < 1 - HALF) & (np.abs(y) < 0.5 - HALF)
    assert np.all(img[inside] == 0.0)                    # the light's black back, seen from above

    disk = _scene(tmp_path, '''def DiskLight "L" { float inputs:radius = 0.7
    float inputs:intensity = 2
    double3 xformOp:translate = (0, 0, 1)
    uniform token[] xformOpOrder = ["xformOp:translate"] }''', name="d.usda")
    rho2 = x * x + y * y
    F = 0.5 * (1.0 - (1.0 + rho2 - 0.49) / np.sqrt((1.0 + rho2 + 0.49) ** 2 - 4.0 * 0.49 * rho2))
    _close(_render(disk), KD * 2.0 * F, np.sqrt(rho2) > 0.7 + 2 * HALF)

    sphere = _scene(tmp_path, '''def SphereLight "L" { float inputs:radius = 0.5
    float inputs:intensity = 4
    double3 xformOp:translate = (0, 0, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"] }''', name="s.usda")
    d2 = rho2 + 4.0
    img = _render(sphere)
    _close(img, KD * 4.0 * (0.25 / d2) * (2.0 / np.sqrt(d2)), np.sqrt(rho2) > 0.5 + 2 * HALF)
    np.testing.assert_allclose(img[np.sqrt(rho2) < 0.5 - 2 * HALF], 4.0, rtol=1e-6)  # the emitting surface


@pytest.mark.parametrize("normalize", [False, True])
def test_distant_cone_render(variant, tmp_path, normalize):
    sc = _scene(tmp_path, f'''def DistantLight "L" {{ float inputs:angle = 20
    float inputs:intensity = 2
    bool inputs:normalize = {1 if normalize else 0}
    float xformOp:rotateX = 30
    uniform token[] xformOpOrder = ["xformOp:rotateX"] }}''')
    E = 2.0 if normalize else 2.0 * math.pi * math.sin(math.radians(10.0)) ** 2
    _close(_render(sc), np.full((16, 16), KD / math.pi * E * math.cos(math.radians(30.0))), np.ones((16, 16), bool))


def test_dome_render(variant, tmp_path):
    sc = _scene(tmp_path, 'def DomeLight "L" { float inputs:intensity = 0.8 }')
    _close(_render(sc), np.full((16, 16), KD * 0.8), np.ones((16, 16), bool))


@pytest.mark.slow
def test_cylinder_and_occluded_rect_render_match_the_reference(variant, tmp_path):
    x, y = _xy()
    cyl = _scene(tmp_path, '''def CylinderLight "L" { float inputs:radius = 0.2
    float inputs:length = 2
    float inputs:intensity = 1
    double3 xformOp:translate = (0, 0, 1)
    uniform token[] xformOpOrder = ["xformOp:translate"] }''', name="c.usda")
    ref, err = reference_image(cyl, with_error=True)
    assert err.max() < 1e-3 * ref.max()
    _close(_render(cyl), ref[..., 0], (np.abs(x) > 1 + HALF) | (np.abs(y) > 0.2 + HALF))
    occ = _scene(tmp_path, RECT.replace("{extra}", "") + '\ndef Sphere "Ball" { double radius = 0.25\n'
                 ' double3 xformOp:translate = (0.8, 0.8, 0.5)\n uniform token[] xformOpOrder = ["xformOp:translate"] }',
                 name="o.usda")
    # The penumbra varies inside a pixel: the render's pixel average is 1.1% above the pixel centre on the
    # shadowed pixels, so the reference is the pixel average too (4 x 4 strata; 8 x 8 differs by 0.03%),
    # and 4,096 spp bring the independent sampler's noise on those ~20 pixels to 0.3% (sd).
    ref = reference_image(occ, order=16, spp=16)
    img = _render(occ, 4 * SPP)
    mask = ((np.abs(x) > 1 + HALF) | (np.abs(y) > 0.5 + HALF)) & (np.hypot(x - 0.8, y - 0.8) > 0.25 + 2 * HALF)
    _close(img, ref[..., 0], mask)
    # the shadowed pixels alone, too
    shadow = mask & (ref[..., 0] < 0.9 * reference_image(_scene(tmp_path, RECT.replace("{extra}", ""), name="n.usda"))[..., 0])
    assert shadow.sum() >= 3
    _close(img, ref[..., 0], shadow)


SHAPED = '''def RectLight "L" (prepend apiSchemas = ["ShapingAPI"]) { float inputs:width = 1
    float inputs:height = 1
    float inputs:intensity = 3
    {extra}
    double3 xformOp:translate = (-2.2, 0, 1.2)
    float xformOp:rotateY = -45
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"] }'''


@pytest.mark.slow
def test_shaping_on_a_rect_light_render_and_reference(variant, tmp_path):
    """ShapingAPI on an area light (cone, softness, focus about its -Z) changes the image, in the render
    (phong_area) and in the reference alike: cone 170 vs 10 and focus 0 vs 5 differ; means within 1%."""
    x, _ = _xy()
    mask = x > -1.5                                   # away from the light's own outline
    means = {}
    for key, extra in {"c170": "float inputs:shaping:cone:angle = 170",
                       "c10": "float inputs:shaping:cone:angle = 10",
                       "soft": "float inputs:shaping:cone:angle = 30\n float inputs:shaping:focus = 2\n"
                               " float inputs:shaping:cone:softness = 0.5",
                       "f0": "float inputs:shaping:cone:angle = 170\n float inputs:shaping:focus = 0",
                       "f5": "float inputs:shaping:cone:angle = 90\n float inputs:shaping:focus = 5"}.items():
        sc = _scene(tmp_path, SHAPED.replace("{extra}", extra), name=key + ".usda")
        ref = reference_image(sc, order=16)
        img = _render(sc)
        _close(img, ref[..., 0], mask)
        means[key] = float(ref[..., 0][mask].mean())
    assert means["c10"] < 0.2 * means["c170"] and means["soft"] < 0.5 * means["c170"]
    assert means["f5"] < 0.8 * means["f0"]


def test_rect_light_phong_lobe_and_colour_render(variant, tmp_path):
    """A Phong lobe (ks 0.4, n 20) under a coloured rect light with exposure 1 and a colour temperature:
    render within 1% of the reference per channel (the reference's lobe is checked against a brute-force
    sum in tests/reference/test_reference_area.py)."""
    from scenecompiler.usd import read_stage
    from scenecompiler.usd.lights import blackbody_rgb
    from helpers.area_scenes import HEAD
    from helpers.usd_text import write
    src = HEAD.replace('color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] }',
                       'rel material:binding = </M> }\ndef Material "M" { token outputs:surface.connect = '
                       '</M/P.outputs:surface>\n def Shader "P" { uniform token info:id = "PhongSurface"\n'
                       ' color3f inputs:diffuseColor = (0.5, 0.5, 0.5)\n color3f inputs:specularColor = (0.4, 0.4, 0.4)\n'
                       ' float inputs:shininess = 20\n token outputs:surface } }')
    light = '''def RectLight "L" { float inputs:width = 1
    float inputs:height = 1
    float inputs:intensity = 1.5
    float inputs:exposure = 1
    color3f inputs:color = (1, 0.5, 0.25)
    bool inputs:enableColorTemperature = 1
    float inputs:colorTemperature = 4000
    double3 xformOp:translate = (-2.2, 0, 1.2)
    float xformOp:rotateY = -45
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"] }'''
    sc = read_stage(write(tmp_path, src + light, up="Z"))
    expect_L = 1.5 * 2.0 * np.array([1, 0.5, 0.25]) * np.array(blackbody_rgb(4000.0))
    np.testing.assert_allclose(sc.lights[0].area.radiance, expect_L, rtol=1e-12)
    x, _ = _xy()
    mask = x > -1.5
    ref = reference_image(sc, order=16)
    img = _render(sc).astype(np.float64)
    for c in range(3):
        r, e = img[..., c][mask], ref[..., c][mask]
        assert abs(r.mean() - e.mean()) <= 0.01 * e.mean(), (c, r.mean(), e.mean())


def test_xml_export_of_the_new_emitters(variant, tmp_path):
    """phong_distant and phong_area are written as <emitter> in the Mitsuba XML and render the same
    image as the dict path (same plugins, same sampler; means within 2%)."""
    import mitsuba as mi
    from scenecompiler.mitsuba.loading import build_and_load
    from scenecompiler.mitsuba.xml import write_xml
    sc = _scene(tmp_path, SHAPED.replace("{extra}", "float inputs:shaping:cone:angle = 40") +
                '\ndef DistantLight "Sun" { float inputs:angle = 10\n float inputs:intensity = 2\n'
                ' bool inputs:normalize = 1 }')
    write_xml(sc, str(tmp_path / "s.xml"), BuildOptions(mode="physical", integrator="direct", spp=256, monte_carlo=True))
    text = (tmp_path / "s.xml").read_text()
    assert '<emitter type="phong_distant"' in text and '<emitter type="phong_area">' in text
    a = np.array(mi.render(mi.load_file(str(tmp_path / "s.xml")), spp=256, seed=1), dtype=np.float64)
    b = np.array(mi.render(build_and_load(sc, BuildOptions(mode="physical", integrator="direct", spp=256, monte_carlo=True)),
                           spp=256, seed=1), dtype=np.float64)
    assert abs(a.mean() - b.mean()) <= 0.02 * b.mean()


def _sky(tmp_path, name, W=64, H=32, uniform=None):
    from PIL import Image
    x = (np.arange(W) + 0.5) / W
    y = (np.arange(H) + 0.5) / H
    X, Y = np.meshgrid(x, y)
    img = np.stack([0.5 + 0.5 * np.cos(2 * np.pi * X), 1.0 - Y, 0.3 + 0.2 * np.sin(np.pi * Y)], -1)
    if uniform is not None:
        img[:] = uniform
    Image.fromarray((img * 255).round().astype(np.uint8)).save(tmp_path / name)


DOME = '''def DomeLight "Sky" {{ asset inputs:texture:file = @{file}@
    float inputs:intensity = 2
    float xformOp:rotateX = 90
    uniform token[] xformOpOrder = ["xformOp:rotateX"] }}'''


def test_textured_dome_latlong(variant, tmp_path):
    """A latlong DomeLight (docs/model.md §4.2): the render's envmap and the reference's lookup agree
    texel for texel where the camera sees the sky, and on the floor it lights (means within 1%); a
    uniform image gives the closed form kd * 2 * srgb_to_linear(128/255)."""
    from scenecompiler.reference.coverage import left_out
    from scenecompiler.usd import read_stage
    from helpers.area_scenes import HEAD
    from helpers.usd_text import write
    _sky(tmp_path, "sky.png")
    cam = '''def Camera "Cam" { float focalLength = 10
    float horizontalAperture = 36
    float verticalAperture = 36
    float xformOp:rotateX = 60
    uniform token[] xformOpOrder = ["xformOp:rotateX"] }
def RenderSettings "S" { token phong:mode = "physical"
    int2 resolution = (16, 16) }
'''
    view = read_stage(write(tmp_path, cam + DOME.format(file="sky.png"), up="Z", name="v.usda"))
    r = render_scene(view, BuildOptions(mode="physical", integrator="direct", spp=1)).image
    ref = reference_image(view)
    assert ref.std() > 0.05                                   # the image varies: orientation matters
    np.testing.assert_allclose(r, ref, atol=1e-5)
    floor = read_stage(write(tmp_path, HEAD + DOME.format(file="sky.png"), up="Z", name="f.usda"))
    assert left_out(floor, "physical") == [] and len(left_out(floor, "classic")) == 1
    ref, err = reference_image(floor, with_error=True)
    img = _render(floor).astype(np.float64)
    for c in range(3):
        assert abs(img[..., c].mean() - ref[..., c].mean()) <= 0.01 * ref[..., c].mean()
    assert err.max() < 1e-2 * ref.max()
    _sky(tmp_path, "grey.png", uniform=128 / 255)
    grey = read_stage(write(tmp_path, HEAD + DOME.format(file="grey.png"), up="Z", name="g.usda"))
    lin = ((128 / 255 + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(reference_image(grey), KD * 2.0 * lin, rtol=1e-9)


@pytest.mark.parametrize("ext", ["exr", "hdr"])
def test_exr_and_hdr_domes_are_in_the_reference(variant, tmp_path, ext):
    """A uniform EXR / HDR dome of 0.5 (the reference decodes it itself: OpenEXR's reader, its own RGBE
    decoder): the floor shows kd * L (intensity 2) in the reference and the render, nothing left out."""
    import mitsuba as mi
    from scenecompiler.reference.coverage import left_out
    from scenecompiler.usd import read_stage
    from helpers.area_scenes import HEAD
    from helpers.usd_text import write
    mi.Bitmap(np.full((8, 16, 3), 0.5, np.float32)).write(str(tmp_path / f"sky.{ext}"))
    sc = read_stage(write(tmp_path, HEAD + DOME.format(file=f"sky.{ext}"), up="Z"))
    assert left_out(sc, "physical") == []
    img = _render(sc)
    np.testing.assert_allclose(img.mean(), KD * 2.0 * 0.5, rtol=0.01)
    ref, err = reference_image(sc, with_error=True)
    np.testing.assert_allclose(ref, KD * 2.0 * 0.5, rtol=1e-6)


def test_dome_orientation_agrees_for_an_exr(variant, tmp_path):
    """A latlong EXR with a different colour per quadrant and a band at each pole, seen by the camera:
    the render's envmap (Mitsuba's decoder) and the reference's lookup (OpenEXR's) agree texel for texel."""
    import OpenEXR
    from scenecompiler.usd import read_stage
    from helpers.usd_text import write
    h, w = 32, 64
    a = np.zeros((h, w, 3), np.float32)
    a[:, : w // 4] = (1.0, 0.1, 0.1)
    a[:, w // 4: w // 2] = (0.1, 1.0, 0.1)
    a[:, w // 2: 3 * w // 4] = (0.1, 0.1, 1.0)
    a[:, 3 * w // 4:] = (0.9, 0.9, 0.1)
    a[:4] = (2.0, 2.0, 2.0)      # the +Y pole (the image's top rows)
    a[-4:] = (0.0, 0.5, 0.5)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"RGB": a}) as f:
        f.write(str(tmp_path / "quad.exr"))
    cam = '''def Camera "Cam" { float focalLength = 8
    float horizontalAperture = 36
    float verticalAperture = 36
    float xformOp:rotateX = 50
    uniform token[] xformOpOrder = ["xformOp:rotateX"] }
def RenderSettings "S" { token phong:mode = "physical"
    int2 resolution = (24, 24) }
'''
    view = read_stage(write(tmp_path, cam + DOME.format(file="quad.exr"), up="Z", name="q.usda"))
    r = render_scene(view, BuildOptions(mode="physical", integrator="direct", spp=1)).image
    ref = reference_image(view)
    assert ref.std() > 0.1
    np.testing.assert_allclose(r, ref, atol=1e-5)


def test_undecodable_dome_validation_is_incomplete_not_a_failed_statistical_check(variant, tmp_path):
    """A physical scene lit by a point light and a (PFM) dome the reference cannot decode: the validation
    is INCOMPLETE and names the dome (docs/model.md §5).  The Monte Carlo check of the extended sources
    renders only what the reference models: it once rendered the dome, compared it with a reference
    without it, and gave FAIL ("image-mean bias +nan%") whatever --allow-incomplete said."""
    import mitsuba as mi
    from scenecompiler.validation.montecarlo import extended_scene
    from scenecompiler.validation.record import INCOMPLETE
    from scenecompiler.usd import read_stage
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    from helpers.area_scenes import HEAD
    from helpers.usd_text import write
    mi.Bitmap(np.full((8, 16, 3), 0.5, np.float32)).write(str(tmp_path / "sky.pfm"))
    bulb = ('def SphereLight "Bulb" { bool treatAsPoint = 1\n float inputs:intensity = 1\n'
            ' double3 xformOp:translate = (1.5, 1.5, 2)\n uniform token[] xformOpOrder = ["xformOp:translate"] }\n')
    path = write(tmp_path, HEAD + bulb + DOME.format(file="sky.pfm"), up="Z")
    assert extended_scene(read_stage(path)) is None          # nothing the reference integrates is left
    r = validate_scene(str(path), ValidateOptions())
    assert r.status == INCOMPLETE and "statistical" not in r.metrics, (r.status, r.criterion, r.notes)
    assert len(r.left_out) == 1 and "</Sky>" in r.left_out[0] and "cannot decode sky.pfm" in r.left_out[0]
    assert r.metrics["aov"]["max_abs"] < 1e-6                 # the point light's part agrees


def test_equal_python_emitters_on_two_shapes_stay_two_emitters(variant, tmp_path):
    """Mitsuba's parser merges nodes of equal properties except its own emitters and shapes, and takes a
    Python emitter for neither: two shapes whose phong_area dicts are equal (two emissive spheres of
    one colour in a two-sided scene; two shaped RectLights side by side) once shared one emitter, and
    the load failed with a traceback ("an endpoint can only be attached to a single shape").  Now each
    shape has its own, and each lights the floor: with one of them removed the mean is half (1%)."""
    from scenecompiler.mitsuba.loading import build_and_load
    sph = ('def Sphere "B{i}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{ double radius = 0.4\n'
           ' rel material:binding = </E>\n double3 xformOp:translate = ({x}, 0, 1)\n'
           ' uniform token[] xformOpOrder = ["xformOp:translate"] }}\n')
    mat = ('def Material "E" { token outputs:surface.connect = </E/P.outputs:surface>\n'
           ' def Shader "P" { uniform token info:id = "PhongSurface"\n color3f inputs:diffuseColor = (0, 0, 0)\n'
           ' color3f inputs:emissiveColor = (0.5, 0.5, 0.5)\n token outputs:surface } }\n')
    from scenecompiler.usd import read_stage
    from helpers.area_scenes import HEAD
    from helpers.usd_text import write
    head = HEAD.replace('token phong:mode = "physical"', 'token phong:mode = "physical"\n bool phong:twoSided = 1')
    sc = read_stage(write(tmp_path, head + sph.format(i=0, x=-1) + sph.format(i=1, x=1) + mat, up="Z",
                          name="spheres.usda"))
    assert sc.light_model.two_sided
    ms = build_and_load(sc, BuildOptions(mode="physical", integrator="direct", spp=4))
    ems = [s.emitter() for s in ms.shapes() if s.emitter() is not None]
    assert len(ems) == 2 and ems[0] is not ems[1]
    # the same dict for both (no transform in it): shaped lights facing down, mirror images in x
    lights = ''.join(f'def RectLight "L{i}" (prepend apiSchemas = ["ShapingAPI"]) {{ float inputs:intensity = 3\n'
                     f' float inputs:shaping:cone:angle = 60\n double3 xformOp:translate = ({x}, 0, 1.5)\n'
                     f' uniform token[] xformOpOrder = ["xformOp:translate"] }}\n' for i, x in ((0, -1), (1, 1)))
    both = reference_image(_scene(tmp_path, lights, name="two.usda"), order=16)
    img = _render(_scene(tmp_path, lights, name="two.usda"))
    one = _render(_scene(tmp_path, lights.split('def RectLight "L1"')[0], name="one.usda"))
    x, y = _xy()                                      # the camera sees the lights' black backs: not there
    mask = (np.minimum(np.abs(x - 1), np.abs(x + 1)) > 0.5 + HALF) | (np.abs(y) > 0.5 + HALF)
    _close(img, both[..., 0], mask)
    assert float(one[..., 0][mask].mean()) == pytest.approx(0.5 * float(img[..., 0][mask].mean()), rel=0.01)


@pytest.mark.parametrize("s", [0.005, 0.02, 0.2])
def test_sphere_light_irradiance_without_float32_cancellation(variant, s):
    """phong_area on a sphere of angular radius asin(s): the emitter-sampled irradiance at a point on
    the axis facing it is the closed form pi L s^2 (docs/model.md §4) to 1e-5, and pdf_direction
    gives the density the sample carries.  (Mitsuba's own ``area`` on the sphere is 1.3e-3 too bright at
    s = 0.005: its cone density forms 1 - cos theta_max in float32, where it is 1.25e-5.)"""
    import drjit as dr
    import mitsuba as mi
    d, r = 0.1, 0.1 * s
    sc = mi.load_dict({"type": "scene", "s": {"type": "sphere", "center": [0, 0, d], "radius": r, "emitter": {
        "type": "phong_area", "radiance": [1.0, 1.0, 1.0], "sphere_center": [0, 0, d], "sphere_radius": r}}})
    n = 1 << 20
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(0.0, 0.0, 0.0)
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(si.n)
    rng = np.random.default_rng(4)
    u = mi.Point2f(mi.Float(rng.random(n).astype(np.float32)), mi.Float(rng.random(n).astype(np.float32)))
    ds, w = sc.sample_emitter_direction(si, u, test_visibility=False)
    E = np.array(w.x * dr.maximum(ds.d.z, 0.0), np.float64).mean()
    assert abs(E / (math.pi * s * s) - 1.0) < 1e-5, E / (math.pi * s * s)
    assert np.allclose(np.array(sc.pdf_emitter_direction(si, ds)), np.array(ds.pdf), rtol=1e-6)


def test_small_sphere_light_validates(variant, tmp_path):
    """A SphereLight of the sun's angular size (0.29 degrees) over a floor: the physical validation's
    statistical check passes (with Mitsuba's ``area`` emitter it failed: image-mean bias +0.12%, 7.6%
    of the pixels beyond noise), and the build gives the sphere phong_area with its cone."""
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.usd import read_stage
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = tmp_path / "sun_sphere.usda"
    path.write_text(SMALL_SPHERE)
    built = build_scene(read_stage(str(path)), BuildOptions(mode="physical", integrator="direct"))
    em = next(v["emitter"] for v in built.plugins.values() if isinstance(v, dict) and v.get("type") == "sphere")
    assert em["type"] == "phong_area" and em["sphere_radius"] == pytest.approx(0.0005)
    res = validate_scene(str(path), ValidateOptions(mode="physical", variant=variant))
    st = res.record.metrics["statistical"]
    assert res.passed, res.record.criterion
    assert max(abs(b) for b in st["bias_rel"]) < 5e-4, st["bias_rel"]
    assert st["float32_origins_pass"] is None          # no failure to diagnose


def _small_floor(tmp_path):
    """SMALL_SPHERE at 16 x 12: the 2 cm floor's edges lie 0.06 px inside its border pixels."""
    path = tmp_path / "sun_floor_16x12.usda"
    path.write_text(SMALL_SPHERE.replace("int2 resolution = (64, 48)", "int2 resolution = (16, 12)"))
    return path


@pytest.mark.slow
def test_scalar_variant_validates_at_pixel_centres(variant, tmp_path):
    """The statistical check's pixel-centre passes in scalar_rgb (one ray at a time): the 16 x 12 floor
    whose edges cut its border pixels PASSes there (with the pixel-area render of mi.render, which the
    scalar path used before, it FAILed: image-mean bias -2.7%, 36% of the pixels beyond noise)."""
    import mitsuba as mi
    from scenecompiler.mitsuba.variants import set_variant
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    if "scalar_rgb" not in mi.variants():
        pytest.skip("scalar_rgb not available")
    try:
        res = validate_scene(str(_small_floor(tmp_path)), ValidateOptions(mode="physical", variant="scalar_rgb"))
    finally:
        set_variant(variant)
    st = res.record.metrics["statistical"]
    assert res.passed, res.record.criterion
    assert max(abs(b) for b in st["bias_rel"]) < 5e-3, st["bias_rel"]


@pytest.mark.slow
def test_scalar_centre_passes_agree_with_the_jit_ones(variant, tmp_path):
    """The scalar and the JIT centre passes estimate the same pixel-centre radiance: per pixel their
    means differ by noise only (|z| < 5.5 everywhere, image mean |z| < 4), while the image mean of the
    scalar pixel-area render (mi.render) differs from the centres' by more than 10 standard errors."""
    import mitsuba as mi
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.passes import render_passes
    from scenecompiler.mitsuba.variants import set_variant
    from scenecompiler.usd import read_stage
    if "scalar_rgb" not in mi.variants() or not variant.startswith(("llvm", "cuda")):
        pytest.skip("needs scalar_rgb and a JIT variant")
    sc = read_stage(str(_small_floor(tmp_path)))
    opts = BuildOptions(mode="physical", integrator="direct")
    got = {}
    try:
        for v in ("scalar_rgb", variant):
            set_variant(v)
            built = build_scene(sc, opts)
            got[v] = render_passes(built, passes=16, spp=16, seed=11, pixel_centres=True)
            if v == "scalar_rgb":
                got["area"] = render_passes(build_scene(sc, opts), passes=16, spp=16, seed=11)
    finally:
        set_variant(variant)
    s, j, a = got["scalar_rgb"], got[variant], got["area"]

    def z(x, y):
        return (x.mean - y.mean) / np.sqrt(np.maximum(x.stderr ** 2 + y.stderr ** 2, 1e-300))
    zz = z(s, j)[..., 0]
    assert np.abs(zz).max() < 5.5, np.abs(zz).max()  # 192 pixels, t with ~30 degrees of freedom
    def image_z(x, y):
        se = math.sqrt(np.mean(x.pass_image_means, axis=1).var(ddof=1) / x.passes
                       + np.mean(y.pass_image_means, axis=1).var(ddof=1) / y.passes)
        return (x.mean.mean() - y.mean.mean()) / se
    assert abs(image_z(s, j)) < 4, image_z(s, j)
    assert abs(image_z(a, j)) > 10, image_z(a, j)




def test_an_emissive_sphere_gets_its_cone_too(variant, tmp_path):
    """A sphere with an emissive material (physical mode) is built with phong_area and its sphere's
    centre and radius, one-sided or two-sided; other emissive shapes keep Mitsuba's area."""
    from dataclasses import replace
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.model import Material, Sphere
    from scenecompiler.usd import read_stage
    path = tmp_path / "s.usda"
    path.write_text(SMALL_SPHERE)
    base = read_stage(str(path))
    glow = Material(name="/World/Looks/Glow", emission=(2.0, 2.0, 2.0))
    ball = Sphere(prim_path="/World/Glow", center=(0.0, 0.004, 0.0), radius=0.001, material=glow)
    for two_sided in (False, True):
        sc = replace(base, shapes=base.shapes + (ball,),
                     light_model=replace(base.light_model, two_sided=two_sided))
        built = build_scene(sc, BuildOptions(mode="physical", integrator="direct"))
        em = built.plugins[built.shape_ids[-1]]["emitter"]
        assert em["type"] == "phong_area" and em["sphere_radius"] == 0.001
        assert em["sphere_center"] == [0.0, 0.004, 0.0] and em.get("two_sided", False) == two_sided
