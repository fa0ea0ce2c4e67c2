"""UsdGeom.Camera -> model.Camera framed as UsdRender says, and a default camera (docs/model.md §6 "Camera").

A USD camera looks along its local -Z with +Y up.  Lens and filmback values
are in tenths of a scene unit (``GfCamera::APERTURE_UNIT`` /
``FOCAL_LENGTH_UNIT`` = 0.1; "mm" when the scene unit is cm).

Framing, in this order (UsdGeom.Camera and UsdRender.SettingsBase schema docs):

1. Aperture window, the film back on the image plane, x right, y up:
   [-h/2 + h_off, h/2 + h_off] x [-v/2 + v_off, v/2 + v_off] with h, v the
   horizontal/verticalAperture and h_off, v_off the
   horizontal/verticalApertureOffset (same units: the offset shifts the image
   plane, a lens shift).  Perspective: divided by focalLength (the window on
   the plane at distance 1, tangents of the view angles); orthographic:
   times 0.1 * metersPerUnit (metres).
2. Conform (``aspectRatioConformPolicy``) to the image aspect
   A = W * pixelAspectRatio / H, about the window's centre; with a = the
   window's width / height:
   expandAperture: a > A: height := width / A, else width := height * A;
   cropAperture: a > A: width := height * A, else height := width / A;
   adjustApertureWidth: width := height * A; adjustApertureHeight:
   height := width / A; adjustPixelAspectRatio: the window is kept and the
   pixel aspect becomes (width / W) / (height / H).
   (CameraUtil's Fit, Crop, MatchVertically, MatchHorizontally, DontConform.)
3. Data window (``dataWindowNDC`` = (xmin, ymin, xmax, ymax), (0, 0) the
   window's bottom-left corner, (1, 1) its top-right): the image is the
   film pixels whose centre lies in it, xmin <= (i + 0.5) / W < xmax and
   ymin <= (k + 0.5) / H < ymax (k counted from the bottom row; min
   inclusive, max exclusive, so adjacent windows tile).  Those pixels are
   exactly the pixels of the uncropped render; a window reaching outside
   [0, 1] (overscan) enlarges the film by whole pixels on both sides.
   An empty pixel set is a SceneError.

Representation limits (noted, and the model camera is what is rendered, so
validation compares like with like): Mitsuba's perspective sensor has square
pixels, so a perspective camera whose conformed window needs non-square
pixels keeps the window's width and centre and takes its height from the
image (approximated, listed by ``--explain``); orthographic cameras have any
pixel aspect.  An orthographic lens shift is recorded as a move of the
camera in its image plane (every ray is the same; the classic local
viewer's eye is then the shifted window's centre).

Depth of field (physical mode only; docs/model.md §6): fStop > 0,
focusDistance > 0 and no ``disableDepthOfField``: a thin lens of radius
focalLength / (2 fStop) (focalLength in scene units, converted to metres)
focused at focusDistance (metres).  Classic mode is the lecture's pinhole
model (a note, once).  Orthographic cameras and lens-shifted perspective
ones (Mitsuba's ``thinlens`` has no principal-point offset) stay pinholes,
with a note.

clippingRange (near, far) in metres; near > 0 and far > near required.

Default camera (no UsdGeom.Camera chosen or found): a perspective camera with
fov_x 40 degrees framing the bounding sphere of all shapes from a 3/4 view,
eye direction (from the centre) (0.5, 0.5, 1) normalised for a Y-up stage
and the same direction rotated to Z-up, (0.5, -1, 0.5), for a Z-up stage;
up = the stage's up axis.  It is announced by a warning and listed by
``--explain`` and in the report notes.
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Optional, Sequence

import numpy as np
from pxr import Usd, UsdGeom

from ..model import Camera, Rectangle, Sphere, TriangleMesh
from .context import ReadContext
from .settings import Framing

DEFAULT_WIDTH = 256
DEFAULT_FOV = 40.0
APERTURE_UNIT = 0.1
Window = tuple[float, float, float, float]


def aperture_aspect(ctx: ReadContext, prim: Usd.Prim) -> float:
    """horizontalAperture / verticalAperture (1 when either is not positive)."""
    cam = UsdGeom.Camera(prim)
    h = float(ctx.get(prim, cam.GetHorizontalApertureAttr()))
    v = float(ctx.get(prim, cam.GetVerticalApertureAttr()))
    return h / v if h > 0 and v > 0 else 1.0


def conform_window(window: Window, policy: str, image_aspect: float) -> Window:
    """``window`` (xmin, ymin, xmax, ymax) conformed to ``image_aspect`` = W * pixelAspectRatio / H by
    the UsdRender ``aspectRatioConformPolicy`` ``policy``, about its centre (module docstring, step 2)."""
    x0, y0, x1, y1 = window
    w, h = x1 - x0, y1 - y0
    a = w / h
    if policy == "expandAperture":
        grow_height = a > image_aspect
    elif policy == "cropAperture":
        grow_height = not a > image_aspect
    elif policy == "adjustApertureHeight":
        grow_height = True
    elif policy == "adjustApertureWidth":
        grow_height = False
    elif policy == "adjustPixelAspectRatio":
        return window
    else:
        raise ValueError(f"unknown aspectRatioConformPolicy {policy!r}")
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    if grow_height:  # the height follows the width (it grows or shrinks)
        h = w / image_aspect
    else:
        w = h * image_aspect
    return (cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0)


def data_window_pixels(ndc: Window, width: int, height: int) -> Optional[tuple[int, int, int, int]]:
    """(first column, first row from the top, columns, rows) of the pixels of a width x height film whose
    centres lie in ``ndc`` (module docstring, step 3); may reach outside the film (overscan).  None: empty."""
    i0 = math.ceil(ndc[0] * width - 0.5)
    i1 = math.ceil(ndc[2] * width - 0.5)       # one past the last column
    k0 = math.ceil(ndc[1] * height - 0.5)      # rows counted from the bottom
    k1 = math.ceil(ndc[3] * height - 0.5)
    if i1 <= i0 or k1 <= k0:
        return None
    return i0, height - k1, i1 - i0, k1 - k0


def frame(ctx: ReadContext, prim: Usd.Prim, window: Window, width: int, height: int, framing: Framing,
          projection: str) -> dict:
    """Model camera fields (window, film_size, crop_offset, width, height, pixel_aspect) for the aperture
    ``window`` on a width x height film (module docstring, steps 2-3)."""
    policy = framing.conform_policy
    par = framing.pixel_aspect
    win = conform_window(window, policy, width * par / height)
    wx, wy = win[2] - win[0], win[3] - win[1]
    par = (wx / width) / (wy / height)
    if projection == "perspective" and abs(par - 1.0) > 1e-9:
        cy = (win[1] + win[3]) / 2.0
        wy2 = wx * height / width
        ctx.approximate(prim, "pixelAspectRatio",
                        f"pixel aspect {par:.6g} ({policy}): Mitsuba's perspective sensor has square pixels; the "
                        f"window keeps its width, its height is {wy2:.6g} instead of {wy:.6g} (tangent units)")
        win, par = (win[0], cy - wy2 / 2.0, win[2], cy + wy2 / 2.0), 1.0
    px = data_window_pixels(framing.data_window, width, height)
    if px is None:
        raise ctx.error(f"dataWindowNDC {framing.data_window} contains no pixel centre of the {width}x{height} image",
                        framing.source or "/", "dataWindowNDC")
    i0, j0, cw, ch = px
    if (i0, j0, cw, ch) == (0, 0, width, height):
        return dict(window=win, film_size=None, crop_offset=(0, 0), width=width, height=height, pixel_aspect=par)
    # overscan: whole pixels added on both sides keep the window's centre and pixel size
    pad_x = max(0, -i0, i0 + cw - width)
    pad_y = max(0, -j0, j0 + ch - height)
    pw, ph = (win[2] - win[0]) / width, (win[3] - win[1]) / height
    win = (win[0] - pad_x * pw, win[1] - pad_y * ph, win[2] + pad_x * pw, win[3] + pad_y * ph)
    return dict(window=win, film_size=(width + 2 * pad_x, height + 2 * pad_y), crop_offset=(i0 + pad_x, j0 + pad_y),
                width=cw, height=ch, pixel_aspect=par)


def read_camera(ctx: ReadContext, prim: Usd.Prim, width: int, height: int, framing: Framing = Framing(),
                mode: str = "classic") -> Camera:
    """The camera prim at the context time, framed on a width x height film (module docstring)."""
    cam = UsdGeom.Camera(prim)
    if not cam:
        raise ctx.error(f"not a UsdGeom.Camera (type {prim.GetTypeName() or 'none'!r})", prim)
    M = ctx.world(prim)
    eye = M[:3, 3]
    fwd = _unit(M[:3, :3] @ np.array([0.0, 0.0, -1.0]))
    up = M[:3, :3] @ np.array([0.0, 1.0, 0.0])
    up = _unit(up - np.dot(up, fwd) * fwd)
    if not (np.all(np.isfinite(fwd)) and np.all(np.isfinite(up))) or np.linalg.norm(fwd) == 0:
        raise ctx.error("camera transform is singular", prim, "xformOpOrder")
    proj = ctx.get(prim, cam.GetProjectionAttr())
    # UsdGeom's allowedTokens: a mistyped one ("Orthographic", "fisheye") was rendered as perspective
    if proj not in (UsdGeom.Tokens.perspective, UsdGeom.Tokens.orthographic):
        raise ctx.error(f"projection must be perspective or orthographic, got {proj!r}", prim, "projection")
    ap = {}
    for attr in (cam.GetHorizontalApertureAttr(), cam.GetVerticalApertureAttr()):
        ap[attr.GetName()] = v = float(ctx.get(prim, attr))
        if v <= 0:
            raise ctx.error(f"{attr.GetName()} must be > 0, got {v:g}", prim, attr.GetName())
    hap, vap = ap["horizontalAperture"], ap["verticalAperture"]
    hoff = float(ctx.get(prim, cam.GetHorizontalApertureOffsetAttr()))
    voff = float(ctx.get(prim, cam.GetVerticalApertureOffsetAttr()))
    clip = ctx.get(prim, cam.GetClippingRangeAttr())
    near, far = float(clip[0]) * ctx.mpu, float(clip[1]) * ctx.mpu
    if not (near > 0 and far > near):
        raise ctx.error(f"clippingRange must satisfy 0 < near < far, got ({clip[0]:g}, {clip[1]:g})",
                        prim, "clippingRange")
    ortho = proj == UsdGeom.Tokens.orthographic
    if ortho:
        scale = APERTURE_UNIT * ctx.mpu
    else:
        f_attr = cam.GetFocalLengthAttr()
        f = float(ctx.get(prim, f_attr))
        if f <= 0:
            raise ctx.error(f"focalLength must be > 0, got {f:g}", prim, f_attr.GetName())
        scale = 1.0 / f
    window = ((-hap / 2 + hoff) * scale, (-vap / 2 + voff) * scale, (hap / 2 + hoff) * scale, (vap / 2 + voff) * scale)
    right = np.cross(fwd, up)
    if ortho and (hoff or voff):
        # an orthographic lens shift is a move in the image plane (module docstring)
        eye = eye + right * (hoff * scale) + up * (voff * scale)
        window = (-hap / 2 * scale, -vap / 2 * scale, hap / 2 * scale, vap / 2 * scale)
    fields = frame(ctx, prim, window, width, height, framing, "orthographic" if ortho else "perspective")
    x0, y0, x1, y1 = fields["window"]
    if fields["film_size"] is None and x0 == -x1 and y0 == -y1:
        # centred and uncropped: the model's implicit window (fov_x or the orthographic size) says the same,
        # and a copy of the camera with another film size (dataclasses.replace) keeps today's meaning
        fields["window"] = None
    common = dict(position=_t(eye), forward=_t(fwd), up=_t(up), near=near, far=far,
                  prim_path=str(prim.GetPath()), conform_policy=framing.conform_policy, **fields)
    if ortho:
        _lens(ctx, prim, cam, framing, mode, None)
        return Camera(projection="orthographic", ortho_width=x1 - x0, ortho_height=y1 - y0, **common)
    radius, focus = _lens(ctx, prim, cam, framing, mode, f * APERTURE_UNIT * ctx.mpu)
    if radius and abs(x0 + x1) + abs(y0 + y1) > 1e-12 * (x1 - x0):
        ctx.approximate(prim, "fStop", "depth of field with a lens shift (horizontal/verticalApertureOffset): "
                        "Mitsuba's thinlens sensor has no principal-point offset; rendered as a pinhole")
        radius, focus = 0.0, 0.0
    fov_x = math.degrees(2.0 * math.atan((x1 - x0) / 2.0))
    return Camera(projection="perspective", fov_x=fov_x, aperture_radius=radius, focus_distance=focus, **common)


def _lens(ctx: ReadContext, prim: Usd.Prim, cam: UsdGeom.Camera, framing: Framing, mode: str,
          focal_m: Optional[float]) -> tuple[float, float]:
    """(aperture radius, focus distance) in metres of the thin lens, (0, 0) for a pinhole (module docstring)."""
    f_stop = float(ctx.get(prim, cam.GetFStopAttr()))
    if not f_stop > 0:
        return 0.0, 0.0
    focus = float(ctx.get(prim, cam.GetFocusDistanceAttr())) * ctx.mpu
    if framing.disable_dof:
        ctx.ignore(prim, "fStop", "depth of field off (disableDepthOfField): pinhole", warn=False)
        return 0.0, 0.0
    if mode != "physical":
        ctx.ignore(prim, "fStop", f"fStop {f_stop:g}: classic mode renders the lecture's pinhole camera "
                   "(depth of field only in physical mode)", warn=True)
        return 0.0, 0.0
    if focal_m is None:
        ctx.ignore(prim, "fStop", "an orthographic camera has no depth of field here: pinhole", warn=False)
        return 0.0, 0.0
    if not focus > 0:
        ctx.ignore(prim, "focusDistance", f"fStop {f_stop:g} with focusDistance {focus:g}: no focus plane, pinhole",
                   warn=True)
        return 0.0, 0.0
    return focal_m / (2.0 * f_stop), focus


def scene_bounds(shapes: Sequence) -> Optional[tuple[np.ndarray, np.ndarray]]:
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for s in shapes:
        if isinstance(s, TriangleMesh):
            if s.positions.shape[0] == 0:
                continue
            P = s.positions  # per column: numpy's axis-0 reduction of an (N, 3) array is ~15x slower
            lo = np.minimum(lo, [P[:, k].min() for k in range(3)])
            hi = np.maximum(hi, [P[:, k].max() for k in range(3)])
        elif isinstance(s, Sphere):
            c = np.array(s.center)
            lo = np.minimum(lo, c - s.radius)
            hi = np.maximum(hi, c + s.radius)
        elif isinstance(s, Rectangle):
            c, u, v = np.array(s.center), np.array(s.u), np.array(s.v)
            pts = np.array([c + a * u + b * v for a in (-1, 1) for b in (-1, 1)])
            lo = np.minimum(lo, pts.min(axis=0))
            hi = np.maximum(hi, pts.max(axis=0))
        else:  # Disk
            c = np.array(s.center)
            lo = np.minimum(lo, c - s.radius)
            hi = np.maximum(hi, c + s.radius)
    if not np.all(np.isfinite(lo)):
        return None
    return lo, hi


def default_camera(shapes: Sequence, up_axis: str, width: int, height: int) -> Camera:
    """A 3/4 view framing the shapes' bounding sphere (see the module docstring)."""
    b = scene_bounds(shapes)
    lo, hi = b if b is not None else (np.full(3, -1.0), np.full(3, 1.0))
    centre = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
    if up_axis == "Z":
        offset, up = np.array([0.5, -1.0, 0.5]), np.array([0.0, 0.0, 1.0])
    else:
        offset, up = np.array([0.5, 0.5, 1.0]), np.array([0.0, 1.0, 0.0])
    offset = offset / np.linalg.norm(offset)
    fov_x = DEFAULT_FOV
    half_x = math.radians(fov_x) / 2.0
    half_y = math.atan(math.tan(half_x) * height / width)
    dist = radius / math.sin(min(half_x, half_y)) * 1.05
    eye = centre + dist * offset
    fwd = -offset
    up = _unit(up - np.dot(up, fwd) * fwd)
    return Camera(position=_t(eye), forward=_t(fwd), up=_t(up), projection="perspective", fov_x=fov_x,
                  near=max(dist - 2.0 * radius, dist * 1e-3), far=(dist + radius) * 2.0, width=width,
                  height=height, prim_path=None)


