"""``phong_distant``: a distant light of finite angular size (UsdLux DistantLight with angle > 0).

docs/model.md §4.2: a DistantLight of angular diameter ``angle`` is a cone of directions of
half-angle theta_max = clamp(angle / 2, 0, 180 degrees) around the direction toward the source,
inside which the incident radiance is a constant L (outside, 0).  Its illuminance on a surface
facing it is E = L * sizeFactor (pi sin^2(theta_max) up to 90 degrees), so this plugin takes the
radiance L and the half-angle; an angle of 0 is the ideal ``phong_directional`` instead.

Sampling (solid angle, uniform in the cone), with Omega = 2 pi (1 - cos theta_max)::

    cos theta = 1 - u1 (1 - cos theta_max),  phi = 2 pi u2,  pdf = 1 / Omega,  weight = L * Omega

Why the source is flagged ``DeltaDirection`` (and its samples ``delta``) although it is not a
delta: Mitsuba allows one environment emitter per scene (an infinite, non-delta emitter) and a
scene may hold a DomeLight and several suns.  So the cone is reached by emitter sampling only:
``eval`` (what an escaping BSDF-sampled ray would see) is 0 and samples carry ``delta = True``,
which makes Mitsuba's integrators give them MIS weight 1.  That is an unbiased estimator of the
whole cone integral (the emitter samples cover the cone; BSDF samples never count it twice); the
only cost is that very glossy surfaces do not get BSDF-sampled help.  The source disc is
therefore not visible to camera rays, as for ``phong_directional`` (the reference agrees).

Parameters: ``direction`` (the travel direction of the light, the DistantLight's -Z; any length),
``radiance`` (L, RGB), ``half_angle`` (theta_max in degrees, in (0, 180]).  Only RGB variants.
Light tracing (``ptracer``) needs the scene's bounds: call ``phong_plugin.attach_scene(scene)`` after
loading (Mitsuba does not forward ``set_scene`` to Python emitters); ``sample_ray`` warns without them.
"""
from __future__ import annotations

import math
import warnings
from typing import Any, Callable

import drjit as dr
import mitsuba as mi

from .emitters import warn_unattached
from .light_params import FALLBACK_RADIUS, emitter_ptr, rgb_param, scene_bounding_sphere, zeros_record

__all__ = ["register", "attach_scene", "PLUGIN_NAME"]

PLUGIN_NAME = "phong_distant"

_classes_for: dict[str, type] = {}


