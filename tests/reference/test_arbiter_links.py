"""Light and shadow linking in the arbiter (docs/model.md §4.2): a light adds nothing to a shape outside its
light link; only the shapes of its shadow link shadow it.  Expected values: the closed form
kd/pi I cos / d^2 of a point light, or 0."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.arbiter.estimate import prepare, sample
from scenecompiler.model import AreaSource, Camera, Light, LightModel, Material, Rectangle, Scene, Sphere

KD = 0.5
FLOOR = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(KD, KD, KD)))
# halfway from the light to the floor point (0.25, 0.25, 0) that pixel (3, 4) sees, off that pixel's ray
BALL = Sphere("/Ball", (0.75, 0.25, 0.75), 0.15, Material(kd=(KD, KD, KD)))
CAM = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
             ortho_width=4.0, ortho_height=4.0, width=8, height=8)
LIGHT = Light("/P", "point", color=(2.0, 2.0, 2.0), position=(1.25, 0.25, 1.5))


def _exact(light: Light) -> float:
    sc = Scene(camera=CAM, shapes=(FLOOR, BALL), lights=(light,), light_model=LightModel(mode="physical"))
    px = prepare(sc, np.array([3]), np.array([4]))
    assert px.shape[0] == 0 and np.allclose(px.position[0], (0.25, 0.25, 0.0))
    return float(px.exact[0, 0])


def _unshadowed() -> float:
    d = np.asarray(LIGHT.position) - (0.25, 0.25, 0.0)
    r = np.linalg.norm(d)
    return KD / math.pi * 2.0 * d[2] / r ** 3


@pytest.mark.parametrize("link, lit", [(None, True), (frozenset({0}), True), (frozenset(), False),
                                       (frozenset({1}), False)])
def test_a_point_light_lights_only_the_shapes_of_its_light_link(link, lit):
    got = _exact(replace(LIGHT, light_link=link, shadow_link=frozenset()))
    assert got == pytest.approx(_unshadowed() if lit else 0.0, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("link, shadowed", [(None, True), (frozenset({1}), True), (frozenset(), False),
                                            (frozenset({0}), False)])
def test_only_the_shapes_of_the_shadow_link_shadow_a_light(link, shadowed):
    got = _exact(replace(LIGHT, shadow_link=link))
    assert got == pytest.approx(0.0 if shadowed else _unshadowed(), rel=1e-12, abs=0.0)


def test_an_area_light_outside_its_light_link_adds_nothing():
    rect = Light("/R", "point", position=(0.0, 0.0, 1.0), light_link=frozenset({1}),
                 area=AreaSource("rect", (3.0, 3.0, 3.0), ((1.0, 0, 0, 0), (0, 1.0, 0, 0), (0, 0, 1.0, 1.0),
                                                           (0, 0, 0, 1.0)), width=0.3, height=0.3))
    for link, lit in ((frozenset({1}), False), (None, True)):
        sc = Scene(camera=CAM, shapes=(FLOOR, BALL), lights=(replace(rect, light_link=link),),
                   light_model=LightModel(mode="physical"))
        px = prepare(sc, np.array([3]), np.array([4]))
        assert px.shape[0] == 0
        s1, _ = sample(sc, px, 256, np.random.default_rng(2))
        assert (s1[0, 0] > 0) == lit
