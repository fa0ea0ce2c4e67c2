"""The arbiter (docs/arbiter.md): its estimate against closed forms, and its verdict on a render broken
on purpose and on a reference broken on purpose (scenecompiler/arbiter/)."""
from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.arbiter.camera import pixel_rays
from scenecompiler.arbiter.estimate import prepare, sample
from scenecompiler.arbiter.shaping import shaping_factor
from scenecompiler.model import AreaSource, Camera, Light, LightModel, Material, Rectangle, Scene
from helpers.paths import ROOT  # noqa: E402

MIX = os.path.join(ROOT, "scenes_usd", "physical_mix.usda")
AREA = os.path.join(ROOT, "scenes_usd", "area_light.usda")
KD = 0.5
FLOOR = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(KD, KD, KD)))
CAM = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
             ortho_width=4.0, ortho_height=4.0, width=8, height=8)
ROWS, COLS = np.array([0, 3, 5, 7]), np.array([1, 4, 2, 6])


def _floor(*lights: Light, **lm) -> Scene:
    return Scene(camera=CAM, shapes=(FLOOR,), lights=lights, light_model=LightModel(mode="physical", **lm))


def _estimate(scene: Scene, n: int = 1 << 15, seed: int = 3):
    px = prepare(scene, ROWS, COLS)
    s1, s2 = sample(scene, px, n, np.random.default_rng(seed))
    mean = s1 / n
    se = np.sqrt(np.maximum(s2 / n - mean * mean, 0.0) / (n - 1))
    return px, px.exact + mean, se


def _frame(c, z) -> tuple:
    """A rigid 4x4 with origin c whose +Z is z."""
    z = np.asarray(z, float) / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[0]) > 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, c
    return tuple(map(tuple, m))


def test_a_lambertian_floor_under_a_point_light_is_kd_over_pi_times_i_cos_over_d2():
    light = Light("/P", "point", color=(2.0, 1.0, 0.5), position=(0.3, 0.2, 1.5))
    px, est, se = _estimate(_floor(light), n=16)
    d = np.asarray(light.position) - px.position
    r = np.linalg.norm(d, axis=1)
    want = KD / math.pi * np.asarray(light.color) * (d[:, 2] / r ** 3)[:, None]
    assert np.allclose(est, want, rtol=1e-12, atol=0) and not se.any()


def test_a_sphere_light_gives_pi_l_sin2_alpha_cos_theta():
    """A sphere wholly above the floor: E = pi L (r / d)^2 cos(theta) exactly."""
    c, r, L = np.array([0.1, -0.2, 1.2]), 0.4, 3.0
    light = Light("/S", "point", position=tuple(c),
                  area=AreaSource("sphere", (L, L, L), _frame(c, (0, 0, 1)), radius=r))
    px, est, se = _estimate(_floor(light))
    v = c - px.position
    d = np.linalg.norm(v, axis=1)
    want = KD / math.pi * math.pi * L * (r / d) ** 2 * v[:, 2] / d
    assert np.all(se[:, 0] < 0.01 * want)
    assert np.all(np.abs(est[:, 0] - want) < 4.5 * se[:, 0]), (est[:, 0], want, se[:, 0])


@pytest.mark.parametrize("tilt", [0.0, 35.0])
def test_a_distant_light_of_illuminance_e_with_an_angle(tilt):
    """DistantLight, angle 20 degrees: L = E / (pi sin^2 10 deg) (docs/model.md §4.2); a cone above the
    horizon gives E cos(tilt) on the floor."""
    E = 2.0
    t = math.radians(tilt)
    light = Light("/Sun", "directional", color=(E, E, E), direction=(-math.sin(t), 0.0, -math.cos(t)), angle=20.0)
    _, est, se = _estimate(_floor(light))
    want = KD / math.pi * E * math.cos(t)
    assert np.all(se[:, 0] < 0.005 * want)
    assert np.all(np.abs(est[:, 0] - want) < 4.5 * se[:, 0]), (est[:, 0], want, se[:, 0])


def test_a_disk_light_on_its_axis_emits_along_minus_z_only():
    """On the axis of a disk of radius R at height h facing down: E = pi L R^2 / (h^2 + R^2); facing up: 0."""
    R, h, L = 0.5, 1.0, 2.0
    down = Light("/D", "point", position=(0.0, 0.0, h),
                 area=AreaSource("disk", (L, L, L), _frame((0, 0, h), (0, 0, 1)), radius=R))
    f = np.array([0.0, 3.0, -0.5]) / math.hypot(3.0, 0.5)
    # one pixel whose centre ray meets the floor at the origin (on the disk's axis), passing under the disk
    cam = Camera(position=(0.0, -3.0, 0.5), forward=tuple(f),
                 up=(0.0, 0.5 / math.hypot(3.0, 0.5), 3.0 / math.hypot(3.0, 0.5)), fov_x=10.0, width=1, height=1)
    for light, want in ((down, KD * L * R * R / (h * h + R * R)),
                        (replace(down, area=replace(down.area, to_world=_frame((0, 0, h), (0, 0, -1)))), 0.0)):
        sc = replace(_floor(light), camera=cam)
        px = prepare(sc, np.array([0]), np.array([0]))
        n = 1 << 16
        s1, s2 = sample(sc, px, n, np.random.default_rng(1))
        m = s1[0, 0] / n
        se = math.sqrt(max(s2[0, 0] / n - m * m, 0.0) / (n - 1))
        assert abs(m - want) < 4.5 * se + 1e-15 and se <= 0.005 * max(want, 1e-300)


