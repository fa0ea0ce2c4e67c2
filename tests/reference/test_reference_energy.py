"""The physical reference's energy rule (docs/model.md §3): kd, ks scaled by 1/(kd + ks) where the sum exceeds 1.

Expectations are closed forms written here: a point light of intensity C straight above a point on
a plane (N = +Z, d = 1), the camera either far off the mirror direction (diffuse only) or on it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.model import Camera, Light, LightModel, Material, Rectangle, Scene
from scenecompiler.reference import shade_points

KD = (0.8, 0.3, 0.2)
KS = (0.6, 0.6, 0.6)
N_EXP = 50.0


def _scene(cam_pos) -> Scene:
    mat = Material(name="m", kd=KD, ks=KS, exponent=N_EXP)
    plane = Rectangle("/Plane", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), mat)
    cam_pos = np.asarray(cam_pos, float)
    fwd = -cam_pos / np.linalg.norm(cam_pos)
    up = np.cross(np.cross(fwd, (0.0, 1.0, 0.0)), fwd)
    cam = Camera(position=tuple(cam_pos), forward=tuple(fwd), up=tuple(up / np.linalg.norm(up)), width=4, height=4)
    light = Light("/L", "point", color=(2.0, 2.0, 2.0), position=(0.0, 0.0, 1.0))
    return Scene(camera=cam, shapes=(plane,), lights=(light,), light_model=LightModel(mode="physical"))


def _expected(spec_cos: float) -> np.ndarray:
    kd, ks = np.array(KD), np.array(KS)
    s = np.where(kd + ks > 1.0, 1.0 / (kd + ks), 1.0)
    f = kd * s / math.pi + ks * s * (N_EXP + 2.0) / (2.0 * math.pi) * spec_cos ** N_EXP
    return f * 2.0  # C / d^2 * cos = 2 / 1 * 1


@pytest.mark.parametrize("cam_pos, spec_cos", [((0.0, 0.0, 5.0), 1.0), ((5.0, 0.0, 0.5), None)])
def test_energy_rule_point_light(cam_pos, spec_cos):
    scene = _scene(cam_pos)
    out = shade_points(scene, np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.array([0]), mode="physical")[0]
    if spec_cos is None:  # R = N, wo = normalize(5, 0, 0.5): R.wo = 0.0995, (R.wo)^50 ~ 1e-50
        spec_cos = 0.5 / math.hypot(5.0, 0.5)
    exp = _expected(spec_cos)
    np.testing.assert_allclose(out, exp, rtol=1e-12)
    # the red channel (kd + ks = 1.4) is scaled, green (0.9) and blue (0.8) are not
    assert out[0] < (KD[0] / math.pi + KS[0] * (N_EXP + 2) / (2 * math.pi) * spec_cos ** N_EXP) * 2.0 / 1.3
