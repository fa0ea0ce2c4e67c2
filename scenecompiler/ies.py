"""IESNA LM-63 photometric files (``.ies``): the reader, shared by the USD reader and the reference.

This module only *reads* the file (input reading, like the USD reader); it holds no lighting rule.
The lookup of a profile at a direction, angleScale and normalize live with each consumer
(docs/model.md §4.2 "IES"): ``scenecompiler/reference/ies.py`` in float64, the Mitsuba backend's
table for ``phong_plugin``.

Formats (ANSI/IESNA LM-63; every version has the same photometric block, they differ in the header):

- LM-63-1986: no format line; free text lines up to the ``TILT=`` line.
- LM-63-1991: first line ``IESNA91``; keyword lines ``[KEYWORD] text``.
- LM-63-1995: first line ``IESNA:LM-63-1995``; keyword lines.
- LM-63-2002: first line ``IESNA:LM-63-2002``; keyword lines (2019: ``IES:LM-63-2019``, read the same).

Then ``TILT=NONE``, ``TILT=INCLUDE`` (followed by the lamp-to-luminaire geometry, the number of tilt
angles n, n angles and n multiplying factors) or ``TILT=<file>`` (the tilt data in another file,
not read).  Then, as numbers separated by blanks, commas or line breaks::

    lamps  lumens_per_lamp  candela_multiplier  n_vertical  n_horizontal  photometric_type
    units_type  width  length  height
    ballast_factor  ballast_lamp_photometric_factor (2002: "future use")  input_watts
    n_vertical vertical angles, n_horizontal horizontal angles (degrees, ascending)
    n_horizontal x n_vertical candela values (for each horizontal angle, every vertical angle)

The candela values are multiplied by candela_multiplier * ballast_factor *
ballast_lamp_photometric_factor (what hdEmbree's reader, OpenUSD ``pxrIES/ies.cpp``, applies).
Tilt factors are read and kept, never applied (a luminaire's tilt in its mounting is not in USD).
Photometric types: 1 = C, 2 = B, 3 = A.  A type B table is converted to the type C grid as hdEmbree
converts it (:mod:`scenecompiler.ies_type_b`); type A is kept as read.

A malformed file raises a one-line :class:`SceneError` naming the file (the USD reader adds the
prim and ``inputs:shaping:ies:file``).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .ies_type_b import check_type_b, type_b_to_c
from .util.errors import SceneError

__all__ = ["IESProfile", "IESShaping", "parse_ies", "read_ies", "TYPE_C", "TYPE_B", "TYPE_A"]

TYPE_C, TYPE_B, TYPE_A = 1, 2, 3
_NUMBER = re.compile(r"[^\s,]+")


@dataclass(frozen=True, eq=False)
class IESProfile:
    """A parsed LM-63 file.

    vertical, horizontal: the angles in degrees, as in the file (ascending); candela: (H, V)
    float64, row h = horizontal angle h, already multiplied by the candela multiplier and the
    ballast factors.  For a type B file these hold the type C grid converted from it
    (:func:`scenecompiler.ies_type_b.type_b_to_c`, hdEmbree's conversion).
    version: 'LM-63-1986', 'LM-63-1991', 'LM-63-1995', 'LM-63-2002' or the
    file's own format line (e.g. 'LM-63-2019').  photometric_type: 1 (C), 2 (B), 3 (A).
    keywords: the ``[KEYWORD]`` lines (1991 on; ``[MORE]`` lines joined to the previous one).
    tilt: 'NONE', 'INCLUDE' or the tilt file's name; tilt_angles / tilt_factors with INCLUDE.
    Compared by identity (``eq=False``): a profile is cached per file.
    """

    file: str
    version: str
    photometric_type: int
    vertical: np.ndarray
    horizontal: np.ndarray
    candela: np.ndarray
    lamps: int = 1
    lumens_per_lamp: float = -1.0
    multiplier: float = 1.0
    units_type: int = 2
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    input_watts: float = 0.0
    keywords: dict = field(default_factory=dict)
    tilt: str = "NONE"
    tilt_angles: tuple[float, ...] = ()
    tilt_factors: tuple[float, ...] = ()

    @property
    def type_name(self) -> str:
        return {TYPE_C: "C", TYPE_B: "B", TYPE_A: "A"}[self.photometric_type]


@dataclass(frozen=True)
class IESShaping:
    """A light's IES profile as UsdLux applies it (docs/model.md §4.2 "IES").

    profile: the parsed file; angle_scale: ``inputs:shaping:ies:angleScale``; normalize:
    ``inputs:shaping:ies:normalize``; frame: the light's rotation (3x3 rows, light -> world,
    column-vector convention), whose -Z is vertical angle 0 and whose axes fix the horizontal angle.
    """

    profile: IESProfile
    angle_scale: float = 0.0
    normalize: bool = False
    frame: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _frozen(a) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


def _version(first: str) -> Optional[str]:
    s = first.strip().upper()
    if s.startswith("IESNA91"):
        return "LM-63-1991"
    m = re.match(r"^(?:IESNA|IES|ANSI/IESNA|ANSI/IES)\s*:?\s*(LM-63-\d{2,4})", s)
    if m:
        return m.group(1)
    return None


def parse_ies(text: str, file: str = "<ies>") -> IESProfile:
    """Parse the text of an LM-63 file (module docstring); SceneError naming ``file`` when malformed."""
    def fail(msg: str) -> SceneError:
        return SceneError(f"not a valid IESNA LM-63 file: {msg}", file=file)

    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if not lines or not text.strip():
        return _raise(fail("the file is empty"))
    version = _version(lines[0]) or "LM-63-1986"
    start = 1 if _version(lines[0]) else 0
    keywords: dict[str, str] = {}
    last = None
    tilt_at = None
    for i in range(start, len(lines)):
        line = lines[i].strip()
        if line.upper().startswith("TILT"):
            tilt_at = i
            break
        m = re.match(r"^\[([^\]]+)\]\s*(.*)$", line)
        if m and version != "LM-63-1986":
            key, val = m.group(1).strip().upper(), m.group(2).strip()
            if key == "MORE" and last is not None:
                keywords[last] = (keywords[last] + " " + val).strip()
            else:
                keywords[key] = val
                last = key
    if tilt_at is None:
        return _raise(fail("no TILT= line"))
    tilt_line = lines[tilt_at].strip()
    if "=" not in tilt_line:
        return _raise(fail(f"malformed TILT line {tilt_line!r}"))
    tilt = tilt_line.split("=", 1)[1].strip() or "NONE"
    tokens = _NUMBER.findall("\n".join(lines[tilt_at + 1:]))
    pos = 0

    def take(n: int, what: str) -> list[float]:
        nonlocal pos
        if pos + n > len(tokens):
            raise fail(f"the file ends before {what} ({len(tokens) - pos} numbers left, {n} needed)")
        try:
            vals = [float(t) for t in tokens[pos:pos + n]]
        except ValueError:
            bad = next(t for t in tokens[pos:pos + n] if not _is_float(t))
            raise fail(f"{bad!r} is not a number ({what})") from None
        if not all(np.isfinite(vals)):
            raise fail(f"a value of {what} is not finite")
        pos += n
        return vals

    tilt_angles: tuple[float, ...] = ()
    tilt_factors: tuple[float, ...] = ()
    if tilt.upper() == "INCLUDE":
        tilt = "INCLUDE"
        _geometry, n_tilt = take(2, "the tilt block")
        if n_tilt < 0 or n_tilt != int(n_tilt):
            raise fail(f"the number of tilt angles must be a whole number >= 0, got {n_tilt:g}")
        tilt_angles = tuple(take(int(n_tilt), "the tilt angles"))
        tilt_factors = tuple(take(int(n_tilt), "the tilt factors"))
    elif tilt.upper() == "NONE":
        tilt = "NONE"
    lamps, lumens, mult, nv, nh, ptype, units, width, length, height = take(10, "the photometric line")
    ballast, ballast_lamp, watts = take(3, "the ballast line")
    for name, n in (("number of vertical angles", nv), ("number of horizontal angles", nh)):
        if n < 1 or n != int(n):
            raise fail(f"the {name} must be a whole number >= 1, got {n:g}")
    if ptype not in (TYPE_C, TYPE_B, TYPE_A):
        raise fail(f"photometric type must be 1 (C), 2 (B) or 3 (A), got {ptype:g}")
    nv, nh = int(nv), int(nh)
    v = np.array(take(nv, "the vertical angles"))
    h = np.array(take(nh, "the horizontal angles"))
    cd = np.array(take(nv * nh, "the candela values")).reshape(nh, nv)
    for name, a in (("vertical", v), ("horizontal", h)):
        if a.size > 1 and not np.all(np.diff(a) > 0):
            raise fail(f"the {name} angles must be strictly ascending")
    if ptype == TYPE_C:
        if v[0] < 0.0 or v[-1] > 180.0:
            raise fail(f"type C vertical angles must lie in [0, 180] degrees, got {v[0]:g}..{v[-1]:g}")
        if h[0] < 0.0 or h[-1] > 360.0:
            raise fail(f"type C horizontal angles must lie in [0, 360] degrees, got {h[0]:g}..{h[-1]:g}")
    factor = mult * ballast * ballast_lamp
    if np.any(cd < 0.0) or factor < 0.0:
        raise fail("candela values and multipliers must be >= 0")
    if ptype == TYPE_B:
        reason = check_type_b(v, h)
        if reason:
            raise fail(reason)
        v, h, cd = type_b_to_c(v, h, cd)
    return IESProfile(file=file, version=version, photometric_type=int(ptype), vertical=_frozen(v),
                      horizontal=_frozen(h), candela=_frozen(cd * factor), lamps=int(lamps),
                      lumens_per_lamp=lumens, multiplier=mult, units_type=int(units),
                      size=(width, length, height), input_watts=watts, keywords=keywords, tilt=tilt,
                      tilt_angles=tilt_angles, tilt_factors=tilt_factors)


def _is_float(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def _raise(e: SceneError):
    raise e


_cache: dict[tuple[str, float], IESProfile] = {}


def read_ies(path: str) -> IESProfile:
    """Read and parse the LM-63 file ``path`` (cached by path and modification time)."""
    try:
        key = (os.path.abspath(path), os.path.getmtime(path))
    except OSError as e:
        raise SceneError(f"IES file cannot be read: {e.strerror or e}", file=path) from None
    hit = _cache.get(key)
    if hit is not None:
        return hit
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise SceneError(f"IES file cannot be read: {e.strerror or e}", file=path) from None
    prof = parse_ies(raw.decode("latin-1"), file=path)
    _cache[key] = prof
    return prof
