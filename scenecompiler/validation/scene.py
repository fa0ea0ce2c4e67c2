"""The cross-check of one scene: render it, evaluate the float64 reference, compare, judge.

USD --load--> Scene --build/render--> image --+
                 \\--reference (float64)------+--compare--> metrics --judge--> ValidationRecord

- :class:`ValidateOptions` -- what to validate and how (JSON-able: it travels in batch jobs).
- :func:`validate_scene` -- one scene -> :class:`ValidationResult` (the record and the images).
- :func:`physical_validation_scene`, :func:`render_per_light` -- the deterministic physical render.

Validating many scenes, writing images and reports: :mod:`scenecompiler.validation.pipeline` (one pipeline for
one scene or many, in-process or on Dask).

Two references:

- **aov**: Mitsuba's built-in ``aov`` integrator reports, for the very same
  camera samples, the hit position, shading normal and shape of each pixel;
  the float64 model is evaluated there.  This isolates *shading* error.
  Only at 1 spp (an average of positions means nothing).
- **analytic**: the float64 ray caster finds the surface point itself, so it
  checks everything end to end (camera, geometry, shading).

The two are computed side by side after the render, each on half the reference threads (their values
do not depend on the threads).

The pass rule is :func:`scenecompiler.validation.passrule.judge`; what the reference leaves out
(:func:`scenecompiler.reference.coverage.left_out`) makes a validation INCOMPLETE
(:mod:`scenecompiler.validation.record`, docs/model.md §5); a physical FAIL (or ``arbiter``) adds the verdict of
:mod:`scenecompiler.arbiter` (docs/arbiter.md).  Physical scenes are rendered deterministically by
:func:`render_per_light` on the part of the scene the reference models
(:func:`physical_validation_scene`).
"""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any, Optional, Sequence

import numpy as np

from ..arbiter.validation import arbiter_of
from .compare import compare
from ..util.errors import SceneError
from ..load import load_scene
from ..mitsuba.build import BuildOptions, build_scene
from ..mitsuba.loading import load_built
from ..mitsuba.render import RenderResult, model_shape_index, render_scene
from ..mitsuba.sampling import render_options
from ..mitsuba.variants import set_variant
from ..model import BLACK, Scene
from .montecarlo import ExtendedCheck, check_extended, extended_scene
from .passrule import DEFAULT_TOL, SILHOUETTE_FRACTION, VISIBILITY_FRACTION, compared, judge
from ..mitsuba.physical_direct import render_all_delta_lights
from .record import ValidationRecord, status_of
from ..reference import reference_image, shade_points
from ..reference.coverage import extended_sources, left_out
from ..reference.emissive import emitting_shapes
from ..reference.image import reference_threads
from .visibility_check import aov_reevaluation, analytic_reevaluation, explain_visibility
from .terms import MAX_PER_LIGHT, TermImages, per_light_images, term_metrics, terms_supported

__all__ = ["ValidateOptions", "ValidationResult", "validate_scene", "physical_validation_scene", "render_per_light"]


