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

Spot factor (docs/model.md §2, the UsdLux ShapingAPI rule): c = -L.A_s, the cosine between the
spot axis (the light's -Z) and the direction from the light to the lit point, theta_c the cone
angle, s the softness, alpha the exponent (focus) and T the focus tint::

    spot(c) = (T + (1 - T) |c|^alpha) * (1 - smoothstep(acos(c); theta_c (1 - s), theta_c))

a ramp of zero width being the hard cone (0 for c < cos(theta_c)); ``cutoff_angle`` 180 with no
softness is no cone, the focus still applies; 0^0 = 1.  Stated once, in
:func:`phong_plugin.light_params.shaping_core`.

Only RGB variants (scalar_rgb, llvm_ad_rgb, cuda_ad_rgb, ...) are supported:
the colours are RGB constants, not spectra.

Call :func:`register` after every ``mi.set_variant``; the classes are built
per variant because they subclass that variant's ``mi.Emitter``.
"""
from __future__ import annotations

import warnings
from typing import Any, Callable

import drjit as dr
import mitsuba as mi

from .ies import ies_table
from .light_params import (ATTENUATION_MODES, FALLBACK_RADIUS, describe, emitter_ptr, read_classic,
                           scene_bounding_sphere, spot_factor, zeros_record)

__all__ = ["register", "attach_scene", "spot_factor", "ATTENUATION_MODES", "PLUGIN_NAMES"]

PLUGIN_NAMES = ("phong_point", "phong_spot", "phong_directional")

_classes_for: dict[str, dict[str, type]] = {}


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
            read_classic(self, self._plugin, props, self._kind)
            # an IES profile (phong_plugin.ies; point and spot lights): emission times ies(w)
            self.ies = ies_table(self._plugin, props) if self._kind != "directional" else None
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
            if self.position is not None:
                # A sweep over the position: phong_local reads it as data, so it does not recompile.
                callback.put("position", self.m_p, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys) -> None:
            if "position" in keys and self.position is not None:
                p = self.m_p
                self.position = tuple(float(dr.slice(p[i])) if dr.is_array_v(p[i]) else float(p[i])
                                      for i in range(3))
            if "intensity" in keys:
                c = self.m_C
                self.intensity = tuple(float(dr.slice(c[i])) if dr.is_array_v(c[i]) else float(c[i])
                                       for i in range(3))
                if self.diffuse_follows_intensity:
                    self.diffuse = self.intensity
                if self.specular_follows_intensity:
                    self.specular = self.intensity

        def to_string(self) -> str:
            return describe(self)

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
            return self.m_C if self.ies is None else self.m_C * self.ies.eval(d_from_light)

        def sample_direction(self, it, sample, active=True):
            ds = zeros_record(mi.DirectionSample3f)
            ds.p = mi.Point3f(self.m_p)
            ds.n = mi.Normal3f(0.0)
            ds.uv = mi.Point2f(0.0)
            ds.pdf = mi.Float(1.0)
            ds.time = it.time
            ds.delta = mi.Bool(True)
            ds.emitter = emitter_ptr(self)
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
            ps = zeros_record(mi.PositionSample3f)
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
            wav, spec = self.sample_wavelengths(zeros_record(mi.SurfaceInteraction3f), sample1, active)
            ray = mi.Ray3f(mi.Point3f(self.m_p), local, time, wav)
            return ray, spec * (4.0 * dr.pi) * (1.0 if self.ies is None else self.ies.eval(local))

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
           - alpha >= 0 (UsdLux focus): spot = |-L.A_s|^alpha inside the cone. (Default: 0)
         * - softness
           - |float|
           - UsdLux shaping:cone:softness in [0, 1] (clamped). (Default: 0)
         * - focus_tint
           - |rgb|
           - UsdLux shaping:focusTint T: the focus factor is T + (1 - T) |c|^alpha. (Default: 0)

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
            f = self.m_C * spot_factor(d_from_light, self.m_axis, self.cutoff_rad, self.exponent, self.softness,
                                       self.focus_tint)
            return f if self.ies is None else f * self.ies.eval(d_from_light)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            # Uniform in the cone (as Mitsuba's spot); the weight carries the profile.
            local = mi.warp.square_to_uniform_cone(sample2, self.cos_cutoff)
            pdf = mi.warp.square_to_uniform_cone_pdf(local, self.cos_cutoff)
            d = self.m_frame.to_world(local)
            wav, spec = self.sample_wavelengths(zeros_record(mi.SurfaceInteraction3f), sample1, active)
            ray = mi.Ray3f(mi.Point3f(self.m_p), d, time, wav)
            prof = spot_factor(d, self.m_axis, self.cutoff_rad, self.exponent, self.softness, self.focus_tint)
            if self.ies is not None:
                prof = prof * self.ies.eval(d)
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

        Physically the same as Mitsuba's ``directional`` (docs/model.md §3). Light
        tracing (``ptracer``) needs the scene's bounding sphere, which Mitsuba hands
        only to its own C++ emitters: call ``phong_plugin.attach_scene(scene)`` after
        loading (``direct``, ``path``, ``prb`` and ``phong_local`` do not need it).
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
            # correct for any scene inside it; sample_ray is unbiased in principle
            # but almost no light path from a 1e5 m disc reaches a scene of metres
            # (black in practice), so it warns (warn_unattached).
            self.bsphere_center = (0.0, 0.0, 0.0)
            self.bsphere_radius = FALLBACK_RADIUS
            self.bounds_known = False

        def set_scene(self, scene) -> None:
            """Take the scene's bounding sphere (light_params.scene_bounding_sphere, as Mitsuba's directional.cpp)."""
            self.bounds_known = True
            self.bsphere_center, self.bsphere_radius = scene_bounding_sphere(scene)

        def sample_direction(self, it, sample, active=True):
            d = mi.Vector3f(self.m_axis)
            center = mi.Point3f(*self.bsphere_center)
            radius = dr.maximum(self.bsphere_radius, dr.norm(it.p - center))
            dist = 2.0 * radius
            ds = zeros_record(mi.DirectionSample3f)
            ds.p = it.p - d * dist
            ds.n = mi.Normal3f(d)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = emitter_ptr(self)
            ds.d = -d
            ds.dist = dist
            return ds, dr.select(active, self.m_C, 0.0)

        def eval_direction(self, it, ds, active=True):
            return dr.select(active, self.m_C, 0.0)

        def sample_position(self, time, sample, active=True):
            # No position to sample (as Mitsuba's directional): NaN weight, never used.
            ps = zeros_record(mi.PositionSample3f)
            return ps, dr.full(mi.Float, float("nan")) if dr.is_jit_v(mi.Float) else float("nan")

        def pdf_position(self, ps, active=True):
            return dr.zeros(mi.Float)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            if not self.bounds_known:
                warn_unattached(self._plugin)
            offset = mi.warp.square_to_uniform_disk_concentric(sample2)
            d = mi.Vector3f(self.m_axis)
            perp = self.m_frame.to_world(mi.Vector3f(offset.x, offset.y, 0.0))
            r = self.bsphere_radius
            origin = mi.Point3f(*self.bsphere_center) + (perp - d) * r
            wav, spec = self.sample_wavelengths(zeros_record(mi.SurfaceInteraction3f), sample1, active)
            return mi.Ray3f(origin, d, time, wav), spec * (dr.pi * r * r)

        def bbox(self) -> mi.ScalarBoundingBox3f:
            return mi.ScalarBoundingBox3f()

    return {"phong_point": PhongPointEmitter, "phong_spot": PhongSpotEmitter,
            "phong_directional": PhongDirectionalEmitter}


def warn_unattached(plugin: str) -> None:
    """The warning of a light-tracing ``sample_ray`` before :func:`phong_plugin.attach_scene`."""
    warnings.warn(f"{plugin}: light tracing (sample_ray) without the scene's bounds: call "
                  "phong_plugin.attach_scene(scene) after loading the scene (Mitsuba does not hand them to "
                  f"Python emitters); until then light paths start on a disc of radius {FALLBACK_RADIUS:g} "
                  "around the origin and almost none reaches a scene of a few metres (a black image)",
                  RuntimeWarning, stacklevel=3)


def attach_scene(scene) -> None:
    """Hand ``scene``'s bounds to its phong_directional emitters (:func:`phong_plugin.attach_scene`
    does this for every phong emitter that needs them).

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
        warnings.warn(f"phong_plugin emitters need an RGB variant; not registered for {mi.variant()}")
        return
    for name, cls in classes().items():
        mi.register_emitter(name, _factory(cls))


def _factory(cls: type) -> Callable[[Any], Any]:
    return lambda props: cls(props)