def test_a_constant_dome_gives_kd_l_exactly():
    """A DomeLight of radiance A over an unoccluded floor: E = pi A, so L_o = kd A (cosine sampling: no noise)."""
    _, est, se = _estimate(_floor(ambient=(0.7, 0.7, 0.7)), n=64)
    assert np.allclose(est, KD * 0.7, rtol=1e-12) and np.all(se < 1e-12)


def test_shaping_follows_the_usdlux_rule():
    """docs/model.md §2: F (1 - smoothstep(theta; (1 - s) theta_c, theta_c)), F = tint + (1 - tint) |c|^focus."""
    spot = Light("/S", "spot", direction=(0.0, 0.0, -1.0), cutoff_angle=40.0, spot_exponent=2.0, softness=0.5,
                 focus_tint=(0.2, 0.0, 0.0))
    for deg in (0.0, 15.0, 25.0, 30.0, 39.0, 41.0, 120.0):
        th = math.radians(deg)
        w = np.array([math.sin(th), 0.0, -math.cos(th)])
        lo, hi = 20.0, 40.0
        x = min(max((deg - lo) / (hi - lo), 0.0), 1.0)
        edge = 1.0 - x * x * (3 - 2 * x)
        c = math.cos(th) ** 2
        want = np.array([0.2 + 0.8 * c, c, c]) * edge
        assert np.allclose(shaping_factor(spot, w), want, rtol=1e-12, atol=1e-15), deg
    # cone 180: no cone, the focus still applies, about the light's -Z (behind it too: |c|)
    wide = replace(spot, cutoff_angle=180.0, focus_tint=None)
    assert np.allclose(shaping_factor(wide, np.array([0.0, 0.6, 0.8])), 0.64)


def test_the_camera_rays_are_the_references_at_pixel_centres():
    """Two independent implementations of docs/model.md §6 "Camera" (here: a lens shift and a crop)."""
    from scenecompiler.reference.camera import camera_rays
    cam = Camera(position=(1.0, 2.0, 3.0), forward=(0.0, -0.6, -0.8), up=(0.0, 0.8, -0.6), fov_x=50.0, width=6,
                 height=4, window=(-0.5, -0.3, 0.6, 0.4), film_size=(8, 6), crop_offset=(1, 2))
    rays = camera_rays(cam)
    rows, cols = np.divmod(np.arange(cam.width * cam.height), cam.width)
    o, d = pixel_rays(cam, rows, cols)
    assert np.allclose(d, np.asarray(rays.directions).reshape(-1, 3), atol=1e-12)
    assert np.allclose(o, np.asarray(rays.origins).reshape(-1, 3), atol=1e-12)


# ------------------------------------------------------------- verdicts on validations broken on purpose

def _validate(path, **kw):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    return validate_scene(path, ValidateOptions(width=32, height=32, **kw))


def test_a_spot_cone_widened_in_the_render_only_fails_and_the_arbiter_names_the_renderer(variant, monkeypatch):
    from scenecompiler.mitsuba import build
    light_dict = build.light_dict
    monkeypatch.setattr(build, "light_dict", lambda light, mode="classic": light_dict(
        replace(light, cutoff_angle=light.cutoff_angle * 1.1) if light.kind == "spot" else light, mode))
    r = _validate(MIX)
    a = r.record.arbiter
    assert r.status == "FAIL" and a["verdict"] == "renderer", a["counts"]
    assert a["counts"]["renderer"] == len(a["pixels"]) > 0
    assert any(n.startswith("arbiter") and "the renderer is wrong here" in n for n in r.notes)


def test_a_reference_without_the_cone_softness_fails_and_the_arbiter_names_the_reference(variant, monkeypatch):
    from scenecompiler.reference import classic, factors, physical
    soft = factors.spot_of_cosine
    hard = lambda light, c: soft(replace(light, softness=0.0), c)  # noqa: E731
    monkeypatch.setattr(factors, "spot_of_cosine", hard)
    monkeypatch.setattr(classic, "spot_of_cosine", hard)
    monkeypatch.setattr(physical, "spot_of_cosine", hard)
    r = _validate(MIX)
    a = r.record.arbiter
    assert r.status == "FAIL" and a["verdict"] == "reference", a["counts"]
    worst = a["pixels"][0]
    assert abs(worst["z_reference"]) > a["z_crit_reference"] and abs(worst["z_render"]) < a["z_agree"]


