"""A built scene -> ``mi.Scene``: :func:`load_built` instantiates the BSDFs, meshes and (where it is
faster) the ``phong_*`` lights of a :class:`~scenecompiler.mitsuba.build.BuiltScene` and loads it;
:func:`build_and_load` builds and loads a model scene in one call.

Needs an active Mitsuba variant (``scenecompiler.mitsuba.variants.set_variant``).
"""
from __future__ import annotations

from ..model import Scene
from .build import BuildOptions, BuiltScene, build_scene
from .shapes import mesh_object


def build_and_load(scene: Scene, opts: BuildOptions = BuildOptions()):
    """Build and load the Mitsuba scene (``mi.Scene``) of a model scene."""
    return load_built(build_scene(scene, opts))


#: the phong_plugin emitters (Python classes) that load_built instantiates itself
_PYTHON_EMITTERS = ("phong_point", "phong_spot", "phong_directional", "phong_distant")


def _preload_emitters(built: BuiltScene, d: dict) -> None:
    """Instantiate the scene's phong_* emitters one by one, in ``d``: the scene's load_dict would build
    them on its worker threads, which contend for the GIL (about 40% slower with thousands of lights).
    Each is created from the ``mi.Properties`` load_dict would parse (:func:`_emitter_properties`).

    Only when every emitter of the scene is such a light: Mitsuba lists the emitters of objects given to
    load_dict before those it builds from dicts, so mixing the two would reorder them (and change the
    light a physical integrator picks for a sample).  Then the order, ids and objects are those of the
    scene's own load.  When one fails, all stay dicts, so that the scene load reports it as before
    (with its node name)."""
    import mitsuba as mi
    ours = [k for k in built.light_ids if isinstance(d.get(k), dict) and d[k].get("type") in _PYTHON_EMITTERS]
    if not ours or len(ours) != len(built.light_ids) or any(m.emitter is not None for m in built.meshes) or any(
            isinstance(v, dict) and (k == "ambient_env" or "emitter" in v) for k, v in d.items()):
        return
    loaded = {}
    create = mi.PluginManager.instance().create_object
    try:
        for k in ours:
            props = _emitter_properties(d[k], k)
            if props is None:
                loaded[k] = mi.load_dict(dict(d[k], id=k))
                continue
            loaded[k] = create(props)
            if props.unqueried():
                return  # a key the plugin does not read: the scene load reports it, as load_dict does
    except Exception:  # noqa: BLE001 - reported by the scene load
        return
    d.update(loaded)


def _emitter_properties(spec: dict, ident: str):
    """The ``mi.Properties`` that ``mi.load_dict`` would build from a light's dict (numbers, strings,
    3-lists, Mitsuba vectors, and ``{"type": "rgb"}`` colours as double-precision colours), or None
    for anything else (then load_dict builds it).  Without load_dict's parsing a light is created in
    about half the time (140 -> 80 us; thousands of lights)."""
    import mitsuba as mi
    props = mi.Properties(spec["type"])
    props.set_id(ident)
    for k, v in spec.items():
        if k == "type":
            continue
        if isinstance(v, dict):
            if v.get("type") != "rgb" or set(v) != {"type", "value"}:
                return None
            props[k] = mi.ScalarColor3d(*(float(x) for x in v["value"]))
        elif isinstance(v, (bool, int, float, str, mi.ScalarVector3f, mi.ScalarPoint3f)) or (
                isinstance(v, list) and len(v) == 3):
            props[k] = v
        else:
            return None
    return props


def load_built(built: BuiltScene):
    """``mi.load_dict`` of a :class:`BuiltScene` (possibly edited by the caller).

    Every BSDF is instantiated once and handed to its shapes: meshes built from numpy need the
    object at construction, and a top-level object cannot be the target of a ``{'type': 'ref'}``.
    """
    import mitsuba as mi
    from phong_plugin import attach_scene
    bsdfs = {k: mi.load_dict(v) for k, v in built.bsdfs.items()}
    d = {}
    for k, v in built.plugins.items():
        if isinstance(v, dict) and isinstance(v.get("bsdf"), dict) and v["bsdf"].get("type") == "ref":
            v = dict(v, bsdf=bsdfs[v["bsdf"]["id"]])
        d[k] = v
    for m in built.meshes:
        em = mi.load_dict(m.emitter) if m.emitter is not None else None
        d[m.id] = mesh_object(m.mesh, bsdfs[m.bsdf_id], em, shape_id=m.id)
    _preload_emitters(built, d)
    # Not optimize: Mitsuba's parser would merge nodes of equal properties, sparing only its own
    # emitters and shapes, and it takes a Python emitter for neither: two equal phong_point lights
    # became one object listed twice (one id, one set of parameters for both), and two shapes with
    # equal phong_area dicts (two emissive spheres of one colour in a two-sided scene, two equal shaped
    # RectLights) one emitter, which it then refused ("an endpoint can only be attached to a single
    # shape"). Every BSDF and mesh here is an object already: there is nothing else to merge.
    mscene = mi.load_dict(d, optimize=False)
    attach_scene(mscene)  # Mitsuba does not forward set_scene to Python emitters
    return mscene
