"""Per-pixel primary rays of a :class:`~scenecompiler.model.Camera`, in float64.

The rays are the ones Mitsuba 3's ``perspective`` / ``orthographic`` sensors
generate for a camera built with ``to_world = look_at(position, position +
forward, up)`` (and, for the orthographic sensor, a scale),
``fov_axis = 'x'``, a ``box`` reconstruction filter and the ``stratified``
sampler with ``jitter = False``; ``tests/reference/test_reference.py`` checks them
against Mitsuba's ``aov`` integrator (hit positions).

Film conventions (Mitsuba's):
    pixel (x, y) has x growing to the right of the image and y growing
    downwards (row 0 is the top row); a sample at offset (u, v) inside the
    pixel has film coordinates ``s = ((x + u) / W, (y + v) / H)`` in [0, 1]^2.
    At 1 spp the stratified sampler without jitter gives u = v = 0.5 (the
    pixel centre); at spp = N^2 it gives the N x N stratum centres
    ((i + 0.5) / N, (j + 0.5) / N) in a per-pixel permuted order, which does
    not matter once the samples are averaged.

Camera frame: ``right = normalize(forward x up)``, ``up' = right x forward``
(Mitsuba's look_at uses left = up x forward; its film x runs along -left).

Screen window (docs/model.md §6 "Camera"): the model camera's
``screen_window`` (xmin, ymin, xmax, ymax) is what the whole film of
``film`` = (W, H) pixels covers, x along right, y along up'; the image is the
width x height block of that film starting at ``crop_offset`` = (cx, cy)
(USD's data window).  An image film coordinate s maps to the window point
    X = xmin + (cx + s_x width) / W (xmax - xmin)
    Y = ymax - (cy + s_y height) / H (ymax - ymin)
(row 0 at the top, so Y falls as s_y grows).  Nothing here assumes a
centred window, square pixels or an uncropped film: lens shift, non-square
pixels and crops are the same two lines.

Perspective (the window on the image plane at distance 1):
    d = normalize(X right + Y up' + forward)
    The ray starts on the near plane, o = eye + d * near / (d . forward), and
    ends on the far plane, t_max = (far - near) / (d . forward), as in
    Mitsuba.

Orthographic (the window in metres on the camera's plane):
    o = eye + X right + Y up' + near forward,  d = forward,  t_max = far - near.

A thin lens (``aperture_radius`` > 0) is not traced here: the deterministic
validation renders it as the pinhole at the lens centre (docs/model.md §6).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..util.errors import SceneError
from ..model import Camera


@dataclass(frozen=True)
class Rays:
    """A batch of rays: ``origins``/``directions`` (..., 3), ``t_max`` (...).

    ``directions`` are unit vectors; a hit counts for t in (0, t_max].
    """

    origins: np.ndarray
    directions: np.ndarray
    t_max: np.ndarray


def camera_frame(camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up', forward) unit vectors of ``camera`` (see module docstring)."""
    fwd = np.asarray(camera.forward, np.float64)
    up = np.asarray(camera.up, np.float64)
    nf = np.linalg.norm(fwd)
    if not np.isfinite(nf) or nf == 0.0:
        raise SceneError(f"camera forward vector {tuple(camera.forward)} has no direction", prim=camera.prim_path)
    fwd = fwd / nf
    right = np.cross(fwd, up)
    nr = np.linalg.norm(right)
    if not np.isfinite(nr) or nr < 1e-12:
        raise SceneError(f"camera up vector {tuple(camera.up)} is parallel to forward {tuple(camera.forward)}",
                         prim=camera.prim_path)
    right = right / nr
    up2 = np.cross(right, fwd)
    return right, up2, fwd


def stratum_offsets(spp: int) -> np.ndarray:
    """(spp, 2) sub-pixel offsets (u, v): the N x N stratum centres, spp = N^2."""
    n = int(round(math.sqrt(spp))) if spp > 0 else 0
    if spp < 1 or n * n != spp:
        raise SceneError(f"spp = {spp} is not a perfect square: the stratified sampler uses an N x N grid "
                         "(1, 4, 9, 16, ...)")
    c = (np.arange(n, dtype=np.float64) + 0.5) / n
    u, v = np.meshgrid(c, c, indexing="xy")
    return np.stack([u.ravel(), v.ravel()], axis=-1)