@pytest.mark.slow
def test_an_area_light_too_bright_in_the_monte_carlo_render_is_the_renderers_fault(variant, monkeypatch):
    from scenecompiler.mitsuba import build
    shape = build.area_light_shape
    monkeypatch.setattr(build, "area_light_shape", lambda light: shape(
        replace(light, area=replace(light.area, radiance=tuple(1.2 * c for c in light.area.radiance)))))
    r = _validate(AREA)
    a = r.record.arbiter
    assert r.status == "FAIL" and r.metrics["statistical"]["status"] == "fail"
    assert a["verdict"] == "renderer", a["counts"]
    # the Monte Carlo render's pixels were chosen for their noise too: a higher bar for its z
    assert a["z_crit_render"] > a["z_crit_reference"]


@pytest.mark.slow
def test_an_area_light_reference_too_dark_is_the_references_fault(variant, monkeypatch):
    from scenecompiler.validation import montecarlo
    ref = montecarlo.reference_image

    def darker(*args, **kw):
        img, err = ref(*args, **kw)
        return img * 0.85, err
    monkeypatch.setattr(montecarlo, "reference_image", darker)
    r = _validate(AREA)
    a = r.record.arbiter
    assert r.status == "FAIL" and a["verdict"] == "reference", a["counts"]
    # the record carries it through JSON
    from scenecompiler.validation.record import ValidationRecord
    assert ValidationRecord.from_dict(r.record.to_dict()).arbiter == r.record.arbiter


@pytest.mark.slow
def test_validate_arbiter_on_the_command_line_writes_it_to_report_json_and_the_page(variant, tmp_path, capsys):
    """``validate --arbiter`` on a scene that agrees: every pixel's render and reference agree with the arbiter
    (delta lights: exact), and the line, report.json and report.html say so."""
    import json
    from scenecompiler.cli import main
    code = main(["validate", MIX, "--width", "32", "--height", "32", "--arbiter", "--allow-incomplete",
                 "--report", str(tmp_path), "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 0 and "arbiter: render and reference both agree with the arbiter here" in out, out
    a = json.loads((tmp_path / "report.json").read_text())["scenes"][0]["arbiter"]
    assert a["verdict"] == "agree" and len(a["pixels"]) == 64
    assert all(abs(p["z_render"]) < 3 and abs(p["z_reference"]) < 3 for p in a["pixels"])
    page = (tmp_path / "report.html").read_text()
    assert "<h3>Arbiter</h3>" in page and "z reference" in page


SHAPED_RECT = """#usda 1.0
(
    upAxis = "Z"
    metersPerUnit = 1
)
def Camera "Cam"
{
    token projection = "orthographic"
    float horizontalAperture = 60
    float verticalAperture = 60
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Mesh "Floor"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)]
    color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
}
def RectLight "Panel" (prepend apiSchemas = ["ShapingAPI"])
{
    float inputs:width = 1
    float inputs:height = 0.5
    float inputs:intensity = 5
    float inputs:shaping:cone:angle = 40
    float inputs:shaping:focus = 2
    float inputs:shaping:cone:softness = 0.3
    double3 xformOp:translate = (0, 4, 1.5)
    float xformOp:rotateX = -30
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}
def RenderSettings "Settings"
{
    token phong:mode = "physical"
}
"""


def test_a_shaped_rect_lights_focus_doubled_in_the_render_only_is_the_renderers_fault(variant, monkeypatch, tmp_path):
    """ShapingAPI on an area light (docs/model.md §6): the arbiter's own shaping rule agrees with the reference's
    and names the render whose focus is 4 instead of 2."""
    from scenecompiler.mitsuba import build
    path = tmp_path / "shaped_rect.usda"
    path.write_text(SHAPED_RECT)
    shape = build.area_light_shape
    monkeypatch.setattr(build, "area_light_shape", lambda light: shape(replace(light, spot_exponent=4.0)))
    r = _validate(str(path))
    a = r.record.arbiter
    assert r.status == "FAIL" and a["verdict"] == "renderer", a["counts"]
    # (|z_reference| is the arbiter's own noise: N(0, 1), so a few of 64 pixels may pass 3 and stay undecided)
    assert a["counts"]["renderer"] >= 0.9 * len(a["pixels"]) and not a["counts"]["reference"]


def test_arbiter_on_a_classic_scene_is_a_note(variant):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "lecture", "02_diffuse_point.usda"),
                       ValidateOptions(width=16, height=16, arbiter=True))
    assert r.record.arbiter is None and any(n.startswith("arbiter: physical scenes only") for n in r.notes)
