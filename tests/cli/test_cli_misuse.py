"""Misuse never crashes: each bad input or option is exit 2 with one line naming it (never exit 3, never
a traceback, never a partial output file); typos and out-of-range values are warnings, errors with
--strict; composition errors compose the rest; compile writes render's physical defaults; every option's
help states its default."""
from __future__ import annotations

import argparse
import errno
import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

from scenecompiler import cli
from scenecompiler.util.errors import SceneError
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)
from helpers.paths import ROOT  # noqa: E402

DEFAULT = os.path.join(ROOT, "scenes_usd", "default.usda")
SMALL = ["--width", "16", "--height", "12"]


def main_err(capsys, *argv) -> tuple[int, str]:
    """cli.main's exit status and its stderr (warnings of this call ignored)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = cli.main(list(argv))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("scenecompiler: error:")]
    assert len(lines) == 1, err
    assert "pxrInternal" not in lines[0] and "pegtl" not in lines[0] and ".tmp-" not in lines[0]
    return lines[0]


def lit_scene(tmp_path, light: str = "", shader: str = "", name: str = "s.usda"):
    """A sphere with a PhongSurface material, a point light and a camera; ``light`` / ``shader``: extra
    attribute lines for the light and the shader."""
    return write(tmp_path, f'''def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    rel material:binding = </Looks/M>
}}
def SphereLight "Key" {{
    bool treatAsPoint = true
    double3 xformOp:translate = (2, 3, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
{light}
}}
def Camera "Cam" {{
    double3 xformOp:translate = (0, 0, 6)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Scope "Looks" {{
    def Material "M" {{
        token outputs:surface.connect = </Looks/M/S.outputs:surface>
        def Shader "S" {{
            uniform token info:id = "PhongSurface"
            color3f inputs:diffuseColor = (0.6, 0.3, 0.2)
{shader}
            token outputs:surface
        }}
    }}
}}''', name=name)


# -- step 1: exit-3 and silent cases become exit 2 with the option or prim named -------------------------

def test_string_intensity_is_a_warning_with_the_fallback_and_strict_error(variant, tmp_path, capsys):
    p = lit_scene(tmp_path, light='    string inputs:intensity = "bright"')
    with pytest.warns(UserWarning, match=r"/Key: inputs:intensity: authored as string, expected float"):
        scene = read_stage(p)
    assert scene.lights[0].color == (1.0, 1.0, 1.0)  # the schema's fallback intensity 1
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "a.png"), *SMALL, "--strict")
    line = one_error_line(err)
    assert rc == 2 and str(p) in line and "/Key" in line and "inputs:intensity" in line
    assert not (tmp_path / "a.png").exists()


def test_output_naming_a_directory(variant, tmp_path, capsys):
    d = tmp_path / "out.png"
    d.mkdir()
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(d), *SMALL)
    assert rc == 2 and str(d) in one_error_line(err) and "directory" in err
    assert os.listdir(d) == [] and os.listdir(tmp_path) == ["out.png"]


@pytest.mark.parametrize("command", [["validate", DEFAULT, *SMALL], ["sweep", DEFAULT, "--param", "/World/Key.inputs:intensity=1,2", *SMALL],
                                     ["bench", DEFAULT, "--quick"], ["bench", "--lights", "1"]])
def test_a_report_path_that_cannot_hold_a_report_is_exit_2_before_any_work(variant, tmp_path, capsys, command):
    """--report naming a file, or a folder under a file: one line and exit 2, checked before any work
    (it was exit 3, 'internal error: FileExistsError', after the work: 23 s of a bench lost)."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    for bad in (afile, afile / "rep"):
        rc, err = main_err(capsys, *command, "--report", str(bad))
        assert rc == 2 and str(bad) in one_error_line(err), err
    assert afile.read_text() == "x" and sorted(os.listdir(tmp_path)) == ["afile"]


def test_output_under_a_file_says_it_is_a_file(variant, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(afile / "x.exr"), *SMALL)
    assert rc == 2 and "is a file, not a directory" in one_error_line(err)