def automatic_camera(ctx: ReadContext, shapes: Sequence, width: int, height: int,
                     framing: Framing = Framing()) -> tuple[Camera, str]:
    """:func:`default_camera` for a stage without a camera and the note that states it (Scene.notes:
    ``--explain`` and the report), announced by a warning; the data window applies to it as to any camera."""
    cam = default_camera(shapes, ctx.up, width, height)
    e, f = cam.position, cam.forward
    note = (f"no UsdGeom.Camera: automatic perspective camera, fov_x {cam.fov_x:g} degrees, "
            f"eye ({e[0]:.4g}, {e[1]:.4g}, {e[2]:.4g}) looking along ({f[0]:.3g}, {f[1]:.3g}, {f[2]:.3g}), "
            "framing the bounding sphere of all shapes")
    warnings.warn(f"{ctx.file}: no UsdGeom.Camera: rendering through an automatic camera (fov_x {cam.fov_x:g} "
                  "degrees, a 3/4 view of the whole scene; --explain shows it)", stacklevel=3)
    if framing.data_window != Framing().data_window or framing.pixel_aspect != 1.0:
        f2 = Framing(conform_policy="adjustApertureHeight", pixel_aspect=framing.pixel_aspect,
                     data_window=framing.data_window, source=framing.source)
        cam = dataclasses.replace(cam, **frame(ctx, "/", cam.screen_window, width, height, f2, "perspective"))
    return cam, note


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _t(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
