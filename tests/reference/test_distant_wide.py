"""A DistantLight over the whole range of angles (0 to 360 degrees, theta_max up to 180) on a floor
facing it, against a closed form written here: the float64 reference and the Monte Carlo render
(docs/model.md §4.2).

Closed form: the floor (N = +Z) sees a cone of directions of half-angle theta_max about +Z with
radiance L; its irradiance is the cosine-weighted integral over the part of the cone above the
horizon, E_floor = L pi sin^2(theta_max) for theta_max <= 90 and L pi above (the whole upper
hemisphere).  L = C with normalize off; with normalize on, L = C / sizeFactor, where UsdLux's
sizeFactor is pi (2 - sin^2 theta_max) above 90 (it counts |cos| below the horizon too), so a
normalized light wider than 180 degrees puts less than C on a facing floor.  angle 0 is the ideal
directional light, E_floor = C.  A Lambertian floor of albedo kd then has radiance kd / pi E_floor.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.mitsuba.build import BuildOptions
from scenecompiler.mitsuba.render import render_scene
from scenecompiler.reference import reference_image

from helpers.area_scenes import KD, _scene# noqa: E402

C = 2.0
ANGLES = [0.0, 1.0, 90.0, 120.0, 180.0, 270.0, 360.0]


@pytest.fixture(autouse=True)
def _our_variant(variant):
    """Other test modules switch variants (scalar_rgb): render these in the session's variant."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)


def _expected(angle: float, normalize: bool) -> float:
    t = math.radians(angle / 2.0)
    if angle == 0.0:
        return KD / math.pi * C
    s2 = math.sin(t) ** 2
    cosine_integral = math.pi * s2 if t <= math.pi / 2 else math.pi        # over the cone, above the horizon
    size_factor = math.pi * s2 if t <= math.pi / 2 else math.pi * (2.0 - s2)  # UsdLux's (|cos| over the cone)
    L = C / size_factor if normalize else C
    return KD / math.pi * L * cosine_integral


def _light(angle: float, normalize: bool) -> str:
    return (f'def DistantLight "L" {{ float inputs:angle = {angle}\n float inputs:intensity = {C}\n'
            f' bool inputs:normalize = {int(normalize)} }}')


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("angle", ANGLES)
def test_reference_is_the_closed_form(tmp_path, angle, normalize):
    ref = reference_image(_scene(tmp_path, _light(angle, normalize)))
    np.testing.assert_allclose(ref[..., 0], _expected(angle, normalize), rtol=1e-9)


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("angle", ANGLES)
def test_render_is_the_closed_form(variant, tmp_path, angle, normalize):
    """Every pixel has the same expectation here, so the spread over pixels is the noise of their mean."""
    sc = _scene(tmp_path, _light(angle, normalize))
    img = render_scene(sc, BuildOptions(mode="physical", integrator="direct", spp=64, seed=5,
                                        monte_carlo=True)).image[..., 0].astype(np.float64)
    exp = _expected(angle, normalize)
    se = img.std(ddof=1) / math.sqrt(img.size)
    assert abs(img.mean() - exp) <= 4.0 * se + 1e-6 * exp, (img.mean(), exp, se)
    assert se <= 0.01 * exp                          # the bound is tight enough to see a 4% bias


@pytest.mark.parametrize("alpha", [1.0, 45.0, 90.0, 120.0, 180.0])
def test_cone_irradiance_against_brute_force(alpha):
    """irradiance.cone against a midpoint rule over the cone (400 x 400 cells), axis at beta from N,
    beta = 0 and 180 included (the hemisphere about N was half its value there)."""
    from scenecompiler.reference import irradiance
    a = math.radians(alpha)
    m = 400
    th = (np.arange(m) + 0.5) * a / m
    ph = (np.arange(m) + 0.5) * 2 * math.pi / m
    T, P = np.meshgrid(th, ph, indexing="ij")
    dw = np.sin(T) * (a / m) * (2 * math.pi / m)
    for beta in [0.0, 30.0, 90.0, 150.0, 180.0]:
        b = math.radians(beta)
        # N in the cone's frame (axis +Z): (sin b, 0, cos b)
        cos_n = np.sin(T) * np.cos(P) * math.sin(b) + np.cos(T) * math.cos(b)
        brute = float(np.sum(np.maximum(cos_n, 0.0) * dw))
        got = float(irradiance.cone(np.array([math.cos(b)]), a)[0])
        assert got == pytest.approx(brute, rel=2e-4, abs=1e-9), (alpha, beta)