@pytest.mark.parametrize("token", ["Orthographic", "fisheye"])
def test_a_projection_usd_does_not_allow_is_an_error(variant, tmp_path, capsys, token):
    """UsdGeom.Camera's projection allows perspective and orthographic only; a mistyped token was
    rendered as perspective without a word."""
    p = write(tmp_path, f'''def Camera "Cam" {{ token projection = "{token}" }}
def Sphere "Ball" {{ }}
def SphereLight "Key" {{ bool treatAsPoint = 1
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"] }}''')
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "x.exr"), *SMALL)
    line = one_error_line(err)
    assert rc == 2 and "/Cam" in line and "projection" in line and token in line
    assert not (tmp_path / "x.exr").exists()


def test_unwritable_output_names_the_users_path(variant, tmp_path, capsys, monkeypatch):
    # As root os.access says yes to everything: the write itself fails here, as on a read-only mount.
    from scenecompiler.util import fsutil
    target = tmp_path / "ro" / "a.png"
    target.parent.mkdir()

    def refuse(*a, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(target.parent / ".tmp-abc.png"))
    monkeypatch.setattr(fsutil.tempfile, "mkstemp", refuse)
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(target), *SMALL)
    line = one_error_line(err)
    assert rc == 2 and str(target) in line and "permission denied" in line
    assert os.listdir(target.parent) == []


def test_unknown_integrator_is_refused_before_loading(variant, tmp_path, capsys):
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.png"), "--integrator", "foo", *SMALL)
    line = one_error_line(err)
    assert rc == 2 and "--integrator foo" in line and "path" in line and "parser.cpp" not in line
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.png"), "--integrator", "pth", *SMALL)
    assert rc == 2 and "did you mean path" in one_error_line(err)


def test_integrator_mitsuba_cannot_build_is_exit_2(variant, tmp_path, capsys):
    # aov needs its channel list: Mitsuba's own reason, on one line, naming the option
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.exr"), "--integrator", "aov", *SMALL,
                       "--spp", "1")
    line = one_error_line(err)
    assert rc == 2 and "--integrator aov" in line and "aovs" in line
    assert not (tmp_path / "a.exr").exists()


@pytest.mark.parametrize("v", ["llvm_ad_mono", "scalar_spectral", "llvm_ad_rgb_polarized"])
def test_non_rgb_variant_says_rgb_is_needed(tmp_path, capsys, v):
    for argv in (["render", DEFAULT, "-o", str(tmp_path / "a.png")], ["validate", DEFAULT],
                 ["compile", DEFAULT, "-o", str(tmp_path / "a.xml")]):
        rc, err = main_err(capsys, *argv, "--variant", v, *SMALL)
        line = one_error_line(err)
        assert rc == 2 and f"--variant {v}" in line and "RGB variant" in line
    assert os.listdir(tmp_path) == []


def test_size_guard_refuses_with_the_figures(variant, tmp_path, capsys, monkeypatch):
    from scenecompiler.mitsuba import render
    from scenecompiler.mitsuba.render import render_memory
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.png"), "--width", "100000",
                       "--height", "100000")
    line = one_error_line(err)
    assert rc == 2 and "100000x100000" in line and "1e+10 samples" in line and "32-bit" in line
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.png"), "--width", "30000",
                       "--height", "30000")
    assert rc == 2 and "film has 4.5e+09 values" in one_error_line(err)
    # within the 32-bit limits, more memory than is available (1 GiB here): the estimate and what is there
    monkeypatch.setattr(render, "available_memory", lambda: 2 ** 30)
    assert render_memory(8000, 8000, 1) > 2 ** 30 > render_memory(64, 48, 1)
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.png"), "--width", "8000",
                       "--height", "8000")
    line = one_error_line(err)
    assert rc == 2 and re.search(r"8000x8000 render at 1 spp needs about [\d.]+ GiB of memory, 1 GiB is "
                                 r"available", line)
    assert os.listdir(tmp_path) == []


