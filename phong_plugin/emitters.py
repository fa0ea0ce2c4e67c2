"""Point, spot and directional emitters for Mitsuba 3, written in Python on Dr.Jit.

Each emitter has two faces (docs/model.md §2, §3):

- *Physical* (what Mitsuba's own integrators such as ``direct`` and ``path``
  call through the emitter trampoline): a point light of radiant intensity C
  (W/sr) with the inverse-square falloff, a spot light that multiplies this
  by the spot factor below, and a directional light of irradiance C.  They
  follow Mitsuba's C++ ``point``, ``spot`` and ``directional`` plugins
  (``src/emitters/*.cpp``) method by method.
- *Classic*: every parameter of the lecture's light (C, Ca, Cd, Cs, the
  attenuation mode and its radius / OpenGL coefficients, the cone) is kept as
  a plain Python attribute, which the ``phong_local`` integrator
  (:mod:`phong_plugin.integrator`) reads at trace time.  The attenuation modes
  are classic-only: the physical face always uses 1/d^2 (docs/model.md §3).

Spot factor (docs/model.md §2, §4), with c = -L.A_s the cosine between the spot
axis and the direction from the light to the lit point, theta the cone
half-angle and alpha the exponent::

    spot(c) = 0                                      if c < cos(theta)
            = max(0, c)^alpha * soft(acos(c))        otherwise
    soft(phi) = 1 - smoothstep(phi, theta*(1 - s), theta)   for softness s in (0, 1]
    soft(phi) = 1                                            for s = 0
    smoothstep(x, a, b) = t^2 (3 - 2 t),  t = clamp((x - a) / (b - a), 0, 1)

The softness rule is UsdLux's ``shaping:cone:softness`` (pxr/usd/usdLux
schema.usda: theta_smoothStart = lerp(softness, theta_cutoff, 0), luminance
times 1 - smoothStep(theta_offAxis, theta_smoothStart, theta_cutoff), softness
clamped to [0, 1]).  ``cutoff_angle >= 180`` means no cone at all: spot = 1
(exponent and softness ignored, as OpenGL's cutoff 180).  ``max(0, c)`` keeps
the power defined for cones wider than 90 degrees; 0^0 = 1.

Only RGB variants (scalar_rgb, llvm_ad_rgb, cuda_ad_rgb, ...) are supported:
the colours are RGB constants, not spectra.

Call :func:`register` after every ``mi.set_variant``; the classes are built
per variant because they subclass that variant's ``mi.Emitter``.
"""
from __future__ import annotations

import math
from typing import Any, Callable

import drjit as dr
import mitsuba as mi

__all__ = ["register", "attach_scene", "spot_factor", "ATTENUATION_MODES", "PLUGIN_NAMES"]

ATTENUATION_MODES = ("none", "linear", "quadratic", "smooth", "gaussian", "gl", "inverse_square")
PLUGIN_NAMES = ("phong_point", "phong_spot", "phong_directional")

#: Bounding-sphere radius a phong_directional assumes before it knows the scene (scene units).
FALLBACK_RADIUS = 1.0e5

_classes_for: dict[str, dict[str, type]] = {}


# --------------------------------------------------------------------------
# Shared maths (used by the emitters and by phong_local)
# --------------------------------------------------------------------------

