"""What ``phong_local`` traces for one scene: the plan and the light groups (docs/model.md §2, §8).

"Model only what the scene needs", decided on the host from the plugins'
plain Python attributes at trace time:

- :class:`Plan` holds the scene-wide terms (ambient, emission, specular,
  the Phong and Blinn lobes) and the phong lights in scene order.
- :func:`group_lights` splits the lights into groups of shared *features*
  (:class:`GroupKey`: kind, attenuation mode, cone, soft cone edge,
  spot exponent, specular colour, ambient colour).  A feature decides which
  code is traced; everything else (positions, axes, colours, radii, cone
  cosines, gl coefficients) is *data*, packed per group into one float32
  table of ``stride`` floats per light (:attr:`LightGroup.table`), which the
  kernel gathers inside a Dr.Jit loop.  So the kernel depends on the set of
  group keys only: not on the number of lights nor on their values (a sweep
  over a light's colour or position compiles once).

Derived per-light constants are computed here in float64 and stored in
float32 (docs/model.md §7 guards): inv_r = min(1/r, float32 max); for gl
the denominator at d_eff = 1e-12; for soft spots theta_0 = theta_c (1 - s)
and 1 / (theta_c - theta_0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Optional

import numpy as np

from .light_params import cone_cuts

__all__ = ["Plan", "GroupKey", "LightGroup", "make_plan", "group_lights", "is_phong_bsdf",
           "BOUNDED_MODES", "FLOAT32_MAX", "D_ZERO", "shaping_features"]

#: float32's largest finite value: the ceiling of every guarded quantity (docs/model.md §7).
FLOAT32_MAX = 3.4028234663852886e38
#: Below this distance (metres) the light counts as being at the shading point (docs/model.md §7).
D_ZERO = 1e-12
#: Attenuation modes that are exactly 0 for d >= r (docs/model.md §2): the lights culling can skip.
BOUNDED_MODES = ("linear", "quadratic", "smooth")

_BLACK = (0.0, 0.0, 0.0)


def _nonzero(c) -> bool:
    # the common black tuple first: called per light and per render
    return c != _BLACK and any(float(x) != 0.0 for x in c)


def is_phong_bsdf(b) -> bool:
    """A BSDF that carries the classic coefficients (docs/model.md §8)."""
    return (b is not None and hasattr(b, "has_specular") and hasattr(b, "lobe")
            and callable(getattr(b, "eval_attribute_3", None)))


_TEXTURES = ("m_diffuse", "m_specular", "m_exponent", "m_emission", "m_ambient")


def _varying(b) -> bool:
    """A phong BSDF with a spatially varying coefficient (or one we cannot inspect)."""
    for name in _TEXTURES:
        t = getattr(b, name, None)
        if t is None or not hasattr(t, "is_spatially_varying") or t.is_spatially_varying():
            return True
    return False


def _is_phong_light(e) -> bool:
    return getattr(e, "kind", None) in ("point", "spot", "directional") and hasattr(e, "cos_cutoff")


@dataclass
class Plan:
    """What the traced kernel must contain for one scene ("model only what the scene needs").

    Every flag that is False removes the matching code from the kernel.
    """

    lights: list = field(default_factory=list)   # phong emitters, in scene order
    ignored_emitters: int = 0                     # non-phong emitters (not modelled)
    ambient: bool = False       # ka*A and/or ka*Ca_i terms
    scene_ambient: bool = False  # ka*A itself
    emission: bool = False
    specular: bool = False
    phong_lobe: bool = False
    blinn_lobe: bool = False
    any_phong_bsdf: bool = False
    any_other_bsdf: bool = False
    uv: bool = True             # some coefficient is a texture (or a non-phong BSDF): the hit needs its uv
    linked: bool = False        # some light has a link_mask: the hit's link class is fetched
    groups: list = field(default_factory=list)    # LightGroup, in order of first appearance

    @property
    def both_lobes(self) -> bool:
        return self.phong_lobe and self.blinn_lobe


#: The emitter attributes the groups are built from (the fingerprint of a light, see make_plan).
_LIGHT_FIELDS = ("kind", "position", "direction", "intensity", "ambient", "diffuse", "specular", "attenuation",
                 "radius", "gl_attenuation", "cutoff_angle", "cos_cutoff", "cutoff_rad", "exponent", "softness", "ies",
                 "link_mask", "shadow_mask")


def make_plan(scene, ambient=_BLACK, cache: Optional[dict] = None) -> Plan:
    """Inspect ``scene`` (its BSDF and emitter objects) and decide which terms to trace.

    ``cache`` (a dict kept by the caller between renders): the light groups are reused when every
    light's parameters (a tuple of its plain attributes) and the scene-wide flags are unchanged,
    which saves rebuilding thousands of table rows per render.
    """
    plan = Plan()
    for e in scene.emitters():
        if _is_phong_light(e):
            plan.lights.append(e)
        else:
            plan.ignored_emitters += 1
    bsdfs = [s.bsdf() for s in scene.shapes()]
    phong = [b for b in bsdfs if is_phong_bsdf(b)]
    plan.any_phong_bsdf = bool(phong)
    plan.any_other_bsdf = len(phong) != len(bsdfs)
    # a BSDF we cannot inspect may read si.uv; phong reads it only through a spatially varying texture
    plan.uv = plan.any_other_bsdf or any(_varying(b) for b in phong)
    plan.linked = any(getattr(l, "link_mask", None) is not None for l in plan.lights)
    any_ka = any(bool(b.has_ambient) for b in phong)
    plan.scene_ambient = any_ka and _nonzero(ambient)
    plan.ambient = any_ka and (plan.scene_ambient or any(_nonzero(l.ambient) for l in plan.lights))
    plan.emission = any(bool(b.has_emission) for b in phong)
    spec_bsdfs = [b for b in phong if bool(b.has_specular)]
    plan.specular = bool(spec_bsdfs) and any(_nonzero(l.specular) for l in plan.lights)
    if plan.specular:
        lobes = {str(b.lobe) for b in spec_bsdfs}
        plan.phong_lobe = "phong" in lobes
        plan.blinn_lobe = "blinn" in lobes
    if cache is None:
        plan.groups = group_lights(plan.lights, plan.specular, plan.ambient)
        return plan
    key = (plan.specular, plan.ambient,
           tuple(tuple(getattr(l, f, None) for f in _LIGHT_FIELDS) for l in plan.lights))
    if cache.get("key") != key:
        cache["key"], cache["groups"] = key, group_lights(plan.lights, plan.specular, plan.ambient)
    plan.groups = cache["groups"]
    return plan


class GroupKey(NamedTuple):
    """The features of a light that decide which code is traced for it."""

    kind: str            # point, spot, directional
    attenuation: str     # one of ATTENUATION_MODES ('none' for directional lights)
    cone: bool           # a spot whose factor is not 1 (cone < 180, a focus or a ramp): the spot factor
    soft: bool           # the UsdLux softness ramp (softness > 0 and theta_0 < theta_c)
    power: bool          # spot exponent (focus) != 0: |c|^alpha
    specular: bool       # Cs != 0 (and some BSDF has ks)
    ambient: bool        # Ca != 0 (and some BSDF has ka)
    #: Cs finite and >= 0 in float32: then ks*Cs*S = +0 wherever ks = 0, so the specular branch of
    #: phong_plugin.light_loop may skip Cs there (a light with another Cs gets its own group)
    plain_specular: bool = True
    tint: bool = False   # a focus tint T != 0 (with power): F = T + (1 - T) |c|^alpha per channel
    #: a link_mask (light linking, docs/model.md §4.2): the term is masked by the hit's link class
    linked: bool = False
    #: a shadow_mask (shadow linking): its shadow rays pass the shapes whose shadow class is not in it
    shadow_linked: bool = False

    @property
    def bounded(self) -> bool:
        """att(d) = 0 exactly for d >= r (docs/model.md §2): culling may skip the light beyond r."""
        return self.kind != "directional" and self.attenuation in BOUNDED_MODES

    def layout(self) -> dict[str, tuple[int, int]]:
        """field name -> (offset, width) in a light's row of the group table."""
        fields: list[tuple[str, int]] = []
        fields.append(("dir", 3) if self.kind == "directional" else ("pos", 3))
        fields.append(("Cd", 3))
        if self.specular:
            fields.append(("Cs", 3))
        if self.ambient:
            fields.append(("Ca", 3))
        if self.attenuation in ("linear", "quadratic", "smooth", "gaussian"):
            fields.append(("inv_r", 1))
        elif self.attenuation == "gl":
            fields.append(("gl", 4))   # kc, kl, kq, den(d_eff)
        if self.cone:
            # cos_cutoff for the culling grid (host side); the kernel tests the cuts (light_params.cone_cuts)
            fields += [("axis", 3), ("cos_cutoff", 1), ("cut_minus", 1), ("cut_cos", 1), ("cut_plus", 1)]
            if self.power:
                fields.append(("exponent", 1))
            if self.tint:
                fields.append(("tint", 3))
            if self.soft:
                fields += [("theta0", 1), ("inv_width", 1)]
        if self.linked:
            fields.append(("link", 1))
        if self.shadow_linked:
            fields.append(("shadow", 1))
        out, off = {}, 0
        for name, w in fields:
            out[name] = (off, w)
            off += w
        return out


