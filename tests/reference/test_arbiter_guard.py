"""The arbiter blames no side on a scene with a feature it does not model (scenecompiler/arbiter/coverage.py,
docs/arbiter.md "What it leaves undecided"): its verdict is undecided and its notes name the feature."""
from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from scenecompiler.arbiter import arbitrate
from scenecompiler.model import AreaSource, Camera, Light, LightModel, Material, Rectangle, Scene, Texture
from helpers.paths import ROOT  # noqa: E402

KD = 0.5
FLOOR = Rectangle("/Floor", (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (0.0, 10.0, 0.0), Material(kd=(KD, KD, KD)))
CAM = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
             ortho_width=4.0, ortho_height=4.0, width=8, height=8)
POINT = Light("/P", "point", color=(2.0, 2.0, 2.0), position=(0.3, 0.2, 1.5))
RECT = Light("/R", "point", position=(0.0, 0.0, 1.0),
             area=AreaSource("rect", (3.0, 3.0, 3.0), ((1.0, 0, 0, 0), (0, 1.0, 0, 0), (0, 0, 1.0, 1.0), (0, 0, 0, 1.0)),
                             width=0.5, height=0.5))   # 1 m above the floor, emitting along its -Z: down
IES = os.path.join(ROOT, "scenes_usd", "ies", "batwing.ies")


def _point_images() -> tuple[np.ndarray, np.ndarray]:
    """(render, reference): the reference the closed form kd/pi I cos / d^2 at pixel centres, the render 1.5 x it."""
    j, i = np.mgrid[0:8, 0:8]
    p = np.stack([-2 + (i + 0.5) * 0.5, 2 - (j + 0.5) * 0.5, np.zeros((8, 8))], axis=-1)
    d = np.asarray(POINT.position) - p
    r = np.linalg.norm(d, axis=-1)
    ref = KD / math.pi * 2.0 * (d[..., 2] / r ** 3)[..., None] * np.ones(3)
    return 1.5 * ref, ref


def _arbitrate(light: Light, render, reference):
    sc = Scene(camera=CAM, shapes=(FLOOR,), lights=(light,), light_model=LightModel(mode="physical"))
    score = np.zeros((8, 8))
    score[[1, 3, 6], [2, 5, 4]] = 10.0
    return arbitrate(sc, render, reference, score, tol=1e-4, max_pixels=3, seconds=20.0)


@pytest.mark.parametrize("feature, change", [
    # a type A file: the model holds its name and no table (docs/ies.md)
    ("IES profiles of photometric type A", lambda l: replace(l, ies_file=IES, ies=None)),
])
def test_an_unmodelled_feature_of_a_point_light_leaves_the_verdict_undecided(feature, change):
    render, ref = _point_images()
    assert _arbitrate(POINT, render, ref).verdict == "renderer"   # the same images, the plain light: blamed
    res = _arbitrate(change(POINT), render, ref)
    assert res.verdict == "undecided", res.counts
    assert res.counts["undecided"] == 3 and not any(res.counts[k] for k in ("renderer", "reference", "neither"))
    note = f"the arbiter does not model {feature}"
    assert any(n.startswith(note) for n in res.notes) and note in res.summary()
    assert any(n.startswith(note) for n in res.to_dict()["notes"])


def test_a_rect_light_textured_by_an_exr_image_leaves_the_verdict_undecided():
    far = np.full((8, 8, 3), 10.0), np.full((8, 8, 3), 20.0)   # both far above what a 3-nit 0.25 m^2 light gives
    assert _arbitrate(RECT, *far).verdict == "neither"
    tex = Texture("/nowhere/panel.exr")   # an EXR image: the arbiter has no reader for it, and stops before reading
    res = _arbitrate(replace(RECT, area=replace(RECT.area, texture=tex)), *far)
    assert res.verdict == "undecided" and res.counts["neither"] == 0, res.counts
    assert any(n.startswith("the arbiter does not model textured RectLights of EXR or HDR images") for n in res.notes)