def spot_factor(cos_a, cos_cutoff: float, cutoff_rad: float, exponent: float, softness: float):
    """The spot factor of docs/model.md §2 with the UsdLux softness rule (see module doc).

    ``cos_a`` = -L.A_s (a Dr.Jit Float or a Python float); the other arguments
    are Python floats, so the cone code is specialised at trace time.
    ``cutoff_rad >= pi`` returns 1 (no cone).
    """
    if cutoff_rad >= math.pi:
        return dr.full(type(cos_a), 1.0) if dr.is_array_v(cos_a) else 1.0
    # hard case: -L.A_s rounds above 1 in float32 (L parallel to A_s) and c^alpha overflows for a huge
    # exponent (1.0000001^1e9 = inf): a cosine is <= 1, so clip it.
    c = dr.clip(cos_a, 0.0, 1.0)
    f = 1.0 if exponent == 0.0 else dr.power(c, exponent)
    s = min(max(softness, 0.0), 1.0)
    start = cutoff_rad * (1.0 - s)
    # hard case: cutoff 0 with softness > 0 (theta_0 == theta_c): (phi - a) / (b - a) = 0/0; the
    # addendum's hard rule applies whenever theta_0 == theta_c.
    if s > 0.0 and cutoff_rad - start > 0.0:
        phi = dr.acos(dr.clip(cos_a, -1.0, 1.0))
        t = dr.clip((phi - start) * (1.0 / (cutoff_rad - start)), 0.0, 1.0)
        f = f * (1.0 - t * t * (3.0 - 2.0 * t))
    return dr.select(cos_a >= cos_cutoff, f, 0.0)


def _zeros(T):
    """A zero-initialised record (dr.zeros in JIT variants; scalar records are built zeroed)."""
    return dr.zeros(T) if dr.is_jit_v(mi.Float) else T()


def _self_ptr(obj):
    return mi.EmitterPtr(obj) if dr.is_jit_v(mi.Float) else obj


def _fail(plugin: str, msg: str) -> None:
    raise ValueError(f"{plugin}: {msg}")


def _rgb(plugin: str, props: mi.Properties, name: str, default) -> tuple[float, float, float]:
    """A constant RGB parameter: float, 3-vector, rgb colour or a constant texture."""
    if name not in props:
        return default
    v = props[name]
    try:
        if isinstance(v, (int, float)):
            return (float(v),) * 3
        if isinstance(v, mi.Texture):
            if v.is_spatially_varying():
                _fail(plugin, f"'{name}' must be a constant colour, not a spatially varying texture")
            c = v.eval(_zeros(mi.SurfaceInteraction3f))
            vals = [float(dr.slice(c[i])) if dr.is_array_v(c[i]) else float(c[i]) for i in range(len(c))]
            return (vals[0],) * 3 if len(vals) == 1 else tuple(vals[:3])
        if hasattr(v, "__len__") and len(v) == 3:
            return (float(v[0]), float(v[1]), float(v[2]))
        if hasattr(v, "__len__") and len(v) == 1:
            return (float(v[0]),) * 3
    except (TypeError, ValueError):
        pass
    _fail(plugin, f"'{name}' must be a float or an RGB colour (got {type(v).__name__})")


def _float(plugin: str, props: mi.Properties, name: str, default: float) -> float:
    if name not in props:
        return default
    v = props[name]
    try:
        return float(v)
    except (TypeError, ValueError):
        _fail(plugin, f"'{name}' must be a number (got {type(v).__name__})")


def _vec3(plugin: str, props: mi.Properties, name: str) -> tuple[float, float, float]:
    v = props[name]
    try:
        out = (float(v[0]), float(v[1]), float(v[2]))
    except (TypeError, ValueError, IndexError):
        _fail(plugin, f"'{name}' must be a 3-vector (got {v!r})")
    return out


def _normalized(plugin: str, name: str, v) -> tuple[float, float, float]:
    n = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if not n > 0.0 or not math.isfinite(n):
        _fail(plugin, f"'{name}' must be a non-zero finite vector (got {tuple(v)})")
    return (v[0] / n, v[1] / n, v[2] / n)


def _coordinate_system(n):
    """Mitsuba's coordinate_system(n) (Duff et al. 2017), in float64."""
    sign = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    return ((n[0] * n[0] * a * sign + 1.0, b * sign, -n[0] * sign), (b, sign + n[1] * n[1] * a, -n[1]))


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _look_at_frame(axis):
    """The (x, y) axes of Transform4f.look_at(0, axis, up) with up from coordinate_system(axis),
    i.e. the frame Mitsuba's directional emitter builds from 'direction'."""
    up, _ = _coordinate_system(axis)
    left = _normalized("frame", "axis", _cross(up, axis))
    return left, _cross(axis, left)


