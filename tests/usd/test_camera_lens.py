"""Depth of field (docs/model.md §6 "Camera"): fStop / focusDistance / focalLength -> Mitsuba's thin lens
in physical mode; classic mode and the validation path are pinholes.

The render check: an emissive half-plane's edge seen through the thin lens is a step on the focus
plane and, off it, the step blurred by the circle of confusion of radius R |1/d - 1/s_f| (tangent
units; R the aperture radius, s_f the focus distance, d the plane's depth), predicted here from
that formula alone (the fraction of lens disk x pixel box that sees the emitter) and compared with
the mean of a jittered 256 spp render (it tells a radius 20% off: max error 0.06 against 0.01).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from scenecompiler.model import Camera, LightModel, Material, Rectangle, Scene
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)

LENS = """
def Camera "Cam" {{
    float focalLength = 50
    float horizontalAperture = 36
    float verticalAperture = 24
    float fStop = {fstop}
    float focusDistance = 400
    float2 clippingRange = (1, 10000)
}}
def RenderSettings "R" {{
    rel camera = </Cam>
    uniform int2 resolution = (48, 32)
    token phong:mode = "{mode}"
{settings}
}}
def Sphere "S" {{ double radius = 50
    double3 xformOp:translate = (0, 0, -400)
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
"""


def lens_file(tmp_path, mode="physical", fstop=8.0, settings=""):
    return write(tmp_path, LENS.format(mode=mode, fstop=fstop, settings=settings), mpu=0.01)


def test_thin_lens_from_fstop_focal_length_and_focus_distance(tmp_path):
    c = read_stage(lens_file(tmp_path)).camera
    # focalLength 50 tenths of a cm = 5 cm; radius = f / (2 N) = 0.05 / 16 m; focus 400 cm = 4 m
    assert math.isclose(c.aperture_radius, 0.05 / 16, rel_tol=1e-6)
    assert math.isclose(c.focus_distance, 4.0, rel_tol=1e-6)


def test_thin_lens_sensor_only_in_physical_mode(tmp_path, variant):
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.report.explain import compile_summary
    sc = read_stage(lens_file(tmp_path))
    s = build_scene(sc, BuildOptions(mode="physical")).plugins["sensor"]
    assert s["type"] == "thinlens" and math.isclose(s["aperture_radius"], 0.05 / 16, rel_tol=1e-6)
    assert math.isclose(s["focus_distance"], 4.0, rel_tol=1e-6)
    assert any(l.startswith("camera   thin lens: aperture radius") for l in compile_summary(sc))
    # the deterministic validation scene is the pinhole at the lens centre, and says so
    from scenecompiler.validation.scene import physical_validation_scene
    vs, notes = physical_validation_scene(sc)
    assert vs.camera.aperture_radius == 0 and any("depth of field" in n for n in notes)
    assert build_scene(vs, BuildOptions(mode="physical")).plugins["sensor"]["type"] == "perspective"


def test_classic_mode_is_a_pinhole_and_says_so_once(tmp_path):
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        sc = read_stage(lens_file(tmp_path, mode="classic"))
    assert sc.camera.aperture_radius == 0
    msgs = [str(w.message) for w in got if "pinhole" in str(w.message)]
    assert len(msgs) == 1 and "fStop 8" in msgs[0]
    assert any(i.feature == "fStop" for i in sc.ignored)


@pytest.mark.parametrize("fstop,settings", [(0.0, ""), (8.0, "    uniform bool disableDepthOfField = 1")])
def test_no_depth_of_field(tmp_path, fstop, settings):
    assert read_stage(lens_file(tmp_path, fstop=fstop, settings=settings)).camera.aperture_radius == 0


W, H = 64, 8
T = 0.36  # tan of the half angle: the window is (-T, T) across W columns


def edge_scene(depth: float, radius: float, focus: float) -> Scene:
    """An emissive half-plane x >= 0 at ``depth`` facing a camera at the origin looking down -Z."""
    cam = Camera(position=(0.0, 0.0, 0.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_x=2 * math.degrees(math.atan(T)),
                 width=W, height=H, near=0.01, far=100.0, aperture_radius=radius, focus_distance=focus)
    m = Material("glow", ka=(0, 0, 0), kd=(0, 0, 0), emission=(1.0, 1.0, 1.0))
    L = 50.0 * depth
    rect = Rectangle("/Glow", (L, 0.0, -depth), (L, 0.0, 0.0), (0.0, L, 0.0), m)
    return Scene(camera=cam, shapes=(rect,), light_model=LightModel(mode="physical"))


def expected_profile(coc: float) -> np.ndarray:
    """Per column: the fraction of (pixel box x lens disk of radius ``coc`` pixels) that sees x >= 0."""
    n = 400
    u = (np.arange(n) + 0.5) / n
    k = np.arange(n)
    r, a = np.sqrt(u), k * math.pi * (3 - math.sqrt(5))             # a Vogel spiral: the disk covered evenly
    disk = coc * r * np.cos(a)
    cols = np.arange(W)[:, None] + u[None, :]                       # positions in pixels within each column
    x = cols[:, :, None] + disk[None, None, :] - W / 2              # 0 at the image centre (the edge)
    return (x >= 0).mean(axis=(1, 2))


def render_profile(scene: Scene) -> np.ndarray:
    import mitsuba as mi
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.loading import build_and_load
    ms = build_and_load(scene, BuildOptions(mode="physical", integrator="path", max_depth=1, spp=256, monte_carlo=True))
    img = np.array(mi.render(ms, spp=256), np.float64)
    return img[..., 0].mean(axis=0)


@pytest.mark.parametrize("depth", [4.0, 8.0, 2.5])
def test_thin_lens_blurs_by_the_circle_of_confusion(variant, depth):
    radius, focus = 0.25, 4.0
    sc = edge_scene(depth, radius, focus)
    coc = radius * abs(1 / depth - 1 / focus) / (2 * T / W)  # radius in pixels
    got = render_profile(sc)
    want = expected_profile(coc)
    assert np.abs(got - want).max() < 0.03, (coc, np.round(got, 3), np.round(want, 3))
    if depth == focus:
        assert ((got > 0.02) & (got < 0.98)).sum() == 0            # sharp: a step at the centre
    else:
        assert ((got > 0.02) & (got < 0.98)).sum() >= 2 * coc - 2   # blurred over the circle's diameter


def test_thin_lens_with_a_data_window_is_the_block_of_the_full_render(variant):
    """The data window is Mitsuba's film crop, which the thin lens honours: the cropped columns carry the
    same blurred profile as the uncropped image."""
    import dataclasses
    sc = edge_scene(8.0, 0.25, 4.0)
    cam = dataclasses.replace(sc.camera, film_size=(W, H), crop_offset=(20, 2), width=24, height=4)
    got = render_profile(dataclasses.replace(sc, camera=cam))
    want = expected_profile(0.25 * abs(1 / 8 - 1 / 4) / (2 * T / W))[20:44]
    assert got.shape == (24,) and np.abs(got - want).max() < 0.05
