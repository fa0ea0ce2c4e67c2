"""IES profiles (docs/model.md §4.2 "IES"): the LM-63 reader, the reference's and the plugin's lookups
(written apart, checked against each other and against closed forms), and rendered scenes."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.ies import IESShaping, parse_ies, read_ies
from scenecompiler.reference.ies import candela_at, ies_factor, profile_mean
from helpers.paths import ROOT  # noqa: E402

DATA = os.path.join(ROOT, "tests", "data", "ies")
FILES = sorted(os.path.join(DATA, f) for f in os.listdir(DATA) if f.endswith(".ies"))


def _f(name):
    return os.path.join(DATA, name)


def test_reader_reads_every_format():
    p86 = read_ies(_f("lm63_1986_bilateral.ies"))
    assert p86.version == "LM-63-1986" and p86.keywords == {}
    # candela multiplier 0.5 applied to every value
    assert np.allclose(p86.candela, 0.5 * np.array([[100, 80, 10], [120, 90, 20], [160, 100, 40]]))
    p91 = read_ies(_f("lm63_1991_quadrant_tilt.ies"))
    assert p91.version == "LM-63-1991" and p91.tilt == "INCLUDE" and len(p91.tilt_angles) == 7
    assert p91.tilt_factors[-1] == 0.98 and p91.lamps == 2 and p91.units_type == 1
    # ballast factor 0.9
    assert np.allclose(p91.candela[0], 0.9 * np.array([400, 300, 200, 100]))
    p95 = read_ies(_f("lm63_1995_axial.ies"))
    assert p95.version == "LM-63-1995" and p95.candela.shape == (1, 5)
    assert p95.keywords["LUMINAIRE"] == "axially symmetric downlight second line of the luminaire description"
    p02 = read_ies(_f("lm63_2002_full.ies"))
    assert p02.version == "LM-63-2002" and p02.candela.shape == (5, 3) and p02.horizontal[-1] == 360.0
    man = read_ies(_f("cos4_manufacturer.ies"))   # CRLF, wrapped lines, [_ABSOLUTE], 37 angles
    assert man.candela.shape == (1, 37) and man.keywords["_ABSOLUTE"] == "1"
    assert np.allclose(man.candela[0, :19], 1000.0 * np.cos(np.radians(np.arange(0, 91, 5.0))) ** 4, atol=1e-4)


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("IESNA:LM-63-2002\n[TEST] x\n1 2 3\n", "no TILT"),
    ("TILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 90\n0\n10 20\n", "ends before the candela values"),
    ("TILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 x\n0\n10 20 30\n", "'x' is not a number"),
    ("TILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 90 45\n0\n10 20 30\n", "strictly ascending"),
    ("TILT=NONE\n1 -1 1 2 1 4 2 0 0 0\n1 1 10\n0 90\n0\n10 20\n", "photometric type"),
    ("TILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 10\n0 90\n0\n10 -20\n", ">= 0"),
])
def test_bad_files_are_one_line_errors(text, words):
    with pytest.raises(SceneError) as e:
        parse_ies(text, file="bad.ies")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("bad.ies: ") and words in msg


def test_lookup_is_the_table_at_its_angles_and_follows_the_symmetries():
    for path in FILES:
        p = read_ies(path)
        V, H = np.meshgrid(p.vertical, p.horizontal)
        assert np.allclose(candela_at(p, V.ravel(), H.ravel()), p.candela.ravel()), path
    q = read_ies(_f("lm63_1991_quadrant_tilt.ies"))
    v = np.full(4, 37.0)
    a = candela_at(q, v, np.full(4, 20.0))
    assert np.allclose(candela_at(q, v, np.array([160.0, 200.0, 340.0, -20.0])), a)
    b = read_ies(_f("lm63_1986_bilateral.ies"))
    assert np.allclose(candela_at(b, v[:2], np.array([120.0, 240.0])), candela_at(b, v[:2], np.array([120.0, 120.0])))
    # outside the vertical range: 0 (the axial file stops at 90 degrees)
    assert candela_at(read_ies(_f("lm63_1995_axial.ies")), np.array([90.5, 120.0]), np.zeros(2)).tolist() == [0, 0]
    # bilinear: the midpoint of a cell is the mean of its corners
    f = read_ies(_f("lm63_2002_full.ies"))
    assert candela_at(f, np.array([45.0]), np.array([45.0]))[0] == pytest.approx((100 + 50 + 200 + 60) / 4.0)


def test_mean_intensity_closed_forms():
    """An isotropic profile's mean is its value; cos^4 on the lower hemisphere has mean 1000/10 (the
    bilinear table with 5-degree steps is within 0.3% of it); the reference's quadrature equals the
    plugin's closed form."""
    iso = parse_ies("TILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 90 180\n0\n7 7 7\n")
    assert profile_mean(iso) == pytest.approx(7.0, rel=1e-12)
    man = read_ies(_f("cos4_manufacturer.ies"))
    assert profile_mean(man) == pytest.approx(100.0, rel=3e-3)
    from phong_plugin.ies import table_mean
    for path in FILES:
        p = read_ies(path)
        assert table_mean(p.vertical, p.horizontal, p.candela) == pytest.approx(profile_mean(p), rel=1e-9), path


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_plugin_lookup_equals_the_reference(variant, path):
    """phong_plugin.ies (float32, on the device) against reference.ies (float64), random frames and
    directions, with angleScale and normalize."""
    import drjit as dr
    import mitsuba as mi
    from phong_plugin.ies import IESTable
    from scenecompiler.mitsuba.ies_params import ies_params
    rng = np.random.default_rng(7)
    p = read_ies(path)
    for scale, norm in ((0.0, False), (0.4, True), (-0.3, False)):
        R = _rotation(rng)
        s = IESShaping(p, angle_scale=scale, normalize=norm, frame=tuple(map(tuple, R)))
        props = mi.Properties("phong_point")
        for k, val in ies_params(s).items():
            props[k] = val
        table = IESTable("phong_point", props)
        w = rng.normal(size=(4000, 3))
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        ref = ies_factor(s, w)
        got = table.eval(mi.Vector3f(w[:, 0], w[:, 1], w[:, 2])) if dr.is_jit_v(mi.Float) else \
            np.array([table.eval(mi.Vector3f(*x)) for x in w])
        got = np.asarray(got, np.float64)
        peak = float(np.max(p.candela)) / (profile_mean(p) if norm else 1.0)
        err = np.abs(got - ref)
        # float32 angles near a table step or the range's edge: a few pixels' worth of slope
        assert np.quantile(err, 0.999) < 1e-4 * peak and np.mean(err) < 1e-5 * peak, (scale, norm, err.max())