def _placement(plugin: str, props: mi.Properties, need_position: bool, need_direction: bool):
    """(position, axis, (x, y) frame axes) from 'position'/'direction' or 'to_world' (+Z axis, origin)."""
    pos = (0.0, 0.0, 0.0)
    axis = (0.0, 0.0, 1.0)
    frame = None
    has_tw = "to_world" in props
    if has_tw and (("position" in props and need_position) or ("direction" in props and need_direction)):
        _fail(plugin, "give either 'to_world' or 'position'/'direction', not both")
    if has_tw:
        m = props["to_world"].matrix
        mm = [[float(m[r][c]) for c in range(4)] for r in range(4)]
        pos = (mm[0][3], mm[1][3], mm[2][3])
        axis = _normalized(plugin, "to_world", (mm[0][2], mm[1][2], mm[2][2]))
        frame = (_normalized(plugin, "to_world", (mm[0][0], mm[1][0], mm[2][0])),
                 _normalized(plugin, "to_world", (mm[0][1], mm[1][1], mm[2][1])))
    if need_position and "position" in props:
        pos = _vec3(plugin, props, "position")
    if need_direction and "direction" in props:
        axis = _normalized(plugin, "direction", _vec3(plugin, props, "direction"))
        frame = None
    if frame is None:
        frame = _look_at_frame(axis)
    return pos, axis, frame


def _read_classic(self, plugin: str, props: mi.Properties, kind: str) -> None:
    """Parse the parameters of docs/model.md §8 into plain attributes."""
    self.kind = kind
    self.plugin_name = plugin
    if kind == "directional":
        if "intensity" in props and "irradiance" in props:
            _fail(plugin, "give either 'intensity' or its alias 'irradiance', not both")
        name = "irradiance" if "irradiance" in props else "intensity"
        self.intensity = _rgb(plugin, props, name, (1.0, 1.0, 1.0))
    else:
        self.intensity = _rgb(plugin, props, "intensity", (1.0, 1.0, 1.0))
    self.ambient = _rgb(plugin, props, "ambient", (0.0, 0.0, 0.0))
    # Cd and Cs default to C and keep following it when C is changed through mi.traverse.
    self.diffuse_follows_intensity = "diffuse" not in props
    self.specular_follows_intensity = "specular" not in props
    self.diffuse = _rgb(plugin, props, "diffuse", self.intensity)
    self.specular = _rgb(plugin, props, "specular", self.intensity)
    pos, axis, frame = _placement(plugin, props, kind != "directional", kind != "point")
    self.frame = frame  # x and y axes around the +Z axis 'direction' (sampling only)
    self.position = pos if kind != "directional" else None
    self.direction = axis if kind != "point" else None

    self.attenuation = "none"
    self.radius = 1.0
    self.gl_attenuation = (1.0, 0.0, 0.0)
    if kind != "directional":
        att = props["attenuation"] if "attenuation" in props else "none"
        if att not in ATTENUATION_MODES:
            _fail(plugin, f"unknown attenuation {att!r}; expected one of {', '.join(ATTENUATION_MODES)}")
        self.attenuation = str(att)
        self.radius = _float(plugin, props, "radius", 1.0)
        if not (self.radius > 0.0 and math.isfinite(self.radius)):
            _fail(plugin, f"'radius' must be > 0 (got {self.radius})")
        if "gl_attenuation" in props:
            self.gl_attenuation = _vec3(plugin, props, "gl_attenuation")
            if min(self.gl_attenuation) < 0.0 or max(self.gl_attenuation) <= 0.0:
                _fail(plugin, f"'gl_attenuation' (kc, kl, kq) must be >= 0 and not all 0 (got {self.gl_attenuation})")
    elif "attenuation" in props:
        _fail(plugin, "a directional light has no attenuation")

    self.cutoff_angle = 180.0
    self.exponent = 0.0
    self.softness = 0.0
    if kind == "spot":
        self.cutoff_angle = _float(plugin, props, "cutoff_angle", 180.0)
        # hard case: cutoff 0 is valid UsdLux (shaping:cone:angle >= 0): only the axis itself is lit.
        if not (0.0 <= self.cutoff_angle <= 180.0):
            _fail(plugin, f"'cutoff_angle' must be in (0, 180] degrees, or 0 for the axis alone "
                  f"(got {self.cutoff_angle})")
        self.exponent = _float(plugin, props, "exponent", 0.0)
        if not (self.exponent >= 0.0 and math.isfinite(self.exponent)):
            _fail(plugin, f"'exponent' must be a finite number >= 0 (got {self.exponent})")
        self.softness = min(max(_float(plugin, props, "softness", 0.0), 0.0), 1.0)
    self.cutoff_rad = math.radians(self.cutoff_angle)
    # Rounded so that exact angles give exact cosines (cos 90 = 0, cos 60 = 0.5), not 6e-17 / 0.5000000000000001.
    self.cos_cutoff = -1.0 if self.cutoff_angle >= 180.0 else round(math.cos(self.cutoff_rad), 15)


