"""Another renderer's images of a scene, judged against the float64 reference (docs/peers.md).

- :func:`judge_images` -- ``scenecompiler validate SCENE --image RENDER.exr [--image ...]``: the
  reference of the scene at its USD camera and resolution (pixel centres, docs/model.md §5), and
  the images, as a :class:`scenecompiler.validation.scene.ValidationResult` that the report shows as it
  shows ours (render, reference, error, the viewer's probe).

K >= 2 independent images (different seeds) are K passes: per pixel and channel the mean m of the
K values, its standard error s = sd(values, unbiased) / sqrt(K), and the K image means; the
statistical rule of docs/model.md §5 (:func:`scenecompiler.validation.statistics.statistical_check`, rules (a)
and (b), silhouette pixels left out as for our own renders) decides PASS or FAIL.

One image has no noise estimate.  It gets the image-mean ratio M / R per channel and the 5th, 50th
and 95th percentiles of render / reference over the lit pixels (reference above 1% of its mean);
it is FAIL where an image-mean ratio is off by more than ``single_rtol`` (default 5%), else PASS,
and its criterion says that this cannot separate noise from bias.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from typing import Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..load import load_scene
from ..validation.montecarlo import ExtendedCheck
from ..validation.passrule import DEFAULT_TOL, compared
from ..validation.record import ValidationRecord, status_of
from ..reference import reference_image
from ..reference.coverage import left_out
from ..reference.pixels import silhouettes
from ..validation.statistics import statistical_check
from ..validation.scene import ValidationResult
from .images import DISPLAY_FORMATS, read_linear

__all__ = ["judge_images", "summary_line", "SINGLE_RTOL", "single_image_metrics", "SINGLE_WORDING"]

#: One image: the largest |M / R - 1| of a channel's image mean that is PASS.
SINGLE_RTOL = 0.05
SINGLE_WORDING = ("one image: an image-mean and percentile comparison only; it cannot separate noise "
                  "from bias (give two or more independent renders for the statistical rule of docs/model.md §5)")


def _mean_error(diff: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The reference image mean's error from its signed refinement (as scenecompiler.validation.montecarlo does)."""
    return np.maximum(np.abs(diff[mask].mean(axis=0)), 0.1 * np.abs(diff[mask]).mean(axis=0))


