"""Opening a USD stage and the reading context shared by the other modules.

What this module decides (docs/model.md §4; docs/architecture.md "usd/: reading only"):

- **Opening.**  Any layer USD can open (usda, usdc, usdz; references,
  payloads and variants are composed by USD itself, payloads loaded).  A
  missing file, a parse error or any other ``Tf.ErrorException`` becomes one
  :class:`~scenecompiler.util.errors.SceneError` naming the file (and, for parse
  errors, the prim and attribute USD complained about).
- **Time code.**  ``time`` given: that time code.  Otherwise the stage's
  ``startTimeCode`` when the stage authors a time-code range, else
  ``Usd.TimeCode.EarliestTime()``.  EarliestTime resolves to an attribute's
  *default* value when it has no time samples and to its first sample when it
  has some, which is what "the default time code unless the stage has time
  samples" should mean (plain ``Usd.TimeCode.Default()`` would silently drop
  animated-only values, e.g. an xformOp authored only as time samples reads as
  identity).  :attr:`Scene.time_code` records the float time, or ``None`` for
  EarliestTime.
- **Units.**  ``metersPerUnit`` scales every length.  When the stage does not
  author it we take **1.0** (metres), not USD's schema fallback 0.01: the
  project's hand-written scenes are in metres, and a silent factor 100 would
  change inverse-square light falloff by 10^4.  Authored values are used as
  given: world matrices are
  pre-multiplied by ``diag(mpu, mpu, mpu, 1)``, so positions, radii, sizes and
  the light/camera placement come out in metres.
- **Up axis.**  Recorded (``Y`` or ``Z``); coordinates are *not* rotated: the
  model keeps the stage's own frame (docs/model.md, model.py docstring).

USD's error texts are condensed by :mod:`.messages`; the reading context of one stage (attribute
reads, transforms, notes) is :class:`.context.ReadContext`.
"""
from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tempfile
from typing import Optional

from pxr import Ar, Sdf, Tf, Usd, UsdGeom

from ..util.errors import SceneError
from .messages import error_text, parse_error, usd_message


def open_stage(path: str | os.PathLike, notes: Optional[list] = None,
               broken: Optional[list] = None) -> tuple[Usd.Stage, str]:
    """Open ``path`` with every payload loaded; return the stage and the file name used in errors.

    USD composes what it can and so do we: a reference or payload to a file or prim that does not
    exist, or a missing sublayer, leaves the rest of the stage as its author wrote it.  Each such
    composition error is appended to ``broken`` as (prim path, one-line description naming the
    missing target); the caller warns (or refuses the stage under ``--strict``).  Without a
    ``broken`` list the first one is a :class:`SceneError`.  An arc to an existing file in a format
    this USD build has no plugin for (typically a MaterialX ``.mtlx`` with usd-core, which ships
    without usdMtlx) goes to ``notes`` as (prim path, asset path, extension) instead.  USD's own
    multi-line warnings about these errors are not passed on to stderr (ours replace them).
    """
    fname = os.fspath(path)
    if not os.path.exists(fname):
        raise SceneError("file not found", file=fname)
    if os.path.isdir(fname):
        raise SceneError("is a directory, not a USD file", file=fname)
    ext = os.path.splitext(fname)[1].lstrip(".").lower()
    if not ext or Sdf.FileFormat.FindByExtension(ext) is None:
        what = f".{ext} files" if ext else "a file without an extension"
        raise SceneError(f"not a USD file: no USD file format reads {what} (give a .usd, .usda, .usdc or "
                         ".usdz file)", file=fname)
    try:
        with _quiet_usd_composition_warnings():
            stage = Usd.Stage.Open(fname, Usd.Stage.LoadAll)
    except Tf.ErrorException as e:
        raise parse_error(fname, error_text(e, fname)) from None
    if stage is None:  # pragma: no cover - USD raises instead in practice
        raise SceneError("USD could not open the file", file=fname)
    errors = [e for e in stage.GetCompositionErrors() if not _unreadable_format(e, notes)]
    described = [(_site(e), _describe_composition_error(e, fname)) for e in errors]
    if broken is not None:
        broken.extend(described)
    elif described:
        site, msg = described[0]
        more = f" (and {len(described) - 1} more composition errors)" if len(described) > 1 else ""
        raise SceneError(f"composition error: {msg}{more}", file=fname, prim=site)
    return stage, fname


