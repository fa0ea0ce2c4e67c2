"""Frame specs and per-frame output paths, in usdrecord's form (``UsdAppUtils.framesArgs``; docs/model.md §6, "Frames").

- :func:`parse_frame_spec` -- ``"1:35"``, ``"1:35x2"``, ``"105:101"``, ``"101:104x0.5"``,
  ``"1,5,9"`` (FrameSpecs joined by commas), ``"all"`` (the stage's authored range) ->
  :class:`FrameSpec` (the time codes, in order, and the precision they need).
- :func:`check_frames` -- every frame inside the stage's authored time-code range, else a
  :class:`~scenecompiler.util.errors.SceneError` naming the first frame outside it; a stage that authors
  no range reads every frame at that time code (default values where nothing is animated), said
  once as a warning.
- :func:`frame_format`, :func:`frame_path`, :func:`frame_paths` -- ``out.####.exr`` -> ``out.0001.exr``.
- :func:`frame_label` -- the frame in a record name (``scene@0001``).

The FrameSpec grammar is USD's ``UsdUtilsTimeCodeRange::CreateFromFrameSpec``: ``start``,
``start:end`` (stride 1, or -1 when end < start) or ``start:endxstride``; the stride must be non-zero
and point from start to end; the range holds floor((end - start + stride) / stride) time codes
start + k*stride.  It is parsed here rather than through ``pxr.UsdUtils`` because USD's parser
crashes the process on some malformed specs (``"1:"``).

The output placeholder (usdrecord's rule): exactly one group of ``#`` (``out.####.exr``) or two
groups joined by a dot (``out.####.##.exr``); the whole placeholder's width is the minimum field
width (zero-padded on the left) and the hashes after the dot the decimals: ``####`` is
``{frame:04.0f}`` (1 -> ``0001``), ``###.##`` is ``{frame:06.2f}`` (1.5 -> ``001.50``).  The
placeholder needs at least as many decimals as the spec's strides have (``1:2x0.25`` needs two);
names that would still collide (``1.4,1.6`` with ``####``) are an error too.
"""
from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from typing import Optional, Sequence

from ..util.errors import SceneError

__all__ = ["FrameSpec", "parse_frame_spec", "check_frames", "frame_placeholder", "frame_format", "frame_path",
           "frame_paths", "frame_label", "ALL"]

ALL = "all"
_PLACEHOLDER = re.compile(r"^[^#]*(?P<ph>#+(\.#+)?)[^#]*$")


@dataclass(frozen=True)
class FrameSpec:
    """The time codes of a frame spec, in order (duplicates kept once), and the decimals they need."""

    frames: tuple[float, ...]
    precision: int = 0
    text: str = ""


