"""``phong_direct``: deterministic direct lighting from every delta light, in one render (docs/model.md §3).

At the first surface hit of each camera ray::

    L_o = Le + sum_i f(wi_i, wo) (wi_i.N) Li_i V_i

over every ``phong_point`` / ``phong_spot`` / ``phong_directional`` emitter
of the scene, no light sampling: Li = C * spot(-L.A_s) / d^2 for point and
spot lights (C the radiant intensity), C for directional lights (the
irradiance), V_i a shadow ray.  f (wi.N) is the scene BSDF's own ``eval``
(Mitsuba's BSDF interface: any BSDF, ours or built-in), Le the emission of an
area emitter the camera ray hits (``emission``, on by default when the
scene has one).  The d = 0 rule of docs/model.md §7 applies (L := N,
d_eff = max(d, 1e-12)).

This is what Mitsuba's ``direct`` estimates; ``direct`` picks one light per
sample, so with N lights an exact image took N renders of one light each.
Here the lights are data (as in ``phong_local``,
:mod:`phong_plugin.light_groups`): positions, intensities and cones are
gathered in a Dr.Jit loop per group of lights with the same code (kind,
cone, soft edge, exponent), so the kernel does not depend on the number of
lights.  The physical face of the emitters is evaluated from their data
here (the formula above, docs/model.md §3), not through their
``sample_direction`` (a Dr.Jit virtual call per emitter instance would trace
one branch per light); ``tests/plugin/test_phong_direct.py`` checks it against
Mitsuba's ``direct`` light by light.

.. pluginparameters::

 * - emission
   - |bool|
   - Add Le of the area emitters camera rays hit. (Default: |true|)
 * - terms
   - |bool|
   - Add the channels emission.R/G/B (Le), diffuse.R/G/B and specular.R/G/B: the sum above with
     the BSDF evaluated for its diffuse lobe only (``BSDFContext.type_mask`` DiffuseReflection)
     and for its glossy lobe only (docs/model.md §9); 0 on misses. Traced only when |true|.
     (Default: |false|)

RGB variants only; other emitters (area, environment) are not summed.
"""
from __future__ import annotations

import warnings
from typing import Optional

import drjit as dr
import mitsuba as mi
import numpy as np

from .light_groups import D_ZERO, GroupKey, cone_fields, shaping_features
from .light_loop import DeviceGroup, LightRecord, device_table, linked_here, linked_occluded, spot_from_data
from .light_params import bool_param
from .shadow_ray import ray_from_light

__all__ = ["register"]

_classes_for: dict[str, type] = {}


def _physical_key(light) -> GroupKey:
    cone, soft, power, tint = shaping_features(light)
    return GroupKey(light.kind, "none", cone, soft, power, False, False, True, tint,
                    linked=getattr(light, "link_mask", None) is not None,
                    shadow_linked=getattr(light, "shadow_mask", None) is not None)


def _tables(lights) -> list[tuple[GroupKey, dict, np.ndarray]]:
    """(key, layout, float64 table) per group: GroupKey's layout with the "Cd" columns holding C, the
    radiant intensity (irradiance for directional lights), docs/model.md §3."""
    groups: dict[GroupKey, list] = {}
    for l in lights:
        groups.setdefault(_physical_key(l), []).append(l)
    out = []
    for key, members in groups.items():
        layout = key.layout()
        rows = []
        for l in members:
            row = [0.0] * sum(w for _, w in layout.values())

            def put(name, vals, row=row, layout=layout):
                off, w = layout[name]
                row[off:off + w] = [float(v) for v in vals]
            put("dir" if key.kind == "directional" else "pos",
                l.direction if key.kind == "directional" else l.position)
            put("Cd", l.intensity)
            if key.cone:
                for name, vals in cone_fields(key, l).items():
                    put(name, vals)
            if key.linked:
                put("link", [l.link_mask])
            if key.shadow_linked:
                put("shadow", [l.shadow_mask])
            rows.append(row)
        out.append((key, layout, np.array(rows, np.float64)))
    return out