@dataclass(frozen=True)
class ValidateOptions:
    """Options of a validation (every field JSON-able; ``None`` = the scene's own value).

    mode, spp, width, height, camera, time: as for ``render``; tol: the tolerance
    (default :data:`scenecompiler.validation.passrule.DEFAULT_TOL`); variant: Mitsuba variant;
    global_: also render with path tracing (what global illumination adds); analytic: also
    compare with the float64 ray caster; seed: sampler seed; silhouette_fraction and
    visibility_fraction: the pass rule's allowances (:func:`scenecompiler.validation.passrule.judge`;
    ``visibility_fraction`` is the visibility allowance); headlight: the headlight rule of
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
    visibility_fraction: float = VISIBILITY_FRACTION
    terms: bool = False   # per-term images and metrics (docs/model.md §9; 1 spp)
    per_light: bool = False   # one image per light, up to terms.MAX_PER_LIGHT (1 spp)
    arbiter: bool = False   # physical: the arbiter's verdict (docs/arbiter.md); always on a physical FAIL


@dataclass(frozen=True)
class ValidationResult:
    """A validation in memory: its :class:`~scenecompiler.validation.record.ValidationRecord` and its images.

    render, reference: linear float images (H, W, 3); global_render / global_direct: the
    ``--global`` path-traced and direct renders, else None.  The record's fields are readable on
    the result too (``result.passed``, ``result.metrics``, ...).
    """

    record: ValidationRecord
    render: np.ndarray
    reference: np.ndarray
    global_render: Optional[np.ndarray] = None
    global_direct: Optional[np.ndarray] = None
    terms: Optional[TermImages] = None   # with ``terms``: part -> render / reference (docs/model.md §9)
    #: physical scenes with extended sources: their Monte Carlo part (K-pass mean, standard errors, reference
    #: and its error, the compared pixels; docs/model.md §5), already summed into ``render``/``reference``
    extended: Optional[ExtendedCheck] = None
    #: with ``extended``: the deterministic part (render, reference) judged by tol (delta lights, emission)
    deterministic: Optional[tuple[np.ndarray, np.ndarray]] = None


def _record_field(name: str) -> property:
    return property(lambda self: getattr(self.record, name), doc=f"``record.{name}``")


for _name in ("name", "scene_path", "status", "passed", "mode", "variant", "integrator", "spp", "tol", "criterion",
              "primary", "metrics", "reference_kind", "timings", "features", "notes", "left_out", "global_metrics",
              "term_metrics"):
    setattr(ValidationResult, _name, _record_field(_name))


def _aov_reference(scene: Scene, mscene_opts, mode: str, live=None, terms: bool = False,
                   hits: Optional[dict] = None, rendered: Optional[RenderResult] = None,
                   threads: Optional[int] = None):
    """Float64 model at the hit points Mitsuba's built-in ``aov`` integrator reports (1 spp).

    ``live``: a :class:`scenecompiler.mitsuba.live.LiveScene` holding this scene's classic build
    (frames), or ``rendered``: the classic render of this scene (``render_scene``, which keeps its
    build and loaded scene): that loaded scene is rendered with the ``aov`` integrator instead of
    loading another (the same sensor and shapes; the ``aov`` integrator replaces the scene's own, so a
    ``terms`` build serves too).  Loading is what grows with the light count (N Python emitters).
    ``hits``: a dict filled in with those hit points (``positions``, ``normals``, ``shape_ids``,
    ``uvs``, ``geo_normals``; flat arrays over pixels), for :func:`.visibility_check.aov_reevaluation`.  ``threads``:
    the reference's (:func:`scenecompiler.reference.image.shade_points`).
    Returns (image, seconds, parts): parts the per-term images (``terms``, docs/model.md §9) or None."""
    import mitsuba as mi
    t0 = time.perf_counter()
    opts = BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=mscene_opts.seed)
    if live is not None and live.opts == opts:
        built, ms = live.built, live.mscene
    elif rendered is not None and rendered.mscene is not None and replace(mscene_opts, terms=False) == opts:
        built, ms = rendered.built, rendered.mscene
    else:
        built = build_scene(scene, opts)
        if rendered is not None and rendered.built is not None and rendered.mscene is not None and \
                _same_hits(built, rendered.built, scene):
            # a physical render's loaded scene: the same camera and shapes (its emitters are not read)
            built, ms = rendered.built, rendered.mscene
        else:
            ms = load_built(built)
    textured = any(m.textured for m in scene.materials)
    # the texture coordinates at the same hits, for textured materials (Mitsuba's interpolated mesh uvs)
    # and the geometric normals last (what a float32 shadow ray is offset along: visibility_check)
    aovs = "pp:position,nn:sh_normal,si:shape_index" + (",uv:uv" if textured else "") + ",ng:geo_normal"
    aov = mi.load_dict({"type": "aov", "aovs": aovs})
    img = np.array(mi.render(ms, integrator=aov, spp=1, seed=mscene_opts.seed), dtype=np.float64)
    h, w = img.shape[:2]
    pos = img[..., 0:3].reshape(-1, 3)
    nrm = img[..., 3:6].reshape(-1, 3)
    shape_index = model_shape_index(ms, img[..., 6], built.shape_index).reshape(-1)
    uvs = img[..., 7:9].reshape(-1, 2) if textured else None
    if hits is not None:
        hits.update(positions=pos, normals=nrm, shape_ids=shape_index, uvs=uvs,
                    geo_normals=img[..., 9 if textured else 7:][..., :3].reshape(-1, 3))
    out = shade_points(scene, pos, nrm, shape_index, mode=mode, uvs=uvs, terms=terms, threads=threads)
    parts = None
    if terms:
        parts = {k: v.reshape(h, w, 3) for k, v in out.items() if k != "total"}
        out = out["total"]
    return np.asarray(out, dtype=np.float64).reshape(h, w, 3), time.perf_counter() - t0, parts


def _same_arrays(a, b) -> bool:
    """Two built meshes with the same vertices, faces, normals and texture coordinates."""
    def same(x, y) -> bool:
        return x is y or (x is not None and y is not None and x.shape == y.shape and np.array_equal(x, y))
    return all(same(getattr(a, k), getattr(b, k)) for k in ("positions", "indices", "normals", "texcoords"))


def _same_hits(classic, other, scene: Scene) -> bool:
    """Whether the ``aov`` integrator sees the same hits in the loaded scene of build ``other`` (e.g. the
    physical render's) as in the classic build ``classic`` of ``scene``: the same sensor and shapes, and
    no area light, which only a physical build makes a shape."""
    same_meshes = len(other.meshes) == len(classic.meshes) and all(
        a.id == b.id and a.bsdf_id == b.bsdf_id and a.emitter is None and b.emitter is None
        and _same_arrays(a.mesh, b.mesh) for a, b in zip(other.meshes, classic.meshes))
    return (other.plugins.get("sensor") == classic.plugins.get("sensor") and other.shape_ids == classic.shape_ids
            and same_meshes and all(l.area is None for l in scene.lights)
            and all(other.plugins.get(k) == classic.plugins.get(k) for k in classic.shape_ids
                    if k in classic.plugins))


def validate_scene(path: str, options: ValidateOptions = ValidateOptions(),
                   overrides: Sequence[tuple[str, str, Any]] = (), *, name: Optional[str] = None,
                   scene: Optional[Scene] = None, live=None, read_seconds: Optional[float] = None) -> ValidationResult:
    """Render ``path``, compare with the float64 reference(s), judge, return the record and images.

    ``overrides``: (prim path, attribute name, value) triples applied in the stage's session
    layer (the user's file is never rewritten), for sweeps.  ``name``: the record's label
    (default: the file name without extension).  Frames (:mod:`scenecompiler.runs.animation`): ``scene``
    the model already read from the opened stage (``read_seconds`` it took), ``live`` a
    :class:`scenecompiler.mitsuba.live.LiveScene` updated in place for a classic render.  Bad input
    raises SceneError.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if scene is None:
        scene = load_scene(path, time=options.time, camera=options.camera, width=options.width,
                           height=options.height, mode=options.mode, overrides=overrides, headlight=options.headlight)
    timings["read_usd"] = time.perf_counter() - t0 if read_seconds is None else read_seconds
    mode = scene.light_model.mode
    full_scene = scene
    notes = list(scene.notes)  # e.g. the automatic camera
    notes += [f"{i.prim_path}: {i.feature}: {i.reason}" for i in scene.ignored + scene.approximations]
    missing = left_out(scene, mode)
    if mode == "physical":
        scene, more = physical_validation_scene(scene)
        notes += more
    spp = options.spp or 1
    # Every validation render is deterministic (classic, or physical delta lights at pixel centres).
    tol = options.tol if options.tol is not None else DEFAULT_TOL
    variant = set_variant(options.variant)
    integrator = "phong_local" if mode == "classic" else "direct"
    want_terms = options.terms and terms_supported(mode, spp)
    want_lights = options.per_light and terms_supported(mode, spp) and bool(scene.lights)
    if options.per_light and not want_lights:
        notes.append("per-light images: compared at 1 spp, for a scene with lights (docs/model.md §9): none")
    if want_lights and len(scene.lights) > MAX_PER_LIGHT:
        notes.append(f"per-light images: the first {MAX_PER_LIGHT} of {len(scene.lights)} lights only")
    if options.terms and not want_terms:
        notes.append("per-term images: compared at 1 spp only (docs/model.md §9): not compared")
    bopts = BuildOptions(mode=mode, integrator=integrator, spp=spp, seed=options.seed, terms=want_terms)
    if mode == "physical" or not scene.shapes or want_terms:
        live = None  # per-light scenes, or render_scene's background-only path: built at every frame
    if mode == "physical":
        res = render_per_light(scene, bopts)
    elif live is not None:
        res = _render_live(scene, bopts, live)
    else:
        res = render_scene(scene, bopts, warmup=True)
    timings["compile"] = res.compile_seconds
    timings["render"] = res.render_seconds

    refs = _references(scene, bopts, spp, options.analytic, live, want_terms, res, timings, notes)
    if not refs.images:
        raise SceneError("no reference could be computed (the analytic caster refused and the AOV path needs "
                         "classic mode at 1 spp)", file=path)
    metrics: dict[str, dict] = {}
    for k, ref in refs.images.items():
        metrics[k] = compared(res.image, ref, tol)
    visibility = scene.light_model.shadows or mode == "physical"
    if visibility:
        # docs/model.md §7 "Visibility ambiguity": the same rule for both comparisons, at their own hit points
        t1 = time.perf_counter()
        for kind, ref in refs.images.items():
            if kind == "aov":
                reevaluate, cand = aov_reevaluation(scene, mode, ref, refs.aov_hits)
            else:
                reevaluate, cand = analytic_reevaluation(scene, mode, spp), None
            metrics[kind].update(explain_visibility(res.image, ref, tol, reevaluate, cand))
        timings["visibility_explained"] = time.perf_counter() - t1
    primary = "aov" if "aov" in refs.images else "analytic"
    agrees, crit = judge(metrics, primary, tol=tol, visibility=visibility,
                         visibility_fraction=options.visibility_fraction,
                         silhouette_fraction=options.silhouette_fraction)
    render_img, ref_img = res.image, refs.images[primary]
    ext = extended_scene(full_scene) if mode == "physical" else None
    mc = det_pair = None
    if ext is not None:
        # The extended sources: a Monte Carlo render, judged statistically (scenecompiler/validation/montecarlo.py).
        mc = check_extended(ext, seed=options.seed)
        metrics["statistical"] = mc.to_dict()
        timings.update(mc.timings)
        agrees = agrees and mc.stat.passed
        crit += (f"; extended sources (a {mc.passes}-pass Monte Carlo render, {mc.spp} spp): explained by its "
                 f"noise (docs/model.md §5, statistical rule; {int(mc.mask.size - mc.mask.sum())} silhouette "
                 "pixels left out)")
        notes += _extended_notes(mc)
        det_pair = (render_img, ref_img)
        render_img = (render_img.astype(np.float64) + mc.mean).astype(np.float32)
        ref_img = ref_img + mc.reference

    t_images, light_prims = _term_images(scene, bopts, res, refs.parts, want_terms, want_lights, timings)
    t_metrics = None
    if t_images is not None:
        t_metrics = term_metrics(t_images.render, t_images.reference, tol)
        for k, prim in light_prims.items():
            t_metrics[k]["light"] = prim
    g_render = g_direct = g_metrics = None
    if options.global_:
        t2 = time.perf_counter()
        g_render, g_direct, g_metrics = _global(full_scene, spp, options.seed, tol)
        timings["global"] = time.perf_counter() - t2
    arb = arbiter_of(mode, options.arbiter, agrees, full_scene, ext, render_img, ref_img, det_pair, tol, mc,
                     seed=options.seed, timings=timings, notes=notes)
    record = ValidationRecord(
        name=name or os.path.splitext(os.path.basename(path))[0], scene=os.path.abspath(os.fspath(path)),
        status=status_of(agrees, missing), mode=mode, variant=variant, integrator=res.integrator, spp=spp,
        tol=tol, width=int(res.image.shape[1]), height=int(res.image.shape[0]), criterion=crit, primary=primary,
        metrics=metrics, reference_kind=primary, timings=timings, features=tuple(sorted(scene.features)),
        notes=tuple(notes), left_out=tuple(missing), global_metrics=g_metrics, term_metrics=t_metrics,
        overrides=tuple(tuple(o) for o in overrides), arbiter=None if arb is None else arb.to_dict())
    return ValidationResult(record=record.replace(**_plain_numbers(record)), render=render_img,
                            reference=ref_img, global_render=g_render, global_direct=g_direct,
                            terms=t_images, extended=mc, deterministic=det_pair)


@dataclass
class _References:
    """The float64 references of one validation: ``images`` by kind ('aov': the model at Mitsuba's own
    hit points, 'analytic': at the float64 caster's), the aov hit points (for
    :mod:`.visibility_check`) and the per-term parts of the aov reference (``terms``), or None."""

    images: dict[str, np.ndarray]
    aov_hits: dict
    parts: Optional[dict]


def _references(scene: Scene, bopts: BuildOptions, spp: int, analytic: bool, live, want_terms: bool,
                rendered: RenderResult, timings: dict, notes: list) -> _References:
    """The aov reference (1 spp only) and the analytic one (``analytic``), timed into ``timings``; a
    caster refusal of the analytic one becomes a note.

    The two run side by side, each on its share of the threads: most of a reference of many lights is
    Python's per-light work, which holds the GIL, so one reference split over two threads gains little;
    two references, one a thread, overlap (physical, 512 lights: 2.37 s against 2.87 s for the two one
    after the other).  Each timing is its own wall time, alongside the other.  With one reference
    thread (SCENECOMPILER_REFERENCE_THREADS=1, or one core) they run one after the other."""
    mode = bopts.mode
    out = _References({}, {}, None)
    both = spp == 1 and analytic and reference_threads() >= 2
    threads = reference_threads() // 2 if both else None

    def analytic_image() -> tuple[np.ndarray, float]:
        t1 = time.perf_counter()
        img = np.asarray(reference_image(scene, spp=spp, mode=mode, threads=threads), dtype=np.float64)
        return img, time.perf_counter() - t1

    with ThreadPoolExecutor(max_workers=1) as pool:
        later = pool.submit(analytic_image) if both else None
        if spp == 1:
            out.images["aov"], timings["reference_aov"], out.parts = _aov_reference(
                scene, bopts, mode, live, want_terms, out.aov_hits, rendered=rendered, threads=threads)
        if analytic:
            try:
                out.images["analytic"], timings["reference_analytic"] = later.result() if both else analytic_image()
            except SceneError as e:
                notes.append(f"analytic reference skipped: {e}")
    return out


def _extended_notes(mc: ExtendedCheck) -> list[str]:
    """What the summary says of the extended sources' Monte Carlo check beyond pass or fail."""
    notes = list(mc.stat.reasons) if not mc.stat.passed else []
    if mc.float32_origins_pass:
        notes.append("extended sources: against the reference whose shadow rays start where a float32 renderer "
                     "starts them (p + (1 + max|p_i|) * 1500 * 2^-24 m along the normal, docs/model.md §7 "
                     "'Visibility ambiguity') the render passes: the disagreement is the renderer's ray offset, "
                     "large against this scene's features; still a FAIL (docs/model.md §5: Monte Carlo "
                     "differences must be explained by noise)")
    if mc.failed_at_spp:
        counts = ", ".join(str(n) for n in mc.failed_at_spp)
        notes.append(f"extended sources: the check failed at {counts} spp and was rendered again with 4x the "
                     f"samples; the verdict is the {mc.spp}-spp render's (docs/model.md §5)")
    if not mc.stat.powered and math.isfinite(mc.stat.min_detectable_bias):  # inf: a black reference, no scale
        notes.append(f"statistical check underpowered: at {mc.spp} spp it detects image-mean biases of "
                     f"{mc.stat.min_detectable_bias:.2%} and more, not the 1% docs/model.md §5 promises")
    return notes


def _term_images(scene: Scene, bopts: BuildOptions, res: RenderResult, parts: Optional[dict], want_terms: bool,
                 want_lights: bool, timings: dict) -> tuple[Optional[TermImages], dict[str, str]]:
    """The per-term images (the render's term AOVs beside the aov reference's ``parts``) and, with
    ``want_lights``, one render and reference per light (docs/model.md §9): (the images, None without
    either; per-light key -> the light's prim path)."""
    if not (want_terms or want_lights):
        return None, {}
    render: dict[str, np.ndarray] = {}
    reference: dict[str, np.ndarray] = {}
    prims: dict[str, str] = {}
    if want_terms:
        common = [k for k in parts if k in res.aovs]
        render.update({k: res.aovs[k] for k in common})
        reference.update({k: parts[k] for k in common})
    if want_lights:
        t2 = time.perf_counter()
        plain = replace(bopts, terms=False)
        render_one = (lambda s: render_per_light(s, plain).image) if bopts.mode == "physical" else \
            (lambda s: render_scene(s, plain).image)
        lights, prims = per_light_images(scene, render_one, lambda s: _aov_reference(s, bopts, bopts.mode)[0])
        render.update(lights.render)
        reference.update(lights.reference)
        timings["per_light"] = time.perf_counter() - t2
    return TermImages(render=render, reference=reference), prims


def _render_live(scene: Scene, opts: "BuildOptions", live) -> "RenderResult":
    """Render ``scene`` with the LiveScene ``live`` (updated in place, or rebuilt); ``compile`` is the
    update or build time, ``render`` the render.  After a build the time is a warm render's, as
    ``render_scene(warmup=True)`` gives (:func:`.mitsuba.render.warm_render`); after an in-place update
    of values ``phong_local`` reads as Python numbers (light parameters, the eye), the timed render
    includes tracing the new kernel."""
    import mitsuba as mi
    from ..mitsuba.render import RenderResult, timed, warm_render
    t0 = time.perf_counter()
    action = live.set(scene, opts)
    t1 = time.perf_counter()
    arr, render_s = (warm_render if action == "built" else timed)(live.render)
    return RenderResult(image=np.ascontiguousarray(arr[..., :3]), variant=mi.variant(), integrator=opts.integrator,
                        spp=opts.spp, compile_seconds=t1 - t0, render_seconds=render_s)


def _plain_numbers(record: ValidationRecord) -> dict[str, Any]:
    """The record's nested values as JSON gives them back, so that a record made here equals one read
    back from results.jsonl or returned by a Dask worker."""
    d = record.to_dict()
    return {"metrics": d["metrics"], "timings": d["timings"], "global_metrics": d["global_metrics"],
            "term_metrics": d["term_metrics"], "arbiter": d["arbiter"],
            "overrides": tuple(tuple(o) for o in d["overrides"])}


def _global(scene: Scene, spp: int, seed: int, tol: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """``--global``: path-traced and direct physical renders of the whole scene (area lights and the
    environment included), as ``render`` makes them (:mod:`scenecompiler.mitsuba.sampling`), and what
    global illumination adds."""
    g_spp = max(spp, 64)
    gp = render_scene(scene, render_options("physical", g_spp, "path", seed))
    gd = render_scene(scene, render_options("physical", g_spp, "direct", seed))
    diff = gp.image.astype(np.float64) - gd.image.astype(np.float64)
    g_metrics = {"spp": g_spp, "mean_added": float(np.mean(diff)), "max_added": float(np.max(diff)),
                 "fraction_of_light_from_gi": float(np.sum(diff) / max(np.sum(gp.image), 1e-30)),
                 **{f"vs_direct_{k}": v for k, v in compare(gp.image, gd.image, tol=tol).to_dict().items()
                    if k in ("rmse", "max_abs", "mean_abs", "psnr")}}
    return gp.image, gd.image, g_metrics


def physical_validation_scene(scene: Scene) -> tuple[Scene, list[str]]:
    """The part of a physical scene the deterministic per-light render can be compared on, and notes.

    Delta lights (point, spot, ideal directional) and emission as seen.  The extended sources the
    reference models but whose render is a Monte Carlo estimate
    (:func:`scenecompiler.reference.coverage.extended_sources`: area lights, DistantLights with angle,
    the DomeLight, the emissive surfaces that light others) are left out of this render and reference; what the reference does not model at
    all is named by :func:`scenecompiler.reference.coverage.left_out` (the validation is then
    INCOMPLETE).  A thin lens is validated as the pinhole at its centre (a note)."""
    notes = [f"{item}: in the reference, but its render is a Monte Carlo estimate: not in the deterministic "
             "comparison" for item in extended_sources(scene, "physical")]
    kept = tuple(l for l in scene.lights if l.area is None and not (l.kind == "directional" and l.angle > 0.0))
    lm = replace(scene.light_model, ambient=BLACK, environment=None)
    # an emissive surface that lights others is an extended source: its emission is in the Monte Carlo part
    lamps = {id(s) for s in emitting_shapes(scene)}
    shapes = tuple(replace(s, material=replace(s.material, emission=BLACK)) if id(s) in lamps else s
                   for s in scene.shapes)
    cam = scene.camera
    if cam.aperture_radius > 0:
        # docs/model.md §6 "Camera": the thin lens is a render feature; validation frames the same image
        # through the pinhole at the lens centre (in focus everywhere)
        notes.append(f"{cam.prim_path}: depth of field (thin lens, aperture radius {cam.aperture_radius:.4g} m, "
                     f"focus {cam.focus_distance:.4g} m) not validated: validated as the pinhole at the lens centre")
        cam = replace(cam, aperture_radius=0.0, focus_distance=0.0)
    return replace(scene, lights=kept, shapes=shapes, light_model=lm, camera=cam), notes


def render_per_light(scene: Scene, opts: BuildOptions) -> RenderResult:
    """Physical mode, deterministically: every delta light (and the emission seen directly) in one
    ``phong_direct`` render (:mod:`scenecompiler.mitsuba.physical_direct`; no light sampling, so no noise;
    checked against Mitsuba's ``direct`` light by light in tests/plugin/test_phong_direct.py)."""
    return render_all_delta_lights(scene, opts)
