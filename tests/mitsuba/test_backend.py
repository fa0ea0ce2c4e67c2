"""Scene model -> Mitsuba: dict and XML paths agree, meshes, cameras, only the needed terms."""
from __future__ import annotations


import numpy as np

from scenecompiler.model import Camera, Disk, Light, LightModel, Material, Rectangle, Scene, Sphere, TriangleMesh
from scenecompiler.mitsuba.build import BuildOptions
from scenecompiler.mitsuba.emitters import light_dict
from scenecompiler.mitsuba.loading import build_and_load
from scenecompiler.mitsuba.materials import material_dict
from scenecompiler.mitsuba.render import render_scene
from scenecompiler.mitsuba.xml import write_xml

RED = Material(name="red", ka=(0.8, 0.1, 0.1), kd=(0.8, 0.1, 0.1), ks=(0.4, 0.4, 0.4), exponent=30)
GREY = Material(name="grey", ka=(0.5,) * 3, kd=(0.5,) * 3)


def scene(**kw) -> Scene:
    floor = TriangleMesh("/Floor", positions=[(-3, 0, 3), (3, 0, 3), (3, 0, -3), (-3, 0, -3)],
                         indices=[(0, 1, 2), (0, 2, 3)], normals=[(0, 1, 0)] * 4, material=GREY)
    base = dict(camera=Camera(position=(0, 2, 6), forward=(0, -0.316228, -0.948683), up=(0, 0.948683, -0.316228),
                              fov_x=50, width=40, height=30),
                shapes=(Sphere("/Ball", (0, 1, 0), 1.0, RED), floor,
                        Disk("/Disk", (2, 0.5, 0), (0, 0, 1), 0.4, GREY),
                        Rectangle("/Card", (-2, 0.5, 0), (0.4, 0, 0), (0, 0.4, 0), GREY)),
                lights=(Light("/Key", "point", position=(3, 5, 4)),
                        Light("/Spot", "spot", position=(0, 4, 0), direction=(0, -1, 0), cutoff_angle=30,
                              spot_exponent=2, color=(0.5, 0.5, 0.2)),
                        Light("/Sun", "directional", direction=(0, -1, -1), color=(0.2, 0.2, 0.3))),
                light_model=LightModel(ambient=(0.1, 0.1, 0.1)))
    base.update(kw)
    return Scene(**base)


def test_zero_terms_are_left_out():
    d = material_dict(GREY)
    assert "specular_reflectance" not in d and "exponent" not in d and "emission" not in d
    assert "ambient_reflectance" not in d  # ka == kd: the plugin's default
    l = light_dict(Light("/L", "point"))
    assert "attenuation" not in l and "ambient" not in l


def test_xml_and_dict_render_identically(variant, tmp_path):
    s = scene()
    a = render_scene(s, BuildOptions()).image
    import mitsuba as mi
    write_xml(s, tmp_path / "scene.xml")
    assert (tmp_path / "scene_meshes" / "shape1.ply").exists()
    ms = mi.load_file(str(tmp_path / "scene.xml"))
    b = np.array(mi.render(ms, spp=1), dtype=np.float32)[..., :3]
    assert a.max() > 0.1
    np.testing.assert_array_equal(a, b)


def test_physical_xml_and_dict_render_identically(variant, tmp_path):
    s = scene(light_model=LightModel(mode="physical"))
    a = render_scene(s, BuildOptions(mode="physical", integrator="direct", spp=4)).image
    import mitsuba as mi
    write_xml(s, tmp_path / "p.xml", BuildOptions(mode="physical", integrator="direct", spp=4))
    b = np.array(mi.render(mi.load_file(str(tmp_path / "p.xml")), spp=4), dtype=np.float32)[..., :3]
    assert a.max() > 0.01
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)


def test_orthographic_extent(variant):
    """An orthographic camera of width 4 sees x in [-2, 2]: pixel centres at -2 + (i + 0.5) * 4 / W."""
    import mitsuba as mi
    cam = Camera(position=(0, 0, 5), forward=(0, 0, -1), up=(0, 1, 0), projection="orthographic",
                 ortho_width=4.0, ortho_height=2.0, width=8, height=4)
    s = Scene(camera=cam, shapes=(Rectangle("/R", (0, 0, 0), (10, 0, 0), (0, 10, 0), GREY),))
    ms = build_and_load(s, BuildOptions())
    img = np.array(mi.render(ms, integrator=mi.load_dict({"type": "aov", "aovs": "p:position"}), spp=1))
    xs = -2 + (np.arange(8) + 0.5) * 0.5
    ys = 1 - (np.arange(4) + 0.5) * 0.5
    np.testing.assert_allclose(img[0, :, 0], xs, atol=1e-5)
    np.testing.assert_allclose(img[:, 0, 1], ys, atol=1e-5)


