"""``phong_area``: Mitsuba's ``area`` emitter with UsdLux ShapingAPI (docs/model.md §4.1, §4.2).

An area light of constant radiance L on its shape's front side (the side its normal points to), or
on both sides with ``two_sided`` (an emissive surface of a two-sided physical scene, docs/model.md §6),
times the shaping factor of the emission direction w (unit, from the light toward the lit point)
about the light's axis A (its -Z: the direction it shines, not the surface normal of a sphere or
cylinder), the same rule as a spot light's (docs/model.md §2, UsdLux ShapingAPI), with c = w.A::

    shaping(w) = (T + (1 - T) |c|^focus) * (1 - smoothstep(acos(c); theta_c (1 - s), theta_c))

(T the focus tint, per channel; a ramp of zero width is the hard cone, 0 for c < cos(theta_c);
theta_c = 180 with s = 0: no cone, the focus still applies; :func:`phong_plugin.light_params.shaping_core`).

Method by method it follows Mitsuba's ``src/emitters/area.cpp`` (positions and directions are
sampled by the shape itself: ``get_shape().sample_direction`` etc.), multiplying the radiance by
the shaping factor wherever it is evaluated.  The sampling density is the shape's (it does not
follow the shaping), so the estimator is unbiased, only noisier for narrow cones.

Parameters: ``radiance`` (RGB), ``axis`` (A, the light's -Z; any length), ``cutoff_angle`` (theta_c,
degrees, default 180: no cone), ``exponent`` (focus, default 0), ``softness`` (default 0),
``focus_tint`` (T, RGB, default 0), ``two_sided`` (default false: emit from the front only, as ``area``; true: L from either side, the
shape's own solid-angle sampling serving both, since its pdf uses |cos| already), ``sphere_center``
and ``sphere_radius`` (the shape's sphere, when it is one: see below), ``emitter_sampling`` (default
true; see below).  Only RGB variants.  Must be the child of a shape.

A mesh with shading normals emits on the side its shading normal faces (as ``area``, through the
hit's shading frame), but Mitsuba's mesh gives a sampled point the density dist^2 / (A |cos|) with
the cosine of the *shading* normal, where the solid angle the point covers has the geometric
normal's: emitter samples would estimate the integral of L f cos_r |cos_s| / |cos_g| (5x too dark
on a floor below a fan mesh whose authored constant normal is far from its faces').  Such a mesh
is sampled here instead (:mod:`phong_plugin.mesh_sampling`): a face by area, a point on it, the
weight of the geometric normal's density, and dist^2 / A as the density MIS compares, in
``sample_direction`` and ``pdf_direction`` alike.  With ``emitter_sampling`` false the emitter is
reached by BSDF-sampled rays only (``sample_direction`` gives no sample and ``pdf_direction`` 0,
so the BSDF samples' MIS weight is 1): unbiased, noisier.

A sphere samples the cone of directions it subtends from a point outside it, of solid angle
2 pi (1 - cos theta_max), sin theta_max = s = r / d.  Mitsuba's sphere samples that cone accurately
for small spheres but gives the sample the density 1 / (2 pi (1 - cos theta_max)) with
1 - cos theta_max formed in float32: a relative error of about 2^-24 / (1 - cos theta_max), +0.14%
for s = 0.005 (0.29 degrees, the sun's angular radius).  With ``sphere_center`` and ``sphere_radius``
the density is 1 / (2 pi s^2 / (1 + sqrt(1 - s^2))), the same quantity without the cancellation, in
``sample_direction`` and ``pdf_direction`` alike (points inside the sphere keep the shape's)::

    'type': 'sphere', 'center': [0, 0, 5], 'radius': 0.05,
    'emitter': {'type': 'phong_area', 'radiance': [1e4, 1e4, 1e4],
                'sphere_center': [0, 0, 5], 'sphere_radius': 0.05}
"""
from __future__ import annotations

import math
import warnings
from typing import Any, Callable

import drjit as dr
import mitsuba as mi

from .ies import ies_table
from .light_params import bool_param, emitter_ptr, rgb_param, spot_factor
from .mesh_sampling import mesh_sampler, mis_density

__all__ = ["register", "PLUGIN_NAME", "shaping"]

PLUGIN_NAME = "phong_area"
#: A point nearer a two-sided sphere's centre than r^2 (1 - this) is inside it (:meth:`_facing_from`);
#: points on the sphere, which float32 rounding puts either side of r, are outside.
SPHERE_INSIDE_REL = 2.0 ** -10
_classes_for: dict[str, type] = {}
_UNSET = object()


