"""The cross-check of one scene: render it, evaluate the float64 reference, compare, judge.

USD --load--> Scene --build/render--> image --+
                 \\--reference (float64)------+--compare--> metrics --judge--> ValidationRecord

- :class:`ValidateOptions` -- what to validate and how (JSON-able: it travels in batch jobs).
- :func:`validate_scene` -- one scene -> :class:`ValidationResult` (the record and the images).
- :func:`physical_validation_scene`, :func:`render_per_light` -- the deterministic physical render.

Validating many scenes, writing images and reports: :mod:`scenecompiler.pipeline` (one pipeline for
one scene or many, in-process or on Dask).

Two references:

- **aov**: Mitsuba's built-in ``aov`` integrator reports, for the very same
  camera samples, the hit position, shading normal and shape of each pixel;
  the float64 model is evaluated there.  This isolates *shading* error.
  Only at 1 spp (an average of positions means nothing).
- **analytic**: the float64 ray caster finds the surface point itself, so it
  checks everything end to end (camera, geometry, shading).

The pass rule is :func:`scenecompiler.passrule.judge`; what the reference leaves out
(:func:`scenecompiler.reference.coverage.left_out`) makes a validation INCOMPLETE
(:mod:`scenecompiler.record`, docs/model.md §5).  Physical scenes are rendered deterministically by
:func:`render_per_light` on the part of the scene the reference models
(:func:`physical_validation_scene`).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Optional, Sequence

import numpy as np

from .compare import compare
from .errors import SceneError
from .load import load_scene
from .model import BLACK, Scene
from .passrule import (DEFAULT_TOL, SILHOUETTE_FRACTION, VISIBILITY_FRACTION, judge, scaled_error,
                       scaled_fraction_over)
from .record import ValidationRecord, status_of
from .reference import reference_image, shade_points
from .reference.coverage import left_out

if TYPE_CHECKING:  # Mitsuba needs a variant before its modules can be imported (see mitsuba/variants.py)
    from .mitsuba.build import BuildOptions
    from .mitsuba.render import RenderResult

__all__ = ["ValidateOptions", "ValidationResult", "validate_scene", "physical_validation_scene", "render_per_light"]


@dataclass(frozen=True)
class ValidateOptions:
    """Options of a validation (every field JSON-able; ``None`` = the scene's own value).

    mode, spp, width, height, camera, time: as for ``render``; tol: the tolerance
    (default :data:`scenecompiler.passrule.DEFAULT_TOL`); variant: Mitsuba variant;
    global_: also render with path tracing (what global illumination adds); analytic: also
    compare with the float64 ray caster; seed: sampler seed; silhouette_fraction and
    shadow_fraction: the pass rule's allowances (:func:`scenecompiler.passrule.judge`;
    ``shadow_fraction`` is the visibility allowance); headlight: the headlight rule of
    :mod:`scenecompiler.load`.
    """

    mode: Optional[str] = None
    spp: Optional[int] = None
    tol: Optional[float] = None
    variant: str = "auto"
    width: Optional[int] = None
    height: Optional[int] = None
    camera: Optional[str] = None
    time: Optional[float] = None
    global_: bool = False
    analytic: bool = True
    seed: int = 0
    silhouette_fraction: float = SILHOUETTE_FRACTION
    headlight: bool = False
    shadow_fraction: float = VISIBILITY_FRACTION


@dataclass(frozen=True)
class ValidationResult:
    """A validation in memory: its :class:`~scenecompiler.record.ValidationRecord` and its images.

    render, reference: linear float images (H, W, 3); global_render / global_direct: the
    ``--global`` path-traced and direct renders, else None.  The record's fields are readable on
    the result too (``result.passed``, ``result.metrics``, ...).
    """

    record: ValidationRecord
    render: np.ndarray
    reference: np.ndarray
    global_render: Optional[np.ndarray] = None
    global_direct: Optional[np.ndarray] = None


def _record_field(name: str) -> property:
    return property(lambda self: getattr(self.record, name), doc=f"``record.{name}``")


for _name in ("name", "scene_path", "status", "passed", "mode", "variant", "integrator", "spp", "tol", "criterion",
              "primary", "metrics", "reference_kind", "timings", "features", "notes", "left_out", "global_metrics"):
    setattr(ValidationResult, _name, _record_field(_name))


def _aov_reference(scene: Scene, mscene_opts, mode: str) -> tuple[np.ndarray, float]:
    """Float64 model at the hit points Mitsuba's built-in ``aov`` integrator reports (1 spp)."""
    import mitsuba as mi
    from .mitsuba.build import BuildOptions, build_scene, load_built
    from .mitsuba.render import model_shape_index
    t0 = time.perf_counter()
    opts = BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=mscene_opts.seed)
    built = build_scene(scene, opts)
    ms = load_built(built)
    textured = any(m.textured for m in scene.materials)
    # the texture coordinates at the same hits, for textured materials (Mitsuba's interpolated mesh uvs)
    aovs = "pp:position,nn:sh_normal,si:shape_index" + (",uv:uv" if textured else "")
    aov = mi.load_dict({"type": "aov", "aovs": aovs})
    img = np.array(mi.render(ms, integrator=aov, spp=1, seed=mscene_opts.seed), dtype=np.float64)
    h, w = img.shape[:2]
    pos = img[..., 0:3].reshape(-1, 3)
    nrm = img[..., 3:6].reshape(-1, 3)
    shape_index = model_shape_index(ms, img[..., 6], built.shape_index).reshape(-1)
    uvs = img[..., 7:9].reshape(-1, 2) if textured else None
    out = shade_points(scene, pos, nrm, shape_index, mode=mode, uvs=uvs)
    return np.asarray(out, dtype=np.float64).reshape(h, w, 3), time.perf_counter() - t0