def test_cos_power_profile_is_the_analytic_spot_at_its_angles():
    """A cos^4 table (5-degree steps): ies(w) = 1000 cos^4 at the table's angles and within the bilinear
    error bound (h^2 / 8 max|f''|) between them, in the light's frame (vertical 0 = -Z)."""
    p = read_ies(_f("cos4_manufacturer.ies"))
    s = IESShaping(p)
    th = np.radians(np.linspace(0.0, 89.0, 400))
    w = np.stack([np.sin(th), np.zeros_like(th), -np.cos(th)], axis=1)
    exact = 1000.0 * np.cos(th) ** 4
    h = math.radians(5.0)
    bound = h * h / 8.0 * 1000.0 * 4.0 * 3.0   # |d^2/dtheta^2 cos^4| <= 12 (16 cos^4 - 12 cos^2 ... <= 4*3)
    assert np.max(np.abs(ies_factor(s, w) - exact)) < bound
    at = np.radians(np.arange(0.0, 90.0, 5.0))
    wa = np.stack([np.sin(at), np.zeros_like(at), -np.cos(at)], axis=1)
    # the file holds 4 decimals
    assert np.allclose(ies_factor(s, wa), 1000.0 * np.cos(at) ** 4, rtol=0.0, atol=5.1e-5)
    # angleScale 1: the angle from the vertical 180 halved (UsdLux's rule), ies(theta) = I(90 + theta / 2)
    f = read_ies(_f("lm63_2002_full.ies"))
    s1, s2 = IESShaping(f), IESShaping(f, angle_scale=1.0)
    t = np.radians(np.linspace(0.0, 180.0, 37))
    u = 0.5 * math.pi + 0.5 * t
    at_t = np.stack([np.sin(t), 0 * t, -np.cos(t)], 1)
    at_u = np.stack([np.sin(u), 0 * u, -np.cos(u)], 1)
    assert np.allclose(ies_factor(s2, at_t), ies_factor(s1, at_u), rtol=1e-12, atol=1e-9)
    assert np.allclose(ies_factor(s2, at_t), candela_at(f, 90.0 + 0.5 * np.degrees(t), np.zeros_like(t)))