def shaping(w, axis, cutoff_rad: float, exponent: float, softness: float, tint=None):
    """The shaping factor of the module docstring for the unit emission direction ``w`` and the axis:
    a spot light's factor (:func:`phong_plugin.light_params.spot_factor`, the same rule and the same
    float32-safe cone test, docs/model.md §2)."""
    return spot_factor(w, axis, cutoff_rad, exponent, softness, tint)


def _make_class() -> type:
    if not mi.is_rgb or mi.is_polarized:
        raise RuntimeError(f"{PLUGIN_NAME} supports RGB variants only, not {mi.variant()}")

    class PhongAreaEmitter(mi.Emitter):
        r"""
        .. _emitter-phong_area:

        Shaped area light (:monosp:`phong_area`)
        ----------------------------------------

        .. pluginparameters::

         * - radiance
           - |rgb|
           - L, the radiance of the emitting side(s). (Default: (1, 1, 1))
         * - axis
           - |vector|
           - A, the direction the light shines along (the UsdLux light's -Z); any length. (Default: (0, 0, -1))
         * - cutoff_angle
           - |float|
           - theta_c, the ShapingAPI cone angle in degrees; 180 = no cone. (Default: 180)
         * - exponent
           - |float|
           - The ShapingAPI focus, >= 0: |w.A|^focus inside the cone. (Default: 0)
         * - focus_tint
           - |rgb|
           - The ShapingAPI focus tint T: T + (1 - T) |w.A|^focus. (Default: 0)
         * - softness
           - |float|
           - The ShapingAPI cone softness in [0, 1] (clamped). (Default: 0)
         * - two_sided
           - |bool|
           - Emit L from both sides of the shape. (Default: |false|)
         * - emitter_sampling
           - |bool|
           - False: no emitter samples, the emitter is found by BSDF-sampled rays only (module
             docstring). (Default: |true|)
         * - sphere_center, sphere_radius
           - |point|, |float|
           - The shape's sphere, when it is one: the density of its cone of directions without
             float32 cancellation (module docstring). (Default: none, the shape's own density)

        Mitsuba's ``area`` times the shaping factor of the emission direction (module docstring,
        docs/model.md §4.1), sampled by the shape itself (not by the shaping: unbiased, noisier
        for narrow cones).  Must be the child of a shape; RGB variants only.  It does not do
        textured radiance or IES profiles.

        .. tabs::

            .. code-tab:: python

                'type': 'rectangle',
                'emitter': {'type': 'phong_area', 'radiance': [5, 5, 5], 'axis': [0, 0, 1],
                            'cutoff_angle': 40, 'softness': 0.2}
        """

        kind = "area_shaped"

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.radiance = rgb_param(PLUGIN_NAME, props, "radiance", (1.0, 1.0, 1.0))
            a = props["axis"] if "axis" in props else (0.0, 0.0, -1.0)
            n = math.sqrt(float(a[0]) ** 2 + float(a[1]) ** 2 + float(a[2]) ** 2)
            if not (n > 0 and math.isfinite(n)):
                raise ValueError(f"{PLUGIN_NAME}: 'axis' must be a non-zero finite vector")
            self.axis = (float(a[0]) / n, float(a[1]) / n, float(a[2]) / n)
            self.cutoff_angle = float(props["cutoff_angle"]) if "cutoff_angle" in props else 180.0
            self.exponent = float(props["exponent"]) if "exponent" in props else 0.0
            self.softness = float(props["softness"]) if "softness" in props else 0.0
            self.focus_tint = rgb_param(PLUGIN_NAME, props, "focus_tint", (0.0, 0.0, 0.0))
            self.two_sided = bool_param(PLUGIN_NAME, props, "two_sided", False)
            self.emitter_sampling = bool_param(PLUGIN_NAME, props, "emitter_sampling", True)
            self._mesh_sampler = _UNSET
            if not (0.0 <= self.cutoff_angle) or not (0.0 <= self.exponent < math.inf):
                raise ValueError(f"{PLUGIN_NAME}: cutoff_angle must be >= 0 and exponent finite and >= 0 "
                                 f"(got {self.cutoff_angle!r}, {self.exponent!r})")
            self.cutoff_rad = math.radians(min(self.cutoff_angle, 180.0))
            self.ies = ies_table(PLUGIN_NAME, props)   # an IES profile: L times ies(w) (phong_plugin.ies)
            self.m_flags = mi.EmitterFlags.Surface
            self.m_L = mi.Spectrum(mi.Color3f(*self.radiance))
            self.m_axis = mi.Vector3f(*self.axis)
            self.sphere = None
            if "sphere_radius" in props:
                c = props["sphere_center"] if "sphere_center" in props else (0.0, 0.0, 0.0)
                r = float(props["sphere_radius"])
                if not (r > 0.0 and math.isfinite(r)):
                    raise ValueError(f"{PLUGIN_NAME}: 'sphere_radius' must be > 0 and finite")
                self.sphere = ((float(c[0]), float(c[1]), float(c[2])), r)

        def _cone_pdf(self, p):
            """(p outside the sphere, the solid-angle density of the sphere's cone of directions from p):
            1 / (2 pi (1 - cos theta_max)) with 1 - cos theta_max = s^2 / (1 + sqrt(1 - s^2)),
            s = radius / |centre - p|, free of float32 cancellation (module docstring)."""
            (cx, cy, cz), r = self.sphere
            d2 = dr.squared_norm(mi.Point3f(cx, cy, cz) - p)
            s2 = (r * r) / d2
            outside = s2 < 1.0
            one_minus_cos = s2 / (1.0 + dr.safe_sqrt(1.0 - s2))
            return outside, dr.rcp(2.0 * dr.pi * dr.select(outside, one_minus_cos, 1.0))

        def _shaped(self, w_emit, active):
            L = self.m_L * shaping(w_emit, self.m_axis, self.cutoff_rad, self.exponent, self.softness,
                                   self.focus_tint)
            return L if self.ies is None else L * self.ies.eval(w_emit)

        def _facing(self, cos_emit):
            """Whether a direction whose cosine with the shape's normal is ``cos_emit`` leaves an
            emitting side: the front (cos > 0), or either side when two-sided (cos != 0)."""
            return (cos_emit != 0.0) if self.two_sided else (cos_emit > 0.0)

        def _facing_from(self, p, cos_emit):
            """:meth:`_facing` for a direction toward the point ``p``: a two-sided sphere emits toward a
            point on or outside it from its outside only (its inside is seen from inside alone), so that
            a point on the sphere does not receive its own back face: Mitsuba's sphere, sampling the
            whole surface for a point that float32 rounding puts just inside, returns samples next to
            the point itself whose direction grazes the tangent plane on the outer side (+27% of the
            emission on a kd = 0.5 sphere, light a convex surface cannot give itself)."""
            if self.sphere is None or not self.two_sided:
                return self._facing(cos_emit)
            (cx, cy, cz), r = self.sphere
            inside = dr.squared_norm(mi.Point3f(cx, cy, cz) - p) < (r * r) * (1.0 - SPHERE_INSIDE_REL)
            return dr.select(inside, cos_emit != 0.0, cos_emit > 0.0)

        def eval(self, si, active=True):
            front = self._facing(mi.Frame3f.cos_theta(si.wi))
            return dr.select(active & front, self._shaped(si.to_world(si.wi), active), 0.0)

        def _mesh(self):
            """The shape's :class:`phong_plugin.mesh_sampling.MeshSampler` when it is a mesh with vertex
            normals, else None (built on first use: the shape is attached after the emitter is made)."""
            if self._mesh_sampler is _UNSET:
                self._mesh_sampler = mesh_sampler(self.get_shape())
            return self._mesh_sampler

        def _sample_mesh(self, it, sample, mesh, active):
            """(ds, 1 / density): a point drawn by area, the weight's density with the geometric normal,
            ``ds.pdf`` the density MIS compares (:func:`phong_plugin.mesh_sampling.mis_density`)."""
            p, n_s, n_g, p_area = mesh.sample(sample)
            ds = dr.zeros(mi.DirectionSample3f, dr.width(p)) if dr.is_jit_v(mi.Float) else mi.DirectionSample3f()
            ds.p, ds.n, ds.time, ds.delta = p, n_s, it.time, False
            d = p - it.p
            dist2 = dr.squared_norm(d)
            ds.dist = dr.sqrt(dist2)
            ds.d = d / dr.select(ds.dist > 0.0, ds.dist, 1.0)
            ds.pdf = mis_density(ds, mesh)
            cos_g = dr.abs(dr.dot(n_g, ds.d))
            ok = (p_area > 0.0) & (dist2 > 0.0)
            inv_density = cos_g / (dr.select(ok, p_area * dist2, 1.0))
            return ds, dr.select(ok, inv_density, 0.0)

        def sample_direction(self, it, sample, active=True):
            mesh = self._mesh() if self.emitter_sampling else None
            if mesh is not None:
                ds, inv_density = self._sample_mesh(it, sample, mesh, active)
                active = active & self._facing(-dr.dot(ds.d, ds.n)) & (ds.pdf > 0.0) & (inv_density > 0.0)
                ds.emitter = emitter_ptr(self)
                return ds, dr.select(active, self._shaped(-ds.d, active) * inv_density, 0.0)
            ds = self.get_shape().sample_direction(it, sample, active)
            if self.sphere is not None:
                outside, pdf = self._cone_pdf(it.p)
                ds.pdf = dr.select(outside & (ds.pdf > 0.0), pdf, ds.pdf)
            active = active & self._facing_from(it.p, -dr.dot(ds.d, ds.n)) & (ds.pdf != 0.0)
            if not self.emitter_sampling:
                active = active & False
                ds.pdf = dr.zeros(mi.Float, dr.width(ds.pdf))
            ds.emitter = emitter_ptr(self)
            # a zero pdf (no sample) divides by 1 instead: scalar variants would raise on 1/0
            w = self._shaped(-ds.d, active) / dr.select(ds.pdf > 0.0, ds.pdf, 1.0)
            return ds, dr.select(active, w, 0.0)

        def pdf_direction(self, it, ds, active=True):
            active = active & self._facing_from(it.p, -dr.dot(ds.d, ds.n))
            if not self.emitter_sampling:
                active = active & False
            mesh = self._mesh()
            if mesh is not None:
                return dr.select(active, mis_density(ds, mesh), 0.0)
            pdf = self.get_shape().pdf_direction(it, ds, active)
            if self.sphere is not None:
                outside, cone = self._cone_pdf(it.p)
                pdf = dr.select(outside & (pdf > 0.0), cone, pdf)
            return dr.select(active, pdf, 0.0)

        def eval_direction(self, it, ds, active=True):
            active = active & self._facing_from(it.p, -dr.dot(ds.d, ds.n))
            return dr.select(active, self._shaped(-ds.d, active), 0.0)

        def sample_position(self, time, sample, active=True):
            ps = self.get_shape().sample_position(time, sample, active)
            return ps, dr.select(ps.pdf > 0.0, dr.rcp(dr.select(ps.pdf > 0.0, ps.pdf, 1.0)), 0.0)

        def pdf_position(self, ps, active=True):
            return self.get_shape().pdf_position(ps, active)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            # a position on the shape, a cosine-weighted direction about its normal (as area.cpp)
            ps = self.get_shape().sample_position(time, sample2, active)
            if self.two_sided:
                # either side with probability 1/2 (sample3.x reused): the weight doubles
                back = sample3.x < 0.5
                s3 = mi.Point2f(dr.select(back, 2.0 * sample3.x, 2.0 * sample3.x - 1.0), sample3.y)
                local = mi.warp.square_to_cosine_hemisphere(s3)
                local.z = dr.select(back, -local.z, local.z)
                side = 2.0
            else:
                local = mi.warp.square_to_cosine_hemisphere(sample3)
                side = 1.0
            si = mi.SurfaceInteraction3f(ps, dr.zeros(mi.Color0f))
            d = si.to_world(local)
            w = self._shaped(d, active) * (side * dr.pi / dr.select(ps.pdf > 0.0, ps.pdf, 1.0))
            # spawn_ray offsets the origin off the light's own surface (a plain Ray3f would hit it at t ~ 0)
            ray = si.spawn_ray(d)
            ray.time = time
            return ray, dr.select(active & (ps.pdf > 0.0), w, 0.0)

        def sample_wavelengths(self, si, sample, active=True):
            return dr.zeros(mi.Color0f), self.m_L & active

        def pdf_wavelengths(self, wavelengths, active=True):
            return dr.select(active, mi.Spectrum(1.0), mi.Spectrum(0.0))

        def bbox(self) -> mi.ScalarBoundingBox3f:
            return self.get_shape().bbox()

        def traverse(self, callback) -> None:
            callback.put("radiance", self.m_L, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys) -> None:
            pass

        def to_string(self) -> str:
            return (f"PhongAreaEmitter[radiance={self.radiance}, axis={self.axis}, cutoff_angle="
                    f"{self.cutoff_angle:g}, exponent={self.exponent:g}, softness={self.softness:g}, focus_tint={self.focus_tint}, "
                    f"two_sided={self.two_sided}]")

    return PhongAreaEmitter


def register() -> None:
    """Register ``phong_area`` for the active variant (RGB variants only; else a warning)."""
    if not mi.is_rgb or mi.is_polarized:
        warnings.warn(f"{PLUGIN_NAME} needs an RGB variant; not registered for {mi.variant()}")
        return
    variant = mi.variant()
    if variant not in _classes_for:
        _classes_for[variant] = _make_class()
    mi.register_emitter(PLUGIN_NAME, _factory(_classes_for[variant]))


def _factory(cls: type) -> Callable[[Any], Any]:
    return lambda props: cls(props)