def _number(text: str, spec: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or text.strip() != text or not text:
        raise SceneError(f"--frames: invalid FrameSpec {spec!r} (expected START, START:END or START:ENDxSTRIDE, "
                         "several joined by commas, or 'all')")
    return v


def _decimals(text: str) -> int:
    """usdrecord's precision of a number as written: the digits after the dot."""
    parts = text.split(".")
    return len(parts[1]) if len(parts) > 1 else 0


def _one_range(spec: str) -> tuple[list[float], int]:
    parts = spec.split(":")
    if len(parts) > 2:
        _number("", spec)
    start = _number(parts[0], spec)
    if len(parts) == 1:
        return [start], 0
    end_stride = parts[1].split("x")
    if len(end_stride) > 2:
        _number("", spec)
    end = _number(end_stride[0], spec)
    precision = 0
    if len(end_stride) == 2:
        stride = _number(end_stride[1], spec)
        precision = _decimals(end_stride[1])
    else:
        stride = -1.0 if end < start else 1.0
    if stride == 0.0:
        raise SceneError(f"--frames: {spec!r}: the stride cannot be zero")
    if (stride > 0 and end < start) or (stride < 0 and end > start):
        raise SceneError(f"--frames: {spec!r}: a {'positive' if stride > 0 else 'negative'} stride cannot go from "
                         f"{start:g} to {end:g}")
    steps = int(math.floor((end - start + stride) / stride))
    if steps > 1_000_000:
        raise SceneError(f"--frames: {spec!r} has {steps} frames (at most 1000000)")
    return [start + stride * k for k in range(steps)], precision


def parse_frame_spec(spec: str, time_range: Optional[tuple[float, float]] = None,
                     file: Optional[str] = None) -> FrameSpec:
    """The frames of ``spec`` (module docstring).  ``time_range``: the stage's authored
    (startTimeCode, endTimeCode), needed for ``all``; ``file`` names the stage in errors."""
    text = str(spec).strip()
    if text.lower() == ALL:
        if time_range is None:
            raise SceneError("--frames all needs the stage's time-code range, and the stage authors none "
                             "(startTimeCode/endTimeCode): give the frames, e.g. --frames 1:35", file=file)
        start, end = time_range
        return FrameSpec(tuple(_one_range(f"{start!r}:{end!r}")[0]), 0, text)
    if not text:
        raise SceneError("--frames: empty FrameSpec")
    frames: list[float] = []
    precision = 0
    for part in text.split(","):
        got, p = _one_range(part.strip())
        precision = max(precision, p)
        frames.extend(f for f in got if f not in frames)
    return FrameSpec(tuple(frames), precision, text)


def check_frames(frames: Sequence[float], time_range: Optional[tuple[float, float]], file: str) -> None:
    """Every frame inside ``time_range`` (inclusive), else a SceneError naming the first outside it.

    No range (``None``): each frame is read at its time code, which gives every unanimated attribute its
    default value; said once as a warning (RuntimeWarning)."""
    if time_range is None:
        warnings.warn(f"{file}: the stage authors no time-code range (startTimeCode/endTimeCode): each frame reads "
                      "the attributes at that time code (their default values where nothing is animated)",
                      RuntimeWarning, stacklevel=2)
        return
    lo, hi = min(time_range), max(time_range)
    for f in frames:
        if not lo <= f <= hi:
            raise SceneError(f"frame {f:g} is outside the stage's time-code range {lo:g}:{hi:g} "
                             "(startTimeCode:endTimeCode)", file=file)


def frame_placeholder(pattern: str) -> Optional[str]:
    """The placeholder (``####`` or ``###.##``) of ``pattern``, or None unless it has exactly one."""
    m = _PLACEHOLDER.search(pattern or "")
    return m.group("ph") if m else None


def frame_format(pattern: str) -> Optional[str]:
    """``pattern`` with its placeholder as a ``str.format`` float field (``out.{frame:04.0f}.exr``), or None."""
    ph = frame_placeholder(pattern)
    if ph is None:
        return None
    field = "{frame:0" + f"{len(ph)}.{_decimals(ph)}" + "f}"
    return pattern.replace("{", "{{").replace("}", "}}").replace(ph, field)


def frame_path(pattern: str, frame: float) -> str:
    """The output path of ``frame`` (``out.####.exr``, 1 -> ``out.0001.exr``); a SceneError without a placeholder."""
    fmt = frame_format(pattern)
    if fmt is None:
        raise SceneError("with --frames the output path must contain exactly one frame placeholder of the form "
                         "'####' or '####.##' (e.g. out.####.exr)", file=pattern)
    return fmt.format(frame=frame)


def frame_paths(pattern: str, spec: FrameSpec) -> list[str]:
    """One output path per frame of ``spec``; the placeholder must have the spec's decimals and give
    every frame its own name (SceneError otherwise)."""
    ph = frame_placeholder(pattern)
    if ph is not None and _decimals(ph) < spec.precision:
        raise SceneError(f"--frames {spec.text!r} needs {spec.precision} decimal(s) in the frame placeholder, but "
                         f"{ph!r} has {_decimals(ph)} (e.g. {'#' * 4}.{'#' * spec.precision})", file=pattern)
    paths = [frame_path(pattern, f) for f in spec.frames]
    seen: dict[str, float] = {}
    for f, p in zip(spec.frames, paths):
        if p in seen:
            raise SceneError(f"frames {seen[p]:g} and {f:g} would both be written to {p}: add decimals to the "
                             "frame placeholder (e.g. ####.##)", file=pattern)
        seen[p] = f
    return paths


def frame_label(frame: float, precision: int = 0) -> str:
    """The frame as it appears in record names and report rows: 1 -> ``0001``, 1.5 (precision 1) -> ``0001.5``."""
    p = int(precision) if precision else (0 if float(frame).is_integer() else 2)
    return format(float(frame), f"0{4 + (p + 1 if p else 0)}.{p}f")