@dataclass
class LightGroup:
    """Lights of one :class:`GroupKey`, their data as a float64 table (one row per light)."""

    key: GroupKey
    lights: list                 # the emitter objects, in scene order
    table: np.ndarray            # (n, stride) float64; stored as float32 on the device
    layout: dict[str, tuple[int, int]]
    radius: np.ndarray           # (n,) r for bounded modes (else inf)
    profile: Any = None          # an IES table (phong_plugin.ies): a group of one light, its term times ies(w)

    @property
    def stride(self) -> int:
        return self.table.shape[1] if self.table.ndim == 2 else 0

    def column(self, name: str) -> np.ndarray:
        off, w = self.layout[name]
        return self.table[:, off:off + w]


def shaping_features(light) -> tuple[bool, bool, bool, bool]:
    """(cone, soft, power, tint) of a light (:class:`GroupKey`): which parts of the spot factor
    (light_params.shaping_core) it traces; all False where the factor is 1 (not a spot, or a 180-degree
    cone without focus or softness)."""
    if light.kind != "spot":
        return False, False, False, False
    s = min(max(float(light.softness), 0.0), 1.0)
    soft = s > 0.0 and light.cutoff_rad - light.cutoff_rad * (1.0 - s) > 0.0
    power = float(light.exponent) != 0.0
    tint = power and _nonzero(getattr(light, "focus_tint", (0.0, 0.0, 0.0)))
    cone = light.cutoff_angle < 180.0 or soft or power
    return cone, soft, power, tint


