"""The one image writer of a validation: EXR (linear) and PNG (sRGB, error maps) under ``DIR/images/``.

- :func:`write_images` -- the files of one :class:`scenecompiler.validate.ValidationResult`;
  returns the record's ``images`` map (kind -> path relative to the report directory).

Every validation, one scene or many, in-process or on a Dask worker, writes its images here and the
report pages read them from these files (:mod:`scenecompiler.report.html`).
"""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..fsutil import write_bytes_atomically
from ..mitsuba.render import write_image
from . import plots

__all__ = ["write_images", "IMAGES_DIR", "safe_name"]

IMAGES_DIR = "images"


def safe_name(name: str) -> str:
    """``name`` with every character but letters, digits and ``-_.`` replaced by ``_`` (a file name)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "scene"


def write_images(result: Any, directory: str | os.PathLike, prefix: str, style: str = "full") -> dict[str, Any]:
    """Write render, reference and error (EXR and PNG) of ``result`` into ``directory/images``.

    ``prefix``: the start of every file name; ``style``: "full" draws the error map as a figure with a
    colour bar, "quick" as a bare colour-mapped PNG (about 50x cheaper, for sweeps; then the map's
    colour scale is returned as ``error_png_lim``).  Returns kind -> path relative to ``directory``.
    """
    directory = os.fspath(directory)
    img_dir = os.path.join(directory, IMAGES_DIR)
    os.makedirs(img_dir, exist_ok=True)
    out: dict[str, Any] = {}

    def put(kind: str, name: str, data: bytes | None = None, array: np.ndarray | None = None) -> None:
        path = os.path.join(img_dir, f"{prefix}_{name}")
        if array is not None:
            write_image(path, np.asarray(array, dtype=np.float32))
        else:
            write_bytes_atomically(path, data)
        out[kind] = f"{IMAGES_DIR}/{prefix}_{name}"

    render, reference = result.render, result.reference
    put("render", "render.exr", array=render)
    put("reference", "reference.exr", array=reference)
    put("error", "error.exr", array=np.abs(render.astype(np.float64) - reference))
    put("render_png", "render.png", plots.image_png(render))
    put("reference_png", "reference.png", plots.image_png(reference))
    if style == "quick":
        png, lim = plots.error_png_plain(render, reference)
        put("error_png", "error.png", png)
        out["error_png_lim"] = lim
    else:
        put("error_png", "error.png", plots.error_map_png(render, reference))
    if result.global_render is not None:
        put("global_png", "global.png", plots.image_png(result.global_render))
        put("global_error_png", "global_error.png",
            plots.error_map_png(result.global_render, result.global_direct, "global - direct"))
    return out
