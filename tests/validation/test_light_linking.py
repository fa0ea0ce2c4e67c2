"""UsdLux light and shadow linking (docs/model.md §4.2) in the render (phong_local, phong_direct) and the
float64 reference, against closed forms written here.

Set-up: an orthographic camera straight down over [-2, 2]^2 (16 x 16 pixels), so each pixel centre
(x, y) sees a known point: two spheres of radius 0.8 at (-1, 0, 0) and (1, 0, 0) whose normal there is
((x - cx, y, z) / r), or the floor z = -1 (N = +Z).  Lights are directional (classic: I = kd C (N.L);
physical: L_o = kd/pi E (N.L)), so each pixel's value is a closed form of N.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from scenecompiler.mitsuba.build import BuildOptions
from scenecompiler.mitsuba.render import render_scene
from scenecompiler.reference import reference_image
from scenecompiler.reference.coverage import left_out
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)
from helpers.paths import ROOT  # noqa: E402

RES, R, KD = 16, 0.8, 0.5


@pytest.fixture(autouse=True)
def _our_variant(variant):
    """Other test modules switch variants (scalar_rgb): render these in the session's variant."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)


def _stage(tmp_path, mode: str, lights: str, extra: str = "", shadows: bool = False):
    body = f'''
def Camera "Cam" {{ token projection = "orthographic"
    float horizontalAperture = 40
    float verticalAperture = 40
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"] }}
def RenderSettings "S" {{ token phong:mode = "{mode}"
    bool phong:shadows = {1 if shadows else 0}
    int2 resolution = ({RES}, {RES}) }}
def Sphere "Left" {{ double radius = {R}
    double3 xformOp:translate = (-1, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    color3f[] primvars:displayColor = [({KD}, {KD}, {KD})] }}
def Sphere "Right" {{ double radius = {R}
    double3 xformOp:translate = (1, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    color3f[] primvars:displayColor = [({KD}, {KD}, {KD})] }}
def Mesh "Floor" {{ int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-10, -10, -1), (10, -10, -1), (10, 10, -1), (-10, 10, -1)]
    color3f[] primvars:displayColor = [({KD}, {KD}, {KD})] }}
{extra}
{lights}'''
    return read_stage(write(tmp_path, body, up="Z"))


def _pixels():
    c = -2.0 + (np.arange(RES) + 0.5) * 4.0 / RES
    x, y = np.meshgrid(c, -c)            # row 0 at the top (+Y)
    return x, y


def _normals():
    """(N (H, W, 3), which (H, W): 0 left sphere, 1 right sphere, 2 floor, inner (H, W): off silhouettes)."""
    x, y = _pixels()
    N = np.zeros((RES, RES, 3))
    N[..., 2] = 1.0
    which = np.full((RES, RES), 2)
    inner = np.ones((RES, RES), bool)
    for k, cx in enumerate((-1.0, 1.0)):
        rho2 = (x - cx) ** 2 + y ** 2
        on = rho2 < R * R
        z = np.sqrt(np.maximum(R * R - rho2, 0.0))
        N[on] = np.stack([x - cx, y, z], axis=-1)[on] / R
        which[on] = k
        inner &= np.abs(np.sqrt(rho2) - R) > 0.2      # a pixel's footprint away from the outline
    return N, which, inner


# Key lights only the left ball (includeRoot off); Fill lights everything.
KEY = '''def DistantLight "Key" (prepend apiSchemas = ["CollectionAPI:lightLink"]) {{ float inputs:angle = 0
    float inputs:intensity = {ck}
    uniform bool collection:lightLink:includeRoot = 0
    rel collection:lightLink:includes = </Left>
    float3 xformOp:rotateXYZ = (30, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"] }}
def DistantLight "Fill" {{ float inputs:angle = 0
    float inputs:intensity = {cf}
    float3 xformOp:rotateXYZ = (0, -40, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"] }}'''


