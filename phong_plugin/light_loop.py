"""The light sum of ``phong_local`` as a Dr.Jit loop over light data (docs/model.md §2, §7).

For each light group (:mod:`phong_plugin.light_groups`) one ``dr.while_loop``
runs over the group's lights (all of them, or with culling only those listed
for the shading point's grid cell, :mod:`phong_plugin.light_grid`), gathers
the light's row of the group table (as 4-float packet loads, :data:`PACKET`) and adds::

    att * spot * [ka*Ca + (lit) (Cd*kd*(L.N) + Cs*ks*S)]

The code traced for a group depends on its :class:`GroupKey` only; the
values (positions, colours, radii, cosines) and the number of lights are
gathered data and opaque counts, so the kernel is the same for any number of
lights and any values.  Scalar variants run the same term per light in a
Python loop over the group's rows (no culling there).

A light culling skips adds exactly +0 without culling, and the per-cell
lists keep the group's order, so the image is bitwise the same with culling
on and off.

Two parts of the term run in symbolic branches (``dr.if_stmt``, a real branch
per packet of lanes on the LLVM backend): the specular term ks*Cs*S only where
the point is lit and has ks != 0 (a diffuse floor skips the power and the
reads of Cs), and a spot's exponent and softness ramp only inside the cone.
Both give the same bits as evaluating everywhere (``BRANCHES = False``; see
:func:`_specular_term`, :func:`spot_from_data`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import drjit as dr
import mitsuba as mi
import numpy as np

from .light_grid import Grid
from .light_groups import D_ZERO, FLOAT32_MAX, GroupKey, LightGroup, Plan
from .light_params import cone_geometry, shaping_core
from .shadow_ray import ray_from_light

__all__ = ["ShadingContext", "DeviceLights", "DeviceGroup", "LightRecord", "upload", "add_lights", "pow0",
           "spot_from_data", "device_table", "linked_here", "linked_occluded"]


#: Lights per loop iteration: two independent light terms give the CPU work to overlap (1024^2,
#: 8 lights: the kernel ~1.25x faster than one light per iteration); the second is masked off past
#: the end (an odd count costs at most one masked evaluation per group and point).
UNROLL = 2
#: Floats per packet load of a light's row: the device table's rows are padded to a multiple of it, and
#: a row is read as whole packets (``dr.gather(mi.Vector4f, ...)``: Dr.Jit bundles a gather of a
#: power-of-two run of contiguous floats into packet loads, one load per lane instead of one gather
#: per float; the same values).
PACKET = 4
#: False: one gather per float of the padded rows instead (the same values), for timing both forms in
#: one process.
PACKET_LOADS = True
#: Symbolic branches around the specular term and the spot factor (see _specular_term, spot_from_data);
#: False evaluates them everywhere, with the same bits: for timing both forms in one process.
BRANCHES = True


def pow0(x, n):
    """x^n for x >= 0 with 0^0 = 1 and x^0 = 1 (docs/model.md §2)."""
    return dr.select(n == 0.0, 1.0, dr.power(x, n))


@dataclass
class ShadingContext:
    """Everything the light term reads at a shading point (Dr.Jit values; None where not traced)."""

    scene: Any
    plan: Plan
    shadows: bool
    si: Any
    p: Any
    N: Any
    E: Any
    ka: Any
    kd: Any
    ks: Any
    n_exp: Any
    is_blinn: Any
    valid: Any
    #: per point: the specular power must be evaluated (ks != 0, or an exponent or E for which S might
    #: not be a finite number >= 0); elsewhere ks*Cs*S == ks*Cs*0 exactly and S is skipped. None: everywhere.
    spec_on: Any = None
    #: per point: the link class of the hit's BSDF (light linking, docs/model.md §4.2; -1: none), or None
    link_class: Any = None


@dataclass
class DeviceGroup:
    """One light group on the device: its key, row layout and table, and (with culling) its cell lists."""

    key: GroupKey
    layout: dict
    stride: int                 # floats per row of ``table`` (JIT: the layout's, padded to PACKET)
    table: Any                  # mi.Float (n * stride), or the float64 rows (scalar variants)
    count: Any                  # opaque mi.UInt32, or int
    offsets: Any = None         # mi.UInt32 per-cell CSR (culling), else None
    indices: Any = None
    profile: Any = None         # the group's IES table (phong_plugin.ies), else None


@dataclass
class DeviceLights:
    """The groups' tables (and the culling grid) as Dr.Jit arrays."""

    groups: list
    origin: Any = None          # opaque Vector3f
    inv_cell: Any = None        # opaque Vector3f
    dims: Any = None            # opaque UInt32 x3


