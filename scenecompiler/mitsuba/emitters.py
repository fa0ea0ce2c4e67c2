"""Model lights -> Mitsuba emitters (docs/model.md §2, §3, §4): the ``phong_*`` delta lights
(:func:`light_dict`), a physical area light as its emitting shape (:func:`area_light_shape`), a
sphere's cone-sampled emitter (:func:`sphere_emitter`), an emissive material's emitter
(:func:`emission_emitter`) and a textured DomeLight as ``envmap`` (:func:`environment_dict`)."""
from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from ..model import Environment, Light, Material, distant_size_factor
from .ies_params import ies_params
from .light_power import emitted_power
from .light_texture import textured_rect_emitter
from .values import is_zero, rgb_dict, to_transform


def light_dict(light: Light, mode: str = "classic") -> dict:
    """A ``phong_point`` / ``phong_spot`` / ``phong_directional`` emitter (docs/model.md §2, §4).

    In physical mode the attenuation modes are dropped (docs/model.md §3: the
    physical falloff is inverse-square) and the OpenGL colours are not used; a directional light
    with angle > 0 is a ``phong_distant`` cone of radiance L = E / sizeFactor(angle / 2)
    (docs/model.md §4.2; ``light.color`` is the illuminance E).
    """
    if mode == "physical" and light.kind == "directional" and light.angle > 0.0:
        half = min(light.angle / 2.0, 180.0)
        L = np.asarray(light.color, np.float64) / distant_size_factor(math.radians(half))
        return {"type": "phong_distant", "direction": list(map(float, light.direction)), "radiance": rgb_dict(L),
                "half_angle": float(half)}
    d: dict[str, Any] = {"type": f"phong_{light.kind}", "intensity": rgb_dict(light.color)}
    if light.kind == "directional":
        d["direction"] = list(map(float, light.direction))
    else:
        d["position"] = list(map(float, light.position))
    if light.kind == "spot":
        d["direction"] = list(map(float, light.direction))
        d["cutoff_angle"] = float(light.cutoff_angle)
        d["exponent"] = float(light.spot_exponent)
        if light.softness:
            d["softness"] = float(light.softness)
        if _tinted(light):
            d["focus_tint"] = rgb_dict(light.focus_tint)
    if light.ies is not None and light.kind != "directional":
        d.update(ies_params(light.ies))
    if mode == "physical":
        # Mitsuba's direct/path choose a light in proportion to this (default 1: uniform).
        d["sampling_weight"] = emitted_power(light)
    if mode == "classic":
        if not is_zero(light.ambient):
            d["ambient"] = rgb_dict(light.ambient)
        if light.diffuse is not None:
            d["diffuse"] = rgb_dict(light.diffuse)
        if light.specular is not None:
            d["specular"] = rgb_dict(light.specular)
        if light.kind != "directional" and light.attenuation != "none":
            import mitsuba as mi
            d["attenuation"] = light.attenuation
            d["radius"] = float(light.radius)
            if light.attenuation == "gl":
                d["gl_attenuation"] = mi.ScalarVector3f(*map(float, light.gl_attenuation))
    return d


def _tinted(light: Light) -> bool:
    """A focusTint that changes the spot factor (docs/model.md §2: not black, and a focus to tint)."""
    return light.focus_tint is not None and bool(light.spot_exponent) and any(x != 0.0 for x in light.focus_tint)


def sphere_emitter(emitter: dict, center, radius: float) -> dict:
    """The emitter dict of a sphere: ``phong_area`` (from Mitsuba's ``area`` where given one) with the
    sphere's centre and radius, so that the density of its cone of directions has no float32
    cancellation: Mitsuba's sphere forms its 1 - cos theta_max in float32, about 2^-24 / (1 - cos
    theta_max) wrong, +0.14% at the sun's angular radius (docs/model.md §4, "other lights";
    :mod:`phong_plugin.area`)."""
    if emitter["type"] == "area":
        emitter = {"type": "phong_area", "radiance": emitter["radiance"]}
    return dict(emitter, sphere_center=[float(x) for x in center], sphere_radius=float(radius))