def _dir(rx: float, ry: float) -> np.ndarray:
    """Unit vector toward a DistantLight rotated by (rx, ry, 0) degrees (it shines along its -Z)."""
    a, b = math.radians(rx), math.radians(ry)
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    return (Rx @ Ry) @ np.array([0.0, 0.0, 1.0])   # USD's XYZ order: v Rx Ry (row vectors) = Ry^T Rx^T v


@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_a_light_linked_to_one_of_two_spheres_lights_only_it(tmp_path, mode):
    """Key (linked to the left ball) and Fill (every shape): the right ball and the floor get the Fill
    alone.  Physical mode traces shadows (the balls shadow the floor: a ray-sphere test here); pixels
    whose footprint straddles an outline or a shadow edge (a 5 x 5 sub-grid disagrees) are not compared."""
    ck, cf = 0.6, 0.3
    sc = _stage(tmp_path, mode, KEY.format(ck=ck, cf=cf))
    assert left_out(sc, mode) == []
    Lk, Lf = _dir(30, 0), _dir(0, -40)
    scale = 1.0 if mode == "classic" else 1.0 / math.pi   # classic kd C (N.L); physical kd/pi E (N.L)
    shadows = mode == "physical"

    def value(x, y, linked=True):
        P, N = _visible_point(x, y)
        left = (x + 1.0) ** 2 + y ** 2 < R * R
        out = np.zeros(x.shape)
        for L, c, only_left in ((Lk, ck, linked), (Lf, cf, False)):
            lit = np.maximum(N @ L, 0.0) * c
            if shadows:
                lit = np.where(_sun_shadowed(P, L, False, (-1.0, 1.0)), 0.0, lit)
            out += np.where(left, lit, 0.0) if only_left else lit
        return KD * scale * out

    x, y = _pixels()
    expected = value(x, y)
    h = 4.0 / RES
    subs = [(value(x + a * h, y + b * h) > 0, value(x + a * h, y + b * h, False) > 0)
            for a in np.linspace(-0.5, 0.5, 5) for b in np.linspace(-0.5, 0.5, 5)]
    _, which, inner = _normals()
    for k in range(2):
        sub = [t[k] for t in subs]
        inner &= np.all(sub, axis=0) | ~np.any(sub, axis=0)
    ref = reference_image(sc)[..., 0]
    np.testing.assert_allclose(ref[inner], expected[inner], rtol=1e-9, atol=1e-12)
    integrator = "phong_local" if mode == "classic" else "phong_direct"
    img = render_scene(sc, BuildOptions(mode=mode, integrator=integrator, spp=1)).image[..., 0]
    np.testing.assert_allclose(img[inner], expected[inner], rtol=1e-5, atol=1e-6)
    # the link matters: without it the right ball would be brighter by the Key's term (so the test can fail)
    right = inner & (which == 1)
    assert right.sum() >= 10 and np.sum(value(x, y, False)[right] - expected[right] > 1e-3) >= 10


PLATE = '''def Mesh "Plate" { int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-3, -2, 2), (3, -2, 2), (3, -1.25, 2), (-3, -1.25, 2)]
    color3f[] primvars:displayColor = [(0, 0, 0)] }'''
SUN = '''def DistantLight "Sun" (prepend apiSchemas = ["CollectionAPI:shadowLink"]) {{ float inputs:angle = 0
    float inputs:intensity = 0.8
    {link}
    float3 xformOp:rotateXYZ = (45, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"] }}'''


def _visible_point(x, y):
    """(point (..., 3), normal (..., 3)) the camera straight down sees at (x, y): a ball or the floor."""
    P = np.stack([x, y, np.full_like(x, -1.0)], axis=-1)
    N = np.zeros_like(P)
    N[..., 2] = 1.0
    for cx in (-1.0, 1.0):
        rho2 = (x - cx) ** 2 + y ** 2
        on = rho2 < R * R
        z = np.sqrt(np.maximum(R * R - rho2, 0.0))
        P[on] = np.stack([x, y, z], axis=-1)[on]
        N[on] = np.stack([x - cx, y, z], axis=-1)[on] / R
    return P, N