def test_render_memory_estimate_is_an_upper_bound_of_a_real_render(variant):
    """The estimate covers the measured peak of a real 512x512 render (ru_maxrss grows by at most that)."""
    import resource
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.render import render_memory, render_scene
    scene = read_stage(DEFAULT, width=512, height=512)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    render_scene(scene, BuildOptions(spp=4))
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
    assert grown <= render_memory(512, 512, 4)


def test_validate_spp_must_be_a_perfect_square(capsys):
    rc, err = main_err(capsys, "validate", DEFAULT, "--spp", "3", *SMALL)
    line = one_error_line(err)
    assert rc == 2 and "--spp 3" in line and "perfect square" in line and "caster" not in line


def test_a_png_given_as_the_scene(tmp_path, capsys):
    p = tmp_path / "many.png"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "x.png"))
    line = one_error_line(err)
    assert rc == 2 and line.endswith("(give a .usd, .usda, .usdc or .usdz file)") and ".png files" in line


@pytest.mark.parametrize("text,expect", [
    ('def Xform "A" { string s = "abc\n}\n', "unterminated string"),
    ('def Xform "A" { asset s = @@@abc }\n', "syntax error"),
    ('def Xform "A" { string s = "a\x01b" }\n', "syntax error"),
])
def test_unusual_strings_give_a_clean_parse_error(tmp_path, capsys, text, expect):
    p = tmp_path / "odd.usda"
    p.write_text("#usda 1.0\n" + text)
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "x.png"))
    line = one_error_line(err)
    assert rc == 2 and expect in line and str(p) in line and "line 2" in line


def test_invalid_utf8_is_exit_2_not_a_decode_error(tmp_path, capsys):
    p = tmp_path / "bytes.usda"
    p.write_bytes(b'#usda 1.0\ndef Xform "A" { string s = "a\xff\xfeb" }\n')
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "x.png"))
    line = one_error_line(err)
    assert rc == 2 and "not UTF-8" in line and "line 2" in line


def test_physical_integrator_without_mode_renders_physically_at_64_spp(variant, tmp_path, capsys):
    rc, err = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "a.exr"), "--integrator", "direct", *SMALL)
    assert rc == 0 and "mode physical, 64 spp" in err
    rc, err2 = main_err(capsys, "render", DEFAULT, "-o", str(tmp_path / "b.exr"), "--integrator", "direct",
                        "--mode", "classic", *SMALL)
    assert rc == 2 and "--mode classic" in one_error_line(err2)


def test_no_camera_is_said_once(variant, tmp_path):
    p = write(tmp_path, 'def Sphere "S" {}\ndef DistantLight "L" {}')
    with pytest.warns(UserWarning, match="automatic camera") as rec:
        scene = read_stage(p)
    assert sum("automatic camera" in str(w.message) for w in rec) == 1
    assert sum("automatic perspective camera" in n for n in scene.notes) == 1 and scene.camera.prim_path is None
    scene = read_stage(lit_scene(tmp_path, name="cam.usda"))
    assert not any("automatic" in n for n in scene.notes)


# -- step 2: attribute checks ----------------------------------------------------------------------------

