"""phong_local's one-sample film pass (phong_plugin.film_pass) against Mitsuba's own render pass.

The expectation is Mitsuba's ``SamplingIntegrator.render`` itself (``film_pass.ENABLED = False``),
bitwise: the returned image, the film's raw storage, its developed image and its bitmap, on every
shipped scene and on what the compiler never makes (an rgba film, a crop window, AOVs, orthographic
and thin-lens sensors, a shutter, independent and jittered samplers, a scene without shapes), and
the forward derivative of the image. The pass must be what runs (one kernel, no develop kernel)
and must step aside where it does not apply.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

from helpers.shipped import SCENES# noqa: E402
from helpers.paths import ROOT  # noqa: E402



@pytest.fixture
def jit(variant):
    if not dr.is_jit_v(mi.Float):
        pytest.skip("the film pass is for JIT variants")
    return variant


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32)).view(np.uint32)


def _render_both(scene, seed: int = 0, spp: int = 0, sensor: int = 0):
    """(Mitsuba's pass, the film pass): [image, raw storage, develop(), bitmap] each."""
    from phong_plugin import film_pass
    out = []
    for enabled in (False, True):
        film_pass.ENABLED = enabled
        try:
            img = mi.render(scene, seed=seed, spp=spp, sensor=sensor)
            film = scene.sensors()[sensor].film()
            out.append([np.array(img), np.array(film.develop(raw=True)), np.array(film.develop()),
                        np.array(film.bitmap())])
        finally:
            film_pass.ENABLED = True
    return out


def _assert_same(both) -> None:
    mitsuba_pass, ours = both
    for name, a, b in zip(("image", "storage", "develop", "bitmap"), mitsuba_pass, ours):
        assert a.shape == b.shape, (name, a.shape, b.shape)
        same = _bits(a) == _bits(b)
        assert same.all(), (name, int((~same).sum()), "values differ, first at", np.argwhere(~same)[0])


def _compiled(path: str, width: int = 40, height: int = 28, **film):
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.mitsuba.loading import load_built
    from scenecompiler.usd import read_stage
    sc = read_stage(path, mode="classic", width=width, height=height)
    built = build_scene(sc, BuildOptions(mode="classic", integrator="phong_local", spp=1))
    built.plugins["sensor"]["film"].update(film)
    return load_built(built)


@pytest.mark.parametrize("path", SCENES, ids=lambda p: os.path.basename(p))
def test_every_shipped_scene_is_bitwise_mitsubas_pass(jit, path):
    from phong_plugin import film_pass
    scene = _compiled(path)
    assert film_pass.unsupported(scene.sensors()[0], 0, True) is None
    _assert_same(_render_both(scene, seed=3))


@pytest.mark.parametrize("film", [{"pixel_format": "rgba"},
                                  {"crop_offset_x": 7, "crop_offset_y": 5, "crop_width": 19, "crop_height": 11},
                                  {"pixel_format": "rgba", "crop_offset_x": 1, "crop_offset_y": 2,
                                   "crop_width": 30, "crop_height": 20}],
                         ids=["rgba", "crop", "rgba_crop"])
def test_films_the_compiler_does_not_make(jit, film):
    scene = _compiled(os.path.join(ROOT, "scenes_usd", "default.usda"), **film)
    _assert_same(_render_both(scene, seed=1))


def _dict_scene(sensor: dict, sampler: dict, integrator: dict, shapes: bool = True):
    import phong_plugin
    phong_plugin.register()
    d = {"type": "scene", "integrator": {"type": "phong_local", **integrator},
         "sensor": {**sensor, "film": {"type": "hdrfilm", "width": 33, "height": 21, "rfilter": {"type": "box"},
                                       "pixel_format": "rgb"}, "sampler": sampler},
         "light": {"type": "phong_point", "position": [1.0, 2.0, 3.0], "intensity": [0.8, 0.7, 0.6]},
         "spot": {"type": "phong_spot", "position": [-1.0, 1.5, 2.0], "direction": [0.4, -0.5, -1.0],
                  "intensity": [0.5, 0.6, 0.9], "cutoff_angle": 35.0, "attenuation": "smooth", "radius": 6.0}}
    if shapes:
        bsdf = {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.6, 0.4, 0.3]},
                "specular_reflectance": {"type": "rgb", "value": [0.3, 0.3, 0.3]}, "exponent": 20.0}
        d["ball"] = {"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 0.8, "bsdf": bsdf}
        d["floor"] = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -0.8]).scale(3.0),
                      "bsdf": {"type": "diffuse"}}
    return mi.load_dict(d)


