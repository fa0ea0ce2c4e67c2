"""The small values every Mitsuba plugin dict is made of: an RGB colour, a transform, the zero test
that leaves a term out (docs/model.md §2: a zero coefficient contributes nothing)."""
from __future__ import annotations

import numpy as np


def rgb_dict(c) -> dict:
    """``{"type": "rgb", "value": [r, g, b]}``, the components as Python floats."""
    return {"type": "rgb", "value": [float(x) for x in c]}


def is_zero(c) -> bool:
    """Whether every component of the colour ``c`` is exactly 0."""
    return all(float(x) == 0.0 for x in c)


def to_transform(m: np.ndarray):
    """A 4 x 4 column-vector matrix as ``mi.ScalarTransform4f`` (each entry rounded to float32 once)."""
    import mitsuba as mi
    return mi.ScalarTransform4f(np.asarray(m, dtype=np.float64).tolist())
