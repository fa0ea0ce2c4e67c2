"""Per-term validation (docs/model.md §9): phong_local's ``terms`` AOVs against the float64 reference's
parts, only traced when asked, and a wrong exponent seen in the specular term alone."""
from __future__ import annotations

import os

import numpy as np
import pytest

from conftest import SCENES

LECTURE = os.path.join(SCENES, "lecture")


def _scene(terms: bool, clamp: bool = False) -> dict:
    import mitsuba as mi
    integ = {"type": "phong_local", "ambient": {"type": "rgb", "value": [0.1, 0.1, 0.1]}, "clamp": clamp}
    if terms:
        integ["terms"] = True
    return {"type": "scene", "integrator": integ,
            "sensor": {"type": "perspective", "fov": 40,
                       "to_world": mi.ScalarTransform4f().look_at(origin=[0, 1, 5], target=[0, 0, 0], up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": 24, "height": 24, "rfilter": {"type": "box"}},
                       "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}},
            "ball": {"type": "sphere", "bsdf": {
                "type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.8, 0.1, 0.1]},
                "specular_reflectance": 0.4, "exponent": 50.0, "ambient_reflectance": 0.3,
                "emission": {"type": "rgb", "value": [0.05, 0.0, 0.0]}}},
            "key": {"type": "phong_point", "position": [3, 5, 4], "intensity": {"type": "rgb", "value": [1, 1, 1]},
                    "ambient": {"type": "rgb", "value": [0.2, 0.2, 0.2]}},
            "sun": {"type": "phong_directional", "direction": [0, 0, -1],
                    "irradiance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}}


def test_terms_sum_to_the_unclamped_total_and_leave_it_unchanged(variant):
    import mitsuba as mi
    plain = np.array(mi.render(mi.load_dict(_scene(False))), np.float64)
    sc = mi.load_dict(_scene(True))
    assert sc.integrator().aov_names() == [f"{t}.{c}" for t in ("emission", "ambient", "diffuse", "specular")
                                           for c in "RGB"]
    img = np.array(mi.render(sc), np.float64)
    assert img.shape == (24, 24, 15)
    assert np.array_equal(img[..., :3], plain)          # the total is the same render
    parts = [img[..., 3 + 3 * k:6 + 3 * k] for k in range(4)]
    np.testing.assert_allclose(sum(parts), img[..., :3], atol=2e-6)
    hit = img[..., 3] > 0                                # emission 0.05 in R wherever the ball is hit
    assert 0 < hit.sum() < hit.size
    np.testing.assert_allclose(parts[0][hit], [[0.05, 0, 0]] * int(hit.sum()), atol=1e-7)
    np.testing.assert_allclose(parts[1][hit], [[0.09, 0.09, 0.09]] * int(hit.sum()), atol=1e-7)  # 0.3*(0.1+0.2)
    assert np.all(np.stack(parts)[:, ~hit] == 0)          # misses: every part 0
    assert parts[3].max() > 0.05 and parts[2].max() > 0.5


def _ops(terms: bool) -> int:
    import drjit as dr
    import mitsuba as mi
    sc = mi.load_dict(_scene(terms))
    dr.kernel_history()
    dr.eval(mi.render(sc))
    dr.sync_thread()
    return max(k["operation_count"] for k in dr.kernel_history([dr.KernelType.JIT]))


def test_term_code_only_when_asked(variant):
    import drjit as dr
    if not variant.startswith(("llvm", "cuda")):
        pytest.skip("kernel history needs a JIT variant")
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        off, off_again, on = _ops(False), _ops(False), _ops(True)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert off == off_again
    assert on > off   # the split accumulators and the 12 AOV channels are traced only with terms=True


@pytest.mark.parametrize("name", ["04_specular_n50", "05_multiple_lights", "11_opengl_example"])
@pytest.mark.slow
def test_render_terms_agree_with_reference_terms(variant, name):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    res = validate_scene(os.path.join(LECTURE, name + ".usda"), ValidateOptions(terms=True, analytic=False))
    assert res.status == "PASS"
    assert set(res.term_metrics) == {"emission", "ambient", "diffuse", "specular"}
    for t, m in res.term_metrics.items():
        assert m["max_abs"] <= res.tol, (t, m["max_abs"])
    # the reference's parts add up to its total where nothing is clamped
    ref = res.terms.reference
    tot = sum(ref[t] for t in ("emission", "ambient", "diffuse", "specular"))
    unclamped = np.all(tot <= 1.0, axis=-1)
    np.testing.assert_allclose(tot[unclamped], res.reference[unclamped], atol=1e-12)
    assert res.record.to_dict()["term_metrics"]["diffuse"]["max_abs"] == res.term_metrics["diffuse"]["max_abs"]


def test_exponent_off_by_one_fails_specular_only(variant, monkeypatch):
    """A render-only bug (n + 1 in the BSDF the render uses): the specular part fails, diffuse passes."""
    from scenecompiler.mitsuba import build
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    real = build.material_dict

    def wrong_exponent(m, **kw):
        d = real(m, **kw)
        if "exponent" in d:
            d["exponent"] = d["exponent"] + 1.0
        return d

    monkeypatch.setattr(build, "material_dict", wrong_exponent)
    res = validate_scene(os.path.join(LECTURE, "04_specular_n5.usda"), ValidateOptions(terms=True, analytic=False))
    tm = res.term_metrics
    assert res.status == "FAIL"
    assert tm["specular"]["max_abs"] > 10 * res.tol
    for t in ("emission", "ambient", "diffuse"):
        assert tm[t]["max_abs"] <= res.tol, (t, tm[t]["max_abs"])


def test_terms_outside_classic_are_a_note(variant):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    res = validate_scene(os.path.join(LECTURE, "04_specular_n5.usda"),
                         ValidateOptions(terms=True, spp=4, width=16, height=16))
    assert res.term_metrics is None and res.terms is None
    assert any("per-term images" in n for n in res.notes)


def test_physical_terms_from_phong_direct(variant):
    """Physical mode: phong_direct's emission, diffuse and specular AOVs against the reference's parts."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    res = validate_scene(os.path.join(LECTURE, "14_physical.usda"), ValidateOptions(terms=True, analytic=False))
    assert res.status == "PASS" and res.integrator.startswith("phong_direct")
    assert set(res.term_metrics) == {"emission", "diffuse", "specular"}
    for t, m in res.term_metrics.items():
        assert m["max_abs"] <= res.tol, (t, m["max_abs"])
    ren, ref = res.terms.render, res.terms.reference
    assert ref["diffuse"].max() > 0.05 and ref["specular"].max() > 1e-3
    np.testing.assert_allclose(sum(ref.values()), res.reference, atol=1e-12)     # physical: no clamp
    np.testing.assert_allclose(sum(ren.values()), res.render, atol=1e-5)


def test_phong_direct_term_code_only_when_asked(variant):
    import drjit as dr
    import mitsuba as mi
    if not variant.startswith(("llvm", "cuda")):
        pytest.skip("kernel history needs a JIT variant")

    def ops(terms):
        d = _scene(False)
        d["integrator"] = {"type": "phong_direct", **({"terms": True} if terms else {})}
        sc = mi.load_dict(d)
        dr.kernel_history()
        img = np.array(mi.render(sc))
        dr.sync_thread()
        return img, max(k["operation_count"] for k in dr.kernel_history([dr.KernelType.JIT]))

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        (a, off), (b, on) = ops(False), ops(True)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert on > off and a.shape[-1] == 3 and b.shape[-1] == 12
    assert np.array_equal(a, b[..., :3])


@pytest.mark.slow
def test_per_light_images_add_up_and_name_their_lights(variant):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    res = validate_scene(os.path.join(LECTURE, "05_multiple_lights.usda"),
                         ValidateOptions(terms=True, per_light=True, analytic=False))
    lights = {k: m for k, m in res.term_metrics.items() if k.startswith("light_")}
    assert sorted(lights) == ["light_1", "light_2", "light_3"]
    assert {m["light"] for m in lights.values()} == {"/World/Red", "/World/Green", "/World/Blue"}
    assert all(m["max_abs"] <= res.tol for m in lights.values())
    ref = res.terms.reference
    # I = e + ka*A + sum_i (light i's own term): the lights here have no ambient colour Ca
    tot = ref["emission"] + ref["ambient"] + sum(ref[k] for k in lights)
    unclamped = np.all(tot <= 1.0, axis=-1)
    np.testing.assert_allclose(tot[unclamped], res.reference[unclamped], atol=1e-12)
    for k in lights:   # each light lights the image, and differently
        assert ref[k].max() > 0.05
    assert not np.allclose(ref["light_1"], ref["light_2"])
