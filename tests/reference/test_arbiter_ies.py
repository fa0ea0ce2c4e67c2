"""The arbiter's own IES lookup (scenecompiler/arbiter/ies_lookup.py; docs/model.md §4.2, docs/ies.md) against
tables whose factor is known in closed form: bilinear values, the horizontal folds, angleScale, the
mean intensity of normalize, and a point light's direct light through the estimate."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.arbiter.estimate import prepare
from scenecompiler.arbiter.ies_lookup import ies_factor, ies_mean
from scenecompiler.ies import IESProfile, IESShaping
from scenecompiler.model import Camera, Light, LightModel, Material, Rectangle, Scene

I0 = 100.0


def _profile(vertical, horizontal, candela) -> IESProfile:
    return IESProfile("<test>", "LM-63-2002", 1, np.asarray(vertical, float), np.asarray(horizontal, float),
                      np.asarray(candela, float))


# I(theta) = I0 (1 - theta / 90) on [0, 90], 0 beyond: mean = (I0 / 2)(1 - 2 / pi)
LINEAR = _profile([0.0, 90.0], [0.0], [[I0, 0.0]])


def _dir(theta_deg: float, phi_deg: float) -> np.ndarray:
    """The world direction at vertical angle theta (0 along -Z) and horizontal phi (0 along +X): identity frame."""
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), -math.cos(t)])


@pytest.mark.parametrize("theta", [0.0, 17.0, 45.0, 89.0, 120.0])
def test_an_axial_linear_profile_and_its_mean(theta):
    s = IESShaping(LINEAR)
    want = I0 * max(0.0, 1 - theta / 90.0)
    assert ies_factor(s, _dir(theta, 33.0)) == pytest.approx(want, rel=1e-12, abs=1e-12)
    mean = I0 / 2 * (1 - 2 / math.pi)
    assert ies_mean(s) == pytest.approx(mean, rel=1e-12)
    assert ies_factor(replace(s, normalize=True), _dir(theta, 0.0)) == pytest.approx(want / mean, rel=1e-12, abs=1e-12)


def test_angle_scale_scales_about_vertical_180():
    """theta' = 180 - (180 - theta) / (1 + s): s = 0.5 takes theta = 60 to 100, 150 to 160."""
    prof = _profile([0.0, 180.0], [0.0], [[0.0, 180.0]])   # I(theta') = theta'
    s = IESShaping(prof, angle_scale=0.5)
    assert ies_factor(s, _dir(60.0, 0.0)) == pytest.approx(100.0, rel=1e-12)
    assert ies_factor(s, _dir(150.0, 0.0)) == pytest.approx(160.0, rel=1e-12)


@pytest.mark.parametrize("horizontal, phi, want", [
    ([0.0, 90.0], 135.0, 0.5),          # quadrants: 135 -> 45
    ([0.0, 90.0], 300.0, 60.0 / 90.0),  # 300 -> 60
    ([0.0, 180.0], 300.0, 60.0 / 180.0),  # bilateral: 300 -> 60
    ([90.0, 270.0], 45.0, 45.0 / 180.0),  # about the 90-270 plane: 45 -> 135
    ([90.0, 270.0], 315.0, 135.0 / 180.0),  # 315 -> 225
    ([0.0, 120.0], 240.0, 0.5),         # 0..120 closed to 360 by the values at 0: halfway from 120 to 360
])
def test_the_horizontal_angle_is_folded_by_the_symmetry(horizontal, phi, want):
    """I = 0 at the first horizontal angle, 1 at the last (constant in theta), so I is the fraction along them."""
    s = IESShaping(_profile([0.0, 180.0], horizontal, [[0.0, 0.0], [1.0, 1.0]]))
    assert ies_factor(s, _dir(70.0, phi)) == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_a_point_light_with_a_profile_lights_the_floor_by_it():
    kd = 0.5
    floor = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(kd, kd, kd)))
    cam = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
                 ortho_width=4.0, ortho_height=4.0, width=8, height=8)
    light = Light("/P", "point", color=(0.02, 0.01, 0.03), position=(0.3, 0.2, 1.5), ies_file="<test>",
                  ies=IESShaping(LINEAR))
    sc = Scene(camera=cam, shapes=(floor,), lights=(light,), light_model=LightModel(mode="physical"))
    px = prepare(sc, np.array([0, 3, 5, 7]), np.array([1, 4, 2, 6]))
    d = np.asarray(light.position) - px.position
    r = np.linalg.norm(d, axis=1)
    theta = np.degrees(np.arccos(d[:, 2] / r))
    want = kd / math.pi * np.asarray(light.color) * (I0 * (1 - theta / 90) * d[:, 2] / r ** 3)[:, None]
    assert np.allclose(px.exact, want, rtol=1e-12, atol=0)