def film_samples(camera: Camera, spp: int = 1) -> np.ndarray:
    """(H, W, spp, 2) film coordinates s = ((x + u) / W, (y + v) / H)."""
    w, h = int(camera.width), int(camera.height)
    if w < 1 or h < 1:
        raise SceneError(f"camera resolution {w}x{h} is empty", prim=camera.prim_path)
    off = stratum_offsets(spp)
    ys, xs = np.meshgrid(np.arange(h, dtype=np.float64), np.arange(w, dtype=np.float64), indexing="ij")
    sx = (xs[..., None] + off[None, None, :, 0]) / w
    sy = (ys[..., None] + off[None, None, :, 1]) / h
    return np.stack([sx, sy], axis=-1)


def window_points(camera: Camera, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X, Y) screen-window coordinates, each (..., 1), of image film coordinates ``samples`` (..., 2)."""
    x0, y0, x1, y1 = (float(v) for v in camera.screen_window)
    if not (x1 > x0 and y1 > y0) or not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        raise SceneError(f"camera screen window {(x0, y0, x1, y1)} is empty", prim=camera.prim_path)
    fw, fh = (int(v) for v in camera.film)
    cx, cy = (int(v) for v in camera.crop_offset)
    s = np.asarray(samples, np.float64)
    fx = (cx + s[..., 0:1] * int(camera.width)) / fw     # 0 left edge .. 1 right edge of the whole film
    fy = (cy + s[..., 1:2] * int(camera.height)) / fh    # 0 top edge .. 1 bottom edge
    return x0 + fx * (x1 - x0), y1 - fy * (y1 - y0)


def rays_from_film(camera: Camera, samples: np.ndarray) -> Rays:
    """Rays for image film coordinates ``samples`` (..., 2) in [0, 1]^2 (module docstring)."""
    right, up, fwd = camera_frame(camera)
    X, Y = window_points(camera, samples)
    eye = np.asarray(camera.position, np.float64)
    near, far = float(camera.near), float(camera.far)
    if camera.projection == "perspective":
        if camera.window is None and not (0.0 < camera.fov_x < 180.0):
            raise SceneError(f"perspective fov_x = {camera.fov_x} degrees is outside (0, 180)", prim=camera.prim_path)
        d = X * right + Y * up + fwd
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        cos = d @ fwd
        o = eye + d * (near / cos)[..., None]
        tmax = (far - near) / cos
    elif camera.projection == "orthographic":
        if camera.window is None and not (camera.ortho_width > 0 and camera.ortho_height > 0):
            raise SceneError(f"orthographic size {camera.ortho_width} x {camera.ortho_height} is not positive",
                             prim=camera.prim_path)
        o = eye + X * right + Y * up + near * fwd
        d = np.broadcast_to(fwd, o.shape).copy()
        tmax = np.full(o.shape[:-1], far - near)
    else:
        raise SceneError(f"unknown camera projection {camera.projection!r}", prim=camera.prim_path)
    return Rays(origins=o, directions=d, t_max=tmax)


def camera_rays(camera: Camera, spp: int = 1) -> Rays:
    """Primary rays of every pixel and stratum: arrays shaped (H, W, spp, 3) / (H, W, spp)."""
    return rays_from_film(camera, film_samples(camera, spp))


def eye_vectors(camera: Camera, points: np.ndarray, *, local: bool) -> np.ndarray:
    """Unit vectors E from ``points`` (K, 3) toward the eye (docs/model.md §1).

    local=True: E = normalize(camera.position - p) (for either projection,
    the OpenGL local viewer); local=False: E = -forward everywhere.  A point
    exactly at the eye gets E = -forward.
    """
    _, _, fwd = camera_frame(camera)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if not local:
        return np.broadcast_to(-fwd, p.shape).copy()
    e = np.asarray(camera.position, np.float64) - p
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(n > 0, e / np.where(n > 0, n, 1.0), -fwd)
    return out


def view_vectors(camera: Camera, points: np.ndarray) -> np.ndarray:
    """The true direction back along the primary ray (physical mode's wo).

    Perspective: normalize(camera.position - p); orthographic: -forward.
    """
    return eye_vectors(camera, points, local=camera.projection == "perspective")