def test_perspective_fov_x(variant):
    """fov_x = 90 degrees: the right edge of the film is at x = z-distance."""
    import mitsuba as mi
    cam = Camera(position=(0, 0, 1), forward=(0, 0, -1), up=(0, 1, 0), fov_x=90.0, width=2, height=2)
    s = Scene(camera=cam, shapes=(Rectangle("/R", (0, 0, 0), (10, 0, 0), (0, 10, 0), GREY),))
    ms = build_and_load(s, BuildOptions())
    img = np.array(mi.render(ms, integrator=mi.load_dict({"type": "aov", "aovs": "p:position"}), spp=1))
    # pixel centres at NDC +-0.5 -> x = +-0.5 * tan(45 deg) * 1
    np.testing.assert_allclose(img[0, :, 0], [-0.5, 0.5], atol=1e-5)
    np.testing.assert_allclose(img[:, 0, 1], [0.5, -0.5], atol=1e-5)


def test_flat_meshes_go_to_mitsuba_without_their_redundant_normals():
    """A mesh whose every corner normal is its triangle's own unit normal (winding order) is built without
    vertex normals (Mitsuba's flat shading gives the same N); a flipped, tilted, non-planar-smooth or
    degenerate one keeps them."""
    import numpy as np

    from scenecompiler.mitsuba.shapes import FLAT_NORMAL_TOL, without_redundant_normals
    from scenecompiler.model import TriangleMesh
    quad = np.array([(-1.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 0.0, -1.0), (-1.0, 0.0, -1.0)])
    tri = np.array([(0, 1, 2), (0, 2, 3)])
    up = np.tile((0.0, 1.0, 0.0), (4, 1))

    def mesh(n, p=quad, t=tri):
        return TriangleMesh("/M", p, t, normals=n)
    assert without_redundant_normals(mesh(up)).normals is None
    assert without_redundant_normals(mesh(up * 3.0)).normals is None            # non-unit, same direction
    nearly = up + np.array([0.3 * FLAT_NORMAL_TOL, 0.0, 0.0])
    assert without_redundant_normals(mesh(nearly)).normals is None
    assert without_redundant_normals(mesh(-up)).normals is not None             # against the winding
    tilted = np.tile((0.0, 1.0, 10.0 * FLAT_NORMAL_TOL), (4, 1))
    assert without_redundant_normals(mesh(tilted)).normals is not None
    bent = up.copy()
    bent[1] = (0.6, 0.8, 0.0)                                                    # one smooth corner
    assert without_redundant_normals(mesh(bent)).normals is not None
    flat_tri = np.array([(0, 1, 2), (0, 2, 3), (0, 0, 1)])                      # a degenerate triangle
    assert without_redundant_normals(mesh(up, t=flat_tri)).normals is not None
    assert without_redundant_normals(mesh(None)).normals is None
    kept = without_redundant_normals(mesh(up))
    assert np.array_equal(kept.positions, quad) and np.array_equal(kept.indices, tri)


def test_equal_lights_stay_two_emitters(variant):
    """Mitsuba's parser merges nodes of equal properties, but for its own emitters and shapes, and a
    Python emitter is neither: two equal point lights beside a dome (so not preloaded one by one) were
    one object listed twice, with one id and one set of parameters for both (a sweep of one light's
    intensity changed both).  The scene is loaded without that merge: two objects, two ids."""
    import mitsuba as mi
    twin = Light("/A", "point", position=(0, 4, 0))
    s = scene(lights=(twin, Light("/B", "point", position=(0, 4, 0))),
              light_model=LightModel(mode="physical", ambient=(0.1, 0.1, 0.1)))
    ms = build_and_load(s, BuildOptions(mode="physical", integrator="direct", spp=4))
    ems = [e for e in ms.emitters() if e.id().startswith("light")]
    assert sorted(e.id() for e in ems) == ["light0", "light1"] and ems[0] is not ems[1]
    keys = set(mi.traverse(ms).keys())
    assert any(k.startswith("light0.") for k in keys) and any(k.startswith("light1.") for k in keys)


def test_xml_plugins_carry_the_ids_of_the_dict_scene(variant, tmp_path):
    """Lights and analytic shapes of the XML have the ids the dict scene gives them (light0,
    shape0, ...), so that mi.traverse names the lights' parameters alike (they were anonymous,
    'object_<address>'; a BSDF is named by its id, mat0, ..., in the XML and under its shape in the
    dict scene)."""
    import mitsuba as mi
    s = scene(light_model=LightModel(mode="physical"))
    opts = BuildOptions(mode="physical", integrator="direct", spp=4)
    write_xml(s, tmp_path / "p.xml", opts)
    xs, ds = mi.load_file(str(tmp_path / "p.xml")), build_and_load(s, opts)
    lights = {k for k in mi.traverse(ds).keys() if k.startswith("light")}
    assert lights and lights <= set(mi.traverse(xs).keys())
    assert sorted(e.id() for e in xs.emitters()) == sorted(e.id() for e in ds.emitters()) == ["light0", "light1", "light2"]
    assert sorted(sh.id() for sh in xs.shapes()) == sorted(sh.id() for sh in ds.shapes())