def _describe(self) -> str:
    keys = ("position", "direction", "intensity", "ambient", "diffuse", "specular", "attenuation",
            "radius", "gl_attenuation", "cutoff_angle", "exponent", "softness")
    fields = ", ".join(f"{k}={getattr(self, k)!r}" for k in keys if getattr(self, k, None) is not None)
    return f"{type(self).__name__}[{fields}]"


# --------------------------------------------------------------------------
# The per-variant classes
# --------------------------------------------------------------------------

def _make_classes() -> dict[str, type]:
    if not mi.is_rgb or mi.is_polarized:
        raise RuntimeError(f"phong_plugin emitters support RGB variants only, not {mi.variant()}")

    def color(c) -> mi.Spectrum:
        return mi.Spectrum(mi.Color3f(*c))

    class _PhongEmitterBase(mi.Emitter):
        """Shared code: spectrum, wavelengths, positional pdfs, traversal."""

        _kind = "point"
        _plugin = "phong_point"

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            _read_classic(self, self._plugin, props, self._kind)
            self._update()

        def _update(self) -> None:
            self.m_C = color(self.intensity)
            if self.position is not None:
                self.m_p = mi.Point3f(*self.position)
            if self.direction is not None:
                self.m_axis = mi.Vector3f(*self.direction)
                self.m_frame = mi.Frame3f(mi.Vector3f(*self.frame[0]), mi.Vector3f(*self.frame[1]),
                                          mi.Vector3f(*self.direction))

        # Spectral handling: RGB constants, no wavelengths to sample.
        def sample_wavelengths(self, si, sample, active=True):
            return dr.zeros(mi.Color0f), self.m_C & active

        def pdf_wavelengths(self, wavelengths, active=True):
            return dr.select(active, mi.Spectrum(1.0), mi.Spectrum(0.0))

        def eval(self, si, active=True):
            # Delta lights cannot be hit by a ray.
            return dr.zeros(mi.Spectrum)

        def pdf_direction(self, it, ds, active=True):
            return dr.zeros(mi.Float)

        def traverse(self, callback) -> None:
            callback.put("intensity", self.m_C, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys) -> None:
            if "intensity" in keys:
                c = self.m_C
                self.intensity = tuple(float(dr.slice(c[i])) if dr.is_array_v(c[i]) else float(c[i])
                                       for i in range(3))
                if self.diffuse_follows_intensity:
                    self.diffuse = self.intensity
                if self.specular_follows_intensity:
                    self.specular = self.intensity

        def to_string(self) -> str:
            return _describe(self)

    class PhongPointEmitter(_PhongEmitterBase):
        r"""
        .. _emitter-phong_point:

        Phong point light (:monosp:`phong_point`)
        -----------------------------------------

        .. pluginparameters::

         * - position
           - |point|
           - Light position (world space). Alternative to ``to_world`` (its origin). (Default: (0, 0, 0))
         * - intensity
           - |rgb|
           - C: radiant intensity (W/sr) in physical use; the light colour C_i in classic use. (Default: 1)
         * - ambient
           - |rgb|
           - Ca: the light's ambient colour (OpenGL light_ambient), classic only. (Default: 0)
         * - diffuse
           - |rgb|
           - Cd: colour of the diffuse term, classic only. (Default: = intensity)
         * - specular
           - |rgb|
           - Cs: colour of the specular term, classic only. (Default: = intensity)
         * - attenuation
           - |string|
           - none, linear, quadratic, smooth, gaussian, gl, inverse_square (docs/model.md §2),
             classic only. (Default: none)
         * - radius
           - |float|
           - r > 0 for the linear/quadratic/smooth/gaussian modes. (Default: 1)
         * - gl_attenuation
           - |vector|
           - (kc, kl, kq) for the gl mode: 1/(kc + kl d + kq d^2). (Default: (1, 0, 0))

        Physically (Mitsuba's ``direct``/``path``): the same as Mitsuba's
        ``point``: radiance arriving at distance d is C / d^2 (docs/model.md §3).  It
        does not implement the classic attenuation modes physically, nor
        spectral variants or textured intensity.

        .. tabs::

            .. code-tab:: python

                'type': 'phong_point',
                'position': [0, 2, 1],
                'intensity': {'type': 'rgb', 'value': [1, 1, 1]},
                'attenuation': 'gl', 'gl_attenuation': [1, 0.1, 0.01]
        """

        _kind = "point"
        _plugin = "phong_point"

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.m_flags = mi.EmitterFlags.DeltaPosition

        def _emission(self, d_from_light, active):
            """Radiant intensity towards the unit direction ``d_from_light``."""
            return self.m_C

        def sample_direction(self, it, sample, active=True):
            ds = _zeros(mi.DirectionSample3f)
            ds.p = mi.Point3f(self.m_p)
            ds.n = mi.Normal3f(0.0)
            ds.uv = mi.Point2f(0.0)
            ds.pdf = mi.Float(1.0)
            ds.time = it.time
            ds.delta = mi.Bool(True)
            ds.emitter = _self_ptr(self)
            d = ds.p - it.p
            ds.dist = dr.norm(d)
            inv_dist = dr.rcp(ds.dist)
            ds.d = d * inv_dist
            w = self._emission(-ds.d, active) * dr.square(inv_dist)
            return ds, dr.select(active, w, 0.0)

        def eval_direction(self, it, ds, active=True):
            inv_dist = dr.rcp(dr.norm(ds.p - it.p))
            w = self._emission(-ds.d, active) * dr.square(inv_dist)
            return dr.select(active, w, 0.0)

        def sample_position(self, time, sample, active=True):
            ps = _zeros(mi.PositionSample3f)
            ps.p = mi.Point3f(self.m_p)
            ps.n = mi.Normal3f(0.0) if self.direction is None else mi.Normal3f(self.m_axis)
            ps.uv = mi.Point2f(0.5)
            ps.time = time
            ps.pdf = mi.Float(1.0)
            ps.delta = mi.Bool(True)
            return ps, dr.select(active, mi.Float(1.0), 0.0)

        def pdf_position(self, ps, active=True):
            # A delta position: the discrete probability of the only position is 1.
            return dr.select(active, mi.Float(1.0), 0.0)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            local = mi.warp.square_to_uniform_sphere(sample3)
            wav, spec = self.sample_wavelengths(_zeros(mi.SurfaceInteraction3f), sample1, active)
            ray = mi.Ray3f(mi.Point3f(self.m_p), local, time, wav)
            return ray, spec * (4.0 * dr.pi)

        def bbox(self) -> mi.ScalarBoundingBox3f:
            p = mi.ScalarPoint3f(*self.position)
            return mi.ScalarBoundingBox3f(p, p)

    class PhongSpotEmitter(PhongPointEmitter):
        r"""
        .. _emitter-phong_spot:

        Phong spot light (:monosp:`phong_spot`)
        ---------------------------------------

        .. pluginparameters::

         * - position, intensity, ambient, diffuse, specular, attenuation, radius, gl_attenuation
           - (as phong_point)
           - See ``phong_point``.
         * - direction
           - |vector|
           - A_s, the axis the spot shines along. Alternative to ``to_world`` (its +Z axis,
             as Mitsuba's ``spot``). (Default: (0, 0, 1))
         * - cutoff_angle
           - |float|
           - theta: cone half-angle in degrees, in [0, 180]; 180 = no cone; 0 = the axis only. (Default: 180)
         * - exponent
           - |float|
           - alpha >= 0: spot = (-L.A_s)^alpha inside the cone. (Default: 0)
         * - softness
           - |float|
           - UsdLux shaping:cone:softness in [0, 1] (clamped). (Default: 0)

        Physically: radiant intensity C * spot(-L.A_s) with the 1/d^2 falloff
        (docs/model.md §2, 3; spot factor in the module docstring).  Unlike Mitsuba's
        ``spot`` there is no linear ``beam_width`` ramp and no projected
        texture.

        .. tabs::

            .. code-tab:: python

                'type': 'phong_spot',
                'position': [0, 3, 0], 'direction': [0, -1, 0],
                'cutoff_angle': 30, 'exponent': 8, 'intensity': 5
        """

        _kind = "spot"
        _plugin = "phong_spot"

        def _emission(self, d_from_light, active):
            cos_a = dr.dot(d_from_light, self.m_axis)
            return self.m_C * spot_factor(cos_a, self.cos_cutoff, self.cutoff_rad, self.exponent, self.softness)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            # Uniform in the cone (as Mitsuba's spot); the weight carries the profile.
            local = mi.warp.square_to_uniform_cone(sample2, self.cos_cutoff)
            pdf = mi.warp.square_to_uniform_cone_pdf(local, self.cos_cutoff)
            d = self.m_frame.to_world(local)
            wav, spec = self.sample_wavelengths(_zeros(mi.SurfaceInteraction3f), sample1, active)
            ray = mi.Ray3f(mi.Point3f(self.m_p), d, time, wav)
            prof = spot_factor(dr.dot(d, self.m_axis), self.cos_cutoff, self.cutoff_rad, self.exponent,
                               self.softness)
            return ray, spec * (prof / pdf)

    class PhongDirectionalEmitter(_PhongEmitterBase):
        r"""
        .. _emitter-phong_directional:

        Phong directional light (:monosp:`phong_directional`)
        -----------------------------------------------------

        .. pluginparameters::

         * - direction
           - |vector|
           - The travel direction of the light (L = -direction). Alternative to
             ``to_world`` (its +Z axis). (Default: (0, 0, 1))
         * - intensity (alias irradiance)
           - |rgb|
           - C: irradiance on a surface facing the light (physical); C_i (classic). (Default: 1)
         * - ambient, diffuse, specular
           - |rgb|
           - Ca, Cd, Cs as for ``phong_point``.

        Physically the same as Mitsuba's ``directional`` (docs/model.md §3); it needs
        the scene's bounding sphere, which Mitsuba hands over in ``set_scene``.
        No attenuation (att = 1, docs/model.md §2).

        .. tabs::

            .. code-tab:: python

                'type': 'phong_directional',
                'direction': [0, -1, -1],
                'irradiance': {'type': 'rgb', 'value': [1, 0.9, 0.8]}
        """

        _kind = "directional"
        _plugin = "phong_directional"

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.m_flags = mi.EmitterFlags.Infinite | mi.EmitterFlags.DeltaDirection
            self.m_needs_sample_3 = False
            # Mitsuba 3.9's Python trampoline does not forward Emitter::set_scene,
            # so the scene bounds are unknown unless attach_scene() (or
            # set_scene()) is called.  Until then a sphere of radius
            # FALLBACK_RADIUS stands in: shadow rays from sample_direction stay
            # correct for any scene inside it, and sample_ray stays unbiased
            # (only noisier for light tracing).
            self.bsphere_center = (0.0, 0.0, 0.0)
            self.bsphere_radius = FALLBACK_RADIUS
            self.bounds_known = False

        def set_scene(self, scene) -> None:
            """Take the scene's bounding sphere (as Mitsuba's directional.cpp)."""
            self.bounds_known = True
            bb = scene.bbox()
            # Mitsuba's RayEpsilon (dr.epsilon(Float32) * 1500); a constant because dr.epsilon refuses the
            # plain Python float that mi.Float is in scalar variants (attach_scene crashed in scalar_rgb).
            eps = 2.0 ** -24 * 1500.0
            if bb.valid():
                bs = bb.bounding_sphere()
                c = bs.center
                self.bsphere_center = (float(c[0]), float(c[1]), float(c[2]))
                self.bsphere_radius = max(eps, float(bs.radius) * (1.0 + eps))
            else:
                self.bsphere_center = (0.0, 0.0, 0.0)
                self.bsphere_radius = eps

        def sample_direction(self, it, sample, active=True):
            d = mi.Vector3f(self.m_axis)
            center = mi.Point3f(*self.bsphere_center)
            radius = dr.maximum(self.bsphere_radius, dr.norm(it.p - center))
            dist = 2.0 * radius
            ds = _zeros(mi.DirectionSample3f)
            ds.p = it.p - d * dist
            ds.n = mi.Normal3f(d)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = _self_ptr(self)
            ds.d = -d
            ds.dist = dist
            return ds, dr.select(active, self.m_C, 0.0)

        def eval_direction(self, it, ds, active=True):
            return dr.select(active, self.m_C, 0.0)

        def sample_position(self, time, sample, active=True):
            # No position to sample (as Mitsuba's directional): NaN weight, never used.
            ps = _zeros(mi.PositionSample3f)
            return ps, dr.full(mi.Float, float("nan")) if dr.is_jit_v(mi.Float) else float("nan")

        def pdf_position(self, ps, active=True):
            return dr.zeros(mi.Float)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            offset = mi.warp.square_to_uniform_disk_concentric(sample2)
            d = mi.Vector3f(self.m_axis)
            perp = self.m_frame.to_world(mi.Vector3f(offset.x, offset.y, 0.0))
            r = self.bsphere_radius
            origin = mi.Point3f(*self.bsphere_center) + (perp - d) * r
            wav, spec = self.sample_wavelengths(_zeros(mi.SurfaceInteraction3f), sample1, active)
            return mi.Ray3f(origin, d, time, wav), spec * (dr.pi * r * r)

        def bbox(self) -> mi.ScalarBoundingBox3f:
            return mi.ScalarBoundingBox3f()

    return {"phong_point": PhongPointEmitter, "phong_spot": PhongSpotEmitter,
            "phong_directional": PhongDirectionalEmitter}


