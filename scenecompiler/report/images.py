"""The one image writer of a validation: EXR (linear) and PNG (sRGB, error maps) under ``DIR/images/``.

- :func:`write_images` -- the files of one :class:`scenecompiler.validation.scene.ValidationResult`;
  returns the record's ``images`` map (kind -> path relative to the report directory).

Every validation, one scene or many, in-process or on a Dask worker, writes its images here and the
report pages read them from these files (:mod:`scenecompiler.report.html`).
"""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..util.fsutil import write_bytes_atomically
from ..mitsuba.render import write_image
from . import plots
from .interactive import probe_arrays, values_npz

__all__ = ["write_images", "IMAGES_DIR", "safe_name"]

IMAGES_DIR = "images"


def safe_name(name: str) -> str:
    """``name`` with every character but letters, digits and ``-_.`` replaced by ``_`` (a file name)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "scene"


def write_images(result: Any, directory: str | os.PathLike, prefix: str, style: str = "full") -> dict[str, Any]:
    """Write render, reference and error (EXR and PNG) of ``result`` into ``directory/images``, with
    ``terms`` each part's render and reference (EXR and PNG, kinds ``term_<part>_render`` ...), and
    the viewer's float values (``values``, :func:`scenecompiler.report.interactive.probe_arrays`), and
    for a result with a Monte Carlo part (``result.extended``, docs/model.md §5) its mean, reference,
    standard error, reference error, z and compared-pixel mask (kinds ``mc_render`` ... ``mc_mask``).

    ``prefix``: the start of every file name; ``style``: "full" draws the error map as a figure with a
    colour bar, "quick" as a bare colour-mapped PNG (about 50x cheaper, for sweeps; then the map's
    colour scale is returned as ``error_png_lim``), "png" PNGs only (render, reference and terms; no EXR,
    error map or values: the gallery).  Returns kind -> path relative to ``directory``.
    """
    directory = os.fspath(directory)
    img_dir = os.path.join(directory, IMAGES_DIR)
    os.makedirs(img_dir, exist_ok=True)
    out: dict[str, Any] = {}

    def put(kind: str, name: str, data: bytes | None = None, array: np.ndarray | None = None) -> None:
        if style == "png" and not name.endswith(".png"):
            return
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
    tol = getattr(getattr(result, "record", None), "tol", None)   # the error maps' fixed scale
    if style == "png":
        pass
    elif style == "quick":
        png, lim = plots.error_png_plain(render, reference, lim=tol, scaled=True)
        put("error_png", "error.png", png)
        out["error_png_lim"] = lim
    else:
        # on the tolerance's scale, (render - reference) / max(1, |reference|) (docs/model.md §5)
        put("error_png", "error.png", plots.error_map_png(
            render, reference, "(render - reference) / max(1, |ref|)" + (" (scale \u00b1tol)" if tol else ""),
            lim=tol, scaled=True))
    terms = getattr(result, "terms", None)
    pairs = {}
    if terms is not None:
        # per-term images (docs/model.md §9): EXRs of the render's and the reference's part, and a PNG each
        for t, r in terms.render.items():
            ref = terms.reference[t]
            pairs[t] = (r, ref)
            put(f"term_{t}_render", f"{t}_render.exr", array=r)
            put(f"term_{t}_reference", f"{t}_reference.exr", array=ref)
            put(f"term_{t}_render_png", f"{t}_render.png", plots.image_png(r))
            put(f"term_{t}_reference_png", f"{t}_reference.png", plots.image_png(ref))
    mc = getattr(result, "extended", None)
    mc_arrays = None
    if mc is not None and style == "full":   # (the viewer's; sweeps and the gallery show none)
        # the Monte Carlo part of a physical image (scenecompiler/validation/montecarlo.py): what the statistical
        # rule judged (docs/model.md §5), as linear EXRs (the mask: 1 compared, 0 a silhouette left out)
        mc_arrays = {"render": mc.mean, "reference": mc.reference, "stderr": mc.stderr,
                     "reference_error": mc.reference_error, "z": mc.pixel_z(), "mask": mc.mask,
                     "t_crit": mc.stat.pixel_t_crit, "dof": mc.stat.dof, "pixel_alpha": mc.stat.pixel_alpha}
        for name in ("render", "reference", "stderr", "reference_error", "z"):
            put(f"mc_{name}", f"mc_{name}.exr", array=mc_arrays[name])
        put("mc_mask", "mc_mask.exr", array=np.repeat(np.asarray(mc.mask, np.float32)[..., None], 3, axis=-1))
        det = getattr(result, "deterministic", None)
        if det is not None and (np.any(det[0]) or np.any(det[1])):
            pairs = {"deterministic": det, **pairs}   # its own row, on the tolerance's scale (the viewer's)
    # the float values the interactive viewer embeds (report/interactive.py: exact up to its pixel limit)
    if style == "full":   # sweeps and the gallery show no viewer: no values file
        put("values", "values.npz", values_npz(probe_arrays(render, reference, pairs, mc_arrays)))
    if result.global_render is not None:
        put("global_png", "global.png", plots.image_png(result.global_render))
        put("global_error_png", "global_error.png",
            plots.error_map_png(result.global_render, result.global_direct, "global - direct"))
    return out
