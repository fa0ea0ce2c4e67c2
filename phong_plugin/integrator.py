"""The classic local-illumination integrator ``phong_local`` (docs/model.md §2).

Call :func:`register` after every ``mi.set_variant``; the class is built per
variant because it subclasses that variant's ``mi.SamplingIntegrator``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import drjit as dr
import mitsuba as mi

from .emitters import _rgb as _emitter_rgb
from .emitters import spot_factor

__all__ = ["register", "Plan", "make_plan", "AOV_NAMES"]

AOV_NAMES = ("pos.X", "pos.Y", "pos.Z", "nrm.X", "nrm.Y", "nrm.Z")

_classes_for: dict[str, type] = {}

_BLACK = (0.0, 0.0, 0.0)


def _nonzero(c) -> bool:
    return any(float(x) != 0.0 for x in c)


def _is_phong_bsdf(b) -> bool:
    """A BSDF that carries the classic coefficients (docs/model.md §8)."""
    return (b is not None and hasattr(b, "has_specular") and hasattr(b, "lobe")
            and callable(getattr(b, "eval_attribute_3", None)))


def _is_phong_light(e) -> bool:
    return getattr(e, "kind", None) in ("point", "spot", "directional") and hasattr(e, "cos_cutoff")


@dataclass
class Plan:
    """What the traced kernel must contain for one scene ("model only what the scene needs").

    Built from plain Python attributes of the scene's BSDFs and emitters at
    trace time; every flag that is False removes the matching code from the
    kernel.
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

    @property
    def both_lobes(self) -> bool:
        return self.phong_lobe and self.blinn_lobe


def make_plan(scene, ambient=_BLACK) -> Plan:
    """Inspect ``scene`` (its BSDF and emitter objects) and decide which terms to trace."""
    plan = Plan()
    for e in scene.emitters():
        if _is_phong_light(e):
            plan.lights.append(e)
        else:
            plan.ignored_emitters += 1
    bsdfs = [s.bsdf() for s in scene.shapes()]
    phong = [b for b in bsdfs if _is_phong_bsdf(b)]
    plan.any_phong_bsdf = bool(phong)
    plan.any_other_bsdf = len(phong) != len(bsdfs)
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
    return plan


def _floats3(v) -> tuple[float, float, float]:
    """Three Python floats from a scalar or width-1 JIT 3-vector."""
    out = []
    for i in range(3):
        x = v[i]
        out.append(float(dr.slice(x)) if dr.is_array_v(x) else float(x))
    return tuple(out)


def _rgb_prop(props, name: str, default) -> tuple[float, float, float]:
    """A constant RGB option (float, 3-vector, rgb colour or constant texture), parsed as the emitters do."""
    return _emitter_rgb("phong_local", props, name, default)


def _bool_prop(props, name: str, default: bool) -> bool:
    if name not in props:
        return default
    v = props[name]
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "false"):
        return v.lower() == "true"
    raise ValueError(f"phong_local: '{name}' must be a boolean (got {v!r})")


def _pow0(x, n):
    """x^n for x >= 0 with 0^0 = 1 and x^0 = 1 (docs/model.md §2)."""
    return dr.select(n == 0.0, 1.0, dr.power(x, n))


#: float32's largest finite value: the ceiling of every guarded quantity (docs/model.md §7).
FLOAT32_MAX = 3.4028234663852886e38
#: Below this distance (metres) the light counts as being at the shading point (docs/model.md §7).
D_ZERO = 1e-12