def attach_scene(scene) -> None:
    """Hand ``scene``'s bounds to its phong_directional emitters.

    Mitsuba calls ``Emitter::set_scene`` only on C++ emitters (the Python
    trampoline does not forward it), so call this after loading a scene that
    is rendered with light tracing (``ptracer``); ``direct``, ``path`` and
    ``phong_local`` are correct without it.
    """
    for e in scene.emitters():
        if getattr(e, "kind", None) == "directional" and hasattr(e, "bsphere_radius"):
            e.set_scene(scene)


def classes() -> dict[str, type]:
    """The emitter classes of the active variant (built on first use)."""
    variant = mi.variant()
    if variant is None:
        raise RuntimeError("phong_plugin.emitters: set a Mitsuba variant first (mi.set_variant)")
    if variant not in _classes_for:
        _classes_for[variant] = _make_classes()
    return _classes_for[variant]


def register() -> None:
    """Register ``phong_point``, ``phong_spot``, ``phong_directional`` for the active variant.

    In a variant that is not RGB (spectral, polarised, mono) nothing is
    registered and a warning says so, so that the rest of phong_plugin still
    registers.
    """
    if not mi.is_rgb or mi.is_polarized:
        import warnings
        warnings.warn(f"phong_plugin emitters need an RGB variant; not registered for {mi.variant()}")
        return
    for name, cls in classes().items():
        mi.register_emitter(name, _factory(cls))


def _factory(cls: type) -> Callable[[Any], Any]:
    return lambda props: cls(props)
