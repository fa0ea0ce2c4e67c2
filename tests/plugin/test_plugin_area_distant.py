"""phong_area and phong_distant as Mitsuba plugins: every integrator that uses another trampoline method
(path: sample_direction / eval / pdf_direction with MIS; ptracer: sample_ray, sample_position) agrees
with Mitsuba's own area emitter, and with the closed form of a distant cone (docs/model.md §4.2)."""
from __future__ import annotations

import math

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _our_variant(variant):
    """Other test modules switch variants (scalar_rgb): render these in the session's variant."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)



def _scene(mi, emitter, integrator, light_shape=True):
    integ = {"type": integrator} if integrator == "direct" else {"type": integrator, "max_depth": 2}
    d = {"type": "scene", "integrator": integ,
         "sensor": {"type": "perspective", "fov": 30,
                    "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 10], target=[0, 0, 0], up=[0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}}},
         "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(10), "bsdf": {"type": "diffuse"}}}
    if light_shape:
        d["light"] = {"type": "rectangle", "emitter": emitter, "bsdf": {"type": "diffuse", "reflectance": 0.0},
                      "to_world": mi.ScalarTransform4f().translate([-2, 0, 1.2]) @ mi.ScalarTransform4f().rotate(
                          [0, 1, 0], 135)}
    else:
        d["light"] = emitter
    return mi.load_dict(d)


@pytest.mark.parametrize("integrator", ["path", "ptracer"])
def test_phong_area_without_shaping_is_mitsubas_area(variant, integrator):
    import mitsuba as mi
    ref = np.array(mi.render(_scene(mi, {"type": "area", "radiance": 3.0}, integrator), spp=512, seed=2))
    # cutoff 90 about the emitting normal: every front direction is inside, factor 1
    ours = np.array(mi.render(_scene(mi, {"type": "phong_area", "radiance": 3.0, "axis": [0.7071068, 0, -0.7071068],
                                          "cutoff_angle": 90.0}, integrator), spp=512, seed=2))
    assert abs(ours.mean() - ref.mean()) <= 0.01 * ref.mean()


@pytest.mark.parametrize("integrator", ["direct", "path", "ptracer"])
def test_phong_distant_cone_closed_form(variant, integrator):
    import mitsuba as mi
    from phong_plugin.distant import attach_scene
    t = math.radians(30.0)
    sc = _scene(mi, {"type": "phong_distant", "direction": [0.0, -math.sin(t), -math.cos(t)], "radiance": 1.0,
                     "half_angle": 10.0}, integrator, light_shape=False)
    attach_scene(sc)
    # light tracing spreads its samples over the scene's bounding disc: it needs more of them here
    img = np.array(mi.render(sc, spp=8192 if integrator == "ptracer" else 512, seed=1))
    # diffuse 0.5 floor, cone wholly above the horizon: L_o = 0.5/pi * L * pi sin^2(10 deg) cos(30 deg)
    expect = 0.5 * math.sin(math.radians(10.0)) ** 2 * math.cos(t)
    assert abs(img.mean() - expect) <= 0.01 * expect
