"""A Mitsuba scene kept loaded across animation frames, updated in place where the topology allows.

- :class:`LiveScene` -- ``set(scene)`` builds the frame's :class:`~scenecompiler.mitsuba.build.BuiltScene`,
  compares it with the loaded one and either changes the differing values through ``mi.traverse``
  (``params[key] = value; params.update()``: the same ``mi.Scene``, so Dr.Jit reuses the compiled
  kernel wherever the value lives in an opaque JIT array) or loads the new build (a *rebuild*).
  ``render()`` renders the loaded scene.
- :func:`update_plan` -- the comparison: the traverse updates from one build to the next, or None.

What can change in place (the leaf of the built dicts -> its ``mi.traverse`` key):

- mesh ``vertex_positions``, ``vertex_normals``, ``vertex_texcoords`` (same faces, same attributes);
- BSDF values (``shapeK.bsdf.diffuse_reflectance.value``, ``specular_reflectance``, ``exponent``,
  ``ambient_reflectance``, ``emission``) when the material keeps the same terms;
- the camera's ``to_world`` and ``fov`` (``sensor.x_fov``), near and far clip;
- a sphere's centre and radius (``shapeK.to_world``), a disk's or rectangle's ``to_world``;
- a light parameter that the emitter lists in its ``traverse`` (today ``phong_*`` list only
  ``intensity``; a position, direction, cone or attenuation change rebuilds the scene).

Everything else rebuilds: other shapes, lights or materials, a term appearing or vanishing (the
"model only what the scene needs" choice of terms is made when the kernel is traced), film size,
integrator options.  Kernel reuse: values that ``phong_local`` reads as Python numbers at trace time
(every light parameter and the eye position of the local viewer, docs/model.md §2) are literals in
the traced kernel, so changing them traces and compiles a new kernel although the scene is updated
in place; BSDF values, mesh points, sphere transforms and the field of view are opaque arrays and
keep the kernel.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Optional

import numpy as np

from ..model import Scene
from .build import BuildOptions, BuiltScene, build_scene
from .loading import load_built
from .sampling import render_image

__all__ = ["LiveScene", "update_plan", "BUILT", "UPDATED", "UNCHANGED"]

BUILT, UPDATED, UNCHANGED = "built", "updated", "unchanged"


def _leaves(d: Any, path: tuple = ()) -> dict[tuple, Any]:
    """Flatten a plugin dict into path -> comparable value (transforms as matrices, bitmaps as arrays)."""
    if isinstance(d, dict):
        out: dict[tuple, Any] = {}
        for k, v in d.items():
            out.update(_leaves(v, path + (k,)))
        return out
    return {path: d}


def _same(a: Any, b: Any) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, (str, bool, int, float, type(None))):
        return a == b
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return np.array_equal(_array(a), _array(b))


def _array(v: Any) -> np.ndarray:
    """A Mitsuba transform, vector or bitmap as a numpy array for comparison."""
    m = getattr(v, "matrix", None)
    return np.asarray(m if m is not None else v, dtype=np.float64)


def _is_transform(v: Any) -> bool:
    return hasattr(v, "matrix") and hasattr(v, "inverse")


def _sphere_to_world(center, radius):
    import mitsuba as mi
    return mi.ScalarTransform4f().translate([float(x) for x in center]) @ mi.ScalarTransform4f().scale(float(radius))


def _keys_for(owner: str, leaf: tuple) -> list[str]:
    """Candidate traverse keys of a changed leaf of plugin ``owner``."""
    name = ".".join((owner,) + leaf)
    keys = [name]
    if leaf[-1] == "value" and len(leaf) > 1:
        keys.append(".".join((owner,) + leaf[:-1]))
    if owner == "sensor" and leaf == ("fov",):
        keys = ["sensor.x_fov"]  # sensor.sensor_dict uses fov_axis 'x'
    return keys


def _converted(current: Any, value: Any) -> Any:
    """``value`` (as the build dict has it) in the type of the parameter ``current``, or raise TypeError."""
    if _is_transform(value):
        return value
    if isinstance(value, (list, tuple)):
        vals = [float(x) for x in value]
        if type(current).__name__.startswith("Float") or isinstance(current, float):
            if len(set(vals)) != 1:
                raise TypeError("an RGB value for a scalar parameter")
            return type(current)(vals[0])
        return type(current)(*vals)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return type(current)(float(value))
    raise TypeError(f"cannot convert {type(value).__name__}")


def update_plan(old: BuiltScene, new: BuiltScene, params) -> Optional[list[tuple[str, Any]]]:
    """The ``(traverse key, value)`` updates that turn the loaded ``old`` build into ``new``, or None when
    the scene must be rebuilt (module docstring).  ``params``: ``mi.traverse`` of the loaded scene."""
    if (set(old.plugins) != set(new.plugins) or old.bsdf_ids != new.bsdf_ids or old.shape_ids != new.shape_ids
            or old.light_ids != new.light_ids or set(old.bsdfs) != set(new.bsdfs)):
        return None
    changes: list[tuple[str, Any]] = []

    def diff(prefixes: list[str], a: dict, b: dict) -> bool:
        """Append the updates from dict ``a`` to ``b`` (traverse keys under ``prefixes``); False: rebuild."""
        la, lb = _leaves(a), _leaves(b)
        if set(la) != set(lb):
            return False
        for leaf, v in lb.items():
            if _same(la[leaf], v):
                continue
            key = next((k for prefix in prefixes for k in _keys_for(prefix, leaf) if k in params), None)
            if key is None:
                return False
            try:
                changes.append((key, _converted(params[key], v)))
            except TypeError:
                return False
        return True

    for pid, d in new.plugins.items():
        o = old.plugins[pid]
        if not isinstance(d, dict):
            if d != o:
                return None
            continue
        if d.get("type") == "sphere" and isinstance(o, dict) and f"{pid}.to_world" in params:
            # Mitsuba's sphere exposes its centre and radius as one to_world transform
            placed = ("center", "radius")
            if not all(_same(o.get(k), d.get(k)) for k in placed):
                changes.append((f"{pid}.to_world", _sphere_to_world(d["center"], d["radius"])))
            o = {k: v for k, v in o.items() if k not in placed}
            d = {k: v for k, v in d.items() if k not in placed}
        if pid in new.light_ids and "sampling_weight" in d:
            # The light choice in proportion to power (light_power.py) is not traversable; a stale weight
            # changes only the variance of a Monte Carlo render, never its expectation, so it does not
            # force a rebuild (a rebuild, for another reason, refreshes it).
            o = {k: v for k, v in o.items() if k != "sampling_weight"}
            d = {k: v for k, v in d.items() if k != "sampling_weight"}
        if not diff([pid], o, d):
            return None
    users: dict[str, list[str]] = {}
    for m in new.meshes:
        users.setdefault(m.bsdf_id, []).append(m.id)
    for pid, d in new.plugins.items():
        if isinstance(d, dict) and isinstance(d.get("bsdf"), dict) and d["bsdf"].get("type") == "ref":
            users.setdefault(d["bsdf"]["id"], []).append(pid)
    for bid, d in new.bsdfs.items():
        # a BSDF shared by several shapes is listed once by mi.traverse, under one of them
        if not diff([f"{sid}.bsdf" for sid in users.get(bid, [])], old.bsdfs[bid], d):
            return None
    if len(old.meshes) != len(new.meshes):
        return None
    for a, b in zip(old.meshes, new.meshes):
        ma, mb = a.mesh, b.mesh
        if (a.id != b.id or a.bsdf_id != b.bsdf_id or not _same_dict(a.emitter, b.emitter)
                or not np.array_equal(ma.indices, mb.indices) or ma.positions.shape != mb.positions.shape
                or (ma.normals is None) != (mb.normals is None) or (ma.texcoords is None) != (mb.texcoords is None)):
            return None
        for name, x, y in (("vertex_positions", ma.positions, mb.positions), ("vertex_normals", ma.normals, mb.normals),
                           ("vertex_texcoords", ma.texcoords, mb.texcoords)):
            if x is None or np.array_equal(x, y):
                continue
            key = f"{b.id}.{name}"
            if key not in params:
                return None
            changes.append((key, type(params[key])(np.ascontiguousarray(y, dtype=np.float32).ravel())))
    return changes


def _same_dict(a: Optional[dict], b: Optional[dict]) -> bool:
    if a is None or b is None:
        return a is b
    la, lb = _leaves(a), _leaves(b)
    return set(la) == set(lb) and all(_same(la[k], lb[k]) for k in la)


class LiveScene:
    """One loaded Mitsuba scene across frames (module docstring).

    ``opts``: the build options of every frame.  After :meth:`set`: ``action`` (``built``,
    ``updated`` or ``unchanged``), ``updated_keys`` (the traverse keys changed), ``builds`` and
    ``updates`` (counts), ``built`` (the current :class:`BuiltScene`), ``mscene`` (the ``mi.Scene``).
    """

    def __init__(self, opts: BuildOptions = BuildOptions()) -> None:
        self.opts = opts
        self.built: Optional[BuiltScene] = None
        self.mscene = None
        self._params = None
        self.action = ""
        self.updated_keys: tuple[str, ...] = ()
        self.builds = 0
        self.updates = 0

    def set(self, scene: Scene, opts: Optional[BuildOptions] = None) -> str:
        """Make the loaded scene ``scene``: update in place where possible, else rebuild; the action taken."""
        import mitsuba as mi
        if opts is not None and opts != self.opts:
            self.opts, self.built = opts, None
        new = build_scene(scene, self.opts)
        plan = update_plan(self.built, new, self._params) if self.built is not None else None
        if plan is None:
            self.mscene = load_built(new)
            self._params = mi.traverse(self.mscene)
            self.builds += 1
            self.action, self.updated_keys = BUILT, ()
        elif plan:
            for key, value in plan:
                self._params[key] = value
            self._params.update()
            self.updates += 1
            self.action, self.updated_keys = UPDATED, tuple(k for k, _ in plan)
        else:
            self.action, self.updated_keys = UNCHANGED, ()
        self.built = new
        return self.action

    def render(self, spp: Optional[int] = None, seed: Optional[int] = None):
        """The loaded scene's image as ``render`` makes it (:func:`scenecompiler.mitsuba.sampling.render_image`:
        the build options' spp and seed by default)."""
        opts = replace(self.opts, spp=spp or self.opts.spp, seed=self.opts.seed if seed is None else int(seed))
        return render_image(self.mscene, opts)