def validate_scene(path: str, options: ValidateOptions = ValidateOptions(),
                   overrides: Sequence[tuple[str, str, Any]] = (), *, name: Optional[str] = None) -> ValidationResult:
    """Render ``path``, compare with the float64 reference(s), judge, return the record and images.

    ``overrides``: (prim path, attribute name, value) triples applied in the stage's session
    layer (the user's file is never rewritten), for sweeps.  ``name``: the record's label
    (default: the file name without extension).  Bad input raises SceneError.
    """
    from .mitsuba.build import BuildOptions
    from .mitsuba.render import render_scene
    from .mitsuba.variants import set_variant

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    scene = load_scene(path, time=options.time, camera=options.camera, width=options.width,
                       height=options.height, mode=options.mode, overrides=overrides, headlight=options.headlight)
    timings["read_usd"] = time.perf_counter() - t0
    mode = scene.light_model.mode
    full_scene = scene
    notes = [f"{i.prim_path}: {i.feature}: {i.reason}" for i in scene.ignored + scene.approximations]
    missing = left_out(scene, mode)
    if mode == "physical":
        scene = physical_validation_scene(scene)
    spp = options.spp or 1
    # Every validation render is deterministic (classic, or physical delta lights at pixel centres).
    tol = options.tol if options.tol is not None else DEFAULT_TOL
    variant = set_variant(options.variant)
    integrator = "phong_local" if mode == "classic" else "direct"
    bopts = BuildOptions(mode=mode, integrator=integrator, spp=spp, seed=options.seed)
    if mode == "physical":
        res = render_per_light(scene, bopts)
    else:
        res = render_scene(scene, bopts, warmup=True)
    timings["compile"] = res.compile_seconds
    timings["render"] = res.render_seconds

    refs: dict[str, np.ndarray] = {}
    if spp == 1:
        ref_aov, dt = _aov_reference(scene, bopts, mode)
        timings["reference_aov"] = dt
        refs["aov"] = ref_aov
    if options.analytic:
        t1 = time.perf_counter()
        try:
            refs["analytic"] = np.asarray(reference_image(scene, spp=spp, mode=mode), dtype=np.float64)
            timings["reference_analytic"] = time.perf_counter() - t1
        except SceneError as e:
            notes.append(f"analytic reference skipped: {e}")
    if not refs:
        raise SceneError("no reference could be computed (the analytic caster refused and the AOV path needs "
                         "classic mode at 1 spp)", file=path)
    metrics: dict[str, dict] = {}
    for k, ref in refs.items():
        metrics[k] = compare(res.image, ref, tol=tol).to_dict()
        metrics[k]["max_scaled_error"] = scaled_error(res.image, ref)
        metrics[k]["fraction_scaled_over_tol"] = scaled_fraction_over(res.image, ref, tol)
    primary = "aov" if "aov" in refs else "analytic"
    agrees, crit = judge(metrics, primary, tol=tol, visibility=scene.light_model.shadows or mode == "physical",
                         visibility_fraction=options.shadow_fraction,
                         silhouette_fraction=options.silhouette_fraction)

    g_render = g_direct = g_metrics = None
    if options.global_:
        t2 = time.perf_counter()
        g_render, g_direct, g_metrics = _global(full_scene, spp, options.seed, tol)
        timings["global"] = time.perf_counter() - t2
    record = ValidationRecord(
        name=name or os.path.splitext(os.path.basename(path))[0], scene=os.path.abspath(os.fspath(path)),
        status=status_of(agrees, missing), mode=mode, variant=variant, integrator=res.integrator, spp=spp,
        tol=tol, width=int(res.image.shape[1]), height=int(res.image.shape[0]), criterion=crit, primary=primary,
        metrics=metrics, reference_kind=primary, timings=timings, features=tuple(sorted(scene.features)),
        notes=tuple(notes), left_out=tuple(missing), global_metrics=g_metrics,
        overrides=tuple(tuple(o) for o in overrides))
    return ValidationResult(record=record.replace(**_plain_numbers(record)), render=res.image,
                            reference=refs[primary], global_render=g_render, global_direct=g_direct)


