"""A convex polyhedron under a constant dome (scenecompiler/reference/dome_fast.py, docs/model.md §6):
the closed form over the faces turned toward the point against brute-force integration over the
hemisphere written here (a midpoint grid, shadow rays by the test's own slab test of the box, ray-sphere
and ray-square tests).

Scene: scenes_usd/lecture/13_display_color.usda's geometry: a 1.4 m box turned 30 degrees about Y on an
8 x 8 m floor y = 0, a unit ball at (-1.2, 1, 0), dome radiance 1."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.model import Rectangle, Sphere, TriangleMesh
from scenecompiler.reference import area, dome_fast

BOX_C, BOX_H, TURN = np.array([1.4, 0.7, 0.0]), 0.7, math.radians(30.0)
BALL_C, BALL_R = np.array([-1.2, 1.0, 0.0]), 1.0
_ROT = np.array([[math.cos(TURN), 0.0, math.sin(TURN)], [0.0, 1.0, 0.0], [-math.sin(TURN), 0.0, math.cos(TURN)]])

# the 6 faces of the unit cube [-1, 1]^3, corners counter-clockwise seen from outside
_FACES = [((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)), ((-1, -1, -1), (-1, -1, 1), (-1, 1, 1), (-1, 1, -1)),
          ((-1, 1, -1), (-1, 1, 1), (1, 1, 1), (1, 1, -1)), ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)),
          ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)), ((-1, -1, -1), (-1, 1, -1), (1, 1, -1), (1, -1, -1))]


def _box(inward: bool = False) -> TriangleMesh:
    pos, idx = [], []
    for f in _FACES:
        b = len(pos)
        pos += [BOX_C + _ROT @ (BOX_H * np.array(c, float)) for c in f]
        tri = [[b, b + 1, b + 2], [b, b + 2, b + 3]]
        idx += [t[::-1] for t in tri] if inward else tri
    return TriangleMesh("/Box", np.array(pos), np.array(idx))


def _scene(box: TriangleMesh):
    return type("S", (), {"shapes": (Sphere("/Ball", tuple(BALL_C), BALL_R), box,
                                     Rectangle("/Floor", (0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 0.0, 4.0))),
                          "light_model": None})()


def _grid(N: np.ndarray, m: int):
    th = (np.arange(m) + 0.5) * (0.5 * math.pi / m)
    ph = (np.arange(2 * m) + 0.5) * (math.pi / m)
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    a = np.array([1.0, 0.0, 0.0]) if abs(N[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(N, a)
    x /= np.linalg.norm(x)
    y = np.cross(N, x)
    ST = np.sin(TH)
    w = (ST * np.cos(PH))[..., None] * x + (ST * np.sin(PH))[..., None] * y + np.cos(TH)[..., None] * N
    return w.reshape(-1, 3), (ST * (0.5 * math.pi / m) * (math.pi / m)).ravel()


def _visible(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The dome seen from p along w: misses the box (slabs in its own frame), the ball and the floor."""
    o, d = _ROT.T @ (p - BOX_C), w @ _ROT          # the box frame: [-h, h]^3
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-BOX_H - o) / d, (BOX_H - o) / d
    t_in = np.nanmax(np.minimum(t1, t2), axis=1)
    t_out = np.nanmin(np.maximum(t1, t2), axis=1)
    hit_box = (t_in < t_out) & (t_out > 1e-9) & (t_out - np.maximum(t_in, 0.0) > 1e-9)
    oc = p - BALL_C
    b = w @ oc
    disc = b * b - (oc @ oc - BALL_R * BALL_R)
    hit_ball = (disc > 0) & (-b + np.sqrt(np.maximum(disc, 0.0)) > 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -p[1] / w[:, 1]
    q = p + np.where(np.isfinite(t), t, 0.0)[:, None] * w
    hit_floor = (t > 1e-9) & (np.abs(q[:, 0]) <= 4) & (np.abs(q[:, 2]) <= 4)
    return ~(hit_box | hit_ball | hit_floor)


def _brute(p, N, wo, n, m=900):
    w, dw = _grid(N, m)
    V = _visible(p, w)
    cos = w @ N
    R = 2.0 * (N @ wo) * N - wo
    return float(np.sum(cos * V * dw)), float(np.sum(np.power(np.clip(w @ R, 0.0, 1.0), n) * cos * V * dw))


def _points():
    """Floor points beside the box and between it and the ball (where their caps are apart: elsewhere the
    ball stands behind the box and the point goes to the general rule), on its top and two side faces."""
    P, N = [], []
    for x, z in [(0.0, 0.4), (1.0, -1.8), (1.0, 3.0), (-1.5, -3.0)]:
        P.append([x, 0.0, z])
        N.append([0.0, 1.0, 0.0])
    P.append(BOX_C + _ROT @ np.array([0.2, BOX_H, -0.3]))
    N.append([0.0, 1.0, 0.0])
    for local, nl in [((BOX_H, -0.3, 0.1), (1, 0, 0)), ((0.2, 0.25, BOX_H), (0, 0, 1))]:
        P.append(BOX_C + _ROT @ np.array(local))
        N.append(_ROT @ np.array(nl, float))
    P, N = np.array(P), np.array(N)
    wo = np.array([0.0, 2.2, 7.0]) - P
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    return P, N, wo


def _shading(P, N, wo, kd, ks, n):
    k = P.shape[0]
    return area.Shading(P=P, N=N, wo=wo, front=np.ones(k, bool), kd=np.full((k, 3), kd),
                        ks=np.full((k, 3), ks), n=np.full(k, n), blinn=np.zeros(k, bool),
                        norm=np.full(k, (n + 2) / (2 * math.pi)))


@pytest.mark.parametrize("inward", [False, True])
@pytest.mark.parametrize("n", [0.0, 20.0])
def test_a_box_on_the_floor_against_brute_force(n, inward):
    P, N, wo = _points()
    kd, ks = 0.5, 0.4
    src = area.Source("/Dome", "dome", (1.0, 1.0, 1.0))
    occ = dome_fast.occluders([_box(inward)])
    assert [o.kind for o in occ] == ["convex"]
    done, Lo, err = dome_fast.constant_dome(_scene(_box(inward)), _shading(P, N, wo, kd, ks, n), src, [],
                                            eps=1e-7, order=8, signed=False)
    assert done.all()      # the ball's and the box's caps apart, or the box below the horizon
    for i in np.nonzero(done)[0]:
        D, S = _brute(P[i], N[i], wo[i], n)
        want = kd / math.pi * D + ks * (n + 2) / (2 * math.pi) * S
        # the grid's own error at two shadow outlines: up to 4e-4 of the answer (m = 900 to 3000 differ so)
        assert Lo[i, 0] == pytest.approx(want, abs=1e-3 * want + err[i, 0] + 1e-6), (i, Lo[i, 0], want)


def test_only_closed_convex_meshes_are_convex_occluders():
    box = _box()
    open_box = TriangleMesh("/Open", box.positions, box.indices[:-2])           # one face missing
    dent = box.positions.copy()
    top = np.isclose(dent[:, 1], BOX_C[1] + BOX_H)
    dent[top] -= np.array([0.0, 0.1, 0.0]) * (np.arange(len(dent))[top] % 2 == 0)[:, None]
    flipped = TriangleMesh("/Mixed", box.positions, np.concatenate([box.indices[:2, ::-1], box.indices[2:]]))
    kinds = [o.kind for o in dome_fast.occluders([box, open_box, TriangleMesh("/Dent", dent, box.indices),
                                                  flipped])]
    assert kinds == ["convex", "other", "other", "other"]
