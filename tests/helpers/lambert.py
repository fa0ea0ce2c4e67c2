"""Lambert's polygon formula, written for the tests (an oracle independent of scenecompiler.reference)."""
from __future__ import annotations

import math

import numpy as np


def polygon_irradiance(p: np.ndarray, normal: np.ndarray, poly: np.ndarray) -> float:
    """E / L at p (unit ``normal``) of a polygon (V, 3) wholly above its horizon:
    (1/2) |sum_i beta_i n.(r_i x r_i+1) / |r_i x r_i+1||."""
    r = poly - p
    r = r / np.linalg.norm(r, axis=1, keepdims=True)
    tot = 0.0
    for i in range(len(r)):
        a, b = r[i], r[(i + 1) % len(r)]
        g = np.cross(a, b)
        tot += math.acos(np.clip(a @ b, -1, 1)) * (normal @ g) / np.linalg.norm(g)
    return 0.5 * abs(tot)