def _attenuation(light, d):
    """att(d, r) of docs/model.md §2, or None for 'none' (no code traced).

    ``d`` is the distance with the d = 0 rule already applied (d < 1e-12 m
    set to 0).  The infinite modes use d_eff = max(d, 1e-12) (docs/model.md §7): inverse_square always, gl only where its denominator is 0.
    """
    mode = light.attenuation
    if mode == "none" or light.kind == "directional":
        return None
    # hard case: r tiny (1e-40, a float32 denormal) makes 1/r overflow float32 and 0 * inf = NaN at d = 0; use
    # (d * (1/r))^2 with 1/r capped at float32 max: finite or +inf, never NaN, 0 at d = 0.
    inv_r = min(1.0 / float(light.radius), FLOAT32_MAX)
    if mode == "linear":
        return dr.maximum(0.0, 1.0 - d * inv_r)
    q = 1.0 - dr.square(d * inv_r)
    if mode == "quadratic":
        return dr.maximum(0.0, q)
    if mode == "smooth":
        return dr.square(dr.maximum(0.0, q))
    if mode == "gaussian":
        return dr.exp(-dr.square(d * inv_r))
    if mode == "gl":
        kc, kl, kq = (float(x) for x in light.gl_attenuation)
        den = kc + kl * d + kq * dr.square(d)
        # hard case: gl with kc = 0 at d = 0 (den = 0): use d_eff = 1e-12 (docs/model.md §7);
        # the cap keeps a den that underflows float32 (kq tiny) from giving +inf.
        den_eff = kc + kl * D_ZERO + kq * D_ZERO * D_ZERO
        return dr.minimum(dr.rcp(dr.select(den > 0.0, den, den_eff)), FLOAT32_MAX)
    if mode == "inverse_square":
        # hard case: light at the shading point: d_eff = max(d, 1e-12) -> att <= 1e24, finite.
        return dr.rcp(dr.square(dr.maximum(d, D_ZERO)))
    raise ValueError(f"phong_local: unknown attenuation mode {mode!r}")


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
          geometric one of flat meshes, as Mitsuba gives it.

        The coefficients come from ``si.bsdf().eval_attribute_3`` /
        ``eval_attribute_1`` ('ambient_reflectance', 'diffuse_reflectance',
        'specular_reflectance', 'emission', 'exponent', 'lobe') of the
        ``phong`` BSDF, in one vectorised dispatch.  Any other BSDF (e.g.
        Mitsuba's ``diffuse``) counts as kd = eval_diffuse_reflectance(si) and
        ka = ks = e = 0.  Lights are the ``phong_point``, ``phong_spot`` and
        ``phong_directional`` emitters; other emitters are ignored.

        The kernel contains only the terms the scene uses: no specular code
        when no BSDF has a specular term (or no light a specular colour), no
        ambient code without ka*A or Ca_i, no shadow rays when shadows are
        off, no attenuation code for lights without one, no cone code for
        non-spots, Blinn code only for Blinn materials (both lobes: selected
        per hit by the 'lobe' attribute).  These choices are made from the
        plugins' Python attributes when the kernel is traced.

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
            self.shadows = _bool_prop(props, "shadows", False)
            self.two_sided = _bool_prop(props, "two_sided", False)
            self.local_viewer = _bool_prop(props, "local_viewer", True)
            self.clamp = _bool_prop(props, "clamp", True)
            self.aovs = _bool_prop(props, "aovs", False)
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
            self.last_plan: Optional[Plan] = None

        def aov_names(self) -> list[str]:
            return list(AOV_NAMES) if self.aovs else []

        def to_string(self) -> str:
            return (f"PhongLocalIntegrator[ambient={self.ambient}, shadows={self.shadows}, "
                    f"two_sided={self.two_sided}, local_viewer={self.local_viewer}, clamp={self.clamp}, "
                    f"background={self.background}, aovs={self.aovs}]")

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

        # -- material coefficients ------------------------------------------
        def _fetch(self, plan: Plan, si, active):
            """(ka, kd, ks, e, n, lobe) at si; entries not needed by ``plan`` are None."""
            Color = mi.Color3f

            def fetch(b, si, active):
                if _is_phong_bsdf(b):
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
            plan = make_plan(scene, self.ambient)
            self.last_plan = plan
            jit = dr.is_jit_v(mi.Float)
            background = mi.Color3f(*self.background)
            if len(scene.shapes()) == 0:
                # Nothing to hit (and no BSDF to dispatch over): every ray gets the background.
                zero = mi.Float(0.0)
                return mi.Spectrum(background), mi.Bool(False), ([zero] * 6 if self.aovs else [])
            si = scene.ray_intersect(ray, active)
            valid = si.is_valid() & active

            if not jit and not valid:
                aovs = [0.0] * 6 if self.aovs else []
                return mi.Spectrum(background), False, aovs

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

            for light in plan.lights:
                I += self._light_term(scene, plan, light, si, p, N, E, ka, kd, ks, n_exp,
                                      is_blinn if plan.both_lobes else None, valid)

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
            return mi.Spectrum(I), valid, aovs

        def _light_term(self, scene, plan, light, si, p, N, E, ka, kd, ks, n_exp, is_blinn, valid):
            """att * spot * [ka*Ca + (lit) (Cd*kd*(L.N) + Cs*ks*S)] for one light, unrolled."""
            directional = light.kind == "directional"
            if directional:
                L = mi.Vector3f(*(-x for x in light.direction))
                d = None
            else:
                to_light = mi.Point3f(*light.position) - p
                d = dr.norm(to_light)
                # hard case: light at the shading point (docs/model.md §7): d < 1e-12 m counts as
                # d = 0 and L := N (lit head-on: L.N = 1, R = N); the attenuation then uses d_eff.
                at_light = d < D_ZERO
                L = dr.select(at_light, N, to_light * dr.rcp(dr.select(at_light, 1.0, d)))
                d = dr.select(at_light, 0.0, d)

            factor = None  # att * spot; None = exactly 1, no code
            att = _attenuation(light, d) if d is not None else None
            if att is not None:
                factor = att
            if light.kind == "spot" and light.cutoff_angle < 180.0:
                spot = spot_factor(dr.dot(-L, mi.Vector3f(*light.direction)), light.cos_cutoff,
                                   light.cutoff_rad, light.exponent, light.softness)
                factor = spot if factor is None else factor * spot

            NdotL = dr.dot(N, L)
            lit = valid & (NdotL > 0.0)
            if factor is not None:
                lit &= factor > 0.0
            if self.shadows:
                ray = si.spawn_ray(L) if directional else si.spawn_ray_to(mi.Point3f(*light.position))
                occluded = scene.ray_test(ray, lit)
                lit = lit & (~occluded if dr.is_array_v(occluded) else not occluded)

            direct = kd * mi.Color3f(*light.diffuse) * NdotL
            if plan.specular and _nonzero(light.specular):
                S = None
                if plan.phong_lobe:
                    R = 2.0 * NdotL * N - L
                    # hard case: R.E rounds above 1 in float32 (e.g. 1 + 2^-23 when R = E) and
                    # (1 + 2^-23)^n overflows for n = 1e9; R.E <= 1 exactly for unit vectors.
                    S_phong = _pow0(dr.clip(dr.dot(R, E), 0.0, 1.0), n_exp)
                    S = S_phong
                if plan.blinn_lobe:
                    H = L + E
                    h = dr.norm(H)
                    H = dr.select(h > 0.0, H * dr.rcp(h), 0.0)
                    # hard case: N.H rounds above 1 in float32 (H = N): clip to 1 as for R.E.
                    S_blinn = _pow0(dr.clip(dr.dot(N, H), 0.0, 1.0), n_exp)
                    S = S_blinn if S is None else dr.select(is_blinn, S_blinn, S_phong)
                direct += ks * mi.Color3f(*light.specular) * S
            term = dr.select(lit, direct, 0.0)
            if plan.ambient and _nonzero(light.ambient):
                term += ka * mi.Color3f(*light.ambient)
            if factor is not None:
                term *= factor
            return term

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
        import warnings
        warnings.warn(f"phong_local needs an RGB variant; not registered for {mi.variant()}")
        return
    cls = integrator_class()
    mi.register_integrator("phong_local", lambda props: cls(props))