@pytest.mark.parametrize("light,shader,prim,attr,hint", [
    ("    float inputs:intesity = 2", "", "/Key", "inputs:intesity", "did you mean inputs:intensity?"),
    ("    bool treatAsPoit = true", "", "/Key", "treatAsPoit", "did you mean treatAsPoint?"),
    ("", "            color3f inputs:difuseColor = (1, 0, 0)", "/Looks/M/S", "inputs:difuseColor",
     "did you mean inputs:diffuseColor?"),
    ("", "            float inputs:shinyness = 9", "/Looks/M/S", "inputs:shinyness", "did you mean inputs:shininess?"),
    ("", "            float inputs:roughness = 0.2", "/Looks/M/S", "inputs:roughness", "its inputs: ambientColor"),
    ("", "            float inputs:specularColor = 0.5", "/Looks/M/S", "inputs:specularColor",
     "authored as float, expected color3f"),
    ("    float inputs:intensity = -3", "", "/Key", "inputs:intensity", "negative intensity"),
    ("    float phong:attenuationRadius = 2\n    token phong:atenuation = \"linear\"", "", "/Key",
     "phong:atenuation", "did you mean phong:attenuation?"),
])
def test_attribute_findings_warn_and_strict_refuses(variant, tmp_path, capsys, light, shader, prim, attr, hint):
    p = lit_scene(tmp_path, light=light, shader=shader)
    with pytest.warns(UserWarning) as rec:
        scene = read_stage(p)
    msgs = [str(w.message) for w in rec if attr in str(w.message)]
    assert len(msgs) == 1 and f"{prim}: {attr}:" in msgs[0] and hint in msgs[0]
    assert any(i.prim_path == prim and i.feature == attr and hint in i.reason for i in scene.ignored)
    with pytest.raises(SceneError) as ei:
        read_stage(p, strict=True)
    assert ei.value.prim == prim and ei.value.attribute == attr and "--strict" in ei.value.message
    rc, err = main_err(capsys, "compile", str(p), "-o", str(tmp_path / "y.xml"), "--strict")
    assert rc == 2 and attr in one_error_line(err) and not (tmp_path / "y.xml").exists()


def test_explain_lists_the_findings(variant, tmp_path, capsys):
    p = lit_scene(tmp_path, light="    float inputs:intesity = 2")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert cli.main(["compile", str(p), "-o", str(tmp_path / "x.xml"), "--explain"]) == 0
    assert "ignored  /Key: inputs:intesity: unknown attribute" in capsys.readouterr().out


def test_mistyped_colour_uses_the_default_not_a_broadcast(variant, tmp_path):
    p = lit_scene(tmp_path, shader="            float inputs:specularColor = 0.5")
    with pytest.warns(UserWarning, match="expected color3f"):
        scene = read_stage(p)
    assert scene.shapes[0].material.ks == (0.0, 0.0, 0.0)  # PhongSurface's default ks, not (0.5, 0.5, 0.5)


@pytest.mark.parametrize("angle,used", [(200.0, 180.0), (400.0, 180.0)])
def test_cone_angle_over_180_warns(variant, tmp_path, angle, used):
    p = lit_scene(tmp_path, light=f"    float inputs:shaping:cone:angle = {angle}")
    with pytest.warns(UserWarning, match=rf"inputs:shaping:cone:angle: cone angle {angle:g} degrees is outside"):
        scene = read_stage(p)
    assert scene.lights[0].kind == "spot" and scene.lights[0].cutoff_angle == used


def test_foreign_namespaces_and_known_attributes_are_quiet(variant, tmp_path):
    p = lit_scene(tmp_path, light='    float karma:light:samples = 4\n    float inputs:exposure = 1\n'
                                   '    float phong:attenuationRadius = 3\n    token phong:attenuation = "linear"',
                  shader="            float inputs:shininess = 8\n            token inputs:lobe = \"blinn\"")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = read_stage(p)
    assert scene.lights[0].attenuation == "linear" and scene.shapes[0].material.lobe == "blinn"


def test_known_names_come_from_the_schemas():
    from scenecompiler.usd.checks import light_attribute_types, shader_input_types
    spot = light_attribute_types("SphereLight")
    assert {"inputs:intensity", "treatAsPoint", "inputs:shaping:cone:angle", "intensity",
            "phong:attenuation"} <= set(spot)
    assert spot["inputs:color"] == "color3f" and "inputs:width" in light_attribute_types("RectLight")
    prev = shader_input_types("UsdPreviewSurface")
    assert prev["inputs:roughness"] == "float" and "inputs:diffuseColor" in prev
    assert "inputs:roughness" not in shader_input_types("PhongSurface")


# -- step 3: composition errors ----------------------------------------------------------------------------

