"""UsdGeom.Camera -> model.Camera, and a default camera when the stage has none (docs/model.md §4).

A USD camera looks along its local -Z with +Y up.  Lens and filmback values
are in tenths of a scene unit (``GfCamera::APERTURE_UNIT`` /
``FOCAL_LENGTH_UNIT`` = 0.1; "mm" when the scene unit is cm).

- Perspective: fov_x = 2 atan(horizontalAperture / (2 focalLength)), the
  full horizontal angle; the film is fitted **horizontally**: the horizontal
  aperture always spans the image width and the vertical field of view
  follows from the resolution's aspect (verticalAperture only chooses the
  default aspect when no resolution is given anywhere).
- Orthographic: ortho_width = horizontalAperture * 0.1 * metersPerUnit
  (metres), ortho_height = ortho_width / (width / height) (horizontal fit).
- clippingRange (near, far) in metres; near > 0 and far > near required.
- horizontalApertureOffset / verticalApertureOffset, fStop (depth of field)
  and shutter are not modelled (noted when authored with non-default values).

Default camera (no UsdGeom.Camera chosen or found): a perspective camera with
fov_x 40 degrees framing the bounding sphere of all shapes from a 3/4 view,
eye direction (from the centre) (0.5, 0.5, 1) normalised for a Y-up stage
and the same direction rotated to Z-up, (0.5, -1, 0.5), for a Z-up stage;
up = the stage's up axis.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from pxr import Usd, UsdGeom

from ..model import Camera, Rectangle, Sphere, TriangleMesh
from .stage import ReadContext

DEFAULT_WIDTH = 256
DEFAULT_FOV = 40.0
APERTURE_UNIT = 0.1


def aperture_aspect(ctx: ReadContext, prim: Usd.Prim) -> float:
    cam = UsdGeom.Camera(prim)
    h = float(ctx.get(prim, cam.GetHorizontalApertureAttr()))
    v = float(ctx.get(prim, cam.GetVerticalApertureAttr()))
    return h / v if h > 0 and v > 0 else 1.0


def read_camera(ctx: ReadContext, prim: Usd.Prim, width: int, height: int) -> Camera:
    """The camera prim at the context time, for a film of width x height pixels."""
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
    hap_attr = cam.GetHorizontalApertureAttr()
    hap = float(ctx.get(prim, hap_attr))
    if hap <= 0:
        raise ctx.error(f"horizontalAperture must be > 0, got {hap:g}", prim, hap_attr.GetName())
    clip = ctx.get(prim, cam.GetClippingRangeAttr())
    near, far = float(clip[0]) * ctx.mpu, float(clip[1]) * ctx.mpu
    if not (near > 0 and far > near):
        raise ctx.error(f"clippingRange must satisfy 0 < near < far, got ({clip[0]:g}, {clip[1]:g})",
                        prim, "clippingRange")
    for name, neutral in (("horizontalApertureOffset", 0.0), ("verticalApertureOffset", 0.0), ("fStop", 0.0)):
        a = prim.GetAttribute(name)
        if a and a.HasAuthoredValue() and float(ctx.get(prim, a)) != neutral:
            ctx.ignore(prim, name, "not modelled (pinhole camera, centred film)", warn=False)
    common = dict(position=_t(eye), forward=_t(fwd), up=_t(up), near=near, far=far, width=width, height=height,
                  prim_path=str(prim.GetPath()))
    if proj == UsdGeom.Tokens.orthographic:
        ow = hap * APERTURE_UNIT * ctx.mpu
        return Camera(projection="orthographic", ortho_width=ow, ortho_height=ow * height / width, **common)
    f_attr = cam.GetFocalLengthAttr()
    f = float(ctx.get(prim, f_attr))
    if f <= 0:
        raise ctx.error(f"focalLength must be > 0, got {f:g}", prim, f_attr.GetName())
    fov_x = math.degrees(2.0 * math.atan(hap / (2.0 * f)))
    return Camera(projection="perspective", fov_x=fov_x, **common)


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


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _t(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