def _usda(tmp_path, ies_text=None, extra="", light_extra="", name="s"):
    if ies_text is not None:
        (tmp_path / f"{name}.ies").write_text(ies_text)
    ies_line = f'asset inputs:shaping:ies:file = @{name}.ies@' if ies_text is not None else ""
    body = f'''#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Camera "Cam"
{{
    double3 xformOp:translate = (0, 0.5, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    float focalLength = 20
    float horizontalAperture = 36
}}
def Mesh "Floor"
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-4, -1, 3), (4, -1, 3), (4, -1, -3), (-4, -1, -3)]
    normal3f[] normals = [(0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0)] (interpolation = "vertex")
}}
def SphereLight "Lamp" (
    prepend apiSchemas = ["ShapingAPI"]
)
{{
    bool treatAsPoint = 1
    float inputs:intensity = 2
    {ies_line}
    {light_extra}
    double3 xformOp:translate = (0, 1, 0)
    float3 xformOp:rotateXYZ = (-90, 20, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
{extra}
'''
    path = tmp_path / f"{name}.usda"
    path.write_text(body)
    return str(path)


ISO = "TILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 90 180\n0\n1 1 1\n"


def test_isotropic_profile_equals_no_profile(variant, tmp_path):
    """A profile of 1 cd everywhere is the light without a profile: render and reference, physical."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir()
    b.mkdir()
    with_p = validate_scene(_usda(a, ISO, light_extra="float inputs:shaping:cone:angle = 20"),
                            ValidateOptions(mode="physical", width=48))
    without = validate_scene(_usda(b, None), ValidateOptions(mode="physical", width=48))
    assert with_p.status == "PASS" and without.status == "PASS", (with_p.left_out, with_p.criterion)
    assert float(np.max(without.render)) > 0.05
    assert np.max(np.abs(with_p.render - without.render)) < 1e-6
    assert np.max(np.abs(with_p.reference - without.reference)) < 1e-12


@pytest.mark.parametrize("mode", ["physical", "classic"])
def test_ies_scene_passes(variant, mode):
    """The shipped scene: phong_direct (physical) and phong_local (classic) against the reference."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = os.path.join(ROOT, "scenes_usd", "ies_point.usda")
    r = validate_scene(path, ValidateOptions(mode=mode, width=64))
    assert r.status == "PASS" and not r.left_out, (r.criterion, r.left_out, r.metrics[r.primary]["max_abs"])
    assert float(np.max(r.render)) > 0.05


def test_bad_ies_in_usd_names_file_prim_and_attribute(tmp_path):
    from scenecompiler.usd import read_stage
    path = _usda(tmp_path, "TILT=NONE\n1 2 3\n")
    with pytest.raises(SceneError) as e:
        read_stage(path)
    msg = str(e.value)
    assert "\n" not in msg and "s.usda" in msg and "/Lamp" in msg and "inputs:shaping:ies:file" in msg \
        and "s.ies" in msg
    path = _usda(tmp_path, ISO, light_extra="float inputs:shaping:ies:angleScale = -1", name="t")
    with pytest.raises(SceneError, match="angleScale"):
        read_stage(path)


