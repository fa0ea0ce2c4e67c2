"""Walking the composed stage: visibility, purpose, instancing, dispatch.

- Traversal: ``Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)`` from
  the pseudo-root (active, loaded, defined, non-abstract prims; instanceable
  prims are walked through their instance proxies, so each instance is
  placed with its own world transform).
- Visibility: a prim whose ``visibility`` is ``invisible`` at the time code
  hides its whole subtree (UsdGeom's inherited visibility, what
  ``ComputeVisibility`` gives).  Invisible lights are skipped too.
- Purpose: a prim's purpose is its authored ``purpose``, else its parent's
  (``ComputePurpose``); ``guide`` and ``proxy`` gprims and lights are
  skipped, ``default`` and ``render`` kept.
- ``UsdGeom.PointInstancer``: ``ComputeInstanceTransformsAtTime`` (prototype
  root xform included, mask applied by us from ``ComputeMaskAtTime``), and
  each instance walks its prototype subtree with
  ``world = instancer_world @ instance @ relative(prim -> prototype root)``.
  The instancer's own children are not walked as ordinary prims
  (prototypes are only drawn through instances).
- Anything else Imageable that we do not model (BasisCurves, Points,
  NurbsPatch, Volume, unknown light types, prims of unregistered types) is
  warned about and listed in ``Scene.ignored``; its children are still walked.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np
from pxr import Usd, UsdGeom, UsdLux, UsdShade

from ..model import Environment, Light
from . import geometry, gprims, lights, linking, materials, mesh_lights
from .context import ReadContext, gf_to_np

XfFn = Callable[[Usd.Prim], np.ndarray]
_SKIP_PURPOSES = (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy)
_PREDICATE = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)


@dataclass
class Collected:
    shapes: list = field(default_factory=list)
    lights: list[Light] = field(default_factory=list)
    ambient: list[np.ndarray] = field(default_factory=list)
    environments: list[Environment] = field(default_factory=list)
    cameras: list[Usd.Prim] = field(default_factory=list)
    render_settings: list[Usd.Prim] = field(default_factory=list)
    #: light prims that author a light or shadow link collection (UsdLux light linking)
    linked: list[Usd.Prim] = field(default_factory=list)


def walk_stage(ctx: ReadContext) -> Collected:
    out = Collected()
    for child in ctx.stage.GetPseudoRoot().GetFilteredChildren(_PREDICATE):
        _walk(ctx, child, None, UsdGeom.Tokens.default_, out, depth=0)
    _apply_linking(ctx, out)
    return out


def _apply_linking(ctx: ReadContext, out: Collected) -> None:
    """UsdLux light and shadow linking (docs/model.md §4.2, :mod:`.linking`): each light of a prim that
    authors a link collection gets the indices of the shapes it lights and of those that shadow it."""
    if not out.linked:
        return
    paths = [s.prim_path for s in out.shapes]
    sets = {}
    for prim in out.linked:
        authored = [n for n in linking.COLLECTIONS if ctx.has_opinion_prefix(prim, f"collection:{n}")]
        if authored:
            sets[str(prim.GetPath())] = linking.link_sets(prim, paths, authored)
    out.lights = [replace(l, light_link=sets[l.prim_path][0], shadow_link=sets[l.prim_path][1])
                  if l.prim_path in sets else l for l in out.lights]


def _walk(ctx: ReadContext, root: Usd.Prim, xf: Optional[XfFn], purpose: str, out: Collected, depth: int) -> None:
    stack = [(root, purpose)]
    registry = Usd.SchemaRegistry()
    while stack:
        prim, inherited = stack.pop()
        tn = str(prim.GetTypeName())
        imageable = prim.IsA(UsdGeom.Imageable)
        p = inherited
        if imageable:
            # visibility and purpose unauthored: their fallbacks (inherited, default); asked only when a
            # layer has an opinion (ctx.has_opinion: one lookup of the prim's names, reused by the readers)
            img = UsdGeom.Imageable(prim)
            if ctx.has_opinion(prim, "visibility") and \
                    img.GetVisibilityAttr().Get(ctx.time) == UsdGeom.Tokens.invisible:
                continue  # the whole subtree is invisible
            if ctx.has_opinion(prim, "purpose"):
                pa = img.GetPurposeAttr()
                if pa.HasAuthoredValue():
                    p = pa.Get(ctx.time)
        descend = True
        skip = p in _SKIP_PURPOSES

        if tn in geometry.GEOMETRY_TYPES:
            if not skip:
                _gprim(ctx, prim, tn, xf, out)
        elif tn == "PointInstancer":
            descend = False
            if not skip:
                _point_instancer(ctx, prim, xf, p, out, depth)
        elif tn in lights.LIGHT_TYPES:
            if not skip:
                light, amb = lights.read_light(ctx, prim, _world(ctx, prim, xf), tn)
                if light is not None:
                    out.lights.append(light)
                    if ctx.has_opinion_prefix(prim, "collection:"):
                        out.linked.append(prim)
                if isinstance(amb, Environment):
                    out.environments.append(amb)
                elif amb is not None:
                    out.ambient.append(amb)
        elif tn == "Camera":
            if xf is None:
                out.cameras.append(prim)
        elif tn == "RenderSettings":
            out.render_settings.append(prim)
            descend = False
        elif prim.IsA(UsdShade.Material) or tn in ("RenderProduct", "RenderVar", "RenderPass"):
            descend = False  # no geometry below; shaders are read through bindings
        elif prim.IsA(UsdLux.BoundableLightBase) or prim.IsA(UsdLux.NonboundableLightBase) \
                or prim.HasAPI(UsdLux.LightAPI) and not prim.IsA(UsdGeom.Gprim):
            if not skip:
                ctx.ignore(prim, tn or "light", "unsupported light type; ignored", emits=lights.emits(ctx, prim))
        elif prim.IsA(UsdLux.LightFilter):
            ctx.ignore(prim, tn, "light filters are not modelled")
        elif imageable and prim.IsA(UsdGeom.Gprim):
            if not skip:
                ctx.ignore(prim, tn, "unsupported geometry type; ignored")
        elif tn and registry.FindConcretePrimDefinition(tn) is None:
            ctx.ignore(prim, tn, "unknown prim type (no registered schema); ignored")
        if prim.HasAPI(UsdLux.MeshLightAPI) and not skip and tn != "Mesh":
            ctx.ignore(prim, "MeshLightAPI", "mesh lights are not modelled; the mesh is drawn unlit by itself",
                       emits=lights.emits(ctx, prim))
        elif prim.HasAPI(UsdLux.VolumeLightAPI) and not skip:
            ctx.ignore(prim, "VolumeLightAPI", "volume lights are not modelled; ignored", emits=lights.emits(ctx, prim))

        if descend:
            children = prim.GetFilteredChildren(_PREDICATE)
            stack.extend((c, p) for c in reversed(list(children)))


def _world(ctx: ReadContext, prim: Usd.Prim, xf: Optional[XfFn]) -> np.ndarray:
    return ctx.world(prim) if xf is None else xf(prim)


def _gprim(ctx: ReadContext, prim: Usd.Prim, tn: str, xf: Optional[XfFn], out: Collected) -> None:
    M = _world(ctx, prim, xf)
    mat = materials.material_for(ctx, prim)
    if tn == "Mesh":
        subsets = materials.subset_materials(ctx, prim) if _has_subsets(prim) else None
        shapes = geometry.read_mesh(ctx, prim, M, mat, subsets)
        if prim.HasAPI(UsdLux.MeshLightAPI):
            shapes = mesh_lights.emitting(ctx, prim, shapes)   # an emissive surface (docs/model.md §4.2)
        out.shapes.extend(shapes)
    else:
        out.shapes.extend(gprims.read_gprim(ctx, prim, M, mat, tn))


def _has_subsets(prim: Usd.Prim) -> bool:
    return any(c.GetTypeName() == "GeomSubset" for c in prim.GetFilteredChildren(_PREDICATE))


def _point_instancer(ctx: ReadContext, prim: Usd.Prim, xf: Optional[XfFn], purpose: str, out: Collected,
                     depth: int) -> None:
    if depth > 16:
        raise ctx.error("point instancers nested more than 16 deep", prim, "prototypes")
    pi = UsdGeom.PointInstancer(prim)
    protos = pi.GetPrototypesRel().GetForwardedTargets()
    idx = np.asarray(ctx.get(prim, pi.GetProtoIndicesAttr()) or [], dtype=np.int64)
    for name in ("positions", "orientations", "orientationsf", "scales", "velocities", "angularVelocities"):
        a = prim.GetAttribute(name)
        if a and a.HasAuthoredValue():
            ctx.get(prim, a)  # NaN / Inf check with the attribute's name
    if idx.size == 0:
        return
    if idx.min() < 0 or idx.max() >= len(protos):
        raise ctx.error(f"protoIndices out of range [0, {len(protos)})", prim, "protoIndices")
    xforms = pi.ComputeInstanceTransformsAtTime(ctx.time, ctx.time, UsdGeom.PointInstancer.IncludeProtoXform,
                                                UsdGeom.PointInstancer.IgnoreMask)
    if xforms is None or len(xforms) != idx.size:
        raise ctx.error("instance transforms could not be computed (positions / protoIndices sizes differ?)",
                        prim, "positions")
    mask = list(pi.ComputeMaskAtTime(ctx.time) or [])
    M_pi = _world(ctx, prim, xf)
    proto_prims = []
    for path in protos:
        pp = ctx.stage.GetPrimAtPath(path)
        if not pp or not pp.IsValid():
            raise ctx.error(f"prototype {path} does not exist", prim, "prototypes")
        proto_prims.append(pp)
    for i, (k, X) in enumerate(zip(idx, xforms)):
        if mask and not mask[i]:
            continue
        Xn = gf_to_np(X)
        if not np.all(np.isfinite(Xn)):
            raise ctx.error(f"instance {i} transform contains NaN or Inf", prim, "positions")
        proto = proto_prims[int(k)]
        inst = M_pi @ Xn  # M_pi already carries metersPerUnit; Xn is in instancer units

        def xf_i(p: Usd.Prim, _inst=inst, _root=proto) -> np.ndarray:
            return _inst if p == _root else _inst @ ctx.relative(p, _root)

        _walk(ctx, proto, xf_i, purpose, out, depth + 1)