@pytest.mark.parametrize("sensor", [
    {"type": "perspective", "fov": 45.0},
    {"type": "perspective", "fov": 45.0, "shutter_open": 0.2, "shutter_close": 0.7},
    {"type": "orthographic"},
    {"type": "thinlens", "fov": 45.0, "aperture_radius": 0.2, "focus_distance": 4.0}],
    ids=["perspective", "shutter", "orthographic", "thinlens"])
@pytest.mark.parametrize("sampler", [{"type": "independent", "sample_count": 1},
                                     {"type": "stratified", "sample_count": 1, "jitter": True},
                                     {"type": "multijitter", "sample_count": 1}],
                         ids=["independent", "stratified", "multijitter"])
def test_sensors_and_samplers(jit, sensor, sampler):
    look = mi.ScalarTransform4f().look_at(origin=[0.5, -4.0, 2.0], target=[0, 0, 0], up=[0, 0, 1])
    scene = _dict_scene({**sensor, "to_world": look}, sampler, {"shadows": True})
    _assert_same(_render_both(scene, seed=5))


@pytest.mark.parametrize("integrator", [{"aovs": True}, {"terms": True}, {"aovs": True, "terms": True},
                                        {"background": [0.1, 0.2, 0.3], "clamp": False}],
                         ids=["aovs", "terms", "aovs_terms", "background"])
def test_aov_channels(jit, integrator):
    look = mi.ScalarTransform4f().look_at(origin=[0.5, -4.0, 2.0], target=[0, 0, 0], up=[0, 0, 1])
    scene = _dict_scene({"type": "perspective", "fov": 45.0, "to_world": look},
                        {"type": "independent", "sample_count": 1}, integrator)
    both = _render_both(scene, seed=2)
    _assert_same(both)
    assert both[1][0].shape[2] == 3 + len(scene.integrator().aov_names())


def test_a_scene_without_shapes(jit):
    look = mi.ScalarTransform4f().look_at(origin=[0.5, -4.0, 2.0], target=[0, 0, 0], up=[0, 0, 1])
    scene = _dict_scene({"type": "perspective", "fov": 45.0, "to_world": look},
                        {"type": "independent", "sample_count": 1}, {"background": [0.25, 0.5, 1.0], "aovs": True},
                        shapes=False)
    both = _render_both(scene)
    _assert_same(both)
    assert np.all(both[1][0][..., :3] == np.float32([0.25, 0.5, 1.0]))


def test_a_second_render_replaces_the_film(jit):
    """The film's storage is the last render's, not a sum with the one before (prepare clears it)."""
    scene = _compiled(os.path.join(ROOT, "scenes_usd", "default.usda"))
    first = np.array(mi.render(scene, seed=0))
    again = np.array(mi.render(scene, seed=0))
    film = scene.sensors()[0].film()
    assert np.array_equal(_bits(again), _bits(first))
    assert np.array_equal(_bits(np.array(film.develop())), _bits(first))
    assert np.all(np.array(film.develop(raw=True))[..., 3] == 1.0)     # W: one sample per pixel


def test_one_kernel_and_no_develop_kernel(jit):
    """What the pass is for: Mitsuba's pass launches the render kernel and a develop kernel, after
    clearing a block; the film pass only the render kernel."""
    from phong_plugin import film_pass
    scene = _compiled(os.path.join(ROOT, "scenes_usd", "default.usda"))
    counts = {}
    for enabled in (False, True):
        film_pass.ENABLED = enabled
        try:
            dr.eval(mi.render(scene))
            dr.sync_thread()
            dr.set_flag(dr.JitFlag.KernelHistory, True)
            dr.kernel_history()
            dr.eval(mi.render(scene))
            dr.sync_thread()
            h = dr.kernel_history()
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
            film_pass.ENABLED = True
        counts[enabled] = sum(1 for k in h if k["type"] == dr.KernelType.JIT)
    assert counts == {False: 2, True: 1}


