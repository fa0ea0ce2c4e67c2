"""The classic local-illumination integrator ``phong_local`` (docs/model.md §2).

Call :func:`register` after every ``mi.set_variant``; the class is built per
variant because it subclasses that variant's ``mi.SamplingIntegrator``.
"""
from __future__ import annotations

import hashlib
import math
import operator
import warnings
from typing import Optional

import drjit as dr
import mitsuba as mi
import numpy as np

from . import film_pass
from .light_grid import Grid, build_grid
from .light_groups import FLOAT32_MAX, Plan, is_phong_bsdf, make_plan
from .light_loop import DeviceLights, ShadingContext, add_lights, upload
from .light_params import bool_param, rgb_param

__all__ = ["register", "Plan", "make_plan", "AOV_NAMES", "TERM_NAMES", "TERM_AOV_NAMES"]

AOV_NAMES = ("pos.X", "pos.Y", "pos.Z", "nrm.X", "nrm.Y", "nrm.Z")
#: The ``terms`` AOVs (docs/model.md §9): e, ambient, diffuse and specular, unclamped, 0 on misses.
TERM_NAMES = ("emission", "ambient", "diffuse", "specular")
TERM_AOV_NAMES = tuple(f"{t}.{c}" for t in TERM_NAMES for c in "RGB")

_classes_for: dict[str, type] = {}

_BLACK = (0.0, 0.0, 0.0)


def _floats3(v) -> tuple[float, float, float]:
    """Three Python floats from a scalar or width-1 JIT 3-vector."""
    out = []
    for i in range(3):
        x = v[i]
        out.append(float(dr.slice(x)) if dr.is_array_v(x) else float(x))
    return tuple(out)


def _rgb_prop(props, name: str, default) -> tuple[float, float, float]:
    """A constant RGB option (float, 3-vector, rgb colour or constant texture), parsed as the emitters do."""
    return rgb_param("phong_local", props, name, default)


class _HostState:
    """The last plan, device tables and grid of one integrator (a plain object: not a Dr.Jit pytree)."""

    __slots__ = ("digest", "grid_digest", "device", "grid", "plan", "groups_cache")

    def __init__(self) -> None:
        self.groups_cache: dict = {}
        self.digest: Optional[str] = None
        self.grid_digest: Optional[str] = None
        self.device: Optional[DeviceLights] = None
        self.grid: Optional[Grid] = None
        self.plan: Optional[Plan] = None


