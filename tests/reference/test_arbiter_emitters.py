"""The arbiter's emissive surfaces (scenecompiler/arbiter/emitters.py, docs/model.md §4.2 and §6) against
closed forms: Lambert's polygon formula for a square or a mesh, the cone of a sphere; emitting sides
one- and two-sided."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.arbiter.estimate import prepare, sample
from scenecompiler.model import Camera, LightModel, Material, Rectangle, Scene, Sphere, TriangleMesh

from helpers.lambert import polygon_irradiance

KD = 0.5
FLOOR = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(KD, KD, KD)))
# looking straight down at [-2, 2]^2: every pixel's ray meets the floor; the emitters lie outside the view
CAM = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
             ortho_width=4.0, ortho_height=4.0, width=8, height=8)
ROWS, COLS = np.array([0, 3, 5, 7, 2]), np.array([1, 4, 2, 6, 7])
E = (1.5, 1.0, 0.5)
GLOW = Material(kd=(0.0, 0.0, 0.0), emission=E)
# a 0.7 x 1.0 square at x = 3 facing (-1, 0, -1) / sqrt 2, toward the floor under the camera
C = np.array([3.0, 0.0, 1.0])
U = np.array([1.0, 0.0, -1.0]) / math.sqrt(2) * 0.35
V = np.array([0.0, -0.5, 0.0])
CORNERS = np.array([C - U - V, C + U - V, C + U + V, C - U + V])   # counter-clockwise seen from the front


def _scene(emitter, two_sided: bool = False) -> Scene:
    return Scene(camera=CAM, shapes=(FLOOR, emitter), lights=(),
                 light_model=LightModel(mode="physical", two_sided=two_sided))


def _estimate(scene: Scene, n: int = 1 << 15, seed: int = 5):
    px = prepare(scene, ROWS, COLS)
    assert np.all(px.shape == 0)
    s1, s2 = sample(scene, px, n, np.random.default_rng(seed))
    mean = s1 / n
    se = np.sqrt(np.maximum(s2 / n - mean * mean, 0.0) / (n - 1))
    return px, px.exact + mean, se


def _square_mesh(flip: bool) -> TriangleMesh:
    """The square as three triangles of unequal area (a vertex a quarter along one edge)."""
    m = CORNERS[0] + 0.25 * (CORNERS[1] - CORNERS[0])
    P = np.vstack([CORNERS, m])
    F = np.array([[0, 4, 3], [4, 1, 2], [4, 2, 3]])
    return TriangleMesh("/Glow", P, F[:, ::-1] if flip else F, material=GLOW)


def _want(px) -> np.ndarray:
    up = np.array([0.0, 0.0, 1.0])
    return np.array([[KD / math.pi * e * polygon_irradiance(p, up, CORNERS) for e in E] for p in px.position])


@pytest.mark.parametrize("shape", ["rect", "mesh"])
def test_an_emissive_square_gives_lamberts_polygon_formula(shape):
    em = Rectangle("/Glow", tuple(C), tuple(U), tuple(V), GLOW) if shape == "rect" else _square_mesh(False)
    px, est, se = _estimate(_scene(em))
    want = _want(px)
    assert np.all(want > 1e-4) and np.all(se < 0.01 * want)
    assert np.all(np.abs(est - want) < 4.5 * se), (est, want, se)


@pytest.mark.parametrize("shape", ["rect", "mesh"])
def test_an_emissive_squares_back_emits_only_in_a_two_sided_scene(shape):
    """Facing away from the floor: nothing one-sided (docs/model.md §6), the same light two-sided."""
    em = Rectangle("/Glow", tuple(C), tuple(-U), tuple(V), GLOW) if shape == "rect" else _square_mesh(True)
    _, est, se = _estimate(_scene(em), n=1 << 10)
    assert not est.any() and not se.any()
    px, est, se = _estimate(_scene(em, two_sided=True))
    want = _want(px)
    assert np.all(se < 0.01 * want) and np.all(np.abs(est - want) < 4.5 * se), (est, want, se)


@pytest.mark.parametrize("two_sided", [False, True])
def test_an_emissive_sphere_gives_its_cone_closed_form(two_sided):
    """A sphere wholly above the floor: E = pi e (r / d)^2 cos(theta), so L_o = kd e (r / d)^2 cos(theta)
    (two-sided too: a sphere emits from its outside only)."""
    c, r = np.array([3.0, 0.5, 1.2]), 0.4
    px, est, se = _estimate(_scene(Sphere("/Ball", tuple(c), r, GLOW), two_sided))
    v = c - px.position
    d = np.linalg.norm(v, axis=1)
    want = KD * np.asarray(E) * ((r / d) ** 2 * v[:, 2] / d)[:, None]
    assert np.all(se < 0.01 * want)
    assert np.all(np.abs(est - want) < 4.5 * se), (est, want, se)


def test_a_lone_planar_emissive_shape_lights_nothing_and_a_sphere_not_itself():
    """docs/model.md §4.2: a sphere does not light itself (points on it get no emitted light from it)."""
    ball = Sphere("/Ball", (0.0, 0.0, 0.0), 1.0, Material(kd=(KD, KD, KD), emission=E))
    sc = Scene(camera=CAM, shapes=(ball, Sphere("/Far", (40.0, 0.0, 0.0), 0.1, Material(kd=(KD,) * 3))),
               lights=(), light_model=LightModel(mode="physical", two_sided=True))
    px = prepare(sc, np.array([3, 4]), np.array([3, 4]))
    assert np.all(px.shape == 0)
    s1, _ = sample(sc, px, 256, np.random.default_rng(0))
    assert np.allclose(px.exact, E) and not s1.any()


def test_a_big_emissive_triangle_a_few_millimetres_above_the_floor_is_estimated_tightly():
    """A 4 m emissive triangle 4 mm above the floor under the camera (facing it): E = L * (nearly pi) at the
    pixels under it, by Lambert's formula.  Area samples alone find the light near the point in ~1 of
    10^5 draws (a heavy tail: a mean far below the truth with a small standard error); with cosine
    samples combined (emitters._mesh_mis) the estimate is tight and right (physical fuzz seed 3604377567,
    cases 1552 and 1851: a fan mesh passing 4 mm from its own points)."""
    h = 0.004
    tri = np.array([[-2.5, -2.5, h], [2.5, -2.5, h], [0.0, 3.0, h]])[:, :]
    em = TriangleMesh("/Glow", tri, np.array([[0, 2, 1]]), material=GLOW)   # wound to face -Z
    from dataclasses import replace
    # the camera between the two, looking down at the floor (its near plane under 1 mm)
    cam = replace(CAM, position=(0.0, 0.0, 0.5 * h), near=1e-5, ortho_width=1.0, ortho_height=1.0)
    scene = replace(_scene(em), camera=cam)
    px, est, se = _estimate(scene, n=1 << 12)
    up = np.array([0.0, 0.0, 1.0])
    want = np.array([[KD / math.pi * e * polygon_irradiance(p, up, tri) for e in E] for p in px.position])
    assert np.all(want[:, 0] > 0.9 * KD * E[0])   # nearly the whole hemisphere
    assert np.all(np.abs(est - want) < 4.5 * se + 1e-9), (est / want)
    assert np.all(se < 0.025 * want)   # half the samples are cosine ones, each carrying 2x: se ~ 1/sqrt(n)
    # area samples alone (the arbiter before): the same number of them is far below, inside its own se
    from scenecompiler.arbiter.emitters import sample_emitter
    from scenecompiler.arbiter.estimate import _reflected
    idx = np.arange(px.rows.size)
    a = _reflected(scene, px, idx, sample_emitter(scene, 1, px.position, 1 << 12, np.random.default_rng(5),
                                                   px.shape == 1))[..., 0]
    a_mean, a_se = a.mean(axis=1), a.std(axis=1, ddof=1) / math.sqrt(a.shape[1])
    assert np.all(np.abs(a_mean - want[:, 0]) > 4.5 * a_se), (a_mean / want[:, 0], a_se)
