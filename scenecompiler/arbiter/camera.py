"""Pixel-centre camera rays of a model :class:`~scenecompiler.model.Camera`, float64 (docs/model.md §6 "Camera").

Frame: right = normalize(forward x up), up' = right x forward.  Pixel (column i, row j from the top)
of the image, offset by the data window's ``crop_offset`` (cx, cy) in a film of W x H pixels that
the screen window (xmin, ymin, xmax, ymax) covers, has its centre at
    X = xmin + (cx + i + 0.5) / W (xmax - xmin),   Y = ymax - (cy + j + 0.5) / H (ymax - ymin).
Perspective: d = normalize(X right + Y up' + forward) from the eye, starting on the near plane;
orthographic: d = forward from eye + X right + Y up' + near forward.  Validation renders a thin
lens as the pinhole at its centre, and so does the arbiter.
"""
from __future__ import annotations

import numpy as np

from ..model import Camera

__all__ = ["pixel_rays"]


def pixel_rays(camera: Camera, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(origins, unit directions), each (K, 3), of the rays through the centres of pixels (rows, cols)."""
    f = np.asarray(camera.forward, float)
    f = f / np.linalg.norm(f)
    r = np.cross(f, np.asarray(camera.up, float))
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    xmin, ymin, xmax, ymax = camera.screen_window
    W, H = camera.film
    cx, cy = camera.crop_offset
    X = xmin + (cx + np.asarray(cols, float) + 0.5) / W * (xmax - xmin)
    Y = ymax - (cy + np.asarray(rows, float) + 0.5) / H * (ymax - ymin)
    eye = np.asarray(camera.position, float)
    if camera.projection == "orthographic":
        o = eye + X[:, None] * r + Y[:, None] * u + camera.near * f
        return o, np.broadcast_to(f, o.shape).copy()
    d = X[:, None] * r + Y[:, None] * u + f
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    return eye + d * (camera.near / (d @ f))[:, None], d