def _plain_numbers(record: ValidationRecord) -> dict[str, Any]:
    """The record's nested values as JSON gives them back, so that a record made here equals one read
    back from results.jsonl or returned by a Dask worker."""
    d = record.to_dict()
    return {"metrics": d["metrics"], "timings": d["timings"], "global_metrics": d["global_metrics"],
            "overrides": tuple(tuple(o) for o in d["overrides"])}


def _global(scene: Scene, spp: int, seed: int, tol: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """``--global``: path-traced and direct physical renders of the whole scene (area lights and the
    environment included), as Monte Carlo estimates, and what global illumination adds."""
    from .mitsuba.build import BuildOptions
    from .mitsuba.render import render_scene
    g_spp = max(spp, 64)
    gp = render_scene(scene, BuildOptions(mode="physical", integrator="path", spp=g_spp, seed=seed, jitter=True))
    gd = render_scene(scene, BuildOptions(mode="physical", integrator="direct", spp=g_spp, seed=seed, jitter=True))
    diff = gp.image.astype(np.float64) - gd.image.astype(np.float64)
    g_metrics = {"spp": g_spp, "mean_added": float(np.mean(diff)), "max_added": float(np.max(diff)),
                 "fraction_of_light_from_gi": float(np.sum(diff) / max(np.sum(gp.image), 1e-30)),
                 **{f"vs_direct_{k}": v for k, v in compare(gp.image, gd.image, tol=tol).to_dict().items()
                    if k in ("rmse", "max_abs", "mean_abs", "psnr")}}
    return gp.image, gd.image, g_metrics


def physical_validation_scene(scene: Scene) -> Scene:
    """The part of a physical scene the float64 reference models: delta lights (point, spot,
    directional) and emission seen directly.  USD area lights and the DomeLight environment are
    left out of the validation render and reference; :func:`scenecompiler.reference.coverage.left_out`
    names them, and the validation is then INCOMPLETE."""
    kept = tuple(l for l in scene.lights if l.area is None)
    lm = scene.light_model
    if any(c != 0 for c in lm.ambient):
        lm = replace(lm, ambient=BLACK)
    return replace(scene, lights=kept, light_model=lm)


def render_per_light(scene: Scene, opts: "BuildOptions") -> "RenderResult":
    """Physical mode, deterministically: the sum of one render per delta light (Mitsuba's ``direct``),
    plus one pass for the emission seen directly.

    With one delta light and the stratified sampler at pixel (or stratum) centres, ``direct`` has no
    sampling noise at all (emitter sampling of a delta light is exact; BSDF samples cannot hit it).
    With several emitters its random emitter choice is noise, and with an unjittered stratified
    sampler even a bias (the choice falls on fixed strata), so each delta light gets its own render
    with every material's emission off, and emission gets a pass of its own (``path`` with
    ``max_depth = 1``: only the emitters camera rays hit).  The light that
    emissive surfaces cast on others is real transport the direct-lighting reference does not model;
    it is left out here (named in the notes by :func:`physical_validation_scene`).
    """
    from .mitsuba.render import RenderResult, render_scene
    dark = tuple(replace(s, material=replace(s.material, emission=BLACK)) for s in scene.shapes)
    passes = [(replace(scene, shapes=dark, lights=(light,)), opts) for light in scene.lights]
    if any(m.has_emission for m in scene.materials):
        passes.append((replace(scene, lights=()), replace(opts, integrator="path", max_depth=1)))
    if not passes:
        passes = [(replace(scene, lights=()), opts)]
    total = None
    compile_s = render_s = 0.0
    for i, (one, o) in enumerate(passes):
        r = render_scene(one, o, warmup=(i == 0))
        total = r.image.astype(np.float64) if total is None else total + r.image
        compile_s += r.compile_seconds
        render_s += r.render_seconds
    n = len(scene.lights)
    return RenderResult(image=total.astype(np.float32), variant=r.variant, integrator=f"{r.integrator} (sum over "
                        f"{n} light{'s' if n != 1 else ''}{' + emission' if len(passes) > n else ''})", spp=r.spp,
                        compile_seconds=compile_s, render_seconds=render_s)
