"""The constant dome's closed forms (scenecompiler/reference/dome_fast.py, docs/model.md §6) against
brute-force integration over the hemisphere written here: a fine midpoint grid in (theta, phi)
about N with the shadow rays traced by the test's own ray-sphere and ray-square tests.

Scene: a unit sphere at (0, 1, 0) over an 8 x 8 m floor y = 0 under a dome of radiance 1 (the
default scene's geometry)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.model import Rectangle, Sphere
from scenecompiler.reference import area, dome_fast

C, RAD = np.array([0.0, 1.0, 0.0]), 1.0


def _hemisphere_grid(N: np.ndarray, m: int):
    """Directions (M, 3) and solid-angle weights (M,) of a midpoint grid over N's hemisphere."""
    th = (np.arange(m) + 0.5) * (0.5 * math.pi / m)
    ph = (np.arange(2 * m) + 0.5) * (math.pi / m)
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    CT, ST = np.cos(TH), np.sin(TH)
    a = np.array([1.0, 0.0, 0.0]) if abs(N[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(N, a)
    x /= np.linalg.norm(x)
    y = np.cross(N, x)
    w = (ST * np.cos(PH))[..., None] * x + (ST * np.sin(PH))[..., None] * y + CT[..., None] * N
    return w.reshape(-1, 3), (ST * (0.5 * math.pi / m) * (math.pi / m)).ravel()


def _visible(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The dome seen from p along w: misses the sphere and the floor square |x|, |z| <= 4 at y = 0."""
    oc = p - C
    b = w @ oc
    disc = b * b - (oc @ oc - RAD * RAD)
    t_far = -b + np.sqrt(np.maximum(disc, 0.0))
    hit_sphere = (disc > 0) & (t_far > 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -p[1] / w[:, 1]
    q = p + np.where(np.isfinite(t), t, 0.0)[:, None] * w
    hit_floor = (t > 1e-9) & (np.abs(q[:, 0]) <= 4) & (np.abs(q[:, 2]) <= 4)
    return ~(hit_sphere | hit_floor)


def _brute(p, N, wo, n, m=700):
    """(D, S) of docs/model.md §6's dome integrals by the grid (Phong lobe, 0^0 = 1)."""
    w, dw = _hemisphere_grid(N, m)
    V = _visible(p, w)
    cos = w @ N
    R = 2.0 * (N @ wo) * N - wo
    lobe = np.power(np.clip(w @ R, 0.0, 1.0), n)
    return float(np.sum(cos * V * dw)), float(np.sum(lobe * cos * V * dw))


@pytest.mark.parametrize("a", [1.0, 0.8, 0.3, 0.05])
@pytest.mark.parametrize("n", [0.0, 1.0, 10.0, 50.0, 500.0])
@pytest.mark.slow
def test_hemisphere_specular_against_a_grid(a, n):
    N = np.array([0.0, 0.0, 1.0])
    wo = np.array([math.sqrt(1 - a * a), 0.0, a])
    w, dw = _hemisphere_grid(N, 1500 if n >= 50 else 600)
    R = 2.0 * a * N - wo
    want = float(np.sum(np.power(np.clip(w @ R, 0.0, 1.0), n) * (w @ N) * dw))
    got = float(dome_fast.hemisphere_specular(np.array([a]), np.array([n]))[0])
    assert got == pytest.approx(want, rel=2e-3, abs=1e-7)
    if n == 0:
        assert got == math.pi


def _shading(P, N, wo, kd, ks, n):
    k = P.shape[0]
    return area.Shading(P=P, N=N, wo=wo, front=np.ones(k, bool), kd=np.full((k, 3), kd),
                        ks=np.full((k, 3), ks), n=np.full(k, n), blinn=np.zeros(k, bool),
                        norm=np.full(k, (n + 2) / (2 * math.pi)))


def _points():
    """Floor points around the sphere's contact and sphere points all round, with their normals and
    view directions toward a camera at (0, 2.2, 7)."""
    P, N = [], []
    for x, z in [(0.3, 0.2), (1.2, -0.5), (2.5, 1.0), (-0.7, 0.9)]:
        P.append([x, 0.0, z])
        N.append([0.0, 1.0, 0.0])
    for th, ph in [(2.6, 0.3), (2.0, 1.2), (1.2, 0.1), (0.4, 1.0), (2.9, -0.4)]:
        d = np.array([math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)])
        P.append(C + RAD * d)
        N.append(d)
    P, N = np.array(P), np.array(N)
    wo = np.array([0.0, 2.2, 7.0]) - P
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    keep = np.einsum("ki,ki->k", N, wo) > 0.05
    return P[keep], N[keep], wo[keep]


class _Scene:
    shapes = (Sphere("/Ball", tuple(C), RAD),
              Rectangle("/Floor", (0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 0.0, 4.0)))


@pytest.mark.parametrize("n", [1.0, 20.0, 50.0])
@pytest.mark.slow
def test_constant_dome_over_a_sphere_and_a_floor_against_brute_force(n):
    P, N, wo = _points()
    kd, ks = 0.5, 0.4
    src = area.Source("/Dome", "dome", (1.0, 1.0, 1.0))
    done, Lo, err = dome_fast.constant_dome(_Scene(), _shading(P, N, wo, kd, ks, n), src, [], eps=1e-7,
                                            order=8, signed=False)
    assert done.all()  # one occluder above every horizon: all closed forms
    for i in range(P.shape[0]):
        D, S = _brute(P[i], N[i], wo[i], n)
        want = kd / math.pi * D + ks * (n + 2) / (2 * math.pi) * S
        # the grid's own error at the shadow outline is ~1e-4 of the answer; the estimate adds the rest
        assert Lo[i, 0] == pytest.approx(want, abs=3e-4 * want + err[i, 0] + 1e-6), (i, Lo[i, 0], want, err[i, 0])


def test_overlapping_occluders_go_to_the_general_rule():
    # a point on a wall x = -3 facing +X sees the sphere in front of the floor: the caps overlap
    P = np.array([[-3.0, 0.6, 0.0], [0.3, 0.0, 0.2]])
    N = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    wo = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    src = area.Source("/Dome", "dome", (1.0, 1.0, 1.0))
    done, _, _ = dome_fast.constant_dome(_Scene(), _shading(P, N, wo, 0.5, 0.0, 1.0), src, [], eps=1e-7,
                                         order=8, signed=False)
    assert list(done) == [False, True]


def test_closed_dome_agrees_with_the_quadrature_within_its_estimate():
    P, N, wo = _points()
    sh = _shading(P, N, wo, 0.5, 0.4, 20.0)
    scene = type("S", (), {"shapes": _Scene.shapes, "light_model": None})()
    src = [area.Source("/Dome", "dome", (1.0, 1.0, 1.0))]
    fast, e_fast = area.direct(scene, sh, eps=1e-7, order=8, srcs=src)
    slow, e_slow = area.direct(scene, sh, eps=1e-7, order=32, srcs=src, closed_dome=False)
    assert np.all(np.abs(fast - slow) <= e_fast + e_slow + 2e-5)


@pytest.mark.xfail(strict=True, reason="the lobe's rule (specular_lobe._lobe_specular, shared with the general "
                   "quadrature) gives 0.1215 at orders 8 and 16 where the horizon cuts this grazing lobe; "
                   "the truth is 0.1207, so its n-vs-2n estimate does not bound the error here")
def test_grazing_lobe_cut_by_the_horizon_over_the_floor():
    th, ph = 1.6, 2.0                                   # N.y = -0.03: the floor at the horizon
    d = np.array([math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)])
    P, N = (C + RAD * d)[None], d[None]
    wo = np.array([0.0, 2.2, 7.0]) - P
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    src = area.Source("/Dome", "dome", (1.0, 1.0, 1.0))
    _, Lo, err = dome_fast.constant_dome(_Scene(), _shading(P, N, wo, 0.5, 0.4, 20.0), src, [], eps=1e-7,
                                         order=8, signed=False)
    D, S = _brute(P[0], N[0], wo[0], 20.0)
    want = 0.5 / math.pi * D + 0.4 * 22.0 / (2 * math.pi) * S
    assert Lo[0, 0] == pytest.approx(want, abs=3e-4 * want + err[0, 0] + 1e-6)
