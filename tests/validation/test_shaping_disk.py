"""A large shaped DiskLight (radius 0.9) tilted over the floor (docs/model.md §2 ShapingAPI about the light's
-Z, §4.2): the reference against a brute-force sum over the disk written here, at floor points inside and
outside the cone measured from the disk's centre (outside it, the disk's near rim may still be inside the
cone), and the render against the reference.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from scenecompiler.reference import reference_image
from scenecompiler.usd import read_stage

from helpers.area_scenes import HEAD, KD, _xy
from helpers.usd_text import write

R = 0.9
ROT = 60.0                 # about X: the light's -Z is (0, sin 60, -cos 60)
CENTRE = np.array([0.0, 0.0, 1.0])
INTENSITY = 3.0


def _light(cone: float, soft: float, focus: float) -> str:
    return f'''def DiskLight "L" (prepend apiSchemas = ["ShapingAPI"]) {{ float inputs:radius = {R}
    float inputs:intensity = {INTENSITY}
    float inputs:shaping:cone:angle = {cone}
    float inputs:shaping:cone:softness = {soft}
    float inputs:shaping:focus = {focus}
    double3 xformOp:translate = (0, 0, 1)
    float xformOp:rotateX = {ROT}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"] }}'''


def _spot(c: np.ndarray, cone: float, soft: float, focus: float) -> np.ndarray:
    """|c|^focus (1 - smoothstep(theta; (1 - s) theta_c, theta_c)), theta = acos c (docs/model.md §2)."""
    c = np.clip(c, -1.0, 1.0)
    theta, tc = np.arccos(c), math.radians(cone)
    a = tc * (1.0 - soft)
    if tc - a > 0.0:
        t = np.clip((theta - a) / (tc - a), 0.0, 1.0)
        ramp = 1.0 - t * t * (3.0 - 2.0 * t)
    else:                                   # the hard cone, lit at theta = theta_c
        ramp = np.where(theta <= tc, 1.0, 0.0)
    return (np.abs(c) ** focus if focus else 1.0) * ramp


def _rot():
    a = math.radians(ROT)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _brute(P: np.ndarray, cone, soft, focus, m: int = 200) -> np.ndarray:
    """kd/pi * sum L spot((-w).A) cos_l cos_p / d^2 dA over an equal-area polar grid of the disk (A the
    light's -Z, the disk emitting toward it)."""
    Rm = _rot()
    A = Rm @ [0.0, 0.0, -1.0]
    rr, ph = np.meshgrid(R * np.sqrt((np.arange(m) + 0.5) / m), 2 * math.pi * (np.arange(2 * m) + 0.5) / (2 * m))
    Q = np.stack([rr.ravel() * np.cos(ph.ravel()), rr.ravel() * np.sin(ph.ravel()), 0 * rr.ravel()], -1) @ Rm.T + CENTRE
    dA = math.pi * R * R / rr.size
    out = np.zeros(P.shape[0])
    for k, p in enumerate(P):
        v = Q - p
        d2 = np.einsum("ij,ij->i", v, v)
        w = v / np.sqrt(d2)[:, None]
        ce = -(w @ A)
        out[k] = np.sum(np.maximum(w[:, 2], 0.0) * np.maximum(ce, 0.0) * _spot(ce, cone, soft, focus) / d2) * dA
    return KD / math.pi * INTENSITY * out


def _masks(cone: float):
    """(floor pixels the disk does not hide from the camera above, those outside the cone measured from
    the disk's centre)."""
    x, y = _xy()
    nz = _rot() @ [0.0, 0.0, 1.0]
    o = np.stack([x, y, np.full_like(x, 10.0)], -1)
    t = ((CENTRE - o) @ nz) / (-nz[2])
    hit = o + t[..., None] * np.array([0.0, 0.0, -1.0]) - CENTRE
    clear = np.linalg.norm(hit, axis=-1) > R + 0.3          # off the outline by more than a pixel
    v = np.stack([x, y, np.zeros_like(x)], -1) - CENTRE     # emission direction from the centre
    beyond = (v @ (_rot() @ [0.0, 0.0, -1.0])) < math.cos(math.radians(cone)) * np.linalg.norm(v, axis=-1)
    return clear, beyond


@pytest.mark.parametrize("cone,soft,focus", [(90.0, 0.4442, 0.0), (140.0, 0.0, 3.0), (60.0, 0.9, 4.0),
                                               (50.0, 0.3, 0.0)])
@pytest.mark.slow
def test_a_large_shaped_disk_matches_the_brute_force_sum_over_it(tmp_path, cone, soft, focus):
    sc = read_stage(write(tmp_path, HEAD + _light(cone, soft, focus), up="Z"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = np.asarray(reference_image(sc))[..., 0]
    clear, beyond = _masks(cone)
    x, y = _xy()
    P = np.stack([x, y, np.zeros_like(x)], -1)[clear]
    b = _brute(P, cone, soft, focus)
    r = ref[clear]
    assert b.max() > 0.02
    assert np.abs(r - b).max() <= 2e-4 * b.max(), np.abs(r - b).max() / b.max()
    assert abs(r.sum() / b.sum() - 1.0) < 1e-4
    if cone < 90.0:
        # points outside the centre's cone, lit by the part of the disk still inside theirs (below 90
        # degrees only: a cone of 90 is the disk's emitting half-space, the same from every point of it)
        out = (beyond[clear]) & (b > 1e-3 * b.max())
        assert out.sum() >= 4
        np.testing.assert_allclose(r[out], b[out], rtol=2e-3)


def test_the_large_shaped_disk_validates(variant, tmp_path):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = write(tmp_path, HEAD + _light(90.0, 0.4442, 0.0), up="Z")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = validate_scene(str(p), ValidateOptions(width=32, height=32))
    assert r.extended is not None
    assert r.status == "PASS", r.criterion
