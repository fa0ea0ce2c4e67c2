"""Scene model -> Mitsuba scene dict (``mi.load_dict``), choosing only what the scene needs.

- :func:`build_scene` -- the whole scene for a mode (classic: ``phong_local``;
  physical: Mitsuba's ``direct``/``path``/``prb`` with the physical ``phong`` BSDF), as a
  :class:`BuiltScene`: the plugin dicts and the id of every model shape, light and material.
- :class:`BuildOptions` -- how to build; :func:`integrator_dict` -- the integrator it names.

One object each comes from its own module: the sensor and sampler (:mod:`.sensor`), BSDFs
(:mod:`.materials`), shapes (:mod:`.shapes`), emitters (:mod:`.emitters`); :mod:`.loading` turns
a :class:`BuiltScene` into an ``mi.Scene``.

Needs an active Mitsuba variant (``scenecompiler.mitsuba.variants.set_variant``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from ..model import Scene, Sphere, TriangleMesh
from .emitters import area_light_shape, emission_emitter, environment_dict, light_dict, sphere_emitter
from .linking import LINKABLE as _LINKABLE, bsdf_fields, light_fields, link_classes
from .materials import material_dict
from .sensor import sensor_dict
from .shapes import shape_dict, without_redundant_normals
from .values import is_zero, rgb_dict

CLASSIC_INTEGRATOR = "phong_local"


@dataclass(frozen=True)
class BuildOptions:
    """How to build: ``mode`` classic|physical, ``integrator`` (None: phong_local / path), ``spp``, ``seed``,
    ``aovs`` (hit position and shading normal channels, classic only), ``max_depth`` for path tracers,
    ``monte_carlo`` (an estimate to be averaged: the independent sampler, :func:`sampler_dict`), ``terms`` (``phong_local``'s
    per-term AOVs, docs/model.md §9)."""

    mode: str = "classic"
    integrator: Optional[str] = None
    spp: int = 1
    seed: int = 0
    aovs: bool = False
    max_depth: int = -1
    monte_carlo: bool = False
    # Mitsuba ``direct``: light and BSDF samples per pixel sample (None: Mitsuba's default).
    emitter_samples: Optional[int] = None
    bsdf_samples: Optional[int] = None
    terms: bool = False


def integrator_dict(scene: Scene, opts: BuildOptions) -> dict:
    lm = scene.light_model
    name = opts.integrator or (CLASSIC_INTEGRATOR if opts.mode == "classic" else "path")
    if name == CLASSIC_INTEGRATOR:
        d: dict[str, Any] = {"type": CLASSIC_INTEGRATOR}
        if not is_zero(lm.ambient):
            d["ambient"] = rgb_dict(lm.ambient)
        if not is_zero(lm.background):
            d["background"] = rgb_dict(lm.background)
        d.update(shadows=bool(lm.shadows), two_sided=bool(lm.two_sided), local_viewer=bool(lm.local_viewer),
                 clamp=bool(lm.clamp))
        if opts.aovs:
            d["aovs"] = True
        if opts.terms:
            d["terms"] = True
        return d
    d = {"type": name}
    if name == "phong_direct" and opts.terms:
        d["terms"] = True
    if name in ("path", "prb", "prb_basic", "volpath", "prb_projective") and opts.max_depth != -1:
        d["max_depth"] = int(opts.max_depth)
    if name == "direct":
        d["hide_emitters"] = False
        if opts.emitter_samples is not None:
            d["emitter_samples"] = int(opts.emitter_samples)
        if opts.bsdf_samples is not None:
            d["bsdf_samples"] = int(opts.bsdf_samples)
    return d


@dataclass(frozen=True)
class MeshShape:
    """A triangle mesh of the built scene: created from numpy when the scene is loaded (or written as PLY)."""

    id: str
    mesh: TriangleMesh
    bsdf_id: str
    emitter: Optional[dict] = None


@dataclass(frozen=True)
class BuiltScene:
    """The Mitsuba scene of a model scene, as :func:`build_scene` makes it.

    plugins: the top-level plugin dicts by Mitsuba id (``type``, integrator, sensor, analytic
    shapes, lights, environment); analytic shapes refer to their BSDF as ``{"type": "ref", "id":
    ...}``.  bsdfs: BSDF id -> BSDF dict, one per model material.  meshes: the triangle meshes.
    shape_ids / light_ids / bsdf_ids: the Mitsuba id of each entry of ``Scene.shapes``,
    ``Scene.lights`` and ``Scene.materials``, in order.  The dicts may be edited before loading
    (bench swaps in Mitsuba's built-in BSDFs and emitters by these ids).
    """

    plugins: dict[str, Any]
    bsdfs: dict[str, dict] = field(default_factory=dict)
    meshes: tuple[MeshShape, ...] = ()
    shape_ids: tuple[str, ...] = ()
    light_ids: tuple[str, ...] = ()
    bsdf_ids: tuple[str, ...] = ()

    @property
    def shape_index(self) -> dict[str, int]:
        """Mitsuba shape id -> index into ``Scene.shapes``."""
        return {sid: i for i, sid in enumerate(self.shape_ids)}


def build_scene(scene: Scene, opts: BuildOptions = BuildOptions()) -> BuiltScene:
    """The Mitsuba scene for ``scene`` (docs/model.md §2 for classic, §3 for physical mode).

    Classic: ``phong_local`` with the light model's options; every light a
    ``phong_*`` emitter with its classic parameters; area lights become point
    lights (docs/model.md §4).  Physical: the same BSDFs (their physical eval),
    point/spot/directional emitters with inverse-square falloff, area lights as
    Mitsuba ``area`` emitters, DomeLight ambient as a ``constant`` environment,
    material emission as an emitter on the shape (:func:`emission_emitter`).
    """
    mode = opts.mode
    plugins: dict[str, Any] = {"type": "scene", "integrator": integrator_dict(scene, opts),
                               "sensor": sensor_dict(scene.camera, opts.spp, opts.seed, monte_carlo=opts.monte_carlo,
                                                     thin_lens=mode == "physical")}
    two_sided = scene.light_model.two_sided
    textures: dict = {}
    bsdf_ids = tuple(f"mat{i}" for i in range(len(scene.materials)))
    id_of = dict(zip(scene.materials, bsdf_ids))
    bsdfs = {id_of[m]: material_dict(m, two_sided=two_sided, textures=textures) for m in scene.materials}
    meshes = []
    shape_ids = tuple(f"shape{i}" for i in range(len(scene.shapes)))
    links = link_classes(scene)   # light linking (docs/model.md §4.2): a BSDF per material and link class
    for i, (sid, s) in enumerate(zip(shape_ids, scene.shapes)):
        bid = id_of[s.material]
        if links is not None:
            extra = bsdf_fields(links, i)
            bid, base = bid + "".join(f"_{k}{int(v)}" for k, v in extra.items()), bid
            bsdfs.setdefault(bid, dict(bsdfs[base], **extra))
        emitter = None
        if isinstance(s, TriangleMesh):
            s = without_redundant_normals(s)
        if mode == "physical" and s.material.has_emission:
            emitter = emission_emitter(s.material, two_sided, isinstance(s, TriangleMesh) and s.normals is not None)
            if isinstance(s, Sphere):
                emitter = sphere_emitter(emitter, s.center, s.radius)
        if isinstance(s, TriangleMesh):
            meshes.append(MeshShape(sid, s, bid, emitter))
        else:
            plugins[sid] = shape_dict(s, {"type": "ref", "id": bid}, emitter)
    light_ids = tuple(f"light{i}" for i in range(len(scene.lights)))
    for j, (lid, l) in enumerate(zip(light_ids, scene.lights)):
        shp = area_light_shape(l) if mode == "physical" and l.area is not None else None
        plugins[lid] = shp if shp is not None else light_dict(l, mode)
        if links is not None and plugins[lid]["type"] in _LINKABLE:
            plugins[lid].update(light_fields(links, j))
    if mode == "physical" and scene.light_model.environment is not None:
        plugins["ambient_env"] = environment_dict(scene.light_model.environment, scene.light_model.ambient)
    elif mode == "physical" and not is_zero(scene.light_model.ambient):
        plugins["ambient_env"] = {"type": "constant", "radiance": rgb_dict(scene.light_model.ambient)}
    return BuiltScene(plugins=plugins, bsdfs=bsdfs, meshes=tuple(meshes), shape_ids=shape_ids, light_ids=light_ids,
                      bsdf_ids=bsdf_ids)