def test_broken_arcs_compose_the_rest(variant, tmp_path, capsys):
    p = write(tmp_path, '''def Xform "World" {
    def Xform "RefFile" (prepend references = @./nofile.usda@) {}
    def Xform "RefPrim" (prepend references = </World/Nope>) {}
    def Xform "Pay" (prepend payload = @./nopay.usda@</X>) {}
    def Sphere "S" {}
    def DistantLight "L" {}
}''', extra="subLayers = [@./missing_sub.usda@]\n")
    with pytest.warns(UserWarning) as rec:
        scene = read_stage(p)
    text = "\n".join(str(w.message) for w in rec)
    for prim, target in (("/World/RefFile", "nofile.usda"), ("/World/RefPrim", "/World/Nope"),
                         ("/World/Pay", "nopay.usda"), ("/", "missing_sub.usda")):
        assert re.search(rf"{re.escape(prim)}: composition error: .*{re.escape(target)}", text), (prim, text)
        assert any(i.prim_path == prim and target in i.reason for i in scene.ignored)
    assert len(scene.shapes) == 1 and len(scene.lights) == 1
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "a.png"), *SMALL)
    assert rc == 0 and "_ReportErrors" not in err
    rc, err = main_err(capsys, "render", str(p), "-o", str(tmp_path / "b.png"), *SMALL, "--strict")
    assert rc == 2 and "composition error" in one_error_line(err) and not (tmp_path / "b.png").exists()


def test_validate_of_a_broken_arc_lists_it_in_the_notes(variant, tmp_path, capsys):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = lit_scene(tmp_path, light="")
    text = p.read_text().replace('def Scope "Looks"', 'def Xform "Gone" (prepend references = @./gone.usda@) {}\n'
                                                      'def Scope "Looks"')
    p.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = validate_scene(str(p), ValidateOptions(width=16, height=12))
    assert r.passed and any("/Gone: composition error" in n and "gone.usda" in n for n in r.notes)


# -- step 4: compile --mode physical carries render's defaults ---------------------------------------------

def test_compile_physical_xml_renders_like_render(variant, tmp_path, capsys):
    import mitsuba as mi
    scene = os.path.join(ROOT, "scenes_usd", "lecture", "14_physical.usda")
    assert cli.main(["compile", scene, "-o", str(tmp_path / "d.xml"), "--mode", "physical", *SMALL]) == 0
    xml = (tmp_path / "d.xml").read_text()
    # the independent sampler: unbiased at every spp (tests/validation/test_sampler_bias.py)
    assert re.search(r'<sampler type="independent">.*?name="sample_count" value="64"', xml, re.S)
    assert "stratified" not in xml
    assert '<integrator type="path">' in xml
    # the same seed and spp (one pass): the XML renders exactly what render writes
    assert cli.main(["compile", scene, "-o", str(tmp_path / "s.xml"), "--mode", "physical", "--spp", "16",
                     *SMALL]) == 0
    assert cli.main(["render", scene, "-o", str(tmp_path / "r.exr"), "--mode", "physical", "--spp", "16",
                     *SMALL]) == 0
    img = np.array(mi.render(mi.load_file(str(tmp_path / "s.xml")), seed=0), dtype=np.float32)[..., :3]
    ref = np.array(mi.Bitmap(str(tmp_path / "r.exr")), dtype=np.float32)[..., :3]
    np.testing.assert_array_equal(img, ref)
    # the default 64 spp XML agrees with render's 64 spp (4 passes of 16) within the Monte Carlo noise
    img64 = np.array(mi.render(mi.load_file(str(tmp_path / "d.xml"))), dtype=np.float64)[..., :3]
    assert cli.main(["render", scene, "-o", str(tmp_path / "r64.exr"), "--mode", "physical", *SMALL]) == 0
    ref64 = np.array(mi.Bitmap(str(tmp_path / "r64.exr")), dtype=np.float64)[..., :3]
    assert abs(img64.mean() - ref64.mean()) < 0.03 * ref64.mean()


# -- step 7: help text and --version ------------------------------------------------------------------------

def _subparsers(parser: argparse.ArgumentParser):
    yield "scenecompiler", parser
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            yield from a.choices.items()


def test_every_option_help_states_its_default():
    missing = []
    for name, sp in _subparsers(cli.build_parser()):
        for a in sp._actions:
            if isinstance(a, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)):
                continue
            if not a.option_strings:
                continue  # positional arguments have no default
            if not a.help or "default" not in a.help:
                missing.append(f"{name} {a.option_strings[0]}")
    assert not missing, missing


