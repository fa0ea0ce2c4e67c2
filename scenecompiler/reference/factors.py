"""The model's angular factors and coefficient rules, shared by the reference's light code (numpy, float64).

- :func:`spot_factor`, :func:`spot_of_cosine` -- spot_i of docs/model.md §2, the UsdLux ShapingAPI
  factor (cone, softness, focus) of every shaped light, point spots and area lights alike, about the
  light's -Z axis; :func:`tint_split` / :func:`tints_split` -- its focusTint, per channel.
- :func:`blinn_normalisation` -- the exact normalisation of the cosine-weighted Blinn lobe (§3).
- :func:`energy_scaled` -- the physical BSDF's energy rule (§3).
- :func:`unit` -- a light's direction as a unit vector (a SceneError naming the light when it has none).

Written from docs/model.md, independently of ``phong_plugin``.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Optional

import numpy as np

from ..util.errors import SceneError
from ..model import Light, Scene

__all__ = ["spot_factor", "spot_cutoff_cosine", "spot_of_cosine", "is_shaped", "tint_split", "tints_split",
           "blinn_normalisation", "energy_scaled", "unit", "smoothstep"]


def unit(v, what: str, light: Light) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = float(np.linalg.norm(v))
    if not (np.isfinite(n) and n > 0):
        raise SceneError(f"{what} {tuple(v)} has no direction", prim=light.prim_path)
    return v / n


def smoothstep(x: np.ndarray, a: float, b: float) -> np.ndarray:
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def is_shaped(light: Light) -> bool:
    """Whether the light's ShapingAPI factor can differ from 1: a spot whose cone is below 180 degrees,
    or with a focus, or with a softness (the ramp of a 180-degree cone dims its back, docs/model.md §2)."""
    return light.kind == "spot" and (light.cutoff_angle < 180.0 or float(light.spot_exponent) != 0.0
                                     or float(light.softness) > 0.0)


def spot_cutoff_cosine(light: Light) -> Optional[float]:
    """The cosine below which a spot light's factor is 0 (c = -L.A_s < it: outside the cone), or None when
    the light has no cone (not a spot, or cutoff >= 180 degrees)."""
    if light.kind != "spot" or light.cutoff_angle >= 180.0:
        return None
    # hard case: the view exactly at the cutoff cosine is lit (addendum); cos(radians(90)) = 6e-17 in
    # float64 would put c = 0 outside, so exact angles get exact cosines (cos 90 = 0, cos 60 = 0.5)
    return round(math.cos(math.radians(float(light.cutoff_angle))), 15)


def spot_factor(light: Light, L: np.ndarray) -> np.ndarray:
    """spot_i of docs/model.md §2 (:func:`spot_of_cosine`) for unit L (K, 3), the direction from the lit
    point toward the light: c = -L.A_s with A_s the light's -Z axis (the emission direction is -L)."""
    k = L.shape[0]
    if not is_shaped(light):
        return np.ones(k)
    axis = unit(light.direction, "spot direction", light)
    return spot_of_cosine(light, -(L @ axis))


def spot_of_cosine(light: Light, c: np.ndarray) -> np.ndarray:
    """The UsdLux ShapingAPI factor (docs/model.md §2) from c (K,), the cosine of the angle theta between
    the emission direction and the light's -Z axis::

        spot = |c|^focus * (1 - smoothstep(theta; (1 - s) theta_c, theta_c)),   theta = acos(c) in [0, pi]
        smoothstep(x; a, b) = t^2 (3 - 2 t),  t = clamp((x - a) / (b - a), 0, 1)

    A ramp of zero width (s = 0, or theta_c = 0) is the hard cone: 1 for theta <= theta_c (c >= cos
    theta_c), else 0; theta_c = 180 with s = 0 has no cone, the focus still applies.  |c|^0 = 1.  The
    focusTint is :func:`tint_split`'s.  Only the light's cone, focus and softness are read, so lights
    that share them can be evaluated in one call (elementwise: the same values)."""
    n = np.shape(c)[0]
    if not is_shaped(light):
        return np.ones(n)
    c = np.clip(np.asarray(c, np.float64), -1.0, 1.0)
    theta_c = math.radians(min(float(light.cutoff_angle), 180.0))
    alpha = float(light.spot_exponent)
    out = np.power(np.abs(c), alpha) if alpha != 0.0 else np.ones(n)
    s = min(1.0, max(0.0, float(light.softness)))
    start = theta_c * (1.0 - s)
    if theta_c - start > 0.0:
        out = out * (1.0 - smoothstep(np.arccos(c), start, theta_c))
    cos_c = spot_cutoff_cosine(light)
    # the hard cone (and the ramp's end, where it is 0 already); cutoff 0 with softness is this rule too
    return out if cos_c is None else np.where(c >= cos_c, out, 0.0)


def tint_split(light: Light) -> tuple[Light, ...]:
    """A light with a focusTint T as the two lights whose sum it is (docs/model.md §2): the focus factor
    F = T + (1 - T) |c|^focus, per channel, multiplies every colour of the light linearly, so the light
    is the light of colours T * C without focus plus the light of colours (1 - T) * C with it (the same
    cone and softness); both keep the prim path.  Unchanged without a tint, for focus 0 (F = 1) and
    for unshaped lights."""
    t = light.focus_tint
    if t is None or light.kind != "spot" or float(light.spot_exponent) == 0.0 or not any(x != 0.0 for x in t):
        return (light,)
    T = np.asarray(t, np.float64)

    def scaled(w: np.ndarray, **kw) -> Light:
        def sc(v):
            return None if v is None else tuple(float(x) for x in np.asarray(v, np.float64) * w)
        area = None if light.area is None else replace(light.area, radiance=sc(light.area.radiance))
        return replace(light, color=sc(light.color), ambient=sc(light.ambient), diffuse=sc(light.diffuse),
                       specular=sc(light.specular), area=area, focus_tint=None, **kw)
    return scaled(T, spot_exponent=0.0), scaled(1.0 - T)


def tints_split(scene: Scene) -> Scene:
    """``scene`` with every tinted light split by :func:`tint_split` (the same scene when none is)."""
    lights = tuple(x for l in scene.lights for x in tint_split(l))
    return scene if len(lights) == len(scene.lights) else replace(scene, lights=lights)


def blinn_normalisation(n: np.ndarray) -> np.ndarray:
    """(n+2)(n+4) / (8 pi (2^(-n/2) + n)): the exact normalisation of a cosine-weighted Blinn lobe
    (its albedo at normal incidence is 1; Giesen), as the physical ``phong`` BSDF documents it."""
    return (n + 2.0) * (n + 4.0) / (8.0 * math.pi * (np.exp2(-0.5 * n) + n))


def energy_scaled(kd: np.ndarray, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The physical BSDF's energy rule (docs/model.md §3): per channel, where kd + ks > 1 both are
    scaled by 1 / (kd + ks), so kd' + ks' = 1 there; channels with kd + ks <= 1 are unchanged."""
    kd = np.asarray(kd, np.float64)
    ks = np.asarray(ks, np.float64)
    s = 1.0 / np.maximum(kd + ks, 1.0)
    return kd * s, ks * s
