"""Shading points binned in a uniform grid, to find those within a distance of a light quickly.

The float64 reference evaluates a linear, quadratic or smooth light (exactly 0 at d >= r,
docs/model.md §2) only at the points within r of it; this finds them: the points are sorted by
their grid cell, and the cells of the light's bounding box are searched row by row (one binary
search per row of cells), then the exact float64 distance decides.  Numpy only.

:meth:`PointBins.within_each` does the same for many lights in a few numpy passes (the per-light
Python overhead is what grows with the light count): the same cells, rows, candidates and float64
distances, so every light gets exactly the indices :meth:`PointBins.within` gives it.
"""
from __future__ import annotations

from typing import Iterator

import numpy as np

__all__ = ["CANDIDATE_BATCH", "PointBins"]

#: :meth:`PointBins.within_each` materialises the candidates of this many (point, light) pairs at most
#: at once (about 100 MB of temporaries), so memory stays bounded whatever the lights' radii.
CANDIDATE_BATCH = 1 << 22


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

    def within_each(self, C: np.ndarray, R: np.ndarray) -> Iterator[np.ndarray]:
        """For light k (centre ``C[k]``, radius ``R[k]``), in order: :meth:`within` ``(C[k], R[k])``.

        Vectorised over the lights: each light's cell box (the same floor / clip as :meth:`within`),
        its rows of cells as (light, y, z) triples, one ``searchsorted`` for all rows, the candidates
        of a batch of lights (at most :data:`CANDIDATE_BATCH` pairs, a single light may exceed it)
        gathered and their float64 distances taken at once; a light whose radius is not > 0 or not
        finite gets no points (the caller reports an invalid radius before asking).
        """
        C = np.asarray(C, np.float64).reshape(-1, 3)
        R = np.asarray(R, np.float64).reshape(-1)
        n = C.shape[0]
        if n == 0:
            return
        ok = (R > 0) & np.isfinite(R) & np.all(np.isfinite(C), axis=1)
        Rc = np.where(ok, R, 0.0)[:, None]
        Cc = np.where(ok[:, None], C, self.lo)
        a = np.floor((Cc - Rc - self.lo) / self.cell)
        b = np.floor((Cc + Rc - self.lo) / self.cell)
        a = np.clip(a, 0, self.dims - 1).astype(np.int64)
        b = np.clip(b, -1, self.dims - 1).astype(np.int64)
        ok &= ~(np.any(b < a, axis=1) | np.any(Cc + Rc < self.lo, axis=1)
                | np.any(Cc - Rc > self.lo + self.dims * self.cell, axis=1))
        ny = np.where(ok, b[:, 1] - a[:, 1] + 1, 0)
        nz = np.where(ok, b[:, 2] - a[:, 2] + 1, 0)
        nrows = ny * nz
        # every row of every light: (light, iy, iz) in within()'s meshgrid order
        row_light = np.repeat(np.arange(n), nrows)
        k = np.arange(row_light.size) - np.repeat(np.cumsum(nrows) - nrows, nrows)
        nz_r = nz[row_light]
        iy = a[row_light, 1] + k // np.maximum(nz_r, 1)
        iz = a[row_light, 2] + k % np.maximum(nz_r, 1)
        row = self.dims[0] * (iy + self.dims[1] * iz)
        s0 = np.searchsorted(self.keys, row + a[row_light, 0], side="left")
        s1 = np.searchsorted(self.keys, row + b[row_light, 0], side="right")
        length = np.maximum(s1 - s0, 0)
        per_light = np.bincount(row_light, weights=length, minlength=n).astype(np.int64)
        row_end = np.cumsum(nrows)
        empty = np.zeros(0, np.int64)
        first = 0
        while first < n:
            # a batch of consecutive lights whose candidates fit CANDIDATE_BATCH (at least one light)
            total = np.cumsum(per_light[first:])
            last = first + max(1, int(np.searchsorted(total, CANDIDATE_BATCH, side="right")))
            r0, r1 = (row_end[first - 1] if first else 0), row_end[last - 1]
            ln = length[r0:r1]
            count = int(ln.sum())
            if count == 0:
                for _ in range(first, last):
                    yield empty
                first = last
                continue
            start = np.repeat(s0[r0:r1] - (np.cumsum(ln) - ln), ln)
            cand = self.order[start + np.arange(count)]
            owner = np.repeat(row_light[r0:r1], ln)
            v = self.P[cand] - C[owner]
            keep = np.sqrt(np.einsum("ij,ij->i", v, v)) < R[owner]
            cand, owner = cand[keep], owner[keep]
            # within() returns each light's indices ascending: sort by (light, index)
            o = np.lexsort((cand, owner))
            cand, owner = cand[o], owner[o]
            bounds = np.searchsorted(owner, np.arange(first, last + 1))
            for j in range(last - first):
                yield cand[bounds[j]:bounds[j + 1]] if bounds[j + 1] > bounds[j] else empty
            first = last
