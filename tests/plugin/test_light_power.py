"""Physical renders choose lights in proportion to their power (Mitsuba's emitter sampling_weight)."""
from __future__ import annotations

import math

import pytest

from scenecompiler.mitsuba.light_power import DIRECTIONAL_RADIUS, emitted_power
from scenecompiler.model import Light

Y = 0.2126 * 0.5 + 0.7152 * 1.0 + 0.0722 * 2.0   # luminance of C = (0.5, 1, 2)


def test_power_closed_forms():
    C = (0.5, 1.0, 2.0)
    assert emitted_power(Light("/p", "point", color=C)) == pytest.approx(4 * math.pi * Y, rel=1e-12)
    assert emitted_power(Light("/d", "directional", color=C)) == pytest.approx(Y * math.pi * DIRECTIONAL_RADIUS ** 2)
    assert emitted_power(Light("/s", "spot", color=C)) == pytest.approx(4 * math.pi * Y)      # cutoff 180: no cone
    for theta, alpha in ((30.0, 0.0), (45.0, 3.0), (80.0, 10.0)):
        ct = math.cos(math.radians(theta))
        exact = 2 * math.pi * Y * (1 - ct ** (alpha + 1)) / (alpha + 1)   # 2 pi int_{cos theta}^1 c^alpha dc
        got = emitted_power(Light("/s", "spot", color=C, cutoff_angle=theta, spot_exponent=alpha))
        assert got == pytest.approx(exact, rel=2e-3)
    soft = emitted_power(Light("/s", "spot", color=C, cutoff_angle=40.0, softness=0.5))
    hard = emitted_power(Light("/s", "spot", color=C, cutoff_angle=40.0))
    assert 0 < soft < hard
    assert emitted_power(Light("/b", "point", color=(0.0, 0.0, 0.0))) > 0


def test_physical_scene_samples_lights_by_power(variant):
    """light_dict gives each physical emitter its power as sampling_weight; Mitsuba's emitter pdf follows."""
    import mitsuba as mi
    from scenecompiler.mitsuba.emitters import light_dict
    lights = (Light("/a", "point", color=(1.0, 1.0, 1.0), position=(0, 1, 0)),
              Light("/b", "point", color=(3.0, 3.0, 3.0), position=(1, 1, 0)),
              Light("/c", "spot", color=(2.0, 2.0, 2.0), position=(0, 2, 0), direction=(0, -1, 0), cutoff_angle=60.0))
    ms = mi.load_dict({"type": "scene", **{f"l{i}": light_dict(l, "physical") for i, l in enumerate(lights)}})
    p = [float(dr_first(ms.pdf_emitter(i))) for i in range(3)]
    w = [emitted_power(l) for l in lights]
    assert p == pytest.approx([x / sum(w) for x in w], rel=1e-5)
    assert "sampling_weight" not in light_dict(lights[0], "classic")


def dr_first(x):
    return x[0] if hasattr(x, "__len__") else x
