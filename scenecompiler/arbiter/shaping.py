"""The arbiter's own ShapingAPI rule (docs/model.md §2, §6), written from the model, not from the
render's or the reference's code.

For an emission direction w (unit, from the light toward the lit point) and the light's axis A
(its -Z axis in world space, unit), c = w.A, theta = acos(c):

    spot = F * (1 - smoothstep(theta; (1 - s) theta_c, theta_c)),
    F = focusTint + (1 - focusTint) |c|^focus   (per channel; tint 0 gives |c|^focus)

theta_c the cone angle (180 degrees: no cone, F alone), s the softness; smoothstep(x; a, b) = 0 for
x <= a, 1 for x >= b, 3 t^2 - 2 t^3 between (t = (x - a)/(b - a)); a = b is the hard edge
(0 inside, 1 outside: theta > theta_c is dark).  0^0 = 1.  With an IES profile (docs/model.md §4.2)
the factor is the profile's (:mod:`.ies_lookup`) times F for a spot light (the cone and softness are
not applied), for point, spot and area lights alike.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..model import Light
from .ies_lookup import ies_factor

__all__ = ["shaping_factor", "light_axis"]


def light_axis(light: Light) -> np.ndarray:
    """The light's -Z axis in world space (unit): an area light's frame, else ``light.direction``."""
    if light.area is not None:
        z = np.asarray(light.area.to_world, float)[:3, 2]
        return -z / np.linalg.norm(z)
    d = np.asarray(light.direction, float)
    return d / np.linalg.norm(d)


def _focus(light: Light, w: np.ndarray) -> np.ndarray:
    """(..., 3) F = focusTint + (1 - focusTint) |w.A|^focus."""
    ac = np.abs(np.clip(np.asarray(w, float) @ light_axis(light), -1.0, 1.0))
    focus = float(light.spot_exponent)
    p = np.ones_like(ac) if focus == 0 else ac ** focus
    tint = np.zeros(3) if light.focus_tint is None else np.asarray(light.focus_tint, float)
    return tint + (1.0 - tint) * p[..., None]


def shaping_factor(light: Light, w: np.ndarray) -> Optional[np.ndarray]:
    """(..., 3) the spot factor of emission directions ``w`` (..., 3), or None for an unshaped light."""
    if light.ies is not None:
        f = ies_factor(light.ies, w)[..., None]
        return f * _focus(light, w) if light.kind == "spot" else np.broadcast_to(f, f.shape[:-1] + (3,))
    if light.kind != "spot":
        return None
    F = _focus(light, w)
    if light.cutoff_angle >= 180.0:
        return F
    c = np.clip(np.asarray(w, float) @ light_axis(light), -1.0, 1.0)
    theta = np.arccos(c)
    hi = math.radians(light.cutoff_angle)
    lo = (1.0 - float(light.softness)) * hi
    if hi - lo <= 0:
        step = (theta > hi).astype(float)
    else:
        t = np.clip((theta - lo) / (hi - lo), 0.0, 1.0)
        step = t * t * (3.0 - 2.0 * t)
    return F * (1.0 - step)[..., None]