def test_ies_rect_light_passes(variant):
    """An IES-shaped RectLight (normalize on): the Monte Carlo render against the reference's quadrature."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "ies_rect.usda"), ValidateOptions(width=48))
    st = r.metrics.get("statistical", {})
    assert r.status == "PASS" and not r.left_out, (r.criterion, st.get("reasons"), r.left_out)
    assert float(np.max(r.reference)) > 0.05



def test_plugin_lookup_in_a_scalar_variant():
    """phong_plugin.ies in scalar_rgb (no device arrays: list lookups) against the reference, in a fresh
    process (the session's variant is a JIT one)."""
    import subprocess
    import sys
    code = f'''
import mitsuba as mi
mi.set_variant("scalar_rgb")
import numpy as np
from phong_plugin.ies import IESTable
from scenecompiler.ies import IESShaping, read_ies
from scenecompiler.mitsuba.ies_params import ies_params
from scenecompiler.reference.ies import ies_factor
rng = np.random.default_rng(3)
worst = 0.0
for f in {[os.path.basename(f) for f in FILES]!r}:
    p = read_ies(__import__("os").path.join({DATA!r}, f))
    s = IESShaping(p, angle_scale=0.25, normalize=True)
    props = mi.Properties("phong_point")
    for k, v in ies_params(s).items():
        props[k] = v
    t = IESTable("phong_point", props)
    w = rng.normal(size=(200, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    got = np.array([float(t.eval(mi.Vector3f(*x))) for x in w])
    ref = ies_factor(s, w)
    worst = max(worst, float(np.quantile(np.abs(got - ref), 0.99) / max(ref.max(), 1e-30)))
print(worst)
'''
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=ROOT, env=dict(os.environ, PYTHONPATH=ROOT))
    assert out.returncode == 0, out.stderr[-2000:]
    assert float(out.stdout.strip().splitlines()[-1]) < 1e-4


def test_what_coverage_lists(tmp_path):
    """Type A photometry and a missing file are left out (INCOMPLETE, named); type C and type B
    profiles are not; a DistantLight's IES file is shaping at infinity, ignored with a note, not a
    left-out light."""
    from scenecompiler.reference.coverage import left_out
    from scenecompiler.usd import read_stage
    type_a = ISO.replace("1 -1 1 3 1 1 2", "1 -1 1 3 1 3 2")
    with pytest.warns(UserWarning, match="type A"):
        sc = read_stage(_usda(tmp_path, type_a, name="a"))
    assert len(left_out(sc, "physical")) == 1 and "IES" in left_out(sc, "physical")[0]
    assert left_out(read_stage(_usda(tmp_path, ISO, name="c")), "physical") == []
    type_b = "TILT=NONE\n1 -1 1 2 2 2 2 0 0 0\n1 1 10\n-90 90\n-90 90\n1 1 1 1\n"
    assert left_out(read_stage(_usda(tmp_path, type_b, name="b")), "physical") == []
    (tmp_path / "gone.usda").write_text(open(_usda(tmp_path, ISO, name="g")).read().replace("@g.ies@", "@nothere.ies@"))
    with pytest.warns(UserWarning, match="not found"):
        sc = read_stage(str(tmp_path / "gone.usda"))
    assert len(left_out(sc, "classic")) == 1
    sun = _usda(tmp_path, ISO, name="d")
    text = open(sun).read().replace('def SphereLight "Lamp"', 'def DistantLight "Lamp"').replace("bool treatAsPoint = 1", "")
    (tmp_path / "sun.usda").write_text(text)
    assert left_out(read_stage(str(tmp_path / "sun.usda")), "physical") == []