def _site(err) -> Optional[str]:
    site = getattr(getattr(err, "rootSite", None), "path", None)
    return str(site) if site is not None and not site.isEmpty else None


_INTRODUCED = re.compile(r"\s*(?:introduced by|of layer)\s+@[^@]*@(?:<[^>]*>)?")


def _describe_composition_error(err, fname: str) -> str:
    """One line naming the missing target, without USD's absolute layer names."""
    text = " ".join(str(err).split())
    text = _INTRODUCED.sub("", text)
    text = re.sub(r";?\s*skipping\.?$", "", text).rstrip(". ")
    for name in (os.path.realpath(fname), os.path.abspath(fname)):
        text = text.replace(name, os.path.basename(fname))
    kind = str(getattr(err, "errorType", ""))
    what = ("missing sublayer: the rest of the stage is composed without it" if "Sublayer" in kind else
            "missing target: the prim is composed without that arc")
    return f"{text[:300]} ({what})"


@contextlib.contextmanager
def _quiet_usd_composition_warnings():
    """Hold back USD's stderr warnings while a stage opens; pass on all but the composition-error
    reports (``_ReportErrors``), which :func:`open_stage` turns into one line each."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable fd 2 (embedded interpreter): leave USD's output alone
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            kept = [line for line in text.splitlines() if line.strip() and "_ReportErrors" not in line]
            if kept:
                print("\n".join(kept), file=sys.stderr)


_ASSET = re.compile(r"Could not open asset @([^@]+)@")


def _unreadable_format(err, notes: Optional[list]) -> bool:
    """True for an arc to an existing file in a format no installed SdfFileFormat plugin reads."""
    text = str(err)
    if "Cannot determine file format" not in text:
        return False
    m = _ASSET.search(text)
    if not m:
        return False
    asset = m.group(1)
    resolved = str(Ar.GetResolver().Resolve(asset)) or asset
    ext = os.path.splitext(asset)[1].lstrip(".").lower()
    if not ext or Sdf.FileFormat.FindByExtension(ext) is not None or not os.path.exists(resolved):
        return False
    if notes is not None:
        site = getattr(getattr(err, "rootSite", None), "path", None)
        notes.append((str(site) if site is not None and not site.isEmpty else "/", asset, ext))
    return True


def resolve_time(stage: Usd.Stage, time: Optional[float], fname: str) -> tuple[Usd.TimeCode, Optional[float]]:
    """The time code to read at and its float value for :attr:`Scene.time_code` (see module docstring)."""
    if time is not None:
        t = float(time)
        if not math.isfinite(t):
            raise SceneError(f"time code must be finite, got {time!r}", file=fname)
        return Usd.TimeCode(t), t
    with stage_metadata(fname, "startTimeCode"):
        ranged = stage.HasAuthoredTimeCodeRange()
        t = float(stage.GetStartTimeCode()) if ranged else 0.0
    if ranged:
        return Usd.TimeCode(t), t
    return Usd.TimeCode.EarliestTime(), None


@contextlib.contextmanager
def stage_metadata(fname: str, key: str):
    """USD's error for layer metadata of the wrong type (``upAxis = </X>``) as a SceneError naming it."""
    try:
        yield
    except Tf.ErrorException as e:
        raise SceneError(f"layer metadata {key} has the wrong type: {usd_message(e)}", file=fname, prim="/",
                         attribute=key) from None


def up_axis(stage: Usd.Stage, fname: str = "") -> str:
    with stage_metadata(fname, "upAxis"):
        axis = str(UsdGeom.GetStageUpAxis(stage))
    return "Z" if axis == "Z" else "Y"


def meters_per_unit(stage: Usd.Stage, fname: str) -> float:
    with stage_metadata(fname, "metersPerUnit"):
        if not UsdGeom.StageHasAuthoredMetersPerUnit(stage):
            return 1.0  # see the module docstring: unauthored means metres here
        mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not math.isfinite(mpu) or mpu <= 0.0:
        raise SceneError(f"metersPerUnit must be a positive finite number, got {mpu!r}", file=fname,
                         prim="/", attribute="metersPerUnit")
    return mpu
