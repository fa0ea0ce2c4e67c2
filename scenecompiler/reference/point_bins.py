"""Shading points binned in a uniform grid, to find those within a distance of a light quickly.

The float64 reference evaluates a linear, quadratic or smooth light (exactly 0 at d >= r,
docs/model.md §2) only at the points within r of it; this finds them: the points are sorted by
their grid cell, and the cells of the light's bounding box are searched row by row (one binary
search per row of cells), then the exact float64 distance decides.  Numpy only.
"""
from __future__ import annotations

import numpy as np

__all__ = ["PointBins"]


class PointBins:
    """The shading points binned in a uniform grid (sorted by cell), to find those near a light quickly."""

    def __init__(self, P: np.ndarray, cell: float) -> None:
        self.P = P
        self.lo = P.min(axis=0)
        ext = P.max(axis=0) - self.lo
        self.cell = max(float(cell), float(ext.max()) / 256.0, 1e-300)
        self.dims = np.minimum(np.floor(ext / self.cell).astype(np.int64) + 1, 257)
        q = np.minimum(np.floor((P - self.lo) / self.cell).astype(np.int64), self.dims - 1)
        key = q[:, 0] + self.dims[0] * (q[:, 1] + self.dims[1] * q[:, 2])
        self.order = np.argsort(key, kind="stable")
        self.keys = key[self.order]

    def within(self, c: np.ndarray, r: float) -> np.ndarray:
        """Indices (ascending) of the points with d(p, c) < r, exactly (float64)."""
        a = np.floor((c - r - self.lo) / self.cell)
        b = np.floor((c + r - self.lo) / self.cell)
        a = np.clip(a, 0, self.dims - 1).astype(np.int64)
        b = np.clip(b, -1, self.dims - 1).astype(np.int64)
        if np.any(b < a) or np.any(c + r < self.lo) or np.any(c - r > self.lo + self.dims * self.cell):
            return np.zeros(0, np.int64)
        iy, iz = np.meshgrid(np.arange(a[1], b[1] + 1), np.arange(a[2], b[2] + 1), indexing="ij")
        row = self.dims[0] * (iy.ravel() + self.dims[1] * iz.ravel())
        s0 = np.searchsorted(self.keys, row + a[0], side="left")
        s1 = np.searchsorted(self.keys, row + b[0], side="right")
        if not np.any(s1 > s0):
            return np.zeros(0, np.int64)
        cand = np.concatenate([self.order[x:y] for x, y in zip(s0, s1) if y > x])
        v = self.P[cand] - c
        keep = np.sqrt(np.einsum("ij,ij->i", v, v)) < r
        return np.sort(cand[keep])