def test_help_shows_defaults_and_version_is_the_package_metadata():
    from importlib.metadata import version
    p = subprocess.run([sys.executable, "-m", "scenecompiler", "render", "--help"], capture_output=True, text=True,
                       cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT})
    assert p.returncode == 0 and "(default: 1 in classic mode, 64 in physical mode)" in " ".join(p.stdout.split())
    p = subprocess.run([sys.executable, "-m", "scenecompiler", "--version"], capture_output=True, text=True,
                       cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT})
    assert p.returncode == 0 and p.stdout.strip() == f"scenecompiler {version('scenecompiler')}"


def test_help_defaults_match_the_code():
    from scenecompiler.mitsuba.sampling import RENDER_DEFAULT_SPP
    from scenecompiler.usd.camera import DEFAULT_WIDTH
    assert cli.RENDER_PHYSICAL_SPP == RENDER_DEFAULT_SPP["physical"] and RENDER_DEFAULT_SPP["classic"] == 1
    assert cli.DEFAULT_WIDTH == DEFAULT_WIDTH


def test_compile_that_cannot_write_leaves_nothing(variant, tmp_path, capsys, monkeypatch):
    """The XML write fails after the PLY meshes were written: one line naming the XML, and no files left."""
    from scenecompiler.mitsuba import xml

    def refuse(target, text):
        raise PermissionError(errno.EACCES, "Permission denied", str(target))
    monkeypatch.setattr(xml, "write_text_atomically", refuse)
    rc, err = main_err(capsys, "compile", DEFAULT, "-o", str(tmp_path / "s.xml"), *SMALL)
    line = one_error_line(err)
    assert rc == 2 and str(tmp_path / "s.xml") in line and "permission denied" in line
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


def test_validate_strict_refuses_and_restores_the_environment(variant, tmp_path, capsys):
    from scenecompiler.util.errors import STRICT_ENV
    p = lit_scene(tmp_path, light="    float inputs:intesity = 2")
    assert os.environ.get(STRICT_ENV) is None
    rc, err = main_err(capsys, "validate", str(p), *SMALL, "--strict")
    assert rc == 2 and "inputs:intesity" in err and "did you mean inputs:intensity?" in err
    assert os.environ.get(STRICT_ENV) is None  # main() restores it: later calls are not strict
    rc, err = main_err(capsys, "validate", str(p), *SMALL)
    assert rc == 0


def test_the_python_api_checks_what_the_cli_checks(variant, tmp_path):
    """The API's functions refuse what the CLI refuses, with a SceneError: a negative or zero spp to
    compile (was ValueError 'math domain error', exit 3), a non-RGB variant (was Mitsuba's 'Plugin
    phong_local not found'), a compile output that is not .xml, a validation spp that is not a perfect
    square, a scene that is not a path; and validate_paths takes one path as one scene (a string was
    validated character by character)."""
    from scenecompiler.api import compile_file, load_scene, render_file, validate_paths
    out = str(tmp_path / "x.xml")
    for kw in ({"spp": -3}, {"spp": 0}, {"spp": "4"}, {"variant": "scalar_spectral"}):
        with pytest.raises(SceneError):
            compile_file(DEFAULT, out, **kw)
    with pytest.raises(SceneError, match=r"\.xml"):
        compile_file(DEFAULT, str(tmp_path / "x.txt"))
    with pytest.raises(SceneError, match="RGB"):
        render_file(DEFAULT, str(tmp_path / "x.exr"), variant="scalar_spectral", width=8, height=6)
    with pytest.raises(SceneError, match="perfect square"):
        validate_paths([DEFAULT], spp=3)
    with pytest.raises(SceneError, match="file path"):
        load_scene(None)
    assert os.listdir(tmp_path) == []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = validate_paths(DEFAULT, width=16, height=12)
    assert [r.scene for r in recs] == [DEFAULT] and recs[0].status == "PASS"
