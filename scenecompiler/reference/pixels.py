"""Which pixels a pixel-centre reference stands for: the silhouettes of a scene (numpy, float64).

- :func:`silhouettes` -- (H, W) bool: pixels whose sub-pixel samples see different things (a shape
  edge, a light's outline, the sky behind an object, two faces of a flat-shaded mesh at a crease).

A box-filtered render averages each pixel over its area, the reference is evaluated at pixel
centres: on a silhouette they differ by the contrast of the edge, which no noise explains (and inside
a surface by the radiance's variation across the pixel).  The statistical check of docs/model.md §5
renders its passes through the pixel centres (``scenecompiler.mitsuba.passes.centre_pass``) and still
leaves silhouette pixels out, where float32 and float64 rays grazing an outline may hit different
shapes (they are compared deterministically, at pixel centres, by the delta-light validation and the
analytic reference's 1% silhouette rule).
"""
from __future__ import annotations

import numpy as np

from ..model import Scene, TriangleMesh
from . import area
from .camera import rays_from_film
from .caster import DEFAULT_MAX_TESTS, cast
from .image import _block_size, _run_blocks

__all__ = ["silhouettes", "PROBE_OFFSETS"]

#: Two flat faces whose unit normals' dot product is below 1 - this meet at a crease (float64 rounding of
#: coplanar triangles' normals is ~1e-16).
CREASE_EPS = 1e-9

#: Sub-pixel probe positions (u, v): the centre and the four quarter points.
PROBE_OFFSETS = np.array([[0.5, 0.5], [0.0625, 0.0625], [0.9375, 0.0625], [0.0625, 0.9375], [0.9375, 0.9375]])


def silhouettes(scene: Scene, *, offsets: np.ndarray = PROBE_OFFSETS, max_tests: int = DEFAULT_MAX_TESTS) -> np.ndarray:
    """(H, W) bool: True where the probes of a pixel see different things.

    A probe sees the side (front or back) of the first shape its camera ray hits, -2 where an extended
    source's surface is in front (physical mode: area lights are seen), or -1 for nothing (background
    or dome): an open surface seen from both sides within one pixel is a silhouette too, and so is a
    crease of a flat-shaded mesh (probes on one side of one mesh whose face normals differ).
    """
    cam = scene.camera
    w, h = int(cam.width), int(cam.height)
    out = np.zeros((h, w), bool)
    # per-pixel work only, so blocks of rows on the reference's threads change no value
    rows = max(1, _block_size(w * h * len(offsets), w * len(offsets)) // (w * len(offsets)))

    def block(y0: int) -> None:
        y1 = min(h, y0 + rows)
        out[y0:y1] = _rows(scene, offsets, max_tests, y0, y1)

    _run_blocks(block, list(range(0, h, rows)))
    return out


def _rows(scene: Scene, offsets: np.ndarray, max_tests: int, y0: int, y1: int) -> np.ndarray:
    """:func:`silhouettes` of the rows y0 .. y1 - 1."""
    cam = scene.camera
    w = int(cam.width)
    h = y1 - y0
    ys, xs = np.meshgrid(np.arange(y0, y1, dtype=np.float64), np.arange(w, dtype=np.float64), indexing="ij")
    s = np.stack([(xs[..., None] + offsets[None, None, :, 0]) / w,
                  (ys[..., None] + offsets[None, None, :, 1]) / int(cam.height)], -1)
    rays = rays_from_film(cam, s)
    o, d, tmax = rays.origins.reshape(-1, 3), rays.directions.reshape(-1, 3), rays.t_max.reshape(-1)
    hits = cast(scene, o, d, t_min=0.0, t_max=tmax, max_tests=max_tests)
    front = np.einsum("ki,ki->k", hits.geometric_normal, d) < 0.0
    seen = np.where(hits.hit, 2 * hits.shape_index + front, -1)
    srcs = area.sources(scene) if scene.light_model.mode == "physical" else []
    if srcs:
        t_src, _ = area.camera_hits(srcs, o, d, tmax)
        seen[t_src < hits.t] = -2
    seen = seen.reshape(h, w, len(offsets))
    edge = np.any(seen != seen[..., :1], axis=-1)
    # A crease of a flat-shaded mesh (a cube's edge): the probes see one shape from one side, but two
    # faces of different normals, so the pixel's area average mixes two shadings that its centre
    # does not; a crease is as much an edge as a silhouette (coplanar triangles are not one).
    flat = np.array([isinstance(sh, TriangleMesh) and sh.normals is None for sh in scene.shapes] + [False])
    n = hits.geometric_normal.reshape(h, w, len(offsets), 3)
    on_flat = flat[np.where(hits.hit, hits.shape_index, -1)].reshape(h, w, len(offsets))
    with np.errstate(invalid="ignore"):
        turn = np.einsum("hwki,hwi->hwk", n, n[..., 0, :]) < 1.0 - CREASE_EPS
    crease = np.any(on_flat & on_flat[..., :1] & turn, axis=-1)
    return edge | crease