def test_lights_built_from_properties_equal_load_dict(variant):
    """load_built creates each phong_* light from a mi.Properties (build._emitter_properties) instead of
    mi.load_dict's parsing: every attribute, the id, the sampling weight and the traversed parameters of
    the light are those load_dict gives, for point, spot, directional and distant lights, classic and
    physical, with every optional colour and attenuation parameter."""
    import mitsuba as mi
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.loading import _emitter_properties
    lights = (Light("/P", "point", position=(0.1, 2.0, -0.3), color=(0.2, 0.4, 0.6), ambient=(0.1, 0.2, 0.3),
                    diffuse=(0.3, 0.2, 0.1), specular=(0.7, 0.7, 0.7), attenuation="gl",
                    gl_attenuation=(1.0, 0.1, 0.01)),
              Light("/Q", "point", position=(1.0, 1.0, 1.0), attenuation="smooth", radius=2.5),
              Light("/S", "spot", position=(0, 4, 0), direction=(0.6, -0.8, 0.0), cutoff_angle=33.3,
                    spot_exponent=2.5, softness=0.2, color=(0.5, 0.5, 0.2), attenuation="linear", radius=7.0),
              Light("/D", "directional", direction=(0, -1, -1), color=(0.2, 0.2, 0.3)),
              Light("/A", "directional", direction=(0.3, -1, 0.2), color=(0.9, 0.8, 0.7), angle=2.0))
    keys = ("kind", "position", "direction", "frame", "intensity", "ambient", "diffuse", "specular", "attenuation",
            "radius", "gl_attenuation", "cutoff_angle", "exponent", "softness", "cos_cutoff",
            "diffuse_follows_intensity", "specular_follows_intensity")
    seen = set()
    for mode, integ in (("classic", "phong_local"), ("physical", "direct")):
        built = build_scene(scene(lights=lights), BuildOptions(mode=mode, integrator=integ))
        for k in built.light_ids:
            d = built.plugins[k]
            props = _emitter_properties(d, k)
            assert props is not None, d
            ours, theirs = mi.PluginManager.instance().create_object(props), mi.load_dict(dict(d, id=k))
            seen.add(d["type"])
            for obj in (ours, theirs):
                assert obj.id() == k
            assert [getattr(ours, x, None) for x in keys] == [getattr(theirs, x, None) for x in keys], d
            assert ours.sampling_weight() == theirs.sampling_weight()
            assert str(mi.traverse(ours)) == str(mi.traverse(theirs))
    assert seen == {"phong_point", "phong_spot", "phong_directional", "phong_distant"}
    # anything but numbers, strings, 3-lists, vectors and rgb colours is left to load_dict
    assert _emitter_properties({"type": "phong_point", "intensity": {"type": "bitmap", "filename": "x.exr"}}, "x") is None


def test_a_light_key_no_plugin_reads_is_still_reported(variant):
    """A key the light plugin does not read (a caller's edit of a BuiltScene) is an error of the scene
    load naming it, as with mi.load_dict, not silently dropped by the light creation from Properties."""
    import pytest
    from scenecompiler.mitsuba.build import build_scene
    from scenecompiler.mitsuba.loading import load_built
    built = build_scene(scene(), BuildOptions(mode="classic", integrator="phong_local"))
    k = built.light_ids[0]
    built.plugins[k] = dict(built.plugins[k], intensty=2.0)
    with pytest.raises(Exception, match="intensty"):
        load_built(built)


def test_warm_render_renders_again_only_after_a_compilation(variant):
    """warm_render times a render whose kernels all came from Dr.Jit's kernel cache: a render that
    compiled a kernel (a literal no cache holds yet) is rendered again, a cached one only once, and
    a caller's kernel history is left alone (untimed render, then the timed one; the flag stays on)."""
    import uuid
    import drjit as dr
    import mitsuba as mi
    from scenecompiler.mitsuba.render import warm_render
    import pytest
    from scenecompiler.mitsuba.variants import set_variant
    if not variant.startswith(("llvm", "cuda")):
        pytest.skip("needs a JIT variant")
    c = 1.0 + (uuid.uuid4().int % 10 ** 6) * 1e-9
    calls = []

    def render():
        calls.append(1)
        return dr.arange(mi.Float, 64) * c + 0.25

    expected = np.arange(64, dtype=np.float32) * np.float32(c) + np.float32(0.25)
    for want in (2, 1):
        calls.clear()
        arr, seconds = warm_render(render)
        assert len(calls) == want and seconds > 0
        np.testing.assert_allclose(arr, expected, rtol=1e-6)
    assert not dr.flag(dr.JitFlag.KernelHistory)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        calls.clear()
        warm_render(render)
        assert len(calls) == 2 and dr.flag(dr.JitFlag.KernelHistory)
        assert dr.kernel_history([dr.KernelType.JIT])   # the caller's entries are still there
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        dr.kernel_history()
    if "scalar_rgb" in mi.variants():
        set_variant("scalar_rgb")
        try:
            calls.clear()
            warm_render(lambda: calls.append(1) or mi.Float(1.0))
            assert calls == [1]   # no kernels: the first render is a warm one
        finally:
            set_variant(variant)
