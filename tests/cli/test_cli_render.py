"""The render and compile commands end to end, from USD files, and their bad-input behaviour."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from scenecompiler import cli
from helpers.paths import ROOT  # noqa: E402

DEFAULT = os.path.join(ROOT, "scenes_usd", "default.usda")


def read_exr(path):
    import mitsuba as mi
    return np.array(mi.Bitmap(str(path)), dtype=np.float32)[..., :3]


def test_render_exr_is_linear_and_png_is_srgb(variant, tmp_path):
    assert cli.main(["render", DEFAULT, "-o", str(tmp_path / "a.exr"), "--width", "40", "--height", "30"]) == 0
    assert cli.main(["render", DEFAULT, "-o", str(tmp_path / "a.png"), "--width", "40", "--height", "30"]) == 0
    lin = read_exr(tmp_path / "a.exr")
    from PIL import Image
    png = np.asarray(Image.open(tmp_path / "a.png").convert("RGB"), dtype=np.float64) / 255.0
    assert lin.shape == png.shape == (30, 40, 3)
    x = np.clip(lin.astype(np.float64), 0, 1)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    assert np.abs(srgb - png).max() <= 0.5 / 255 + 1e-6


def test_compile_xml_renders_like_the_dict_path(variant, tmp_path, capsys):
    import mitsuba as mi
    assert cli.main(["compile", DEFAULT, "-o", str(tmp_path / "s.xml"), "--width", "40", "--height", "30",
                     "--explain"]) == 0
    out = capsys.readouterr().out
    assert "features" in out and "point" in out and "specular" in out
    assert (tmp_path / "s_meshes").is_dir()
    img_xml = np.array(mi.render(mi.load_file(str(tmp_path / "s.xml")), spp=1), dtype=np.float32)[..., :3]
    assert cli.main(["render", DEFAULT, "-o", str(tmp_path / "d.exr"), "--width", "40", "--height", "30"]) == 0
    np.testing.assert_array_equal(img_xml, read_exr(tmp_path / "d.exr"))


def _write(tmp_path, name, body):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return str(p)


def _usd_scene(up="Y"):
    # The same scene in Y-up and Z-up coordinates: Z-up (x, y, z) = Y-up (x, -z, y).
    yz = (lambda x, y, z: (x, y, z)) if up == "Y" else (lambda x, y, z: (x, -z, y))
    ball = yz(0, 1, 0); light = yz(2, 4, 3); cam = yz(0, 1, 6)
    rot = "(0, 0, 0)" if up == "Y" else "(90, 0, 0)"
    return f'''#usda 1.0
    (
        upAxis = "{up}"
        metersPerUnit = 1
    )
    def Sphere "Ball"
    {{
        double radius = 1
        double3 xformOp:translate = {ball}
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    def SphereLight "Key"
    {{
        bool treatAsPoint = true
        double3 xformOp:translate = {light}
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    def Camera "Cam"
    {{
        float focalLength = 35
        float horizontalAperture = 36
        double3 xformOp:translate = {cam}
        float3 xformOp:rotateXYZ = {rot}
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }}
    '''


def test_z_up_stage_renders_like_its_y_up_twin(variant, tmp_path):
    a = _write(tmp_path, "y.usda", _usd_scene("Y"))
    b = _write(tmp_path, "z.usda", _usd_scene("Z"))
    for p, o in ((a, "y.exr"), (b, "z.exr")):
        assert cli.main(["render", p, "-o", str(tmp_path / o), "--width", "32", "--height", "24"]) == 0
    ya, za = read_exr(tmp_path / "y.exr"), read_exr(tmp_path / "z.exr")
    assert ya.max() > 0.2
    np.testing.assert_allclose(ya, za, atol=2e-5)


BAD = {
    "nan_intensity.usda": ('''#usda 1.0
        def SphereLight "L"
        {
            bool treatAsPoint = true
            float inputs:intensity = nan
        }
        ''', ["/L", "inputs:intensity"]),
    "negative_radius.usda": ('''#usda 1.0
        def Sphere "S"
        {
            double radius = -1
        }
        ''', ["/S", "radius"]),
    "bad_token.usda": ('''#usda 1.0
        def SphereLight "L"
        {
            bool treatAsPoint = true
            token phong:attenuation = "cubic"
        }
        ''', ["/L", "phong:attenuation"]),
    "syntax.usda": ('''#usda 1.0
        def Sphere "S" {
            double radius = 
        ''', ["syntax.usda"]),
}


@pytest.mark.parametrize("name", sorted(BAD))
@pytest.mark.slow
def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path, name):
    body, must = BAD[name]
    path = _write(tmp_path, name, body)
    out = tmp_path / "out.png"
    p = subprocess.run([sys.executable, "-m", "scenecompiler", "render", path, "-o", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    err = [l for l in p.stderr.splitlines() if "error" in l]
    assert len(err) == 1, p.stderr
    for m in must:
        assert m in err[0]
    assert name in err[0]
    assert "Traceback" not in p.stderr
    assert not out.exists()
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")]


def test_long_physical_renders_go_in_passes_of_the_same_estimator(variant, tmp_path):
    """128 spp as 8 passes of 16 (with a progress bar) estimates the same image as one 128 spp render."""
    from scenecompiler.api import render_file
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.sampling import render_options, render_passes_count
    from scenecompiler.mitsuba.render import render_scene
    from scenecompiler.usd import read_stage
    scene_path = os.path.join(ROOT, "scenes_usd", "lecture", "14_physical.usda")
    assert [render_passes_count(render_options("physical", n)) for n in (128, 16, 100)] == [8, 1, 1]
    assert render_passes_count(render_options("classic", 128)) == 1
    res = render_file(scene_path, str(tmp_path / "p.exr"), spp=128, width=48, height=36)
    one = render_scene(read_stage(scene_path, width=48, height=36),
                       BuildOptions(mode="physical", spp=128, seed=7, monte_carlo=True)).image
    assert res.spp == 128
    # Same expectation: the image means agree to well within the Monte Carlo noise of 128 spp.
    assert abs(float(res.image.mean()) - float(one.mean())) < 0.02 * float(one.mean())


def test_headlight_lights_an_unlit_stage(variant, tmp_path):
    p = _write(tmp_path, "unlit.usda", '''#usda 1.0
    def Sphere "S"
    {
        double radius = 1
    }
    ''')
    with pytest.warns(RuntimeWarning, match="no lights"):
        assert cli.main(["render", p, "-o", str(tmp_path / "a.exr"), "--width", "16", "--height", "16"]) == 0
    assert read_exr(tmp_path / "a.exr").max() == 0.0
    assert cli.main(["render", p, "-o", str(tmp_path / "b.exr"), "--width", "16", "--height", "16",
                     "--headlight"]) == 0
    img = read_exr(tmp_path / "b.exr")
    # The default material (kd = 0.5) lit head-on at the sphere's centre: I = kd * (L.N) = 0.5.
    assert img[8, 8] == pytest.approx([0.5, 0.5, 0.5], abs=2e-2)


def test_validate_headlight_validates_the_lit_scene(variant, tmp_path, capsys):
    p = _write(tmp_path, "unlit2.usda", '''#usda 1.0
    def Sphere "S"
    {
        double radius = 1
    }
    ''')
    assert cli.main(["validate", p, "--headlight", "--width", "16", "--height", "16",
                     "--report", str(tmp_path / "r")]) == 0
    import json
    s = json.loads((tmp_path / "r" / "report.json").read_text())["scenes"][0]
    assert "directional" in s["features"]
    assert any("headlight" in n for n in s["notes"])
