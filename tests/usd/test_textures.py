"""USD textures end to end: UsdUVTexture + UsdPrimvarReader_float2 -> model.Texture -> Mitsuba bitmap,
checked against the float64 reference (Pillow + numpy, its own sRGB decode and bilinear filter) at
Mitsuba's own hit points and uvs (the ``aov`` integrator's ``uv`` channels), and texel values against
closed forms computed here from the PNG's bytes."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from scenecompiler.model import Texture
from scenecompiler.reference.texture import lookup, srgb_to_linear
from scenecompiler.usd import read_stage
from scenecompiler.validation.scene import ValidateOptions, validate_scene

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)

W, H = 4, 3  # a non-square texture: swapped axes or a flip cannot pass
OPTS = ValidateOptions(width=32, height=32)


def checker(tmp_path, name="checker.png", mode="RGB", seed=1) -> np.ndarray:
    """A W x H image of distinct random 8-bit colours (row 0 = the top row of the file)."""
    rng = np.random.default_rng(seed)
    chans = {"RGB": 3, "L": 1, "RGBA": 4}[mode]
    a = rng.integers(10, 246, size=(H, W, chans), dtype=np.uint8)
    Image.fromarray(a[..., 0] if chans == 1 else a, mode).save(tmp_path / name)
    return a


def st_values(lo: float, hi: float, interp: str) -> str:
    corners = [(lo, lo), (hi, lo), (hi, hi), (lo, hi)]  # points (-1,-1), (1,-1), (1,1), (-1,1)
    if interp == "faceVarying":  # 2 triangles given as separate faces: 6 corners
        order = [0, 1, 2, 0, 2, 3]
    else:
        order = [0, 1, 2, 3]
    return ", ".join(f"({corners[i][0]}, {corners[i][1]})" for i in order)


def scene_text(*, interp="faceVarying", lo=0.0, hi=1.0, tex_inputs="", shader="UsdPreviewSurface",
               output="rgb", st_name="st", file="checker.png", with_st=True, extra_prims="") -> str:
    if interp == "faceVarying":
        topo = "int[] faceVertexCounts = [3, 3]\n        int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]"
    else:
        topo = "int[] faceVertexCounts = [4]\n        int[] faceVertexIndices = [0, 1, 2, 3]"
    st = (f'texCoord2f[] primvars:{st_name} = [{st_values(lo, hi, interp)}] (interpolation = "{interp}")'
          if with_st else "")
    surface_in = "color3f inputs:diffuseColor = (0.3, 0.3, 0.3)"
    if shader == "PhongSurface":
        surface_in += "\n            float inputs:shininess = 20\n            color3f inputs:specularColor = (0.2, 0.2, 0.2)"
    else:
        surface_in += "\n            int inputs:useSpecularWorkflow = 1\n            color3f inputs:specularColor = (0.2, 0.2, 0.2)"
    return f"""
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    {topo}
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    {st}
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/M>
}}
{extra_prims}
def Scope "Looks" {{
    def Material "M" {{
        token outputs:surface.connect = </Looks/M/S.outputs:surface>
        def Shader "S" {{
            uniform token info:id = "{shader}"
            {surface_in}
            color3f inputs:diffuseColor.connect = </Looks/M/Tex.outputs:{output}>
            token outputs:surface
        }}
        def Shader "Tex" {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @{file}@
            float2 inputs:st.connect = </Looks/M/Reader.outputs:result>
            {tex_inputs}
            float3 outputs:rgb
            float outputs:r
            float outputs:a
        }}
        def Shader "Reader" {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "{st_name}"
            float2 outputs:result
        }}
    }}
}}
def SphereLight "Key" {{
    bool treatAsPoint = true
    float inputs:intensity = 3
    double3 xformOp:translate = (0.6, 0.4, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def DomeLight "Amb" {{ float inputs:intensity = 0.25 }}
def Camera "Cam" {{
    float focalLength = 30
    float horizontalAperture = 36
    float verticalAperture = 36
    double3 xformOp:translate = (0, 0, 3)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""


def texel_centre_uv(row_from_top: int, col: int) -> tuple[float, float]:
    """(s, t) of a texel's centre: USD's t = 0 is the image's bottom edge."""
    return (col + 0.5) / W, (H - 1 - row_from_top + 0.5) / H


def aov_error(r) -> float:
    return r.metrics["aov"]["max_abs"]


# ----------------------------------------------------------------------------- reading
@pytest.mark.parametrize("interp", ["faceVarying", "vertex"])
def test_reader_builds_texture_and_texcoords(tmp_path, interp):
    checker(tmp_path)
    sc = read_stage(write(tmp_path, scene_text(interp=interp, tex_inputs='token inputs:wrapS = "repeat"\n'
                                               'token inputs:wrapT = "repeat"')))
    mesh = sc.shapes[0]
    m = mesh.material
    assert m.kd_texture == Texture(file=str(tmp_path / "checker.png"), wrap_s="repeat", wrap_t="repeat",
                                   color_space="sRGB", channel="rgb", primvar="st")
    assert m.ka_texture == m.kd_texture                      # UsdPreviewSurface: ka = kd
    assert m.kd == (0.3, 0.3, 0.3)                           # the constant fallback stays
    assert "texture" in sc.features
    assert mesh.texcoords is not None and mesh.texcoords.shape == (mesh.positions.shape[0], 2)
    # each vertex carries the st of its point: s = (x + 1) / 2, t = (y + 1) / 2 here
    np.testing.assert_allclose(mesh.texcoords, (mesh.positions[:, :2] + 1.0) / 2.0, atol=1e-7)
    assert not any("diffuseColor" in i.feature for i in sc.ignored)


def test_texel_centres_are_the_png_bytes_decoded_as_srgb_or_raw(tmp_path):
    """Closed form from the file's bytes: sRGB EOTF (or c / 255 for raw), t up, row 0 at the top."""
    a = checker(tmp_path).astype(np.float64) / 255.0
    f = str(tmp_path / "checker.png")
    uv = np.array([texel_centre_uv(r, c) for r in range(H) for c in range(W)])
    want_raw = a.reshape(-1, 3)
    c = want_raw
    want_srgb = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(lookup(Texture(file=f, color_space="raw"), uv), want_raw, rtol=0, atol=1e-15)
    np.testing.assert_allclose(lookup(Texture(file=f, color_space="sRGB"), uv), want_srgb, rtol=0, atol=1e-15)
    # halfway between two texel centres along s: the mean (bilinear)
    s0, t0 = texel_centre_uv(1, 1)
    mid = lookup(Texture(file=f, color_space="raw"), np.array([[s0 + 0.5 / W, t0]]))[0]
    np.testing.assert_allclose(mid, (a[1, 1] + a[1, 2]) / 2, atol=1e-15)
    # scale and bias act on the decoded value; one channel broadcasts
    t = Texture(file=f, color_space="raw", scale=(2.0, 0.5, 1.0, 1.0), bias=(0.1, 0.0, -0.2, 0.0))
    np.testing.assert_allclose(lookup(t, uv), want_raw * [2.0, 0.5, 1.0] + [0.1, 0.0, -0.2], atol=1e-15)
    g = lookup(Texture(file=f, color_space="raw", channel="g"), uv)
    np.testing.assert_allclose(g, np.repeat(want_raw[:, 1:2], 3, axis=1), atol=1e-15)
    assert srgb_to_linear(np.array([0.5]))[0] == pytest.approx(0.21404114048223255, abs=1e-15)


def test_wrap_modes_closed_form(tmp_path):
    a = checker(tmp_path).astype(np.float64) / 255.0
    f = str(tmp_path / "checker.png")
    s0, t0 = texel_centre_uv(1, 0)
    mk = lambda w: Texture(file=f, color_space="raw", wrap_s=w, wrap_t=w, bias=(0.05, 0.05, 0.05, 0))  # noqa: E731
    uv = np.array([[s0 + 1.0, t0], [s0 - 1.0, t0], [s0 + 2.0, t0], [1.0 + 0.5 / W, t0], [-0.5 / W, t0],
                   [1.0, t0], [0.0, t0]])
    rep = lookup(mk("repeat"), uv)
    np.testing.assert_allclose(rep[:3], np.tile(a[1, 0] + 0.05, (3, 1)), atol=1e-15)
    cl = lookup(mk("clamp"), uv)
    np.testing.assert_allclose(cl[0], a[1, 0] * 0 + a[1, W - 1] + 0.05, atol=1e-15)   # past the right edge
    np.testing.assert_allclose(cl[1], a[1, 0] + 0.05, atol=1e-15)
    mi_ = lookup(mk("mirror"), uv)
    np.testing.assert_allclose(mi_[0], a[1, W - 1] + 0.05, atol=1e-15)               # s in [1, 2) mirrored
    np.testing.assert_allclose(mi_[3], a[1, W - 1] + 0.05, atol=1e-15)               # the edge texel repeated
    bl = lookup(mk("black"), uv)
    np.testing.assert_allclose(bl[:5], 0.05, atol=1e-15)                              # outside: 0 * scale + bias
    np.testing.assert_allclose(bl[5], a[1, W - 1] / 2 + 0.05, atol=1e-15)             # at the edge: half border
    np.testing.assert_allclose(bl[6], a[1, 0] / 2 + 0.05, atol=1e-15)


# ----------------------------------------------------------------------------- Mitsuba vs reference
@pytest.mark.parametrize("interp", ["faceVarying", "vertex"])
def test_textured_quad_validates(variant, tmp_path, interp):
    checker(tmp_path)
    p = write(tmp_path, scene_text(interp=interp))
    r = validate_scene(str(p), OPTS)
    assert r.passed, r.metrics
    assert aov_error(r) <= 1e-4
    # the texture reaches the image: the render is far from the untextured (fallback) one
    q = write(tmp_path, scene_text(interp=interp, with_st=False), name="plain.usda")
    plain = validate_scene(str(q), OPTS)
    assert np.abs(r.render.astype(np.float64) - plain.render).max() > 0.1


@pytest.mark.parametrize("case", [
    ("scale_bias", 'float4 inputs:scale = (0.5, 2, 1, 1)\n            float4 inputs:bias = (0.1, -0.1, 0.2, 0)'),
    ("raw", 'token inputs:sourceColorSpace = "raw"'),
    ("repeat", 'token inputs:wrapS = "repeat"\n            token inputs:wrapT = "repeat"'),
    ("clamp", 'token inputs:wrapS = "clamp"\n            token inputs:wrapT = "clamp"'),
    ("mirror", 'token inputs:wrapS = "mirror"\n            token inputs:wrapT = "mirror"'),
    ("black", 'token inputs:wrapS = "black"\n            token inputs:wrapT = "black"\n'
              '            float4 inputs:bias = (0.1, 0.1, 0.1, 0)'),
], ids=lambda c: c[0])
def test_texture_parameters_validate(variant, tmp_path, case):
    """Each parameter through Mitsuba's bitmap equals the float64 model; uvs span [-0.6, 1.6] so the
    wrap modes are exercised outside [0, 1]."""
    name, inputs = case
    checker(tmp_path)
    lo, hi = (-0.6, 1.6) if name in ("repeat", "clamp", "mirror", "black") else (0.0, 1.0)
    sc_path = write(tmp_path, scene_text(lo=lo, hi=hi, tex_inputs=inputs, shader="PhongSurface"))
    r = validate_scene(str(sc_path), OPTS)
    assert r.passed, (name, r.metrics)
    assert aov_error(r) <= 1e-4
    tex = read_stage(sc_path).shapes[0].material.kd_texture
    assert tex is not None
    if name == "raw":
        assert tex.color_space == "raw"
    if name in ("repeat", "clamp", "mirror", "black"):
        assert tex.wrap_s == tex.wrap_t == name


def test_srgb_and_raw_renders_differ_as_the_transfer_function(variant, tmp_path):
    checker(tmp_path)
    a = validate_scene(str(write(tmp_path, scene_text(), name="a.usda")), OPTS)
    b = validate_scene(str(write(tmp_path, scene_text(tex_inputs='token inputs:sourceColorSpace = "raw"'),
                                 name="b.usda")), OPTS)
    assert a.passed and b.passed
    lit = a.render.sum(axis=-1) > 0.01
    d = (b.render.astype(np.float64) - a.render)[lit]
    assert lit.sum() > 100
    assert d.min() >= -1e-6 and d.mean() > 0.05    # c >= EOTF(c) on [0, 1]: raw texels are never darker


def test_xml_path_equals_dict_path(variant, tmp_path):
    import mitsuba as mi
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.loading import build_and_load
    from scenecompiler.mitsuba.xml import write_xml
    checker(tmp_path)
    sc = read_stage(write(tmp_path, scene_text(lo=-0.3, hi=1.2, tex_inputs='token inputs:wrapS = "black"\n'
                                               'token inputs:wrapT = "black"')), width=24, height=24)
    files = write_xml(sc, tmp_path / "out.xml")
    assert any(f.endswith(".exr") for f in files)
    ply = next(f for f in files if f.endswith(".ply"))
    assert b"property float u" in open(ply, "rb").read(400)
    via_dict = np.array(mi.render(build_and_load(sc, BuildOptions()), spp=1))
    via_xml = np.array(mi.render(mi.load_file(str(tmp_path / "out.xml")), spp=1))
    assert via_dict.max() > 0.1
    np.testing.assert_array_equal(via_xml, via_dict)


# ----------------------------------------------------------------------------- fallbacks and errors
def test_mesh_without_st_keeps_fallback_with_note(tmp_path):
    checker(tmp_path)
    with pytest.warns(UserWarning, match="texture"):
        sc = read_stage(write(tmp_path, scene_text(with_st=False)))
    m = sc.shapes[0].material
    assert m.kd_texture is None and m.ka_texture is None and m.kd == (0.3, 0.3, 0.3)
    assert sc.shapes[0].texcoords is None
    assert any(i.prim_path == "/Quad" and "primvars:st" in i.reason for i in sc.ignored)


def test_sphere_keeps_fallback_with_note(tmp_path):
    checker(tmp_path)
    ball = 'def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) { rel material:binding = </Looks/M> }'
    with pytest.warns(UserWarning):
        sc = read_stage(write(tmp_path, scene_text(extra_prims=ball)))
    by = {s.prim_path: s for s in sc.shapes}
    assert by["/Quad"].material.kd_texture is not None
    assert by["/Ball"].material.kd_texture is None and by["/Ball"].material.kd == (0.3, 0.3, 0.3)
    assert any(i.prim_path == "/Ball" and i.feature == "texture" for i in sc.ignored)


def test_missing_texture_file_warns_and_uses_the_fallback(tmp_path):
    """A missing texture does not stop the render: one warning naming the shader prim, attribute and
    file, the fallback colour, and the note in the scene's ignored list (--explain)."""
    with pytest.warns(UserWarning, match="nothere.png") as rec:
        sc = read_stage(write(tmp_path, scene_text(file="nothere.png")))
    msg = next(str(w.message) for w in rec if "nothere.png" in str(w.message))
    assert "\n" not in msg and "/Looks/M/Tex" in msg and "inputs:file" in msg
    assert all(s.material.kd_texture is None for s in sc.shapes)
    assert any(i.prim_path == "/Looks/M/Tex" and "nothere.png" in i.reason for i in sc.ignored)


def test_a_backend_without_the_row_flip_is_caught(variant, tmp_path, monkeypatch):
    """Negative control: the bitmap's rows in file order (v = 0 at the top) must fail validation."""
    from scenecompiler.mitsuba import materials
    checker(tmp_path)
    real = materials.texture_texels
    monkeypatch.setattr(materials, "texture_texels", lambda t: np.ascontiguousarray(real(t)[::-1]))
    r = validate_scene(str(write(tmp_path, scene_text())), OPTS)
    assert not r.passed and aov_error(r) > 0.1


def test_usdz_packaged_texture_is_read(tmp_path):
    """A texture inside a .usdz is copied out of the package; its texels equal the loose file's."""
    import os
    from pxr import Sdf, UsdUtils
    checker(tmp_path)
    p = write(tmp_path, scene_text(), name="s.usda")
    loose = read_stage(p).shapes[0].material.kd_texture
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(p)), str(tmp_path / "s.usdz"))
    want = lookup(loose, np.array([texel_centre_uv(0, 0), texel_centre_uv(2, 3)]))
    os.remove(tmp_path / "checker.png")
    tex = read_stage(tmp_path / "s.usdz").shapes[0].material.kd_texture
    assert tex is not None and os.path.isfile(tex.file) and tex.file != loose.file
    np.testing.assert_array_equal(lookup(tex, np.array([texel_centre_uv(0, 0), texel_centre_uv(2, 3)])), want)
