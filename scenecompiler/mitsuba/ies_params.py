"""A light's IES profile as ``phong_plugin`` emitter parameters (docs/model.md §4.2 "IES").

The plugin takes the candela table as strings of numbers (``phong_plugin.ies``): ``ies_vertical``,
``ies_horizontal``, ``ies_candela`` (row h = horizontal angle h), ``ies_frame`` (the light's rotation
by rows), ``ies_angle_scale`` and ``ies_normalize``.  The lookup and the normalisation are the plugin's.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..ies import IESShaping

__all__ = ["ies_params"]


def _join(a) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(a, np.float64).ravel())


def ies_params(s: IESShaping) -> dict[str, Any]:
    """The emitter parameters of the shaping ``s``."""
    p = s.profile
    return {"ies_vertical": _join(p.vertical), "ies_horizontal": _join(p.horizontal),
            "ies_candela": _join(p.candela), "ies_frame": _join(s.frame),
            "ies_angle_scale": float(s.angle_scale), "ies_normalize": bool(s.normalize)}
