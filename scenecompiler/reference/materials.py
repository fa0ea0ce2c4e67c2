"""The material coefficients of docs/model.md §2, §3 at surface points: ka, kd, ks, e, n and the lobe
gathered per point from a material table, kd / ka from the material's textures at the points' texture
coordinates where it is textured (:mod:`.texture`)."""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..model import Material
from .texture import lookup


class _MaterialArrays:
    """Per-point material coefficients gathered from a table by index."""

    def __init__(self, materials: Sequence[Material], index: np.ndarray) -> None:
        if len(materials) == 0:
            raise SceneError("no materials to shade with")
        index = np.asarray(index, np.int64)
        if index.size and (index.min() < 0 or index.max() >= len(materials)):
            raise SceneError(f"material index out of range 0..{len(materials) - 1}")
        tab = lambda f: np.array([f(m) for m in materials], np.float64)  # noqa: E731
        self.ka = tab(lambda m: m.ka)[index]
        self.kd = tab(lambda m: m.kd)[index]
        self.ks = tab(lambda m: m.ks)[index]
        self.e = tab(lambda m: m.emission)[index]
        self.n = tab(lambda m: m.exponent)[index]
        self.blinn = np.array([m.lobe == "blinn" for m in materials], bool)[index]
        if np.any(self.n < 0) or not np.all(np.isfinite(self.n)):
            raise SceneError("specular exponent must be finite and >= 0")
        self._materials, self._index = materials, index

    def apply_textures(self, uvs: Optional[np.ndarray]) -> None:
        """kd / ka from the textures at ``uvs`` (K, 2) where a point's material is textured."""
        for k, mat in enumerate(self._materials):
            if not mat.textured:
                continue
            sel = np.nonzero(self._index == k)[0]
            if sel.size == 0:
                continue
            if uvs is None:
                raise SceneError(f"material {mat.name} is textured: shading needs texture coordinates (uvs)")
            uv = uvs[sel]
            if mat.kd_texture is not None:
                self.kd[sel] = lookup(mat.kd_texture, uv)
            if mat.ka_texture is not None:
                self.ka[sel] = self.kd[sel] if mat.ka_texture == mat.kd_texture else lookup(mat.ka_texture, uv)
