"""Emitted power of a delta light: the weight with which Mitsuba picks it (``sampling_weight``).

Mitsuba's light-sampling integrators (``direct``, ``path``) choose one emitter per sample with
probability proportional to its ``sampling_weight`` (1 by default: uniform).  With many lights of
different strengths, choosing in proportion to power sends samples where the light is
(docs/model.md §3 quantities, luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of C):

- point: 4 pi Y(C) (radiant intensity C in every direction);
- spot: Y(C) * 2 pi * integral over c = cos(angle) in [-1, 1] of spot(c) dc, the spot factor of
  docs/model.md §2 (cone, focus |c|^alpha, UsdLux softness; the focus tint's luminance), by the
  midpoint rule on 4096 intervals (a weight, so a numpy estimate of the plugins' factor);
- directional: Y(C) * pi * R^2, the irradiance C over a disk of radius ``DIRECTIONAL_RADIUS``
  (the lights do not know the scene's size here; 10 m is a room-to-street scale).

A weight only changes which light is chosen how often, never the expected value; it is floored at
1e-20 so a black light keeps a valid distribution.
"""
from __future__ import annotations

import math

import numpy as np

from ..model import Light

__all__ = ["emitted_power", "DIRECTIONAL_RADIUS"]

DIRECTIONAL_RADIUS = 10.0


def _luminance(c) -> float:
    return 0.2126 * float(c[0]) + 0.7152 * float(c[1]) + 0.0722 * float(c[2])


def _spot_integral(light: Light) -> float:
    """2 pi * integral of the spot factor over c = cos(angle from the axis) (docs/model.md §2)."""
    s = min(1.0, max(0.0, float(light.softness)))
    alpha = float(light.spot_exponent)
    if light.cutoff_angle >= 180.0 and alpha == 0.0 and s == 0.0:
        return 4.0 * math.pi
    n = 4096
    c = -1.0 + (np.arange(n) + 0.5) * (2.0 / n)
    theta_c = math.radians(min(float(light.cutoff_angle), 180.0))
    f = np.power(np.abs(c), alpha)
    if alpha != 0.0 and light.focus_tint is not None:
        t = _luminance(light.focus_tint) / max(_luminance((1.0, 1.0, 1.0)), 1e-300)
        f = t + (1.0 - t) * f
    if s > 0.0 and theta_c * s > 0.0:
        start = theta_c * (1.0 - s)
        t = np.clip((np.arccos(c) - start) / (theta_c - start), 0.0, 1.0)
        f = f * (1.0 - t * t * (3.0 - 2.0 * t))
    f = np.where(c >= math.cos(theta_c), f, 0.0) if theta_c < math.pi else f
    return 2.0 * math.pi * float(f.sum()) * (2.0 / n)


def emitted_power(light: Light) -> float:
    """The light's power in the sense of the module docstring (W for point and spot lights)."""
    y = max(_luminance(light.color), 0.0)
    if light.kind == "directional":
        p = y * math.pi * DIRECTIONAL_RADIUS ** 2
    elif light.kind == "spot":
        p = y * _spot_integral(light)
    else:
        p = y * 4.0 * math.pi
    return max(p, 1e-20)