def test_the_forward_derivative_is_mitsubas(jit):
    if not dr.is_diff_v(mi.Float):
        pytest.skip("needs an AD variant")
    from phong_plugin import film_pass
    look = mi.ScalarTransform4f().look_at(origin=[0.5, -4.0, 2.0], target=[0, 0, 0], up=[0, 0, 1])
    scene = _dict_scene({"type": "perspective", "fov": 45.0, "to_world": look},
                        {"type": "independent", "sample_count": 1}, {})
    params = mi.traverse(scene)
    key = next(k for k in params.keys() if k.startswith("ball") and k.endswith("diffuse_reflectance.value"))
    grads = []
    for enabled in (False, True):
        film_pass.ENABLED = enabled
        try:
            dr.enable_grad(params[key])
            params.update()
            img = scene.integrator().render(scene, scene.sensors()[0], 0, 1, True, False)
            dr.forward(params[key])
            grads.append(np.array(dr.grad(img)))
            dr.disable_grad(params[key])
        finally:
            film_pass.ENABLED = True
    assert np.abs(grads[0]).max() > 0.05        # kd moves the ball's pixels
    assert np.array_equal(_bits(grads[0]), _bits(grads[1]))


@pytest.mark.parametrize("case, reason", [
    ({"film": {"rfilter": {"type": "gaussian"}}}, "reconstruction filter"),
    ({"film": {"pixel_format": "luminance"}}, "pixel format"),
    ({"film": {"pixel_format": "xyz"}}, "pixel format"),
    ({"film": {"sample_border": True}}, "sample_border"),
    ({"spp": 4}, "4 samples per pixel"),
    ({"develop": False}, "develop=False"),
])
def test_where_it_does_not_apply_mitsubas_pass_renders(jit, case, reason):
    from phong_plugin import film_pass
    scene = _compiled(os.path.join(ROOT, "scenes_usd", "default.usda"), **case.get("film", {}))
    sensor = scene.sensors()[0]
    why = film_pass.unsupported(sensor, case.get("spp", 0), case.get("develop", True))
    assert why is not None and reason in why
    img = scene.integrator().render(scene, sensor, 0, case.get("spp", 0), case.get("develop", True))
    if case.get("develop", True):
        assert np.array(img).shape[:2] == (28, 40) and float(np.array(img).max()) > 0.05


def test_a_negative_zero_sample_is_stored_as_mitsuba_stores_it(jit):
    """Mitsuba's block adds each sample to a cleared buffer, 0 + (-0) = +0; the film pass must give the
    same bits (Dr.Jit folds an explicit v + 0.0 into v). A Python integrator whose every channel is -0
    and whose colour is a pixel index, rendered by Mitsuba's pass and by film_pass.render."""
    from phong_plugin import film_pass

    class MinusZero(mi.SamplingIntegrator):
        def aov_names(self):
            return ["a.X", "a.Y"]

        def sample(self, scene, sampler, ray, medium=None, active=True):
            z = -dr.zeros(mi.Float, dr.width(ray.o.x))
            return mi.Spectrum(z, ray.d.x, z), mi.Bool(True), [z, ray.d.y]

    integ = MinusZero(mi.Properties())
    scene = _compiled(os.path.join(ROOT, "scenes_usd", "default.usda"), pixel_format="rgba")
    sensor = scene.sensors()[0]
    theirs = np.array(mi.SamplingIntegrator.render(integ, scene, sensor, 0, 1, True, True))
    raw_theirs = np.array(sensor.film().develop(raw=True))
    ours = np.array(film_pass.render(integ, scene, sensor, 0, 1, True))
    raw_ours = np.array(sensor.film().develop(raw=True))
    assert np.signbit(theirs[..., 0]).sum() == 0 and theirs.shape == ours.shape == (28, 40, 6)
    assert np.array_equal(_bits(theirs), _bits(ours))
    assert np.array_equal(_bits(raw_theirs), _bits(raw_ours))