def area_light_shape(light: Light) -> Optional[dict]:
    """Physical mode: the Mitsuba area emitter for a USD area light (docs/model.md §4, 'other lights')."""
    a = light.area
    if a is None:
        return None
    m = np.asarray(a.to_world, dtype=np.float64)
    emitter = {"type": "area", "radiance": rgb_dict(a.radiance)}
    if a.texture is not None and a.kind == "rect":
        emitter = textured_rect_emitter(a)   # docs/model.md §4.2: L times the texel
    if light.kind == "spot" and (light.cutoff_angle < 180.0 or light.spot_exponent or light.softness):
        # ShapingAPI on an area light: our phong_area (Mitsuba's area cannot shape), about the light's -Z
        emitter = {"type": "phong_area", "radiance": rgb_dict(a.radiance), "axis": list(map(float, light.direction)),
                   "cutoff_angle": float(light.cutoff_angle), "exponent": float(light.spot_exponent),
                   "softness": float(light.softness)}
        if _tinted(light):
            emitter["focus_tint"] = rgb_dict(light.focus_tint)
    if light.ies is not None:
        if emitter["type"] == "area":
            emitter = {"type": "phong_area", "radiance": rgb_dict(a.radiance)}
        emitter.update(ies_params(light.ies))
    black = {"type": "diffuse", "reflectance": rgb_dict((0.0, 0.0, 0.0))}
    if a.kind == "sphere":
        emitter = sphere_emitter(emitter, m[:3, 3], a.radius)
        return {"type": "sphere", "center": m[:3, 3].tolist(), "radius": float(a.radius),
                "emitter": emitter, "bsdf": black}
    if a.kind == "rect":
        # UsdLux RectLight: width along X, height along Y, emits along -Z: flip Z so Mitsuba's +Z normal faces it.
        s = np.diag([a.width / 2.0, a.height / 2.0, -1.0, 1.0])
        return {"type": "rectangle", "to_world": to_transform(m @ s), "emitter": emitter, "bsdf": black}
    if a.kind == "disk":
        s = np.diag([a.radius, a.radius, -1.0, 1.0])
        return {"type": "disk", "to_world": to_transform(m @ s), "emitter": emitter, "bsdf": black}
    if a.kind == "cylinder":
        # UsdLux CylinderLight: axis X of its transform, centred, `length` long.
        p0 = m @ np.array([-a.length / 2.0, 0.0, 0.0, 1.0])
        p1 = m @ np.array([a.length / 2.0, 0.0, 0.0, 1.0])
        return {"type": "cylinder", "p0": p0[:3].tolist(), "p1": p1[:3].tolist(), "radius": float(a.radius),
                "emitter": emitter, "bsdf": black}
    return None


def environment_dict(env: Environment, ambient=(0.0, 0.0, 0.0)) -> dict:
    """Physical mode: a textured DomeLight as Mitsuba's ``envmap`` (docs/model.md §4.2).

    The texels are decoded by Mitsuba (``mi.Bitmap``; 8-bit files as sRGB), times ``env.scale``,
    plus the constant DomeLights' radiance ``ambient`` (Mitsuba takes one environment emitter per
    scene, so the two are baked into one map); ``to_world`` is the dome's rotation.  Mitsuba's
    envmap reads the OpenEXR latlong layout (model.Environment states the lookup).
    """
    import mitsuba as mi
    bmp = mi.Bitmap(env.file)
    bmp.set_srgb_gamma(env.color_space == "sRGB")
    a = np.array(bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False),
                 dtype=np.float32).reshape(bmp.height(), bmp.width(), 3)
    a = a * np.asarray(env.scale, np.float32) + np.asarray(ambient, np.float32)
    m = np.eye(4)
    m[:3, :3] = np.asarray(env.to_world, np.float64)
    return {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(a)), "to_world": to_transform(m)}


def emission_emitter(material: Material, two_sided: bool, shading_normals: bool = False) -> dict:
    """The emitter of an emissive material in physical mode: radiance e on the shape's front, Mitsuba's
    ``area``; in a two-sided scene on both sides (docs/model.md §6: a two-sided surface's back is a
    front, for its emission too), ``phong_area`` with ``two_sided`` (no cone: cutoff 180).
    ``shading_normals`` (a mesh that keeps vertex normals): ``phong_area``, which weights its samples by
    the geometric normal's density where Mitsuba's ``area`` takes the shading normal's
    (:mod:`phong_plugin.mesh_sampling`)."""
    if two_sided or shading_normals:
        return {"type": "phong_area", "radiance": rgb_dict(material.emission), "two_sided": bool(two_sided)}
    return {"type": "area", "radiance": rgb_dict(material.emission)}