def _make_class() -> type:
    if not mi.is_rgb or mi.is_polarized:
        raise RuntimeError(f"{PLUGIN_NAME} supports RGB variants only, not {mi.variant()}")

    class PhongDistantEmitter(mi.Emitter):
        """A cone of directions of constant radiance (module docstring)."""

        kind = "distant_cone"

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            if "direction" not in props:
                raise ValueError(f"{PLUGIN_NAME}: 'direction' is required")
            d = props["direction"]
            d = (float(d[0]), float(d[1]), float(d[2]))
            n = math.sqrt(sum(x * x for x in d))
            if not (n > 0.0 and math.isfinite(n)):
                raise ValueError(f"{PLUGIN_NAME}: 'direction' must be a non-zero finite vector, got {d}")
            self.direction = (d[0] / n, d[1] / n, d[2] / n)
            self.radiance = rgb_param(PLUGIN_NAME, props, "radiance", (1.0, 1.0, 1.0))
            ha = float(props["half_angle"]) if "half_angle" in props else 0.265
            if not (0.0 < ha <= 180.0):
                raise ValueError(f"{PLUGIN_NAME}: 'half_angle' must be in (0, 180] degrees, got {ha:g}")
            self.half_angle = ha
            self.cos_max = math.cos(math.radians(ha))
            # 1 - cos theta_max without cancellation for tiny cones: 2 sin^2(theta_max / 2)
            self.one_minus_cos = 2.0 * math.sin(math.radians(ha) / 2.0) ** 2
            self.solid_angle = 2.0 * math.pi * self.one_minus_cos
            self.m_flags = mi.EmitterFlags.Infinite | mi.EmitterFlags.DeltaDirection
            self.m_needs_sample_3 = False
            self.bsphere_center = (0.0, 0.0, 0.0)
            self.bsphere_radius = FALLBACK_RADIUS
            self.bounds_known = False
            self._update()

        def _update(self) -> None:
            self.m_L = mi.Spectrum(mi.Color3f(*self.radiance))
            toward = [-x for x in self.direction]
            self.m_frame = mi.Frame3f(mi.Vector3f(*toward))

        def set_scene(self, scene) -> None:
            """The scene's bounding sphere (light_params.scene_bounding_sphere, as Mitsuba's directional.cpp)."""
            self.bounds_known = True
            self.bsphere_center, self.bsphere_radius = scene_bounding_sphere(scene)

        def _cone_direction(self, sample):
            """A unit direction toward the source, uniform in the cone (world space)."""
            cos_t = 1.0 - sample.x * self.one_minus_cos
            sin_t = dr.safe_sqrt((1.0 - cos_t) * (1.0 + cos_t))
            s, c = dr.sincos(2.0 * dr.pi * sample.y)
            return self.m_frame.to_world(mi.Vector3f(c * sin_t, s * sin_t, cos_t))

        def sample_direction(self, it, sample, active=True):
            w = self._cone_direction(sample)
            center = mi.Point3f(*self.bsphere_center)
            dist = 2.0 * dr.maximum(self.bsphere_radius, dr.norm(it.p - center))
            ds = zeros_record(mi.DirectionSample3f)
            ds.p = it.p + w * dist
            ds.n = mi.Normal3f(-w)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0 / self.solid_angle)
            ds.delta = mi.Bool(True)  # weight 1 in MIS: BSDF samples never see this source (docstring)
            ds.emitter = emitter_ptr(self)
            ds.d = w
            ds.dist = dist
            return ds, dr.select(active, self.m_L * self.solid_angle, 0.0)

        def pdf_direction(self, it, ds, active=True):
            return dr.zeros(mi.Float)  # as for any delta-flagged emitter: never found by BSDF sampling

        def eval_direction(self, it, ds, active=True):
            inside = dr.dot(ds.d, self.m_frame.n) >= self.cos_max
            return dr.select(active & inside, self.m_L, 0.0)

        def eval(self, si, active=True):
            return dr.zeros(mi.Spectrum)

        def sample_position(self, time, sample, active=True):
            ps = zeros_record(mi.PositionSample3f)
            return ps, dr.full(mi.Float, float("nan")) if dr.is_jit_v(mi.Float) else float("nan")

        def pdf_position(self, ps, active=True):
            return dr.zeros(mi.Float)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            # Direction uniform in the cone, origin uniform on a disc of the bounding sphere's radius
            # perpendicular to it, upstream: flux = L * Omega * pi r^2 through the disc.
            if not self.bounds_known:
                warn_unattached(PLUGIN_NAME)
            w = self._cone_direction(sample3)
            frame = mi.Frame3f(w)
            offset = mi.warp.square_to_uniform_disk_concentric(sample2)
            r = self.bsphere_radius
            origin = mi.Point3f(*self.bsphere_center) + (frame.to_world(mi.Vector3f(offset.x, offset.y, 0.0))
                                                          + w) * r
            wav, spec = self.sample_wavelengths(zeros_record(mi.SurfaceInteraction3f), sample1, active)
            return mi.Ray3f(origin, -w, time, wav), spec * (self.solid_angle * dr.pi * r * r)

        def sample_wavelengths(self, si, sample, active=True):
            return dr.zeros(mi.Color0f), self.m_L & active

        def pdf_wavelengths(self, wavelengths, active=True):
            return dr.select(active, mi.Spectrum(1.0), mi.Spectrum(0.0))

        def bbox(self) -> mi.ScalarBoundingBox3f:
            return mi.ScalarBoundingBox3f()

        def traverse(self, callback) -> None:
            callback.put("radiance", self.m_L, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys) -> None:
            if "radiance" in keys:
                c = self.m_L
                self.radiance = tuple(float(dr.slice(c[i])) if dr.is_array_v(c[i]) else float(c[i])
                                      for i in range(3))

        def to_string(self) -> str:
            return (f"PhongDistantEmitter[direction={self.direction}, radiance={self.radiance}, "
                    f"half_angle={self.half_angle:g}]")

    return PhongDistantEmitter


def attach_scene(scene) -> None:
    """Hand ``scene``'s bounds to its ``phong_distant`` emitters (needed for light tracing only)."""
    for e in scene.emitters():
        if getattr(e, "kind", None) == "distant_cone":
            e.set_scene(scene)


def register() -> None:
    """Register ``phong_distant`` for the active variant (RGB variants only; else a warning)."""
    if not mi.is_rgb or mi.is_polarized:
        warnings.warn(f"{PLUGIN_NAME} needs an RGB variant; not registered for {mi.variant()}")
        return
    variant = mi.variant()
    if variant not in _classes_for:
        _classes_for[variant] = _make_class()
    cls = _classes_for[variant]
    mi.register_emitter(PLUGIN_NAME, _factory(cls))


def _factory(cls: type) -> Callable[[Any], Any]:
    return lambda props: cls(props)