def test_a_scene_dropped_right_after_render(jit):
    """mi.render(load(...)) lets the scene go as soon as render returns, before anyone reads the image
    (the frames bench does this). The render kernel must have been launched by then, as Mitsuba's pass
    launches it; an image left for later read freed memory (a segmentation fault, so: a subprocess)."""
    import subprocess
    import sys
    code = f"""
import sys
sys.path.insert(0, {ROOT!r})
import numpy as np
from scenecompiler.mitsuba.variants import set_variant
set_variant({mi.variant()!r})
import drjit as dr, mitsuba as mi
from scenecompiler.mitsuba.build import BuildOptions
from scenecompiler.mitsuba.loading import build_and_load
from scenecompiler.usd import read_stage
sc = read_stage({os.path.join(ROOT, 'scenes_usd', 'default.usda')!r}, mode="classic", width=40, height=28)
means = []
for _ in range(4):
    img = mi.render(build_and_load(sc, BuildOptions()), spp=1, seed=0)
    means.append(float(np.array(img).mean()))
print(len(set(means)), means[0])
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    n, mean = r.stdout.split()
    assert n == "1" and float(mean) > 0.05


@pytest.mark.parametrize("sampler", ["ldsampler", "orthogonal"])
def test_samplers_that_round_one_sample_up(jit, sampler):
    """ldsampler and orthogonal make 4 samples of a count of 1: spp=1 must render what Mitsuba renders
    (4 samples a pixel, W = 4), not one."""
    from phong_plugin import film_pass
    look = mi.ScalarTransform4f().look_at(origin=[0.5, -4.0, 2.0], target=[0, 0, 0], up=[0, 0, 1])
    scene = _dict_scene({"type": "perspective", "fov": 45.0, "to_world": look}, {"type": sampler, "sample_count": 16}, {})
    assert film_pass.unsupported(scene.sensors()[0], 1, True) == "4 samples per pixel"
    both = _render_both(scene, seed=1, spp=1)
    _assert_same(both)
    assert np.all(both[1][1][..., 3] == 4.0)


def test_a_numpy_integer_sensor_index(jit):
    scene = _compiled(os.path.join(ROOT, "scenes_usd", "default.usda"))
    integ = scene.integrator()
    a = np.array(integ.render(scene, np.int64(0), 0, 1))
    b = np.array(integ.render(scene, 0, 0, 1))
    assert np.array_equal(_bits(a), _bits(b))
    with pytest.raises(TypeError):
        integ.render(scene, 0, 0, 1.0)          # as Mitsuba's binding: spp is an integer


def test_derivatives_through_zero_valued_channels(jit):
    """d/dz of the floor's height where the floor is at z = 0: pos.Z is 0 there and its derivative 1.
    Mitsuba's pass adds the sample to a cleared buffer (0 + v: the derivative passes); forward and
    backward derivatives must be bitwise Mitsuba's (a select of -0 to +0 had none at v = 0, and the
    scatter into an uninitialised buffer gave NaN derivatives)."""
    if not dr.is_diff_v(mi.Float):
        pytest.skip("needs an AD variant")
    from phong_plugin import film_pass
    look = mi.ScalarTransform4f().look_at(origin=[0.5, -4.0, 2.0], target=[0, 0, 0], up=[0, 0, 1])

    def scene():
        return _dict_scene({"type": "perspective", "fov": 45.0, "to_world": look},
                           {"type": "independent", "sample_count": 1}, {"aovs": True})
    dz = mi.Matrix4f([[0.0] * 4] * 2 + [[0.0, 0.0, 0.0, 1.0], [0.0] * 4])
    fwd, bwd = {}, {}
    for enabled in (False, True):
        film_pass.ENABLED = enabled
        try:
            s = scene()
            params = mi.traverse(s)
            key = "floor.to_world"
            m = mi.ScalarTransform4f().scale(3.0)       # the floor in z = 0
            params[key] = m
            dr.enable_grad(params[key])
            params.update()
            img = mi.render(s, params, seed=1)
            dr.set_grad(params[key], dz)
            fwd[enabled] = np.array(dr.forward_to(img))
            s = scene()
            params = mi.traverse(s)
            params[key] = m
            dr.enable_grad(params[key])
            params.update()
            dr.backward(mi.render(s, params, seed=1))
            bwd[enabled] = np.array(dr.grad(params[key]).matrix)
        finally:
            film_pass.ENABLED = True
    assert not np.isnan(fwd[True]).any()
    assert np.array_equal(_bits(fwd[False]), _bits(fwd[True])) and np.array_equal(_bits(bwd[False]), _bits(bwd[True]))
    assert np.any(fwd[False][..., 5] == 1.0)     # pos.Z moves with the floor
