"""Reading a USD stage into the scene model (docs/model.md §4; docs/architecture.md ``usd/``).

Public entry point: :func:`read_stage`.  One module per USD concept:

- :mod:`.stage`     opening, errors, time code, up axis, metersPerUnit, the read context
- :mod:`.traverse`  visibility, purpose, instance proxies, PointInstancer, dispatch
- :mod:`.geometry`  Mesh and the analytic gprims
- :mod:`.lights`    UsdLux lights, blackbody colour, the ambient term
- :mod:`.materials` material binding, PhongSurface, UsdPreviewSurface, displayColor
- :mod:`.camera`    UsdGeom.Camera and the default camera
- :mod:`.settings`  UsdRender.Settings and the Phong light model
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom

from ..util.errors import STRICT_ENV, SceneError
from ..model import LightModel, Scene
from . import camera as _camera
from .checks import check_stage
from .context import ReadContext
from .messages import usd_message
from .notices import composition_cause
from .overrides import apply_overrides
from .settings import MODES, read_settings
from .stage import meters_per_unit, open_stage, resolve_time, up_axis
from .traverse import walk_stage

__all__ = ["read_stage", "STRICT_ENV", "OpenedStage", "open_scene_stage", "read_opened"]


@dataclass
class OpenedStage:
    """A stage opened once (overrides applied) for reading at several times (animation frames).

    stage: the composed ``Usd.Stage``; file: its name in errors; unreadable: the arcs to layers no
    installed plugin reads; broken: the composition errors (site, message) found when it was opened
    (see :func:`.stage.open_stage`)."""

    stage: Usd.Stage
    file: str
    unreadable: list = field(default_factory=list)
    broken: list = field(default_factory=list)

    @property
    def time_range(self) -> Optional[tuple[float, float]]:
        """(startTimeCode, endTimeCode) when the stage authors a time-code range, else None."""
        if not self.stage.HasAuthoredTimeCodeRange():
            return None
        return float(self.stage.GetStartTimeCode()), float(self.stage.GetEndTimeCode())


def _strict(strict: Optional[bool]) -> bool:
    return os.environ.get(STRICT_ENV, "") not in ("", "0") if strict is None else bool(strict)


def open_scene_stage(path: str | os.PathLike, overrides: Sequence[tuple[str, str, object]] = (),
                     strict: Optional[bool] = None) -> OpenedStage:
    """Open ``path`` once (payloads loaded) and author ``overrides`` in its session layer; with ``strict``
    (default: the ``SCENECOMPILER_STRICT`` environment variable) a composition error is a SceneError."""
    unreadable: list[tuple[str, str, str]] = []
    broken: list[tuple[Optional[str], str]] = []
    stage, fname = open_stage(path, unreadable, broken)
    if broken and _strict(strict):
        site, msg = broken[0]
        more = f" (and {len(broken) - 1} more)" if len(broken) > 1 else ""
        raise SceneError(f"composition error: {msg}{more} (--strict)", file=fname, prim=site)
    if overrides:
        apply_overrides(stage, overrides)
    return OpenedStage(stage=stage, file=fname, unreadable=unreadable, broken=broken)


def read_stage(path: str | os.PathLike, *, time: Optional[float] = None, camera: Optional[str] = None,
               width: Optional[int] = None, height: Optional[int] = None, mode: Optional[str] = None,
               overrides: Sequence[tuple[str, str, object]] = (), strict: Optional[bool] = None) -> Scene:
    """Read the USD file at ``path`` into a :class:`~scenecompiler.model.Scene` (:func:`_read_stage`).

    A ``Tf.ErrorException`` USD raises on something in the file no reader check caught (layer metadata
    or a relationship authored with the wrong kind of value) is a :class:`SceneError` naming the file,
    so every caller (render, compile, the validate pipeline) reports it as bad input, not as a crash.
    """
    try:
        return _read_stage(path, time=time, camera=camera, width=width, height=height, mode=mode,
                           overrides=overrides, strict=strict)
    except Tf.ErrorException as e:
        raise SceneError(f"USD cannot read the scene: {usd_message(e)}", file=os.fspath(path)) from None


def _read_stage(path: str | os.PathLike, *, time: Optional[float] = None, camera: Optional[str] = None,
               width: Optional[int] = None, height: Optional[int] = None, mode: Optional[str] = None,
               overrides: Sequence[tuple[str, str, object]] = (), strict: Optional[bool] = None) -> Scene:
    """Read the USD file at ``path`` into a :class:`~scenecompiler.model.Scene` (world space, metres).

    time: USD time code (default: the stage's startTimeCode if it authors a
    range, else each attribute's default value or first time sample; see
    :mod:`.stage`).  camera: a camera prim path overriding the render
    settings' camera.  width, height: film size in pixels overriding the
    render settings (one of them alone keeps the aspect).  mode: 'classic'
    or 'physical', overriding phong:mode.  overrides: (prim path, attribute,
    value) triples authored in the stage's session layer before reading
    (:mod:`.overrides`; the file itself is never written).  Bad input raises
    :class:`~scenecompiler.util.errors.SceneError` (one line: file, prim, attribute).

    Composition errors (a reference, payload or sublayer whose target is missing) and attributes
    that are unknown, mistyped or out of range (:mod:`.checks`) are warnings listed in
    ``Scene.ignored``; ``strict`` (default: the ``SCENECOMPILER_STRICT`` environment variable, which
    ``--strict`` sets so Dask workers inherit it) makes them errors.
    """
    opened = open_scene_stage(path, overrides, strict)
    return read_opened(opened, time=time, camera=camera, width=width, height=height, mode=mode, strict=strict)


def read_opened(opened: OpenedStage, *, time: Optional[float] = None, camera: Optional[str] = None,
                width: Optional[int] = None, height: Optional[int] = None, mode: Optional[str] = None,
                strict: Optional[bool] = None) -> Scene:
    """Read an already opened stage at ``time`` into a Scene (the arguments are :func:`read_stage`'s):
    every command over frames opens the stage once and reads each frame here."""
    strict = _strict(strict)
    stage, fname, unreadable, broken = opened.stage, opened.file, opened.unreadable, opened.broken
    if mode is not None and mode not in MODES:
        raise SceneError(f"mode must be 'classic' or 'physical', got {mode!r}", file=fname)
    for name, v in (("width", width), ("height", height)):
        if v is not None and (int(v) != v or v <= 0):
            raise SceneError(f"{name} must be a positive integer, got {v!r}", file=fname)
    tc, tval = resolve_time(stage, time, fname)
    ctx = ReadContext(stage=stage, file=fname, time=tc, mpu=meters_per_unit(stage, fname), up=up_axis(stage, fname))
    for i, (prim_path, asset, ext) in enumerate(unreadable):
        # one warning for the first such arc, the others listed in Scene.ignored (--explain) only
        ctx.ignore(prim_path, f"{ext} layer",
                   f"@{os.path.basename(asset)}@ cannot be read by this USD build (no file-format plugin for "
                   f".{ext}); what it defines (e.g. MaterialX materials) is missing and displayColor is used"
                   + (f" ({len(unreadable)} such arcs, all listed by --explain)" if i == 0 and len(unreadable) > 1
                      else ""), warn=i == 0)
    for site, msg in broken:
        ctx.ignore(site or "/", "composition error", msg, cause=composition_cause(msg))
    check_stage(ctx, strict=strict)
    got = walk_stage(ctx)
    rs = read_settings(ctx, got.render_settings)

    cam_prim = None
    if camera is not None:
        if not Sdf.Path.IsValidPathString(camera) or not Sdf.Path(camera).IsAbsolutePath():
            raise SceneError(f"camera must be an absolute prim path, got {camera!r}", file=fname)
        cam_prim = stage.GetPrimAtPath(camera)
        if not cam_prim or not cam_prim.IsValid():
            raise SceneError("camera prim not found", file=fname, prim=camera)
        if not cam_prim.IsA(UsdGeom.Camera):
            raise SceneError(f"not a camera (type {cam_prim.GetTypeName() or 'none'!r})", file=fname, prim=camera)
    elif rs.camera_path is not None:
        cam_prim = stage.GetPrimAtPath(rs.camera_path)
    elif got.cameras:
        cam_prim = got.cameras[0]

    if rs.resolution is not None:
        aspect = rs.resolution[0] / rs.resolution[1]
    elif cam_prim is not None:
        # the default film covers the aperture exactly: W * pixelAspectRatio / H = the aperture's aspect
        aspect = _camera.aperture_aspect(ctx, cam_prim) / rs.framing.pixel_aspect
    else:
        aspect = 1.0
    if width is not None and height is not None:
        w, h = int(width), int(height)
    elif width is not None:
        w, h = int(width), max(1, round(int(width) / aspect))
    elif height is not None:
        w, h = max(1, round(int(height) * aspect)), int(height)
    elif rs.resolution is not None:
        w, h = rs.resolution
    else:
        w, h = _camera.DEFAULT_WIDTH, max(1, round(_camera.DEFAULT_WIDTH / aspect))

    notes: tuple[str, ...] = ()
    if cam_prim is not None:
        cam = _camera.read_camera(ctx, cam_prim, w, h, rs.framing, mode or rs.mode)
    else:
        cam, note = _camera.automatic_camera(ctx, got.shapes, w, h, rs.framing)
        notes = (note,)

    ambient = np.sum(got.ambient, axis=0) if got.ambient else np.zeros(3)
    for extra in got.environments[1:]:  # Mitsuba renders one environment map
        ctx.ignore(extra.prim_path, "DomeLight", f"a second textured dome light is not modelled (only "
                   f"{got.environments[0].prim_path} is); ignored")
    ctx.warn_pending()
    lm = LightModel(ambient=(float(ambient[0]), float(ambient[1]), float(ambient[2])),
                    environment=got.environments[0] if got.environments else None,
                    local_viewer=rs.local_viewer, two_sided=rs.two_sided, shadows=rs.shadows, clamp=rs.clamp,
                    mode=mode or rs.mode, background=rs.background)  # type: ignore[arg-type]
    return Scene(camera=cam, shapes=tuple(got.shapes), lights=tuple(got.lights), light_model=lm, source=fname,
                 up_axis=ctx.up, meters_per_unit=ctx.mpu, time_code=tval, ignored=tuple(ctx.ignored),
                 approximations=tuple(ctx.approximations), notes=notes)  # type: ignore[arg-type]