def single_image_metrics(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict:
    """Image-mean ratio M / R per channel (over ``mask``) and percentiles 5, 50, 95 of render / reference
    over the lit pixels (reference > 1% of its channel mean).  A ratio is None where R is 0."""
    img, ref = image[mask], reference[mask]
    mm, rm = img.mean(axis=0), ref.mean(axis=0)
    ratio = [float(a / b) if b > 0 else None for a, b in zip(mm, rm)]
    lit = ref > 0.01 * np.maximum(rm, 1e-300)
    q = {}
    for p in (5, 50, 95):
        vals = [float(np.percentile(img[lit[:, c], c] / ref[lit[:, c], c], p)) if lit[:, c].any() else None
                for c in range(ref.shape[1])]
        q[f"ratio_p{p}"] = vals
    return {"image_mean": [float(v) for v in mm], "reference_mean": [float(v) for v in rm],
            "mean_ratio": ratio, **q, "lit_pixels": [int(v) for v in lit.sum(axis=0)]}


def _read_all(paths: Sequence[str], w: int, h: int) -> tuple[np.ndarray, list[str]]:
    notes = []
    ims = []
    for p in paths:
        a = read_linear(p)
        if a.shape[:2] != (h, w):
            raise SceneError(f"image is {a.shape[1]} x {a.shape[0]} pixels; the scene's camera renders {w} x {h} "
                             "(the USD camera and resolution, docs/peers.md)", file=os.fspath(p))
        if not np.all(np.isfinite(a)):
            notes.append(f"{p}: {int((~np.isfinite(a)).sum())} NaN/Inf values")
        if os.fspath(p).lower().endswith(DISPLAY_FORMATS):
            notes.append(f"{p}: a display image (sRGB, 8 bits) decoded to linear: quantised, and clipped at 1")
        ims.append(a)
    return np.stack(ims), notes


def judge_images(scene_path: str, image_paths: Sequence[str], *, mode: Optional[str] = None,
                 camera: Optional[str] = None, time_code: Optional[float] = None, name: Optional[str] = None,
                 renderer: str = "external", single_rtol: float = SINGLE_RTOL, tol: float = DEFAULT_TOL,
                 notes: Sequence[str] = ()) -> ValidationResult:
    """The images ``image_paths`` of ``scene_path`` against its float64 reference (module docstring).

    ``renderer``: who made them (the record's variant); ``notes``: added to the record's notes (how they
    were made).  Bad input (an image of the wrong size, an unreadable file) raises SceneError."""
    if not image_paths:
        raise SceneError("--image: give at least one image", file=scene_path)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    scene = load_scene(scene_path, mode=mode, camera=camera, time=time_code)
    mode = scene.light_model.mode
    scene = replace(scene, camera=replace(scene.camera, aperture_radius=0.0, focus_distance=0.0))
    timings["read_usd"] = time.perf_counter() - t
    w, h = int(scene.camera.width), int(scene.camera.height)
    t = time.perf_counter()
    stack, img_notes = _read_all(image_paths, w, h)
    timings["read_images"] = time.perf_counter() - t
    t = time.perf_counter()
    ref, diff = reference_image(scene, spp=1, mode=mode, with_error=True, signed_error=True)
    ref_err = np.abs(diff)
    mask = ~silhouettes(scene)
    if not mask.any():
        mask = np.ones_like(mask)
    timings["reference"] = time.perf_counter() - t
    k = stack.shape[0]
    mean = stack.mean(axis=0)
    metrics: dict[str, dict] = {"external": compared(mean.astype(np.float32), ref, tol)}
    rec_notes = list(scene.notes) + [f"{i.prim_path}: {i.feature}: {i.reason}"
                                     for i in scene.ignored + scene.approximations]
    rec_notes += list(notes) + img_notes
    mc = None
    if k >= 2:
        stderr = stack.std(axis=0, ddof=1) / math.sqrt(k)
        pm = stack[:, mask].mean(axis=1)
        stat = statistical_check(mean[mask][None], stderr[mask][None], ref[mask][None], ref_err[mask][None],
                                 passes=k, pass_image_means=pm, reference_mean_error=_mean_error(diff, mask))
        ys, xs = np.nonzero(mask)
        j = stat.worst.get("x")
        if j is not None and 0 <= j < ys.size:
            stat = replace(stat, worst={**stat.worst, "x": int(xs[j]), "y": int(ys[j])})
        mc = ExtendedCheck(stat=stat, mean=mean, stderr=stderr, reference=ref, reference_error=ref_err, mask=mask,
                           passes=k, spp=0, timings={})
        metrics["statistical"] = {**mc.to_dict(), "integrator": renderer, "sampler": "external", "spp": None}
        agrees = stat.passed
        crit = (f"{k} independent images of {renderer}: per-pixel mean and standard error, explained by their noise "
                f"(docs/model.md §5, statistical rule; {int(mask.size - mask.sum())} silhouette pixels left out)")
        rec_notes += [f"statistical rule: {r}" for r in stat.reasons]
        if not stat.powered:
            rec_notes.append(f"underpowered: these images detect an image-mean bias of "
                             f"{stat.min_detectable_bias:.2%} (docs/model.md §5 promises 1%): more images or samples")
    else:
        single = single_image_metrics(stack[0], ref, mask)
        metrics["single_image"] = single
        off = [abs(r - 1.0) for r in single["mean_ratio"] if r is not None]
        zero_ref = [c for c, r in enumerate(single["mean_ratio"]) if r is None]
        agrees = all(v <= single_rtol for v in off) and all(
            abs(single["image_mean"][c]) <= tol for c in zero_ref)
        crit = f"{SINGLE_WORDING}; FAIL where an image-mean ratio is off by more than {single_rtol:.0%}"
    missing = left_out(scene, mode)
    status = status_of(agrees, missing)
    record = ValidationRecord(
        name=name or os.path.splitext(os.path.basename(scene_path))[0], scene=os.path.abspath(scene_path),
        status=status, mode=mode, variant=renderer, integrator=f"{k} external image{'s' if k > 1 else ''}",
        spp=0, tol=tol, width=w, height=h, criterion=crit, primary="external", metrics=metrics,
        reference_kind="analytic", timings=timings, features=tuple(sorted(scene.features)), notes=tuple(rec_notes),
        left_out=tuple(missing), options={"images": [os.path.abspath(os.fspath(p)) for p in image_paths]})
    return ValidationResult(record=record, render=mean.astype(np.float32), reference=ref, extended=mc)


def summary_line(res: ValidationResult) -> str:
    """One line: status, the image-mean ratio, and the rule that decided."""
    r = res.record
    if "statistical" in r.metrics:
        st = r.metrics["statistical"]
        ratio = [m / q if q else float("nan") for m, q in zip(st["image_mean"], st["reference_mean"])]
        z = max((math.inf if v is None else v for v in st["bias_z"]), key=abs)   # None: infinite (JSON)
        mdb = st.get("min_detectable_bias")
        return (f"{r.status} {r.name}: {r.integrator} ({r.variant}), image-mean ratio "
                f"{', '.join(f'{v:.4g}' for v in ratio)} (R, G, B), bias z {z:+.3g} "
                f"(limit {st['bias_t_crit']:.3g}), {max(st['exceed_share']):.2%} of pixels beyond noise "
                f"(allowed {max(st['allowed_share']):.2%}); detects a "
                f"{'n/a' if mdb is None else format(mdb, '.2%')} bias")
    s = r.metrics["single_image"]
    fmt = lambda v: "n/a" if v is None else f"{v:.4g}"  # noqa: E731
    return (f"{r.status} {r.name}: {SINGLE_WORDING}. Image-mean ratio {', '.join(fmt(v) for v in s['mean_ratio'])} "
            f"(R, G, B); render/reference percentiles 5/50/95 (G): {fmt(s['ratio_p5'][1])} / {fmt(s['ratio_p50'][1])} "
            f"/ {fmt(s['ratio_p95'][1])}")