def _make_class() -> type:

    class PhongLocalIntegrator(mi.SamplingIntegrator):
        r"""
        .. _integrator-phong_local:

        Classic Phong local illumination (:monosp:`phong_local`)
        --------------------------------------------------------

        .. pluginparameters::

         * - ambient
           - |rgb|
           - A, the scene ambient intensity. (Default: 0)
         * - shadows
           - |bool|
           - Cast one shadow ray per light; a blocked light adds only its ambient part. (Default: |false|)
         * - two_sided
           - |bool|
           - Negate N where N.E < 0, so back faces are lit like front faces. (Default: |false|)
         * - local_viewer
           - |bool|
           - E = normalize(eye - p) with eye the origin of the scene's first sensor (OpenGL's
             local viewer, also for orthographic cameras); |false|: E constant. (Default: |true|)
         * - view_direction
           - |vector|
           - Infinite viewer only: E = -normalize(view_direction). (Default: the first sensor's
             viewing direction, its +Z axis)
         * - clamp
           - |bool|
           - Clamp each channel of I to [0, 1]. (Default: |true|)
         * - background
           - |rgb|
           - The value of rays that hit nothing. (Default: 0)
         * - aovs
           - |bool|
           - Add the channels pos.X, pos.Y, pos.Z (hit position) and nrm.X, nrm.Y, nrm.Z (the raw
             shading normal si.sh_frame.n, before any two-sided flip), 0 on misses. (Default: |false|)
         * - terms
           - |bool|
           - Add the channels emission.R/G/B, ambient.R/G/B, diffuse.R/G/B, specular.R/G/B
             (docs/model.md §9): e; ka*A + sum_i att_i*spot_i*ka*Ca_i; sum_i att_i*spot_i*Cd_i*kd*(L_i.N)
             and sum_i att_i*spot_i*Cs_i*ks*S_i where lit; unclamped (NaN -> 0, capped at float32
             max), 0 on misses. Traced only when |true|. (Default: |false|)
         * - culling
           - |bool|
           - Exact light culling: per shading point only the lights that can reach it (linear,
             quadratic and smooth attenuation beyond r, spots outside their cone add exactly 0),
             found through a uniform grid of per-cell light lists. The image is bitwise the same
             with |false| (every light of a group is looped over). JIT variants only. (Default: |true|)

        Renders the lecture's local-illumination model (docs/model.md §2) at the first
        surface hit of each camera ray, deterministically over every light::

            I = e + ka*A + sum_i att_i * spot_i * [ ka*Ca_i + Cd_i*kd*(L_i.N) + Cs_i*ks*S_i ]

        - S_i = max(0, R_i.E)^n (Phong, R_i = 2(L_i.N)N - L_i) or max(0, N.H_i)^n
          (Blinn, H_i = normalize(L_i + E)), with 0^0 = 1 and x^0 = 1 (docs/model.md §2).
        - One-sided: where L_i.N <= 0 (or the light is shadowed) only
          att_i*spot_i*ka*Ca_i remains.
        - att_i: docs/model.md §2 attenuation modes.  Light at the shading point
          (docs/model.md §7): d < 1e-12 m counts as d = 0, L_i := N (lit
          head-on), inverse_square uses d_eff = max(d, 1e-12), gl too where
          its denominator is 0; the finite modes take their value at 0.
        - spot_i: 0 if -L_i.A_s < cos(theta), else max(0, -L_i.A_s)^alpha times
          the UsdLux softness factor; 1 for cutoff 180 and for non-spots (see
          :mod:`phong_plugin.emitters`).
        - N is si.sh_frame.n: the interpolated normal of smooth meshes, the
          geometric one of flat meshes, as Mitsuba gives it.  The hit is asked
          for p, the shading frame and (only where a coefficient is a texture,
          or a BSDF is not phong) the uv, without dp/du partials, and with the
          coherent-ray hint: the same p and N as the full record.

        The coefficients come from ``si.bsdf().eval_attribute_3`` /
        ``eval_attribute_1`` ('ambient_reflectance', 'diffuse_reflectance',
        'specular_reflectance', 'emission', 'exponent', 'lobe') of the
        ``phong`` BSDF, in one vectorised dispatch.  Any other BSDF (e.g.
        Mitsuba's ``diffuse``) counts as kd = eval_diffuse_reflectance(si) and
        ka = ks = e = 0.  Lights are the ``phong_point``, ``phong_spot`` and
        ``phong_directional`` emitters; other emitters are ignored.

        The lights are grouped by the features that decide their code (kind,
        attenuation mode, cone, soft edge, exponent, specular and ambient
        colours; :mod:`phong_plugin.light_groups`); each group is one Dr.Jit
        loop over a table of its lights' data (positions, colours, radii,
        cosines are gathered, not literals), so the kernel does not depend on
        the number of lights nor on their values: a sweep over a light's
        colour or position compiles once (:mod:`phong_plugin.light_loop`).

        The kernel contains only the terms the scene uses: no specular code
        when no BSDF has a specular term (or no light a specular colour), no
        ambient code without ka*A or Ca_i, no shadow rays when shadows are
        off, no attenuation code for lights without one, no cone code for
        non-spots, Blinn code only for Blinn materials (both lobes: selected
        per hit by the 'lobe' attribute).  These choices are made from the
        plugins' Python attributes when the kernel is traced.

        At one sample per pixel through a box filter (the films the compiler makes), ``render``
        writes the film from the render kernel itself (:mod:`phong_plugin.film_pass`): bitwise the
        image and film storage of Mitsuba's own pass, without its cleared block, scatter-adds and
        develop kernel; any other film, filter or sample count goes through Mitsuba's pass.

        It does not do: light transport (no interreflection, no area lights,
        no environment maps), textured light colours, antialiasing beyond
        what the sampler provides (use 1 spp at pixel centres to compare with
        the model), spectral or polarised variants.

        .. tabs::

            .. code-tab:: python

                'type': 'phong_local',
                'ambient': {'type': 'rgb', 'value': [0.1, 0.1, 0.1]},
                'shadows': True,
                'aovs': True
        """

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.ambient = _rgb_prop(props, "ambient", _BLACK)
            self.background = _rgb_prop(props, "background", _BLACK)
            self.shadows = bool_param("phong_local", props, "shadows", False)
            self.two_sided = bool_param("phong_local", props, "two_sided", False)
            self.local_viewer = bool_param("phong_local", props, "local_viewer", True)
            self.clamp = bool_param("phong_local", props, "clamp", True)
            self.aovs = bool_param("phong_local", props, "aovs", False)
            self.terms = bool_param("phong_local", props, "terms", False)
            self.culling = bool_param("phong_local", props, "culling", True)
            # The restricted hit record and the coherent-ray hint of sample(); False gives the full record
            # and incoherent traversal with the same bits: for timing both forms in one process.
            self._minimal_hit = True
            self._coherent = True
            # Host-side state in an opaque holder: Dr.Jit's traversal of the integrator (mi.render's
            # custom op) descends into lists and dataclasses, and would visit every emitter each render.
            self._state = _HostState()
            self.view_direction: Optional[tuple[float, float, float]] = None
            if "view_direction" in props:
                v = props["view_direction"]
                try:
                    v = (float(v[0]), float(v[1]), float(v[2]))
                except (TypeError, ValueError, IndexError):
                    raise ValueError(f"phong_local: 'view_direction' must be a 3-vector (got {v!r})") from None
                n = math.sqrt(sum(x * x for x in v))
                if not n > 0.0:
                    raise ValueError("phong_local: 'view_direction' must be non-zero")
                self.view_direction = tuple(x / n for x in v)

        @property
        def last_plan(self) -> Optional[Plan]:
            """The plan of the last traced render (for tests and tools)."""
            return self._state.plan

        @property
        def last_grid(self) -> Optional[Grid]:
            """The culling grid of the last traced render, None without bounded lights or culling."""
            return self._state.grid

        def aov_names(self) -> list[str]:
            return (list(AOV_NAMES) if self.aovs else []) + (list(TERM_AOV_NAMES) if self.terms else [])

        def to_string(self) -> str:
            return (f"PhongLocalIntegrator[ambient={self.ambient}, shadows={self.shadows}, "
                    f"two_sided={self.two_sided}, local_viewer={self.local_viewer}, clamp={self.clamp}, "
                    f"background={self.background}, aovs={self.aovs}, terms={self.terms}, culling={self.culling}]")

        # -- render --------------------------------------------------------
        def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
            """Mitsuba's render; at one sample per pixel through a box filter the film is written by
            the render kernel itself (:mod:`phong_plugin.film_pass`: the same image and film storage)."""
            cam = sensor if isinstance(sensor, mi.Sensor) else None
            if cam is None and not isinstance(sensor, bool):
                try:
                    i = operator.index(sensor)   # an int, or a numpy integer, as Mitsuba's binding takes
                except TypeError:
                    i = -1
                cams = scene.sensors()
                cam = cams[i] if 0 <= i < len(cams) else None
            try:
                spp_count = operator.index(spp)
            except TypeError:
                spp_count = None                  # Mitsuba's pass gives the error
            if cam is not None and spp_count is not None and film_pass.unsupported(cam, spp_count, develop) is None:
                return film_pass.render(self, scene, cam, seed, spp_count, evaluate)
            return super().render(scene, sensor, seed, spp, develop, evaluate)

        # -- viewer --------------------------------------------------------
        def _viewer(self, scene):
            """('local', eye point) or ('infinite', E) as Python floats."""
            sensors = scene.sensors()
            if self.local_viewer:
                if not sensors:
                    return "local", None
                t = sensors[0].world_transform()
                return "local", _floats3(t.translation())
            if self.view_direction is not None:
                v = self.view_direction
            else:
                if not sensors:
                    raise ValueError("phong_local: the infinite viewer needs a sensor or 'view_direction'")
                v = _floats3(sensors[0].world_transform() @ mi.ScalarVector3f(0.0, 0.0, 1.0)
                             if not dr.is_jit_v(mi.Float)
                             else sensors[0].world_transform() @ mi.Vector3f(0.0, 0.0, 1.0))
                n = math.sqrt(sum(x * x for x in v))
                v = tuple(x / n for x in v)
            return "infinite", (-v[0], -v[1], -v[2])

        # -- lights on the device ------------------------------------------
        def _device_lights(self, scene, plan: Plan) -> DeviceLights:
            """The groups' tables (uploaded again when a light changes) and the culling grid (built again
            only when a group, a bounded light's position, radius or cone, or the scene bounds change)."""
            bb = scene.bbox()
            lo = np.array([float(bb.min[k]) for k in range(3)])
            hi = np.array([float(bb.max[k]) for k in range(3)])
            scope = lo.tobytes() + hi.tobytes() + bytes([self.culling])
            h = hashlib.sha1(scope)
            for g in plan.groups:
                h.update(repr(g.key).encode())
                h.update(g.table.tobytes())
                h.update(g.radius.tobytes())
            digest = h.hexdigest()
            st = self._state
            if st.digest == digest:
                return st.device
            bounded = {gi: (g.column("pos"), g.radius,
                            (g.column("axis"), g.column("cos_cutoff")[:, 0]) if g.key.cone else None)
                       for gi, g in enumerate(plan.groups) if g.key.bounded}
            # The grid depends on the groups' keys, positions, radii and cones only: a sweep over a
            # light's colour uploads new tables but keeps the grid.
            hg = hashlib.sha1(scope)
            for gi, g in enumerate(plan.groups):
                hg.update(repr(g.key).encode())
                if gi in bounded:
                    pos, radius, cone = bounded[gi]
                    for x in (pos, radius) + (cone if cone is not None else ()):
                        hg.update(np.ascontiguousarray(x, dtype=np.float64).tobytes())
            grid_digest = hg.hexdigest()
            grid: Optional[Grid] = None
            if st.grid_digest == grid_digest:
                grid = st.grid
            elif self.culling and bounded and dr.is_jit_v(mi.Float) and bb.valid():
                grid = build_grid(bounded, lo, hi)
                if grid is None:
                    # No bounded light reaches the scene: empty lists for every bounded group.
                    grid = Grid(lo, np.maximum(hi - lo, 1e-30), (1, 1, 1),
                                {gi: (np.zeros(2, np.uint32), np.zeros(0, np.uint32)) for gi in bounded})
            dev = upload(plan.groups, grid)
            st.digest, st.grid_digest, st.device, st.grid = digest, grid_digest, dev, grid
            return dev

        # -- material coefficients ------------------------------------------
        def _link_class(self, si):
            """The link class of the hit's BSDF (light linking, docs/model.md §4.2; -1 without one)."""
            def fetch(b, si):
                return mi.Float(float(getattr(b, "link_class", -1.0)))
            if dr.is_jit_v(mi.Float):
                return dr.dispatch(si.bsdf(), fetch, si)
            return fetch(si.bsdf(), si)

        def _fetch(self, plan: Plan, si, active):
            """(ka, kd, ks, e, n, lobe) at si; entries not needed by ``plan`` are None."""
            Color = mi.Color3f

            def fetch(b, si, active):
                if is_phong_bsdf(b):
                    kd = Color(b.eval_attribute_3("diffuse_reflectance", si, active))
                    ka = ks = e = n = lobe = None
                    if plan.ambient:
                        ka = (Color(b.eval_attribute_3("ambient_reflectance", si, active))
                              if b.has_ambient else dr.zeros(Color))
                    if plan.emission:
                        e = Color(b.eval_attribute_3("emission", si, active)) if b.has_emission else dr.zeros(Color)
                    if plan.specular:
                        if b.has_specular:
                            ks = Color(b.eval_attribute_3("specular_reflectance", si, active))
                            n = mi.Float(b.eval_attribute_1("exponent", si, active))
                        else:
                            ks, n = dr.zeros(Color), dr.zeros(mi.Float)
                        if plan.both_lobes:
                            lobe = mi.Float(b.eval_attribute_1("lobe", si, active))
                else:
                    # Not a phong BSDF: diffuse only (documented fallback).
                    kd = Color(b.eval_diffuse_reflectance(si, active))
                    z = dr.zeros(Color)
                    ka = z if plan.ambient else None
                    e = z if plan.emission else None
                    ks = z if plan.specular else None
                    n = dr.zeros(mi.Float) if plan.specular else None
                    lobe = dr.zeros(mi.Float) if plan.both_lobes else None
                return ka, kd, ks, e, n, lobe

            if dr.is_jit_v(mi.Float):
                return dr.dispatch(si.bsdf(), fetch, si, active)
            return fetch(si.bsdf(), si, active)

        # -- the model --------------------------------------------------------
        def sample(self, scene, sampler, ray, medium=None, active=True):
            plan = make_plan(scene, self.ambient, self._state.groups_cache)
            self._state.plan = plan
            jit = dr.is_jit_v(mi.Float)
            background = mi.Color3f(*self.background)
            if len(scene.shapes()) == 0:
                # Nothing to hit (and no BSDF to dispatch over): every ray gets the background.
                zero = mi.Float(0.0)
                return mi.Spectrum(background), mi.Bool(False), [zero] * len(self.aov_names())
            # Only what the model reads (docs/model.md §2): p, the shading normal and the shape, and
            # the uv where a texture is looked up; no dp/du, dn/du partials (the same p and n).
            # Camera rays at one sample per pixel arrive in scanline order: the coherent hint lets
            # the ray tracer traverse them as packets (the same hits, ~10% of the render less).
            flags = mi.RayFlags.Minimal | mi.RayFlags.ShadingFrame
            if plan.uv or not self._minimal_hit:
                flags = mi.RayFlags.All
            si = scene.ray_intersect(ray, flags, self._coherent, active)
            valid = si.is_valid() & active

            if not jit and not valid:
                return mi.Spectrum(background), False, [0.0] * len(self.aov_names())

            p = si.p
            n_raw = mi.Vector3f(si.sh_frame.n)
            viewer, v = self._viewer(scene)
            if viewer == "local":
                eye = mi.Point3f(*v) if v is not None else mi.Point3f(ray.o)
                E = dr.normalize(eye - p)
            else:
                E = mi.Vector3f(*v)
            N = n_raw
            if self.two_sided:
                N = dr.select(dr.dot(N, E) < 0.0, -N, N)

            ka, kd, ks, e, n_exp, lobe = self._fetch(plan, si, valid)

            I = dr.zeros(mi.Color3f)
            if plan.emission:
                I += e
            if plan.scene_ambient:
                I += ka * mi.Color3f(*self.ambient)
            if plan.both_lobes:
                is_blinn = lobe > 0.5

            spec_on = None
            if plan.specular and jit and not dr.grad_enabled(ks, n_exp, p, N, E):
                # where S must be evaluated (light_loop._specular_term): ks != 0, or an exponent or E
                # for which S might not be a finite number >= 0 (n < 0, inf or NaN; E NaN at the eye).
                # Not when differentiating: d/dks of ks*Cs*S is Cs*S also where ks = 0.
                spec_on = (dr.any(ks != 0.0) | ~(n_exp >= 0.0) | ~dr.isfinite(n_exp)
                           | dr.any(dr.isnan(E)))
            ctx = ShadingContext(scene, plan, self.shadows, si, p, N, E, ka, kd, ks, n_exp,
                                 is_blinn if plan.both_lobes else None, valid, spec_on,
                                 self._link_class(si) if plan.linked else None)
            dev = self._device_lights(scene, plan)
            if self.terms:
                I, t_amb, t_diff, t_spec = add_lights(ctx, dev, I, self.culling, split=True)
                if plan.scene_ambient:
                    t_amb = t_amb + ka * mi.Color3f(*self.ambient)
                term_list = [e if plan.emission else dr.zeros(mi.Color3f), t_amb, t_diff, t_spec]
            else:
                I = add_lights(ctx, dev, I, self.culling)

            # hard case: no Inf/NaN out (docs/model.md §7).  NaN -> 0 first (clip would pass it
            # through or pick a bound depending on the backend), then [0, 1] with clamp, else
            # [0, float32 max] (overflow such as intensity 1e30 * 1/d^2 becomes float32 max).
            I = dr.select(dr.isnan(I), 0.0, I)
            I = dr.clip(I, 0.0, 1.0) if self.clamp else dr.clip(I, 0.0, FLOAT32_MAX)
            I = dr.select(valid, I, background)

            aovs = []
            if self.aovs:
                pz = dr.select(valid, p, 0.0)
                nz = dr.select(valid, n_raw, 0.0)
                aovs = [pz.x, pz.y, pz.z, nz.x, nz.y, nz.z]
            if self.terms:
                for t in term_list:
                    # the unclamped guard of I (docs/model.md §7): NaN -> 0, [0, float32 max]; 0 on misses
                    t = dr.clip(dr.select(dr.isnan(t), 0.0, t), 0.0, FLOAT32_MAX)
                    t = dr.select(valid, t, 0.0)
                    aovs += [t[0], t[1], t[2]]
            return mi.Spectrum(I), valid, aovs

    return PhongLocalIntegrator


def integrator_class() -> type:
    """The ``phong_local`` class of the active variant (built on first use)."""
    variant = mi.variant()
    if variant is None:
        raise RuntimeError("phong_plugin.integrator: set a Mitsuba variant first (mi.set_variant)")
    if variant not in _classes_for:
        if not mi.is_rgb or mi.is_polarized:
            raise RuntimeError(f"phong_local supports RGB variants only, not {variant}")
        _classes_for[variant] = _make_class()
    return _classes_for[variant]


def register() -> None:
    """Register ``phong_local`` for the active variant (RGB variants only; else a warning)."""
    if not mi.is_rgb or mi.is_polarized:
        warnings.warn(f"phong_local needs an RGB variant; not registered for {mi.variant()}")
        return
    cls = integrator_class()
    mi.register_integrator("phong_local", lambda props: cls(props))
