"""The model's angular factors and coefficient rules, shared by the reference's light code (numpy, float64).

- :func:`spot_factor` -- spot_i of docs/model.md §2 with the UsdLux softness rule (§4.1); also the
  ShapingAPI factor of area lights about their -Z axis.
- :func:`blinn_normalisation` -- the exact normalisation of the cosine-weighted Blinn lobe (§3).
- :func:`energy_scaled` -- the physical BSDF's energy rule (§3).
- :func:`unit` -- a light's direction as a unit vector (a SceneError naming the light when it has none).

Written from docs/model.md, independently of ``phong_plugin``.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..errors import SceneError
from ..model import Light

__all__ = ["spot_factor", "spot_cutoff_cosine", "spot_of_cosine", "blinn_normalisation", "energy_scaled", "unit", "smoothstep"]


def unit(v, what: str, light: Light) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = float(np.linalg.norm(v))
    if not (np.isfinite(n) and n > 0):
        raise SceneError(f"{what} {tuple(v)} has no direction", prim=light.prim_path)
    return v / n


def smoothstep(x: np.ndarray, a: float, b: float) -> np.ndarray:
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def spot_cutoff_cosine(light: Light) -> Optional[float]:
    """The cosine below which a spot light's factor is 0 (c = -L.A_s < it: outside the cone), or None when
    the light has no cone (not a spot, or cutoff >= 180 degrees)."""
    if light.kind != "spot" or light.cutoff_angle >= 180.0:
        return None
    # hard case: the view exactly at the cutoff cosine is lit (addendum); cos(radians(90)) = 6e-17 in
    # float64 would put c = 0 outside, so exact angles get exact cosines (cos 90 = 0, cos 60 = 0.5)
    return round(math.cos(math.radians(float(light.cutoff_angle))), 15)


def spot_factor(light: Light, L: np.ndarray) -> np.ndarray:
    """spot_i of docs/model.md §2 with UsdLux softness (module docstring) for unit L (K, 3)."""
    k = L.shape[0]
    cos_c = spot_cutoff_cosine(light)
    if cos_c is None:
        return np.ones(k)
    axis = unit(light.direction, "spot direction", light)
    return spot_of_cosine(light, -(L @ axis))


def spot_of_cosine(light: Light, c: np.ndarray) -> np.ndarray:
    """:func:`spot_factor` from c = -L.A_s (K,): only the light's cone, exponent and softness are read,
    so lights that share them can be evaluated in one call (elementwise: the same values)."""
    cos_c = spot_cutoff_cosine(light)
    if cos_c is None:
        return np.ones(np.shape(c)[0])
    theta_c = math.radians(float(light.cutoff_angle))
    inside = c >= cos_c
    alpha = float(light.spot_exponent)
    base = np.power(np.clip(c, 0.0, 1.0), alpha)  # numpy: 0.0 ** 0.0 == 1; a cosine is <= 1
    s = min(1.0, max(0.0, float(light.softness)))
    # hard case: cutoff 0 with softness > 0 gives theta_0 == theta_c: the hard rule (addendum), not 0/0
    if s > 0.0 and theta_c * s > 0.0:
        theta = np.arccos(np.clip(c, -1.0, 1.0))
        base = base * (1.0 - smoothstep(theta, theta_c * (1.0 - s), theta_c))
    return np.where(inside, base, 0.0)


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
