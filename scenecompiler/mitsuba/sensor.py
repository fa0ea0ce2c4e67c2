"""The model camera -> Mitsuba's sensor, film and sampler (docs/model.md §6 "Camera", §5).

- :func:`sensor_dict` -- ``perspective`` / ``thinlens`` / ``orthographic`` with its ``hdrfilm``.
- :func:`sampler_dict` -- the one sampler rule of every render.
- :func:`look_at`, :func:`look_at_matrix` -- the camera-to-world frame.

Conventions: Mitsuba sensors look along +Z of ``to_world``; ``look_at``
builds it from the model camera's position/forward/up.  The film uses a box
filter and, for square sample counts, a stratified sampler without jitter, so
a deterministic 1 spp render samples pixel centres exactly as the float64 reference does
(docs/model.md §2: "a pixel's value is I at the first surface hit by the ray
through the pixel").
"""
from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from ..model import Camera
from .values import to_transform


def look_at_matrix(position, forward, up) -> np.ndarray:
    """The 4 x 4 float64 camera-to-world matrix of Mitsuba's ``look_at(origin, origin + forward, up)``:
    columns (left, up', dir, origin) with dir = forward / |forward|, left = normalize(up x dir),
    up' = dir x left (Mitsuba's sensors look along +Z; film x runs along -left)."""
    p = np.asarray(position, dtype=np.float64)
    f = np.asarray(forward, dtype=np.float64)
    f = f / np.linalg.norm(f)
    left = np.cross(np.asarray(up, dtype=np.float64), f)
    left = left / np.linalg.norm(left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, np.cross(f, left), f, p
    return m


def look_at(position, forward, up):
    """:func:`look_at_matrix` as a Mitsuba transform, each entry rounded to float32 once.

    Not ``ScalarTransform4f().look_at(origin, origin + forward, up)``: that forms origin + forward in
    float32 and subtracts origin again, so the view direction is off by up to ulp(|origin|) / |forward|
    (6.7e-7 rad, 1.4e-4 pixel, for a camera 150 m from the origin: the 4096-light bench), and the float64
    reference's camera rays (docs/model.md §6 "Camera") hit points up to 0.3 mm away on a floor seen at
    grazing incidence; rounding the float64 frame gives directions within an ulp (6e-8)."""
    return to_transform(look_at_matrix(position, forward, up))


def sampler_dict(spp: int, seed: int = 0, monte_carlo: bool = False) -> dict:
    """The one sampler rule (docs/model.md §5).  A deterministic render (classic, and physical
    validation's delta lights): stratified without jitter for square ``spp`` (the stratum centres the
    reference samples), else independent.  ``monte_carlo`` (every estimate that is averaged: ``render``
    and ``compile`` in physical mode, validation's Monte Carlo part): ``independent``, the sampler
    whose image mean is unbiased at every spp (tests/validation/test_sampler_bias.py).  Mitsuba's jittered
    ``stratified`` correlates the dimensions of a path (pixel position, light choice, BSDF and light
    samples): on scenes_usd/lecture/14_physical.usda with ``path`` its image mean is -2.1% at 4 spp,
    +0.59% at 16, +0.07% at 64 off an independent 2,048 spp render, with Mitsuba's own ``diffuse``
    and ``point`` too; an unjittered one puts every random choice on fixed strata."""
    if monte_carlo:
        return {"type": "independent", "sample_count": spp, "seed": seed}
    root = int(round(math.sqrt(spp)))
    if root * root == spp:
        return {"type": "stratified", "sample_count": spp, "jitter": False, "seed": seed}
    return {"type": "independent", "sample_count": spp, "seed": seed}


def sensor_dict(camera: Camera, spp: int = 1, seed: int = 0, extra_film: Optional[dict] = None,
                monte_carlo: bool = False, thin_lens: bool = False) -> dict:
    """Mitsuba sensor for ``camera``'s screen window (xmin, ymin, xmax, ymax) on its film (W, H)
    (docs/model.md §6 "Camera").

    Perspective: fov = 2 atan((xmax - xmin) / 2) on the x axis and Mitsuba's principal point offset
    for the window's centre, in fractions of the film: principal_point_offset_x = centre_x / (xmax - xmin)
    (positive: the view moves right) and principal_point_offset_y = -centre_y / (ymax - ymin) (Mitsuba's
    positive y offset moves the view down); square pixels required (the USD reader guarantees them).
    ``thin_lens`` and a camera with ``aperture_radius`` > 0: Mitsuba's ``thinlens`` (aperture_radius,
    focus_distance; it has no principal point offset, so the window must be centred).  Orthographic:
    the window's size by a to_world scale (Mitsuba's orthographic sensor spans x in [-1, 1],
    y in [-1/aspect, 1/aspect] before to_world), any pixel aspect, a centred window.  A data window is
    the film's crop (crop_offset_x/y, crop_width/height): the same pixels as the uncropped render.
    """
    import mitsuba as mi
    fw, fh = camera.film
    film = {"type": "hdrfilm", "width": int(fw), "height": int(fh),
            "rfilter": {"type": "box"}, "pixel_format": "rgb", "component_format": "float32"}
    if (fw, fh) != (camera.width, camera.height) or tuple(camera.crop_offset) != (0, 0):
        film.update(crop_offset_x=int(camera.crop_offset[0]), crop_offset_y=int(camera.crop_offset[1]),
                    crop_width=int(camera.width), crop_height=int(camera.height))
    if extra_film:
        film.update(extra_film)
    to_world = look_at(camera.position, camera.forward, camera.up)
    d: dict[str, Any] = {"film": film, "sampler": sampler_dict(spp, seed, monte_carlo),
                         "near_clip": float(camera.near), "far_clip": float(camera.far)}
    x0, y0, x1, y1 = (float(v) for v in camera.screen_window)
    wx, wy = x1 - x0, y1 - y0
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    if camera.projection == "orthographic":
        if abs(cx) > 1e-12 * wx or abs(cy) > 1e-12 * wy:
            raise ValueError(f"orthographic window {camera.screen_window} is not centred (the USD reader moves "
                             "the camera instead)")
        sx = wx / 2.0
        sy = wy * (fw / fh) / 2.0
        d.update(type="orthographic", to_world=to_world @ mi.ScalarTransform4f().scale([sx, sy, 1.0]))
        return d
    if abs(wy * fw / (wx * fh) - 1.0) > 1e-9:
        raise ValueError(f"perspective window {camera.screen_window} on a {fw}x{fh} film needs non-square pixels")
    d.update(type="perspective", fov=math.degrees(2.0 * math.atan(wx / 2.0)), fov_axis="x", to_world=to_world)
    ppx, ppy = cx / wx, -cy / wy
    if thin_lens and camera.aperture_radius > 0:
        if ppx or ppy:
            raise ValueError("Mitsuba's thinlens sensor has no principal point offset")
        d.update(type="thinlens", aperture_radius=float(camera.aperture_radius),
                 focus_distance=float(camera.focus_distance))
        return d
    if ppx:
        d["principal_point_offset_x"] = ppx
    if ppy:
        d["principal_point_offset_y"] = ppy
    return d
