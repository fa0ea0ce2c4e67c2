"""phong_direct (all delta lights in one deterministic render) against Mitsuba's own ``direct``.

With one delta light and pixel-centre samples ``direct`` is exact (no light choice, nothing to sample
on the light), so the sum of one ``direct`` render per light is the reference, in Mitsuba's float32,
computed by Mitsuba's C++ integrator through the emitters' own ``sample_direction``.
"""
from __future__ import annotations

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

from helpers.classic_oracle import use# noqa: E402
from helpers.paths import ROOT  # noqa: E402

LIGHTS = {
    "l0": {"type": "phong_point", "position": [0.5, 1.0, 1.5], "intensity": [1.0, 0.5, 0.2]},
    "l1": {"type": "phong_spot", "position": [-0.5, 1.5, 0.5], "direction": [0.2, -1, -0.1], "cutoff_angle": 35,
           "exponent": 3, "softness": 0.4, "intensity": [2, 2, 2]},
    "l2": {"type": "phong_spot", "position": [1.2, 0.8, -0.3], "direction": [-1, -0.6, 0.2], "cutoff_angle": 50,
           "intensity": [0.7, 1.1, 0.4]},
    "l3": {"type": "phong_directional", "direction": [0.3, -1, -0.4], "intensity": [0.3, 0.4, 0.5]},
}


def _scene(integrator: dict, lights: dict, res=(48, 36), emitter: str = "none", blinn: bool = False):
    T = mi.ScalarTransform4f
    ball_bsdf = {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.6, 0.3, 0.2]},
                 "specular_reflectance": 0.3, "exponent": 20.0, "lobe": "blinn" if blinn else "phong"}
    d = {"type": "scene", "integrator": integrator,
         "sensor": {"type": "perspective", "fov": 45, "to_world": T().look_at([0, 2, 4], [0, 0.3, 0], [0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": res[0], "height": res[1], "rfilter": {"type": "box"},
                             "pixel_format": "rgb"},
                    "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}},
         "ball": {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5, "bsdf": ball_bsdf},
         "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(3),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.4]}}},
         **lights}
    if emitter != "none":
        # a black panel, emitting (area) or not (black): the same geometry, so the same shadows
        d["panel"] = {"type": "rectangle", "to_world": T().translate([-1.2, 0.6, -1.0]).scale(0.3),
                      "bsdf": {"type": "diffuse", "reflectance": 0.0}}
        if emitter == "area":
            d["panel"]["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": [0.9, 0.4, 0.1]}}
    return mi.load_dict(d)


def _img(scene, integrator=None) -> np.ndarray:
    return np.array(mi.render(scene, integrator=integrator, spp=1), dtype=np.float64)


@pytest.mark.parametrize("blinn", [False, True])
def test_matches_direct_light_by_light(blinn):
    use("llvm_ad_rgb")
    ours = _img(_scene({"type": "phong_direct"}, LIGHTS, blinn=blinn))
    ref = sum(_img(_scene({"type": "direct"}, {k: l}, blinn=blinn)) for k, l in LIGHTS.items())
    assert ref.max() > 0.5 and (ref == 0).any()          # lit, and shadowed / outside cones somewhere
    assert np.abs(ours - ref).max() <= 2e-6 * max(1.0, ref.max())


def test_emission_seen_directly():
    use("llvm_ad_rgb")
    ours = _img(_scene({"type": "phong_direct"}, {"l0": LIGHTS["l0"]}, emitter="area"))
    direct_l0 = _img(_scene({"type": "direct"}, {"l0": LIGHTS["l0"]}, emitter="black"))
    emitted = _img(_scene({"type": "path", "max_depth": 1}, {}, emitter="area"))
    assert emitted.max() > 0.5 and direct_l0.max() > 0.5
    # the image is the delta light's direct lighting plus the panel's Le where camera rays hit it
    assert np.abs(ours - (direct_l0 + emitted)).max() <= 2e-6 * max(1.0, ours.max())


def test_scalar_variant_agrees():
    if "scalar_rgb" not in mi.variants():
        pytest.skip("scalar_rgb not available")
    use("scalar_rgb")
    s = _img(_scene({"type": "phong_direct"}, LIGHTS, res=(8, 6)))
    use("llvm_ad_rgb")
    j = _img(_scene({"type": "phong_direct"}, LIGHTS, res=(8, 6)))
    assert s.max() > 0.1
    assert np.abs(s - j).max() <= 1e-5 * max(1.0, j.max())


def test_scalar_variant_agrees_with_an_emitter_in_the_scene():
    """With an area emitter, a camera ray that hits a shape without one: si.emitter() is None in scalar
    variants (it crashed phong_direct there); the image equals the JIT one."""
    if "scalar_rgb" not in mi.variants():
        pytest.skip("scalar_rgb not available")
    use("scalar_rgb")
    s = _img(_scene({"type": "phong_direct"}, {"l0": LIGHTS["l0"]}, emitter="area", res=(8, 6)))
    use("llvm_ad_rgb")
    j = _img(_scene({"type": "phong_direct"}, {"l0": LIGHTS["l0"]}, emitter="area", res=(8, 6)))
    assert j.max() > 0.5
    assert np.abs(s - j).max() <= 1e-5 * max(1.0, j.max())


def test_kernel_does_not_grow_with_the_light_count():
    use("llvm_ad_rgb")
    rng = np.random.default_rng(0)

    def ops(n):
        ls = {f"p{i}": {"type": "phong_point", "position": [float(x) for x in rng.uniform(-1, 1, 3) + [0, 1.5, 0]],
                        "intensity": [float(x) for x in rng.uniform(0.1, 0.5, 3)]} for i in range(n)}
        sc = _scene({"type": "phong_direct"}, ls, res=(8, 6))
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            dr.kernel_history()
            dr.eval(mi.render(sc, spp=1))
            dr.sync_thread()
            return max(k["operation_count"] for k in dr.kernel_history([dr.KernelType.JIT]))
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert ops(2) == ops(40)


def test_validation_render_equals_the_light_by_light_sum(variant):
    """The physical validation render (one phong_direct render) against the former method (one Mitsuba
    ``direct`` render per light plus an emission pass) on the physical test scene (spot softness,
    directional, Blinn, emission, two-sided)."""
    import os
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.physical_direct import render_all_delta_lights, render_light_by_light
    from scenecompiler.usd import read_stage
    from scenecompiler.validation.scene import physical_validation_scene
    root = ROOT
    from dataclasses import replace
    full = read_stage(os.path.join(root, "scenes_usd", "physical_mix.usda"), mode="physical")
    scene, _ = physical_validation_scene(full)
    # the ball's emission lights the floor, so validation checks it with the extended sources: put it back,
    # as the emission pass this test compares
    scene = replace(scene, shapes=full.shapes)
    assert len(scene.lights) >= 3 and any(m.has_emission for m in scene.materials)
    opts = BuildOptions(mode="physical", integrator="direct", spp=1, seed=0)
    one = render_all_delta_lights(scene, opts)
    many = render_light_by_light(scene, opts)
    assert "phong_direct" in one.integrator and "sum over" in many.integrator
    assert many.image.max() > 0.1
    assert np.abs(one.image.astype(np.float64) - many.image).max() <= 2e-6 * max(1.0, float(many.image.max()))