def _key(light, specular: bool, ambient: bool) -> GroupKey:
    kind = light.kind
    att = "none" if kind == "directional" else light.attenuation
    cone, soft, power, tint = shaping_features(light)
    spec = specular and _nonzero(light.specular)
    plain = not spec or bool(np.all(np.isfinite(np.float32(light.specular)))
                             and min(float(x) for x in light.specular) >= 0.0)
    return GroupKey(kind, att, cone, soft, power, spec, ambient and _nonzero(light.ambient), plain, tint,
                    getattr(light, "link_mask", None) is not None, getattr(light, "shadow_mask", None) is not None)


def _table(members: list, key: GroupKey, layout) -> np.ndarray:
    """The group's float64 table, one row per light, filled column by column (one list per field)."""
    table = np.zeros((len(members), sum(w for _, w in layout.values())))

    def put(name, values):
        off, w = layout[name]
        table[:, off:off + w] = np.asarray(values, np.float64).reshape(len(members), w)

    if key.kind == "directional":
        put("dir", [l.direction for l in members])
    else:
        put("pos", [l.position for l in members])
    put("Cd", [l.diffuse for l in members])
    if key.specular:
        put("Cs", [l.specular for l in members])
    if key.ambient:
        put("Ca", [l.ambient for l in members])
    if "inv_r" in layout:
        # hard case: r tiny (1e-40, a float32 denormal) makes 1/r overflow float32 and 0 * inf = NaN
        # at d = 0: 1/r capped at float32 max (docs/model.md §7).
        put("inv_r", [min(1.0 / float(l.radius), FLOAT32_MAX) for l in members])
    if "gl" in layout:
        gl = np.array([[float(x) for x in l.gl_attenuation] for l in members])
        # hard case: kc = 0 at d = 0 (den = 0): the denominator at d_eff = 1e-12 (docs/model.md §7),
        # summed in float64 in this order, as a Python expression would.
        den_eff = [kc + kl * D_ZERO + kq * D_ZERO * D_ZERO for kc, kl, kq in gl.tolist()]
        put("gl", np.column_stack([gl, den_eff]))
    if key.cone:
        fields = [cone_fields(key, l) for l in members]
        for name in fields[0]:
            put(name, [f[name] for f in fields])
    if key.linked:
        put("link", [l.link_mask for l in members])
    if key.shadow_linked:
        put("shadow", [l.shadow_mask for l in members])
    return table


def cone_fields(key: GroupKey, light) -> dict[str, list[float]]:
    """A spot's cone columns of a group table (``phong_local``'s and ``phong_direct``'s): the axis, the
    cosine of the cutoff (for the culling grid), the cuts the kernel tests (light_params.cone_cuts),
    and with ``key.power`` the exponent, with ``key.soft`` the ramp's start angle and 1 / its width."""
    cut_minus, cut_cos, cut_plus = cone_cuts(light.cutoff_rad)
    # +-inf (a test that is always true) as +-float32 max: the same comparisons, and the table stays finite
    out = {"axis": list(light.direction), "cos_cutoff": [light.cos_cutoff], "cut_minus": [min(cut_minus, FLOAT32_MAX)],
           "cut_cos": [max(cut_cos, -FLOAT32_MAX)], "cut_plus": [cut_plus]}
    if key.power:
        out["exponent"] = [light.exponent]
    if key.tint:
        out["tint"] = list(light.focus_tint)
    if key.soft:
        s = min(max(float(light.softness), 0.0), 1.0)
        start = light.cutoff_rad * (1.0 - s)
        out["theta0"] = [start]
        out["inv_width"] = [1.0 / (light.cutoff_rad - start)]
    return out


def group_lights(lights: list, specular: bool, ambient: bool) -> list[LightGroup]:
    """Split ``lights`` into :class:`LightGroup` s (groups in order of first appearance, lights in scene order)."""
    by_key: dict = {}
    for light in lights:
        # a light with an IES profile is a group of its own (its table is not row data)
        ies = getattr(light, "ies", None)
        k = _key(light, specular, ambient)
        by_key.setdefault((k, id(light)) if ies is not None else (k, None), []).append(light)
    groups = []
    for (key, own), members in by_key.items():
        layout = key.layout()
        table = _table(members, key, layout)
        radius = np.array([float(l.radius) if key.bounded else math.inf for l in members])
        groups.append(LightGroup(key, members, table, layout, radius,
                                 profile=members[0].ies if own is not None else None))
    return groups
