"""Exact light culling for ``phong_local``: a uniform 3D grid of per-cell light lists (numpy, host side).

Linear, quadratic and smooth attenuation are exactly 0 for d >= r
(docs/model.md §2), and a spot is exactly 0 where -L.A_s < cos(theta).  A
light can therefore be skipped wherever it provably contributes 0, and the
image does not change by a single bit (a skipped light adds +0).  The grid
covers the bounds of those lights (clipped to the scene's bounding box,
where every shading point lies); each cell lists, in ascending order, the
lights of a group whose sphere of radius r (and, for spots with a cone,
whose cone) reaches the cell.  The kernel finds a shading point's cell and
loops over that list only (:mod:`phong_plugin.light_loop`).

Exactness margins (the kernel computes in float32): a light is listed for a
cell when its sphere, grown by ``REL_MARGIN`` * r plus an absolute margin of
``ABS_MARGIN`` x the scene's coordinate magnitude, meets the cell grown by
the same absolute margin plus ``CELL_MARGIN`` x the cell size (a point on a
cell face may be assigned to either neighbour by float32 rounding).  Only
beyond these margins, where float32's d/r >= 1 for certain, is a light left
out.  The cone test is conservative the same way: a cell is outside a cone
when the angle from the axis to the cell's bounding sphere exceeds theta and
its cosine is below cos(theta) - ``COS_MARGIN``.

Cell size: a quarter of the bounded lights' median radius (``CELLS_PER_RADIUS``),
larger where that grid would have more than ``MAX_CELLS`` cells or its build
would test more than ``MAX_CANDIDATES`` (light, cell) pairs.  Finer cells
list fewer lights that do not reach a point: the bench scene
(:mod:`scenecompiler.bench.lights`, 256x160) renders 1-7% faster at r/4 than at
r/2 from 8 to 4096 lights (medians of 15 interleaved renders); the build,
linear in the pairs, is the price (2048 lights: 49 ms against 24 ms).

The layout on the device: ``offsets`` (cells + 1) and ``indices`` per group,
cell c's lights being indices[offsets[c]:offsets[c + 1]] (indices into the
group's table).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Grid", "build_grid", "REL_MARGIN", "ABS_MARGIN", "CELL_MARGIN", "COS_MARGIN", "MAX_CELLS"]

REL_MARGIN = 1e-4
ABS_MARGIN = 1e-5
CELL_MARGIN = 1e-3
COS_MARGIN = 1e-4
#: Upper bound on the number of cells (memory: 4 bytes per cell and group for the offsets).
MAX_CELLS = 1 << 18
#: Cells per bounded-light radius (median) along each axis, at most: a cell of r/4 lists ~1.5x the
#: lights that reach a point of it, one of r/2 ~2.5x (a light's sphere grown by a cell's diagonal).
CELLS_PER_RADIUS = 4.0
#: Upper bound on the (light, cell) pairs the build examines, the host cost of the grid: where the
#: finest grid would examine more, the cells grow (1.25x a step) until it examines fewer.
MAX_CANDIDATES = 1 << 19


@dataclass
class Grid:
    """A uniform grid: origin, cell size, dims, and per bounded group the CSR light lists."""

    origin: np.ndarray            # (3,) float64
    cell: np.ndarray              # (3,) float64 cell size
    dims: tuple[int, int, int]
    lists: dict[int, tuple[np.ndarray, np.ndarray]]   # group number -> (offsets, indices), uint32

    @property
    def cells(self) -> int:
        return self.dims[0] * self.dims[1] * self.dims[2]

    def cell_of(self, p: np.ndarray) -> np.ndarray:
        """Flat cell index of points p (K, 3), -1 outside (float64; for tests and the host side)."""
        q = np.floor((p - self.origin) / self.cell).astype(np.int64)
        d = np.array(self.dims)
        inside = np.all((q >= 0) & (q < d), axis=-1)
        q = np.clip(q, 0, d - 1)
        flat = q[:, 0] + d[0] * (q[:, 1] + d[1] * q[:, 2])
        return np.where(inside, flat, -1)


def _cone_keeps(apex, axis, theta, cos_cut, centres, rad: float) -> np.ndarray:
    """Cells (bounding spheres: centres (K, 3), radius ``rad``) that may meet the cones (apex, axis,
    theta = arccos(cos_cut)), per row."""
    v = centres - apex
    dist = np.sqrt(np.einsum("ij,ij->i", v, v))
    near = dist <= rad * (1.0 + 1e-6)
    safe = np.where(near, 1.0, dist)
    cos_b = np.einsum("ij,ij->i", v, axis) / safe
    beta = np.arccos(np.clip(cos_b, -1.0, 1.0))
    gamma = np.arcsin(np.clip(rad / safe, 0.0, 1.0))
    ang = beta - gamma
    outside = (ang > theta) & (np.cos(np.minimum(ang, math.pi)) < cos_cut - COS_MARGIN)
    return near | ~outside


def _chunks(counts: np.ndarray, budget: int = 1 << 22):
    """Index arrays of consecutive lights whose cell counts sum to about ``budget`` (bounded memory)."""
    ends = np.cumsum(counts)
    start = 0
    while start < len(counts):
        base = ends[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(ends, base + budget, side="right")))
        yield np.arange(start, stop)
        start = stop


def _box_columns(a: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row of each column, the columns (M, 2)) of the rectangles a[i] .. a[i] + size[i] - 1 of cells
    (x, y), all at once."""
    count = np.prod(size, axis=1)
    li = np.repeat(np.arange(len(a)), count)
    first = np.concatenate([[0], np.cumsum(count)[:-1]])
    k = np.arange(int(count.sum())) - first[li]
    sx = size[li, 0]
    return li, np.stack([k % sx, k // sx], axis=-1) + a[li]


def _sphere_cells(pos: np.ndarray, R: np.ndarray, a: np.ndarray, size: np.ndarray, lo: np.ndarray,
                  cell: np.ndarray, dims: np.ndarray, margin: np.ndarray):
    """The (light, cell) pairs whose grown cell boxes meet the lights' spheres (pos, R): per pair its
    light, its column's number and its z; per column (x, y) of a light's box the cells (M, 2).

    The squared distance from a point to a box is a sum over the axes, so per column of a light's
    box the cells within R form one run along z: those within sqrt(R^2 - dx^2 - dy^2) of the
    light's z, found with the floors that bound the box itself.
    """
    li, q2 = _box_columns(a[:, :2], size[:, :2])
    p = pos[li]
    cmin = lo[:2] + q2 * cell[:2] - margin[:2]
    cmax = lo[:2] + (q2 + 1) * cell[:2] + margin[:2]
    d = np.maximum(np.maximum(cmin - p[:, :2], 0.0), p[:, :2] - cmax)
    rest = R[li] * R[li] - (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    ok = rest >= 0.0
    li, q2, pz, s = li[ok], q2[ok], p[ok, 2], np.sqrt(rest[ok])
    z0 = np.clip(np.floor((pz - s - margin[2] - lo[2]) / cell[2]), 0, dims[2] - 1).astype(np.int64)
    z1 = np.clip(np.floor((pz + s + margin[2] - lo[2]) / cell[2]), -1, dims[2] - 1).astype(np.int64)
    nz = np.maximum(z1 - z0 + 1, 0)
    col = np.repeat(np.arange(len(li)), nz)
    first = np.cumsum(nz) - nz
    z = np.arange(int(nz.sum())) + (z0 - first)[col]
    return li[col], col, q2, z


def _light_boxes(pos: np.ndarray, R: np.ndarray, lo: np.ndarray, cell: np.ndarray, dims: np.ndarray,
                 margin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first cell (n, 3), cells per axis (n, 3), 0 where none) of each light's box of candidate cells."""
    # clipped in float first: a huge r (1e30) would overflow the integers
    a = np.clip(np.floor((pos - R[:, None] - margin - lo) / cell), -1, dims).astype(np.int64)
    b = np.clip(np.floor((pos + R[:, None] + margin - lo) / cell), -1, dims).astype(np.int64)
    a = np.maximum(a, 0)
    b = np.minimum(b, dims - 1)
    return a, np.where(np.all(b >= a, axis=1)[:, None], b - a + 1, 0)


def build_grid(bounded: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray | None]],
               scene_lo: np.ndarray, scene_hi: np.ndarray) -> Grid | None:
    """The culling grid for ``bounded``: group number -> (positions (n, 3), radii (n,), cone or None).

    A cone is (axes (n, 3), cos_cutoff (n,)).  Returns None when no bounded
    light reaches the scene's box (then no point is lit by one).
    """
    pos_all = np.concatenate([b[0] for b in bounded.values()])
    r_all = np.concatenate([b[1] for b in bounded.values()])
    scale = float(max(np.abs(scene_lo).max(), np.abs(scene_hi).max(), np.abs(pos_all).max(), 1e-30))
    absm = ABS_MARGIN * scale
    grow = r_all * (1.0 + REL_MARGIN) + absm
    lo = np.maximum(np.min(pos_all - grow[:, None], axis=0), scene_lo - absm)
    hi = np.minimum(np.max(pos_all + grow[:, None], axis=0), scene_hi + absm)
    if np.any(hi < lo):
        return None
    ext = np.maximum(hi - lo, absm)
    h = float(np.median(r_all)) / CELLS_PER_RADIUS
    if not h >= float(ext.max()) / 1024.0:
        h = float(ext.max()) / 1024.0     # radii of 0 (or NaN): the finest grid the dims allow
    grown = {g: rad * (1.0 + REL_MARGIN) + absm for g, (_, rad, _) in bounded.items()}
    while True:
        dims = np.clip(np.ceil(ext / h), 1, 1024).astype(np.int64)
        cell = ext / dims
        margin = absm + CELL_MARGIN * cell
        boxes = {g: _light_boxes(pos, grown[g], lo, cell, dims, margin) for g, (pos, _, _) in bounded.items()}
        candidates = sum(int(np.prod(size, axis=1).sum()) for _, size in boxes.values())
        if int(np.prod(dims)) <= MAX_CELLS and (candidates <= MAX_CANDIDATES or np.all(dims == 1)):
            break
        h *= 1.25
    lists = {}
    for g, (pos, _, cone) in bounded.items():
        R = grown[g]
        a, size = boxes[g]
        cells_out, lights_out = [], []
        if cone is not None:
            cos_cut = np.clip(cone[1], -1.0, 1.0)
            theta = np.arccos(cos_cut)
            # every cell's bounding sphere: the grown cell's half diagonal
            rad_cell = 0.5 * float(np.linalg.norm(cell + 2.0 * margin))
        for chunk in _chunks(np.prod(size, axis=1)):
            li, col, q2, z = _sphere_cells(pos[chunk], R[chunk], a[chunk], size[chunk], lo, cell, dims, margin)
            li = chunk[li]
            flat = (q2[:, 0] + dims[0] * q2[:, 1])[col] + (dims[0] * dims[1]) * z
            if cone is not None:
                centres = np.empty((len(z), 3))
                centres[:, :2] = (lo[:2] + (q2 + 0.5) * cell[:2])[col]
                centres[:, 2] = lo[2] + (z + 0.5) * cell[2]
                keep = _cone_keeps(pos[li], cone[0][li], theta[li], cos_cut[li], centres, rad_cell)
                flat, li = flat[keep], li[keep]
            cells_out.append(flat)
            lights_out.append(li)
        c = np.concatenate(cells_out) if cells_out else np.zeros(0, np.int64)
        li = np.concatenate(lights_out) if lights_out else np.zeros(0, np.int64)
        # by cell, then ascending light index (the unculled sum order): one sort of a combined key
        nl = max(len(pos), 1)
        key = np.sort(c * nl + li)
        c = key // nl
        li = key - c * nl
        offsets = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(np.bincount(c, minlength=int(np.prod(dims))))
        lists[g] = (offsets.astype(np.uint32), li.astype(np.uint32))
    return Grid(lo, cell, (int(dims[0]), int(dims[1]), int(dims[2])), lists)