def _opaque_f(a: np.ndarray):
    # Dr.Jit maps a numpy array's memory as it is, and reads packets (PACKET) only from memory aligned
    # to its vector width (else it falls back to one gather per float, silently: the kernel would
    # depend on where numpy put the table); numpy aligns to 16 bytes, so the table is placed at 64.
    flat = np.ascontiguousarray(a, dtype=np.float32).ravel()
    buf = np.empty(flat.size + 16, np.float32)
    off = (-buf.ctypes.data % 64) // 4
    buf[off:off + flat.size] = flat
    x = mi.Float(buf[off:off + flat.size])
    dr.make_opaque(x)
    return x


def _opaque_u(a: np.ndarray):
    x = mi.UInt32(np.ascontiguousarray(a, dtype=np.uint32).ravel())
    dr.make_opaque(x)
    return x


def device_table(rows: np.ndarray) -> tuple[Any, int]:
    """(opaque mi.Float, stride): a group's (n, w) float64 rows on the device as float32, each row padded
    to a multiple of PACKET floats (so that :class:`LightRecord` reads it as packets)."""
    stride = -(-rows.shape[1] // PACKET) * PACKET
    table = np.zeros((rows.shape[0], stride))
    table[:, :rows.shape[1]] = rows
    return _opaque_f(table), stride


def upload(groups: list[LightGroup], grid: Optional[Grid]) -> DeviceLights:
    """Copy the group tables (and the grid's cell lists for the groups it holds) to the device."""
    jit = dr.is_jit_v(mi.Float)
    out = DeviceLights([])
    for gi, g in enumerate(groups):
        if not jit:
            out.groups.append(DeviceGroup(g.key, g.layout, g.stride, g.table, len(g.lights), profile=g.profile))
            continue
        table, stride = device_table(g.table.reshape(len(g.lights), g.stride))
        dg = DeviceGroup(g.key, g.layout, stride, table, dr.opaque(mi.UInt32, len(g.lights)), profile=g.profile)
        if grid is not None and gi in grid.lists:
            off, idx = grid.lists[gi]
            dg.offsets = _opaque_u(off)
            # an empty list still needs a buffer to gather from (never read: every count is 0)
            dg.indices = _opaque_u(idx if len(idx) else np.zeros(1, np.uint32))
        out.groups.append(dg)
    if jit and grid is not None:
        out.origin = mi.Vector3f(*(dr.opaque(mi.Float, float(v)) for v in grid.origin))
        out.inv_cell = mi.Vector3f(*(dr.opaque(mi.Float, 1.0 / float(v)) for v in grid.cell))
        out.dims = [dr.opaque(mi.UInt32, int(v)) for v in grid.dims]
    return out


class LightRecord:
    """One light's row: gathered from the device table (JIT) or read from the float64 row (scalar)."""

    def __init__(self, dg: DeviceGroup, index) -> None:
        self.dg, self.index = dg, index
        self._packets = None
        if dr.is_jit_v(mi.Float) and PACKET_LOADS and dg.stride % PACKET == 0:
            # The whole row, gathered here (not on first use: a value first read inside a symbolic
            # branch could not be reused after it); packets no field reads are never traced.
            per_row = dg.stride // PACKET
            self._packets = [dr.gather(mi.Vector4f, dg.table, index * per_row + k) for k in range(per_row)]

    def values(self, name: str) -> list:
        """The field's floats: Dr.Jit values (JIT) or Python floats (scalar)."""
        off, w = self.dg.layout[name]
        if not dr.is_jit_v(mi.Float):
            return [float(v) for v in self.dg.table[self.index][off:off + w]]
        if self._packets is not None:
            return [self._packets[(off + k) // PACKET][(off + k) % PACKET] for k in range(w)]
        base = self.index * self.dg.stride + off
        return [dr.gather(mi.Float, self.dg.table, base + k) for k in range(w)]

    def get(self, name: str, T=None):
        vals = self.values(name)
        return T(*vals) if T is not None else vals[0]


def _attenuation(key: GroupKey, rec: LightRecord, d):
    """att(d, r) of docs/model.md §2 with the data of ``rec``; None for 'none' (no code traced).

    ``d`` has the d = 0 rule applied (d < 1e-12 m set to 0); inverse_square
    uses d_eff = max(d, 1e-12), gl d_eff where its denominator is 0 (docs/model.md §7).
    """
    mode = key.attenuation
    if mode == "none" or key.kind == "directional":
        return None
    if mode in ("linear", "quadratic", "smooth", "gaussian"):
        # (d * (1/r))^2 with 1/r capped at float32 max on the host: never 0 * inf = NaN at d = 0.
        inv_r = rec.get("inv_r")
        if mode == "linear":
            return dr.maximum(0.0, 1.0 - d * inv_r)
        if mode == "gaussian":
            return dr.exp(-dr.square(d * inv_r))
        q = 1.0 - dr.square(d * inv_r)
        return dr.maximum(0.0, q) if mode == "quadratic" else dr.square(dr.maximum(0.0, q))
    if mode == "gl":
        kc, kl, kq, den_eff = rec.values("gl")
        den = kc + kl * d + kq * dr.square(d)
        # the cap keeps a den that underflows float32 (kq tiny) from giving +inf.
        return dr.minimum(dr.rcp(dr.select(den > 0.0, den, den_eff)), FLOAT32_MAX)
    if mode == "inverse_square":
        # hard case: light at the shading point: d_eff = max(d, 1e-12) -> att <= 1e24, finite.
        return dr.rcp(dr.square(dr.maximum(d, D_ZERO)))
    raise ValueError(f"phong_local: unknown attenuation mode {mode!r}")


def spot_from_data(key: GroupKey, rec: LightRecord, w, axis, active=True):
    """The spot factor of docs/model.md §2 (UsdLux softness rule) with the cone as data, for the unit
    direction ``w`` from the light (-L) and the spot axis ``axis``.

    The inside test, the power and the soft ramp use 1 -+ w.A (:func:`.light_params.cone_geometry`,
    the cuts of :func:`.light_params.cone_cuts` in the table), not the float32 cosine, which cannot
    tell a 0.01-degree cone from a 0.024-degree one (:mod:`phong_plugin.light_params`).
    JIT variants compute the factor inside the cone (where ``active``) in a symbolic branch, so a
    packet of points outside every cone skips the exponent, the softness ramp and their reads; outside
    it is 0, as the rule says (the same bits). Not when the direction carries derivatives."""
    c, one_minus, one_plus = cone_geometry(w, axis)
    T = mi.Color3f if key.tint else mi.Float

    def inside(c, one_minus, one_plus):
        # theta_0 < theta_c is a group feature: cutoff 0 with softness (theta_0 == theta_c, 0/0) keeps the hard rule.
        return shaping_core(c, one_minus, one_plus, True, rec.get("exponent") if key.power else None,
                            rec.get("theta0") if key.soft else None, rec.get("inv_width") if key.soft else None,
                            rec.get("tint", mi.Color3f) if key.tint else None)

    # the three cuts of light_params.cone_cuts (two of them always true for a given light)
    in_cone = (one_minus <= rec.get("cut_minus")) & (c >= rec.get("cut_cos")) & (one_plus >= rec.get("cut_plus"))
    # not when differentiating (a derivative through the branch is not needed for the same bits)
    if not dr.is_jit_v(mi.Float) or not (key.power or key.soft) or not BRANCHES or dr.grad_enabled(w):
        return dr.select(in_cone, inside(c, one_minus, one_plus), 0.0)
    return dr.if_stmt(args=(c, one_minus, one_plus), cond=in_cone & active,
                      true_fn=lambda c, m, p: T(inside(c, m, p)),
                      false_fn=lambda c, m, p: dr.zeros(T, dr.width(c)),
                      arg_labels=("c", "one_minus", "one_plus"), label="phong_local_cone")


def _specular_term(ctx: ShadingContext, key: GroupKey, rec: LightRecord, NdotL, L, lit):
    """ks*Cs*S with S = max(0, R.E)^n (Phong) or max(0, N.H)^n (Blinn), 0^0 = 1 (docs/model.md §2).

    JIT variants evaluate it in a symbolic branch taken only where ``lit & ctx.spec_on``, so a packet
    of points without a specular term (a diffuse floor) skips the power and the reads of Cs. Every
    result stays bitwise the same: where the branch is not taken and the point is lit, ks = 0 and
    S is a finite number >= 0 (``spec_on`` covers the points where it might not be), so
    ks*Cs*S = ks*Cs*0 (the branch gives that, reading Cs, unless ``key.plain_specular`` says it is
    +0 for every finite Cs >= 0); unlit points discard the term. ``ctx.spec_on`` None (e.g. when
    differentiating: d/dks is Cs*S also where ks = 0): no branch."""
    N, E = ctx.N, ctx.E

    def power(NdotL, L):
        S = None
        if ctx.plan.phong_lobe:
            R = 2.0 * NdotL * N - L
            # hard case: R.E rounds above 1 in float32 (e.g. 1 + 2^-23 when R = E) and
            # (1 + 2^-23)^n overflows for n = 1e9; R.E <= 1 exactly for unit vectors.
            S_phong = pow0(dr.clip(dr.dot(R, E), 0.0, 1.0), ctx.n_exp)
            S = S_phong
        if ctx.plan.blinn_lobe:
            H = L + E
            h = dr.norm(H)
            H = dr.select(h > 0.0, H * dr.rcp(h), 0.0)
            # hard case: N.H rounds above 1 in float32 (H = N): clip to 1 as for R.E.
            S_blinn = pow0(dr.clip(dr.dot(N, H), 0.0, 1.0), ctx.n_exp)
            S = S_blinn if S is None else dr.select(ctx.is_blinn, S_blinn, S_phong)
        return S

    if not dr.is_jit_v(mi.Float) or ctx.spec_on is None or not BRANCHES:
        return ctx.ks * rec.get("Cs", mi.Color3f) * power(NdotL, L)
    if key.plain_specular:
        return dr.if_stmt(args=(NdotL, L), cond=lit & ctx.spec_on,
                          true_fn=lambda NdotL, L: ctx.ks * rec.get("Cs", mi.Color3f) * power(NdotL, L),
                          false_fn=lambda NdotL, L: dr.zeros(mi.Color3f, dr.width(NdotL)),
                          arg_labels=("NdotL", "L"), label="phong_local_specular")
    S = dr.if_stmt(args=(NdotL, L), cond=lit & ctx.spec_on, true_fn=power,
                   false_fn=lambda NdotL, L: dr.zeros(mi.Float, dr.width(NdotL)),
                   arg_labels=("NdotL", "L"), label="phong_local_specular")
    return ctx.ks * rec.get("Cs", mi.Color3f) * S


def _light_term(ctx: ShadingContext, key: GroupKey, rec: LightRecord, active, split: bool = False, profile=None):
    """att * spot * [ka*Ca + (lit) (Cd*kd*(L.N) + Cs*ks*S)] for the light ``rec`` (docs/model.md §2).

    ``split`` (the ``terms`` AOVs, docs/model.md §9): return (term, ambient, diffuse, specular) with
    ambient = att*spot*ka*Ca, diffuse = att*spot*(lit)*Cd*kd*(L.N), specular = att*spot*(lit)*Cs*ks*S
    (None for a part the group has no code for); ``term`` is computed exactly as without ``split``.
    """
    N, p = ctx.N, ctx.p
    directional = key.kind == "directional"
    if directional:
        L = -rec.get("dir", mi.Vector3f)
        d = None
    else:
        pos = rec.get("pos", mi.Point3f)
        to_light = pos - p
        d = dr.norm(to_light)
        # hard case: light at the shading point (docs/model.md §7): d < 1e-12 m counts as
        # d = 0 and L := N (lit head-on: L.N = 1, R = N); the attenuation then uses d_eff.
        at_light = d < D_ZERO
        L = dr.select(at_light, N, to_light * dr.rcp(dr.select(at_light, 1.0, d)))
        d = dr.select(at_light, 0.0, d)

    factor = _attenuation(key, rec, d) if d is not None else None   # att * spot; None = exactly 1
    if key.cone:
        spot = spot_from_data(key, rec, -L, rec.get("axis", mi.Vector3f), active)
        factor = spot if factor is None else factor * spot
    if profile is not None and d is not None:
        # an IES profile (docs/model.md §4.2): times ies of the emission direction -L
        ies = profile.eval(-L)
        factor = ies if factor is None else factor * ies

    linked = None
    if key.linked and ctx.link_class is not None:
        linked = linked_here(rec.get("link"), ctx.link_class)
    NdotL = dr.dot(N, L)
    lit = active & (NdotL > 0.0)
    if factor is not None:
        if key.tint:   # a Color3f factor (the focus tint): lit where a channel is
            lit &= (factor[0] > 0.0) | (factor[1] > 0.0) | (factor[2] > 0.0)
        else:
            lit &= factor > 0.0
    if linked is not None:
        lit &= linked
    if ctx.shadows:
        # Only lights that contribute here cast a shadow ray (the ray is masked by 'lit').
        if key.shadow_linked:
            occluded = linked_occluded(ctx.scene, ctx.si, None if directional else pos, L, rec.get("shadow"), lit)
        else:
            # a point or spot light's ray starts at the light (shadow_ray: the sphere test is exact near its origin)
            ray = ctx.si.spawn_ray(L) if directional else ray_from_light(ctx.si, pos)
            occluded = ctx.scene.ray_test(ray, lit)
        lit = lit & (~occluded if dr.is_array_v(occluded) else not occluded)

    direct = ctx.kd * rec.get("Cd", mi.Color3f) * NdotL
    diffuse_part = direct
    spec_part = None
    if ctx.plan.specular and key.specular:
        spec_part = _specular_term(ctx, key, rec, NdotL, L, lit)
        direct = direct + spec_part   # not +=: Dr.Jit adds in place, and diffuse_part is the same array
    term = dr.select(lit, direct, 0.0)
    amb_part = None
    if ctx.plan.ambient and key.ambient:
        amb_part = ctx.ka * rec.get("Ca", mi.Color3f)
        term += amb_part
    if factor is not None:
        term *= factor
    if linked is not None:
        # a light that does not light the shape adds nothing there, its ambient part included
        term = dr.select(linked, term, 0.0)
        if amb_part is not None:
            amb_part = dr.select(linked, amb_part, 0.0)
    if not split:
        return term
    parts = [amb_part, dr.select(lit, diffuse_part, 0.0), None if spec_part is None else dr.select(lit, spec_part, 0.0)]
    if factor is not None:
        parts = [None if x is None else x * factor for x in parts]
    return (term, *parts)


def linked_here(mask, link_class):
    """Whether a light whose ``link_mask`` is ``mask`` (a float32-exact integer) lights a point whose BSDF
    has ``link_class`` (docs/model.md §4.2): bit link_class of the mask; a point without a class (-1) is
    lit by every light."""
    cls = mi.UInt32(dr.maximum(link_class, 0.0))
    bit = (mi.UInt32(mask) >> cls) & 1
    return (link_class < 0.0) | (bit != 0)


def _cell(dev: DeviceLights, p, valid):
    """(flat cell index, inside) of p in the culling grid (float32; the grid's margins cover the rounding)."""
    q = (p - dev.origin) * dev.inv_cell
    inside = valid
    idx = []
    for k in range(3):
        inside = inside & (q[k] >= 0.0) & (q[k] < mi.Float(dev.dims[k]))
        idx.append(dr.minimum(mi.UInt32(dr.maximum(q[k], 0.0)), dev.dims[k] - 1))
    return idx[0] + dev.dims[0] * (idx[1] + dev.dims[1] * idx[2]), inside


def _add_split(acc: tuple, t: tuple, mask=None) -> tuple:
    """acc + t part by part (the ``terms`` accumulators; a None part adds nothing), masked by ``mask``."""
    out = []
    for a, x in zip(acc, t):
        if x is not None:
            a = a + (dr.select(mask, x, 0.0) if mask is not None else x)
        out.append(a)
    return tuple(out)


def add_lights(ctx: ShadingContext, dev: DeviceLights, I, culling: bool, split: bool = False):
    """I + the sum over every light of its term (docs/model.md §2), group by group.

    ``split``: return (I, ambient, diffuse, specular), the light sums of each part as well (the
    ``terms`` AOVs, docs/model.md §9); without it no code for them is traced."""
    acc0: tuple = (I,)
    if split:
        zero = dr.zeros(mi.Color3f, dr.width(ctx.p)) if dr.is_jit_v(mi.Float) else dr.zeros(mi.Color3f)
        acc0 = (I, zero, zero, zero)
    if not dr.is_jit_v(mi.Float):
        acc = acc0
        for dg in dev.groups:
            for i in range(dg.count):
                t = _light_term(ctx, dg.key, LightRecord(dg, i), ctx.valid, split, dg.profile)
                acc = _add_split(acc, t if split else (t,))
        return acc if split else acc[0]
    cell = inside = None
    for dg in dev.groups:
        culled = culling and dg.offsets is not None
        if culled:
            if cell is None:
                cell, inside = _cell(dev, ctx.p, ctx.valid)
            start = dr.gather(mi.UInt32, dg.offsets, cell, inside)
            end = dr.select(inside, dr.gather(mi.UInt32, dg.offsets, cell + 1, inside), start)
        else:
            start = dr.zeros(mi.UInt32, dr.width(ctx.p))
            end = dr.select(ctx.valid, dg.count, 0)

        def body(i, *acc, dg=dg, culled=culled, end=end):
            # UNROLL lights per iteration (the later ones masked off past the end), added in order
            for u in range(UNROLL):
                j = i + u if u else i
                act = ctx.valid & (j < end) if u else ctx.valid
                jj = dr.minimum(j, end - 1) if u else j
                li = dr.gather(mi.UInt32, dg.indices, jj, act) if culled else jj
                term = _light_term(ctx, dg.key, LightRecord(dg, li), act, split, dg.profile)
                acc = _add_split(acc, term if split else (term,), act if u else None)
            return (i + UNROLL, *acc)

        labels = ("i", "I", "T_ambient", "T_diffuse", "T_specular")[:1 + len(acc0)]
        _, *acc = dr.while_loop(state=(mi.UInt32(start), *acc0), cond=lambda i, *acc, end=end: i < end,
                                body=body, labels=labels, label="phong_local_lights")
        acc0 = tuple(acc)
    return acc0 if split else acc0[0]


#: Surfaces a shadow ray of a shadow-linked light passes at most (each one a shape that does not
#: shadow the light) before it counts as unblocked.
SHADOW_LINK_STEPS = 16


def _shadow_class(si):
    def fetch(b, si):
        return mi.Float(float(getattr(b, "shadow_class", -1.0)))
    return dr.dispatch(si.bsdf(), fetch, si) if dr.is_jit_v(mi.Float) else fetch(si.bsdf(), si)


def linked_occluded(scene, si, pos, L, mask, active):
    """Whether the shadow ray from ``si`` toward the light (the point ``pos``, or the direction L for a
    directional light when ``pos`` is None) meets a shape that shadows the light (shadow linking,
    docs/model.md §4.2): a shape whose BSDF's ``shadow_class`` has its bit in ``mask`` (or has no class).
    Shapes that do not shadow it are passed through, at most :data:`SHADOW_LINK_STEPS` of them, each
    new segment spawned from the surface passed as the first is from ``si``."""
    ray = si.spawn_ray(L) if pos is None else si.spawn_ray_to(pos)
    if not dr.is_jit_v(mi.Float):
        for _ in range(SHADOW_LINK_STEPS):
            if not active:
                return False
            s2 = scene.ray_intersect(ray, mi.RayFlags.All, False, active)
            if not s2.is_valid():
                return False
            if linked_here(mask, _shadow_class(s2)):
                return True
            ray = s2.spawn_ray(L) if pos is None else s2.spawn_ray_to(pos)
        return False

    def body(blocked, go, k, ray):
        s2 = scene.ray_intersect(ray, mi.RayFlags.All, False, go)
        hit = go & s2.is_valid()
        casts = hit & linked_here(mask, _shadow_class(s2))
        nxt = s2.spawn_ray(L) if pos is None else s2.spawn_ray_to(pos)
        go = hit & ~casts & (k + 1 < SHADOW_LINK_STEPS)
        return blocked | casts, go, k + 1, dr.select(go, nxt, ray)

    blocked, _, _, _ = dr.while_loop(state=(dr.zeros(mi.Bool, dr.width(active)), mi.Bool(active),
                                            dr.zeros(mi.UInt32, dr.width(active)), ray),
                                     cond=lambda blocked, go, k, ray: go, body=body,
                                     labels=("blocked", "go", "k", "ray"), label="shadow_link")
    return blocked