def _make_class() -> type:
    class PhongDirectIntegrator(mi.SamplingIntegrator):
        """Deterministic direct lighting over every delta light (module docstring)."""

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.emission = bool_param("phong_direct", props, "emission", True)
            self.terms = bool_param("phong_direct", props, "terms", False)
            self._state = _State()

        def to_string(self) -> str:
            return f"PhongDirectIntegrator[emission={self.emission}, terms={self.terms}]"

        def aov_names(self) -> list[str]:
            return [f"{t}.{c}" for t in ("emission", "diffuse", "specular") for c in "RGB"] if self.terms else []

        def _groups(self, scene) -> list:
            lights = [e for e in scene.emitters()
                      if getattr(e, "kind", None) in ("point", "spot", "directional") and hasattr(e, "cos_cutoff")]
            # a light with an IES profile is its own group of one, whose Li carries its table's lookup
            ies = [e for e in lights if getattr(e, "ies", None) is not None]
            lights = [e for e in lights if getattr(e, "ies", None) is None]
            tabs = _tables(lights)
            tabs_ies = [(_tables([e])[0], e.ies) for e in ies]
            digest = tuple((k, t.tobytes()) for k, _, t in tabs) + tuple((k, t.tobytes(), id(p))
                                                                          for (k, _, t), p in tabs_ies)
            if self._state.digest == digest:
                return self._state.groups
            jit = dr.is_jit_v(mi.Float)
            groups = []
            for (key, layout, t), profile in [(x, None) for x in tabs] + tabs_ies:
                if jit:
                    table, stride = device_table(t)
                    groups.append(DeviceGroup(key, layout, stride, table, dr.opaque(mi.UInt32, len(t))))
                else:
                    groups.append(DeviceGroup(key, layout, t.shape[1], t, len(t)))
                groups[-1].profile = profile
            self._state.digest, self._state.groups = digest, groups
            return groups

        def _term(self, scene, si, key: GroupKey, rec, active, profile=None, link_class=None):
            """f (wi.N) Li V for one light (docs/model.md §3); with ``terms`` (term, diffuse, specular)."""
            N = si.sh_frame.n
            if key.kind == "directional":
                L = -rec.get("dir", mi.Vector3f)
                Li = rec.get("Cd", mi.Color3f)
                pos = None
            else:
                pos = rec.get("pos", mi.Point3f)
                v = pos - si.p
                d = dr.norm(v)
                # d = 0 rule (docs/model.md §7): L := N, d_eff = max(d, 1e-12)
                at = d < D_ZERO
                L = dr.select(at, N, v * dr.rcp(dr.select(at, 1.0, d)))
                Li = rec.get("Cd", mi.Color3f) * dr.rcp(dr.square(dr.maximum(d, D_ZERO)))
                if key.cone:
                    Li = Li * spot_from_data(key, rec, -L, rec.get("axis", mi.Vector3f))
                if profile is not None:
                    Li = Li * profile.eval(-L)
            bsdf = si.bsdf()
            if key.linked and link_class is not None:
                # light linking (docs/model.md §4.2): nothing where the light does not light the shape
                active = active & linked_here(rec.get("link"), link_class)
            ctx = mi.BSDFContext()
            f = bsdf.eval(ctx, si, si.to_local(L), active)
            # only where f and Li are non-zero: a shadow ray (its mask), never at d = 0 (nothing between)
            contrib = mi.Color3f(f) * Li
            jit = dr.is_jit_v(mi.Float)
            act = active & dr.any(contrib != 0.0)
            if pos is not None:
                act = act & ~at if jit else (act and not at)
            if key.shadow_linked:
                blocked = linked_occluded(scene, si, pos, L, rec.get("shadow"), act)
            else:
                # a point or spot light's ray starts at the light (shadow_ray: the sphere test is exact near its origin)
                ray = si.spawn_ray(L) if pos is None else ray_from_light(si, pos)
                blocked = scene.ray_test(ray, act)
            if jit:
                lit = active & ~(blocked & act)
            else:
                lit = active and not (blocked and act)
            if not self.terms:
                return dr.select(lit, contrib, 0.0)
            parts = []
            for lobe in (mi.BSDFFlags.DiffuseReflection, mi.BSDFFlags.GlossyReflection):
                c = mi.BSDFContext()
                c.type_mask = lobe   # the one lobe (docs/model.md §9)
                parts.append(dr.select(lit, mi.Color3f(bsdf.eval(c, si, si.to_local(L), active)) * Li, 0.0))
            return (dr.select(lit, contrib, 0.0), *parts)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            jit = dr.is_jit_v(mi.Float)
            if len(scene.shapes()) == 0:
                return mi.Spectrum(0.0), mi.Bool(False), [mi.Float(0.0)] * len(self.aov_names())
            si = scene.ray_intersect(ray, active)
            valid = si.is_valid() & active
            if not jit and not valid:
                return mi.Spectrum(0.0), False, [0.0] * len(self.aov_names())
            result = dr.zeros(mi.Color3f)
            le = None
            if self.emission and any(mi.has_flag(e.flags(), mi.EmitterFlags.Surface) for e in scene.emitters()):
                em = si.emitter(scene)
                # scalar variants: a hit on a shape without an emitter gives None (JIT: a null pointer,
                # whose eval is zero)
                le = mi.Color3f(em.eval(si, valid)) if jit or em is not None else mi.Color3f(0.0)
                result = result + le
            # the total, and with terms the diffuse and specular sums (docs/model.md §9)
            acc = (result,)
            if self.terms:
                acc += (dr.zeros(mi.Color3f, dr.width(valid)) if jit else dr.zeros(mi.Color3f),) * 2
            groups = self._groups(scene)
            link_class = None
            if any(dg.key.linked for dg in groups):
                def fetch(b, si):
                    return mi.Float(float(getattr(b, "link_class", -1.0)))
                link_class = dr.dispatch(si.bsdf(), fetch, si) if jit else fetch(si.bsdf(), si)
            for dg in groups:
                if not jit:
                    for i in range(dg.count):
                        t = self._term(scene, si, dg.key, LightRecord(dg, i), valid, dg.profile, link_class)
                        acc = tuple(a + x for a, x in zip(acc, t if self.terms else (t,)))
                    continue

                def body(i, *acc, dg=dg):
                    t = self._term(scene, si, dg.key, LightRecord(dg, i), valid, dg.profile, link_class)
                    return (i + 1, *(a + x for a, x in zip(acc, t if self.terms else (t,))))
                end = dr.select(valid, dg.count, 0)
                _, *acc = dr.while_loop(state=(dr.zeros(mi.UInt32, dr.width(valid)), *acc),
                                        cond=lambda i, *acc, end=end: i < end, body=body,
                                        labels=("i", "L", "L_diffuse", "L_specular")[:1 + len(acc)],
                                        label="phong_direct_lights")
            aovs = []
            if self.terms:
                for t in (le if le is not None else dr.zeros(mi.Color3f), acc[1], acc[2]):
                    t = dr.select(valid, t, 0.0)
                    aovs += [t[0], t[1], t[2]]
            return mi.Spectrum(dr.select(valid, acc[0], 0.0)), valid, aovs

    return PhongDirectIntegrator


class _State:
    """The last light tables (a plain object: Dr.Jit's traversal of the integrator does not descend into it)."""

    __slots__ = ("digest", "groups")

    def __init__(self) -> None:
        self.digest: Optional[tuple] = None
        self.groups: list = []


def register() -> None:
    """Register ``phong_direct`` for the active variant (RGB variants only; else a warning)."""
    if not mi.is_rgb or mi.is_polarized:
        warnings.warn(f"phong_direct needs an RGB variant; not registered for {mi.variant()}")
        return
    variant = mi.variant()
    if variant not in _classes_for:
        _classes_for[variant] = _make_class()
    cls = _classes_for[variant]
    mi.register_integrator("phong_direct", lambda props: cls(props))