def _sun_shadowed(P, L, plate: bool, balls: tuple):
    """Whether the ray P + t L (t > 0) meets the plate (z = 2, x in [-3, 3], y in [-2, -1.25]) or a ball."""
    t = (2.0 - P[..., 2]) / L[2]
    hy, hx = P[..., 1] + t * L[1], P[..., 0] + t * L[0]
    out = plate & (t > 0) & (hy >= -2.0) & (hy <= -1.25) & (np.abs(hx) <= 3.0)
    for cx in balls:
        oc = P - np.array([cx, 0.0, 0.0])
        b = oc @ L
        disc = b * b - (np.einsum("...i,...i->...", oc, oc) - R * R)
        out = out | ((disc > 0) & (-b - np.sqrt(np.maximum(disc, 0)) > 1e-9))
    return out


@pytest.mark.parametrize("mode", ["classic", "physical"])
@pytest.mark.parametrize("excluded", ["", "Plate", "Right"])
def test_a_shadow_link_excluding_a_blocker_removes_its_shadow(tmp_path, mode, excluded):
    """The Sun from 45 degrees toward -Y: a black plate above everything (y in [-2, -1.25], z = 2: the
    camera sees its black top there) shadows the band y + z in [0, 0.75] of what the camera sees, and
    each ball shadows the floor beyond it, unless the Sun's collection:shadowLink excludes that shape.  Expected: kd E (N.L) where the ray toward the
    Sun meets no shape that shadows it (a ray-plane and ray-sphere test here), else 0; pixels whose
    footprint straddles a shadow edge or an outline (a 5 x 5 sub-grid disagrees) are not compared."""
    link = f"rel collection:shadowLink:excludes = </{excluded}>" if excluded else ""
    sc = _stage(tmp_path, mode, SUN.format(link=link), extra=PLATE, shadows=True)
    assert left_out(sc, mode) == []
    L = _dir(45, 0)
    x, y = _pixels()
    balls = tuple(cx for name, cx in (("Left", -1.0), ("Right", 1.0)) if name != excluded)
    scale = 1.0 if mode == "classic" else 1.0 / math.pi

    def value(x, y, plate=excluded != "Plate", balls=balls):
        P, N = _visible_point(x, y)
        cos = np.maximum(N @ L, 0.0)
        on_plate = (y >= -2.0) & (y <= -1.25)
        return np.where(_sun_shadowed(P, L, plate, balls) | on_plate, 0.0, KD * scale * 0.8 * cos)

    expected = value(x, y)
    h = 4.0 / RES
    _, _, inner = _normals()
    for kw in ({}, {"plate": True, "balls": (-1.0, 1.0)}):   # off the edges of either shadow
        sub = [value(x + a * h, y + b * h, **kw) > 0 for a in np.linspace(-0.5, 0.5, 5) for b in np.linspace(-0.5, 0.5, 5)]
        inner &= np.all(sub, axis=0) | ~np.any(sub, axis=0)
    shadowed = inner & (expected == 0)
    assert shadowed.sum() >= 10 and (inner & (expected > 0)).sum() >= 20   # the test sees both
    if excluded:   # and pixels the exclusion lights (so the test fails where the link is ignored)
        linked = value(x, y, True, balls) if excluded == "Plate" else value(x, y, True, (-1.0, 1.0))
        assert np.sum(inner & (linked == 0) & (expected > 1e-3)) >= 2
    ref = reference_image(sc)[..., 0]
    np.testing.assert_allclose(ref[inner], expected[inner], rtol=1e-9, atol=1e-12)
    integrator = "phong_local" if mode == "classic" else "phong_direct"
    img = render_scene(sc, BuildOptions(mode=mode, integrator=integrator, spp=1)).image[..., 0]
    np.testing.assert_allclose(img[inner], expected[inner], rtol=1e-5, atol=1e-6)


def test_the_shipped_light_linking_scene_passes_in_both_modes(variant):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = os.path.join(ROOT, "scenes_usd", "light_linking.usda")
    for mode in ("classic", "physical"):
        r = validate_scene(path, ValidateOptions(mode=mode, width=64))
        assert r.status == "PASS", (mode, r.criterion, r.left_out)
        assert r.metrics[r.primary]["max_abs"] < 1e-4
