"""What the reader tells the user about a scene: one warning line per cause.

The reader records every feature it does not model, once per prim, in ``Scene.ignored``: that
full list is what ``--explain``, ``report.json`` and the report show.  On stderr it says each
*cause* once (docs/cli.md, "Warnings"):

- the same feature and reason on many prims (a missing asset referenced from 548 prims, one
  texture missing on every mesh that uses it): one line, with the count of prims and one example;
- composition errors naming the same missing asset: one line for the asset;
- unknown attributes without a "did you mean" (renderer-specific inputs such as a light's
  ``barndoor*`` controls): one line per prim listing the names, and prims with the same names
  grouped as above; an unknown name with a close known one keeps its own line (a typo to fix).

``SCENECOMPILER_VERBOSE=1`` (``-v``) restores one line per prim and feature.

>>> from scenecompiler.model import Ignored
>>> n = [(Ignored(f"/World/M{i}", "texture", "@wood.png@ not found"), None) for i in range(3)]
>>> warning_lines("s.usda", n)
['s.usda: texture: @wood.png@ not found (3 prims, e.g. /World/M0)']
"""
from __future__ import annotations

import os
import re
from typing import Hashable, Optional, Sequence

from ..model import Ignored

#: set by ``-v``: every note on its own line (inherited by Dask workers, as --strict is)
VERBOSE_ENV = "SCENECOMPILER_VERBOSE"

#: the cause of an unknown attribute without a close known name: (UNKNOWN, what reads the prim)
UNKNOWN = "unknown attribute"

_ASSET = re.compile(r"@[^@]+@")


def composition_cause(message: str) -> Hashable:
    """Composition errors that name the same missing asset share one cause."""
    m = _ASSET.search(message)
    return ("composition", m.group(0)) if m else ("composition", message)


def warning_lines(file: str, pending: Sequence[tuple[Ignored, Optional[Hashable]]],
                  verbose: Optional[bool] = None) -> list[str]:
    """One line per cause of ``pending`` ((note, cause) in reading order; a cause of None means the
    note's feature and reason), the first prim of each cause named."""
    if verbose is None:
        verbose = os.environ.get(VERBOSE_ENV, "") not in ("", "0")
    if verbose:
        return [f"{file}: {e.prim_path}: {e.feature}: {e.reason}" for e, _ in pending]
    # unknown attributes without a hint: gathered per prim first, then prims with the same set grouped
    per_prim: dict[tuple[str, Hashable], list[Ignored]] = {}
    order: list[tuple[str, object]] = []
    for e, cause in pending:
        if isinstance(cause, tuple) and cause and cause[0] == UNKNOWN:
            key = (e.prim_path, cause)
            if key not in per_prim:
                per_prim[key] = []
                order.append(("unknown", key))
            per_prim[key].append(e)
        else:
            order.append(("note", (e, cause)))
    groups: dict[Hashable, list[tuple[str, str]]] = {}   # cause -> [(prim, text)]
    first: list[Hashable] = []
    for kind, item in order:
        if kind == "unknown":
            prim, cause = item  # type: ignore[misc]
            entries = per_prim[item]  # type: ignore[index]
            names = tuple(x.feature for x in entries)
            what = cause[1]
            if len(names) == 1:
                text = f"{names[0]}: {entries[0].reason}"
            else:
                text = f"{len(names)} unknown attributes not read by {what}: {', '.join(names)}; ignored"
            key: Hashable = (UNKNOWN, what, names)
        else:
            e, cause = item  # type: ignore[misc]
            text = f"{e.feature}: {e.reason}"
            prim = e.prim_path
            key = cause if cause is not None else (e.feature, e.reason)
        if key not in groups:
            groups[key] = []
            first.append(key)
        groups[key].append((prim, text))
    lines = []
    for key in first:
        members = groups[key]
        # the example is the first prim path in sorted order, with its own text: USD reports
        # composition errors in no fixed order, and the same scene must say the same line
        prims = sorted(set(p for p, _ in members))
        text = next(t for p, t in members if p == prims[0])
        if len(prims) == 1:
            lines.append(f"{file}: {prims[0]}: {text}")
        else:
            lines.append(f"{file}: {text} ({len(prims)} prims, e.g. {prims[0]})")
    return lines
