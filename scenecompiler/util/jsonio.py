"""The one JSON cleaner: model values, numpy values and records as plain JSON.

- :func:`default` -- ``json.dumps(default=...)`` for numpy scalars and arrays, sets, dataclasses.
- :func:`plain` -- a JSON round trip (tuples become lists, numpy scalars numbers), what a record or a
  job key sees; ``finite=True`` also turns NaN and +-Inf into ``None`` (strict JSON, for bench.json).
- :func:`dumps` -- ``json.dumps`` with :func:`default`, NaN allowed (records keep a NaN metric as NaN).
"""
from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np

__all__ = ["default", "plain", "dumps"]


def default(o: Any) -> Any:
    """JSON form of values ``json`` does not know: numpy scalars and arrays, sets (sorted), dataclasses."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (set, frozenset)):
        return sorted(o)
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        to_dict = getattr(o, "to_dict", None)
        return to_dict() if callable(to_dict) else dataclasses.asdict(o)
    raise TypeError(f"not JSON-able: {type(o).__name__}")


def _finite(v: Any) -> Any:
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def plain(obj: Any, *, finite: bool = False) -> Any:
    """``obj`` as plain JSON values (dict, list, str, int, float, bool, None).

    >>> plain({"a": (1, np.float32(0.5)), "b": {2, 1}})
    {'a': [1, 0.5], 'b': [1, 2]}
    >>> plain([float("inf")], finite=True)
    [None]
    """
    out = json.loads(json.dumps(obj, default=default, allow_nan=True))
    return _finite(out) if finite else out


def dumps(obj: Any, **kw: Any) -> str:
    """``json.dumps`` with :func:`default` (NaN and Inf allowed, as Python's json writes them)."""
    return json.dumps(obj, default=default, allow_nan=True, **kw)
