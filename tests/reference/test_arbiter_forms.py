"""More of the arbiter's estimates against closed forms and brute-force integrals (docs/arbiter.md):
a RectLight (Lambert's form factor), a CylinderLight (a quadrature over its side, here), the BSDF's
normalisation, and the dome's latlong lookup against the reference's (two implementations of one rule)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.arbiter.bsdf import phong_f
from scenecompiler.arbiter.estimate import prepare, sample
from scenecompiler.arbiter.sources import environment_radiance
from scenecompiler.model import AreaSource, Camera, Environment, Light, LightModel, Material, Rectangle, Scene

KD = 0.5
FLOOR = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(KD, KD, KD)))
_F = np.array([0.0, 3.0, -0.5]) / math.hypot(3.0, 0.5)
#: one pixel whose centre ray meets the floor at the origin, low enough to pass under the lights
ONE_PIXEL = Camera(position=(0.0, -3.0, 0.5), forward=tuple(_F), up=(0.0, 0.5 / math.hypot(3.0, 0.5),
                   3.0 / math.hypot(3.0, 0.5)), fov_x=10.0, width=1, height=1)


def _frame(c, z) -> tuple:
    z = np.asarray(z, float) / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[0]) > 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, c
    return tuple(map(tuple, m))


def _origin_estimate(light: Light, n: int = 1 << 16) -> tuple[float, float]:
    sc = Scene(camera=ONE_PIXEL, shapes=(FLOOR,), lights=(light,), light_model=LightModel(mode="physical"))
    px = prepare(sc, np.array([0]), np.array([0]))
    assert np.allclose(px.position[0], 0.0, atol=1e-12)
    s1, s2 = sample(sc, px, n, np.random.default_rng(5))
    m = s1[0, 0] / n
    return m, math.sqrt(max(s2[0, 0] / n - m * m, 0.0) / (n - 1))


def test_a_rect_light_above_its_centre_gives_lamberts_form_factor():
    """E at the foot of a w x h rectangle's axis at height c: 2 L [A atan(b/A') ...] (four corner form factors)."""
    w, h, c, L = 2.0, 1.0, 1.0, 3.0
    light = Light("/R", "point", position=(0, 0, c), area=AreaSource("rect", (L, L, L), _frame((0, 0, c), (0, 0, 1)),
                                                                      width=w, height=h))
    a, b = w / 2, h / 2
    ra, rb = math.hypot(a, c), math.hypot(b, c)
    E = 2 * L * (a / ra * math.atan(b / ra) + b / rb * math.atan(a / rb))
    m, se = _origin_estimate(light)
    assert abs(m - KD / math.pi * E) < 4.5 * se and se < 0.005 * m


def test_a_cylinder_light_against_a_quadrature_over_its_side():
    """A horizontal CylinderLight (no end caps) over the floor: E = integral L cos_p cos_l / d^2 dA over the
    part of its side that faces the point (the tube is convex, so that part is unoccluded)."""
    c, r, length, L = np.array([0.2, 0.1, 0.8]), 0.25, 1.5, 2.0
    frame = _frame(c, (0, 0, 1))
    light = Light("/C", "point", position=tuple(c), area=AreaSource("cylinder", (L, L, L), frame, radius=r,
                                                                    length=length))
    M = np.asarray(frame)
    X, Y, Z = M[:3, 0], M[:3, 1], M[:3, 2]
    k = 1500
    x = (np.arange(k) + 0.5) / k * length - length / 2
    phi = (np.arange(k) + 0.5) / k * 2 * math.pi
    nq = np.cos(phi)[None, :, None] * Y + np.sin(phi)[None, :, None] * Z
    q = c + x[:, None, None] * X + r * nq
    d = np.linalg.norm(q, axis=-1)
    cos_p = q[..., 2] / d
    cos_l = -np.einsum("ijk,ijk->ij", nq, q) / d
    g = np.where((cos_l > 0) & (cos_p > 0), cos_p * cos_l / d ** 2, 0.0)
    E = L * g.sum() * (length / k) * (2 * math.pi * r / k)
    m, se = _origin_estimate(light)
    assert abs(m - KD / math.pi * E) < 4.5 * se + 1e-6 * E and se < 0.01 * m   # half its side faces away


def test_the_bsdf_at_normal_incidence_reflects_ks_with_either_lobe():
    """docs/model.md §3: the lobes are normalised so that at normal incidence the specular albedo is ks."""
    N = np.array([0.0, 0.0, 1.0])
    k = 20000
    th = (np.arange(k) + 0.5) / k * math.pi / 2
    for lobe in ("phong", "blinn"):
        for n in (1.0, 10.0, 200.0):
            m = Material(kd=(0.0, 0.0, 0.0), ks=(0.8, 0.8, 0.8), exponent=n, lobe=lobe)
            wi = np.stack([np.sin(th), np.zeros(k), np.cos(th)], axis=1)
            f = phong_f(m, N, N, wi)[:, 0]
            albedo = np.sum(f * np.cos(th) * np.sin(th)) * (math.pi / 2 / k) * 2 * math.pi
            assert abs(albedo - 0.8) < 1e-5, (lobe, n, albedo)
    m = Material(kd=(0.7, 0.7, 0.7), ks=(0.6, 0.0, 0.0), exponent=5.0)
    f = phong_f(m, N, N, np.array([0.0, 0.0, 1.0]))
    # kd + ks > 1 in red: both scaled by 1 / 1.3 there (docs/model.md §3)
    assert np.allclose(f, [(0.7 / math.pi + 0.6 * 7 / (2 * math.pi)) / 1.3, 0.7 / math.pi, 0.7 / math.pi])
    assert not phong_f(m, N, N, np.array([0.0, 0.6, -0.8])).any()


def test_the_dome_lookup_is_the_references(tmp_path):
    from PIL import Image
    from scenecompiler.reference.environment import environment_lookup
    rng = np.random.default_rng(2)
    img = (rng.random((9, 16, 3)) * 255).astype(np.uint8)
    path = str(tmp_path / "dome.png")
    Image.fromarray(img).save(path)
    c, s = math.cos(0.4), math.sin(0.4)
    env = Environment("/Dome", path, scale=(1.5, 1.0, 0.5), to_world=((c, 0, s), (0, 1, 0), (-s, 0, c)))
    w = rng.normal(size=(500, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    assert np.allclose(environment_radiance(env, w), environment_lookup(env, w), rtol=1e-12, atol=1e-12)
    raw = replace(env, color_space="raw")
    assert np.allclose(environment_radiance(raw, w), environment_lookup(raw, w), rtol=1e-12, atol=1e-12)


def test_an_occluder_the_first_samples_miss_does_not_decide_a_pixel():
    """A floor under a constant dome, a small ball high above: it hides pi L sin^2(alpha) cos(theta) of the
    floor's irradiance E = pi L (the sphere-light formula), so L_o = kd L (1 - sin^2(alpha) cos(theta)).
    Render and reference both give that; the arbiter must agree with both.  Cosine-weighted samples meet
    the ball with a probability of about sin^2(alpha) = 1.6%, so a first round of 16 samples usually
    misses it: a zero sample variance there is no exact value (docs/arbiter.md, the rule of three)."""
    from scenecompiler.arbiter import arbitrate
    from scenecompiler.model import Sphere
    c, r, L = np.array([1.5, 0.0, 2.0]), 0.32, 1.0
    cam = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
                 ortho_width=0.4, ortho_height=0.4, width=4, height=4)
    ball = Sphere("/Ball", tuple(c), r, Material(kd=(0.0, 0.0, 0.0)))
    sc = Scene(camera=cam, shapes=(FLOOR, ball), lights=(), light_model=LightModel(mode="physical", ambient=(L, L, L)))
    px = prepare(sc, *np.divmod(np.arange(16), 4))
    assert not np.any(px.shape == 1)   # every pixel sees the floor beside the ball
    v = c - px.position
    d = np.linalg.norm(v, axis=1)
    want = KD * L * (1.0 - (r / d) ** 2 * v[:, 2] / d)
    img = np.repeat(want.reshape(4, 4, 1), 3, axis=2)
    res = arbitrate(sc, img, img, np.ones((4, 4)), tol=1e-4, max_pixels=16, seconds=60.0, max_samples=1 << 14)
    assert res.verdict == "agree" and res.counts["agree"] >= 14 and not res.counts["neither"], res.counts


def test_a_nan_render_is_the_renderers_fault_even_at_tol_0():
    from scenecompiler.arbiter import arbitrate
    light = Light("/P", "point", color=(2.0, 2.0, 2.0), position=(0.0, 0.0, 1.5))
    cam = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
                 ortho_width=2.0, ortho_height=2.0, width=2, height=2)
    sc = Scene(camera=cam, shapes=(FLOOR,), lights=(light,), light_model=LightModel(mode="physical"))
    px = prepare(sc, *np.divmod(np.arange(4), 2))
    ref = px.exact.reshape(2, 2, 3)
    render = ref.astype(np.float32).astype(np.float64)   # float32 rounding only
    render[0, 1] = np.nan
    res = arbitrate(sc, render, ref, np.ones((2, 2)), tol=0.0)
    by = {(p["x"], p["y"]): p["verdict"] for p in res.pixels}
    assert by[(1, 0)] == "renderer" and [v for k, v in by.items() if k != (1, 0)] == ["agree"] * 3


@pytest.mark.parametrize("exponent, tilt", [(200.0, 0.0), (0.0, 0.0), (0.0, 60.0)])
def test_a_glossy_floor_under_a_dome_reflects_kd_plus_ks(exponent, tilt):
    """A constant dome over an unoccluded floor: L_o = L (kd + ks) where the Phong lobe's albedo is ks
    (docs/model.md §3): seen along the normal (R = N) for any n, and from any direction for n = 0 (a lobe
    of x^0 = 1, f = ks / pi).  The dome is sampled from the cosine and the lobe about R, whose samples
    lie in R's hemisphere only (seen at 60 degrees that is not N's)."""
    L = 0.8
    glossy = replace(FLOOR, material=Material(kd=(0.3, 0.3, 0.3), ks=(0.6, 0.6, 0.6), exponent=exponent))
    t = math.radians(tilt)
    cam = Camera(position=(0.0, -5.0 * math.sin(t), 5.0 * math.cos(t)), forward=(0.0, math.sin(t), -math.cos(t)),
                 up=(0.0, math.cos(t), math.sin(t)), projection="orthographic", ortho_width=1.0, ortho_height=1.0,
                 width=2, height=2)
    sc = Scene(camera=cam, shapes=(glossy,), lights=(), light_model=LightModel(mode="physical", ambient=(L, L, L)))
    px = prepare(sc, *np.divmod(np.arange(4), 2))
    n = 1 << 15
    s1, s2 = sample(sc, px, n, np.random.default_rng(4))
    m = s1[:, 0] / n
    se = np.sqrt(np.maximum(s2[:, 0] / n - m * m, 0.0) / (n - 1))
    assert np.all(np.abs(m - L * 0.9) < 4.5 * se) and np.all(se < 0.005 * L * 0.9), (m, se)


@pytest.mark.parametrize("L", [1e-6, 1.0])
def test_a_gap_under_the_floor_is_below_the_arbiters_resolution(L):
    """A render 20% too bright by the constant dome's closed form beside a ball: at L = 1 the arbiter names
    the renderer; at L = 1e-6 (a near-black image) every gap is under its floor (tol / 4), and it says that
    it cannot side with either, not that more samples are needed (docs/arbiter.md)."""
    from scenecompiler.arbiter import arbitrate
    from scenecompiler.model import Sphere
    c, r = np.array([1.5, 0.0, 2.0]), 0.32
    cam = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
                 ortho_width=0.4, ortho_height=0.4, width=2, height=2)
    ball = Sphere("/Ball", tuple(c), r, Material(kd=(0.0, 0.0, 0.0)))
    sc = Scene(camera=cam, shapes=(FLOOR, ball), lights=(), light_model=LightModel(mode="physical", ambient=(L, L, L)))
    px = prepare(sc, *np.divmod(np.arange(4), 2))
    v = c - px.position
    d = np.linalg.norm(v, axis=1)
    want = np.repeat((KD * L * (1.0 - (r / d) ** 2 * v[:, 2] / d)).reshape(2, 2, 1), 3, axis=2)
    res = arbitrate(sc, 1.2 * want, want, np.full((2, 2), 2.0), tol=1e-4, seconds=60.0, max_samples=1 << 12)
    if L == 1.0:
        assert res.verdict == "renderer", res.counts
    else:
        assert res.verdict == "undecided" and "below its resolution" in res.words, res.notes
        assert any(n.startswith("below the arbiter's resolution") for n in res.notes)
