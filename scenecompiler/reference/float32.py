"""Where a float32 renderer starts a shadow ray (docs/model.md §5, §7): its hit point p is known to
float32 precision only, so the ray starts off the surface, Mitsuba's ``offset_p``::

    e = p + delta(p) * n,    delta(x) = (1 + max_i |x_i|) * RAY_EPSILON,    RAY_EPSILON = 1500 * 2^-24

(n the surface normal, on the target's side), and a ray toward a point stops SHADOW_EPSILON of the way
short.  Imports nothing of the reference, so :mod:`.area` and :mod:`.visibility` both use it."""
from __future__ import annotations

import numpy as np

#: The float32 renderer's ray offset unit (Mitsuba's math::RayEpsilon<float> = 1500 * 2^-24, docs/model.md §7).
RAY_EPSILON = 1500.0 * 2.0 ** -24
#: The relative shortening of a shadow ray toward a point light (Mitsuba's ShadowEpsilon = 10 RayEpsilon):
#: the area lights' rays (:mod:`.area`); a delta light's ray runs from the light (:func:`.visibility.light_segments`).
SHADOW_EPSILON = 10.0 * RAY_EPSILON


def float32_offset(P: np.ndarray) -> np.ndarray:
    """delta(p) = (1 + max_i |p_i|) * RAY_EPSILON (K,) for points P (K, 3): the distance off the
    surface a float32 shadow ray starts at (module docstring, docs/model.md §5)."""
    P = np.asarray(P, np.float64).reshape(-1, 3)
    return (1.0 + np.max(np.abs(P), axis=1)) * RAY_EPSILON


def float32_origin(P: np.ndarray, N: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """(K, 3) the origin p + delta(p) n of a float32 renderer's shadow ray from the points P along
    their normals N, on the side of ``toward`` (directions or vectors toward the target; n where it
    is tangent), as Mitsuba's ``offset_p`` (module docstring)."""
    side = np.sign(np.einsum("ij,ij->i", N, toward))
    return P + (float32_offset(P) * np.where(side == 0, 1.0, side))[:, None] * N
