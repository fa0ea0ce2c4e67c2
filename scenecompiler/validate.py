"""The cross-check harness: render a USD scene, evaluate the float64 reference, compare, report.

USD --read--> Scene --build/render--> image --+
                 \\--reference (float64)------+--compare--> Metrics --> report

Functions
---------
- :func:`validate_scene` -- one scene -> :class:`ValidationResult`.
- :func:`validate_files` -- several scenes (serial here; see :mod:`scenecompiler.batch`
  for Dask), then ``report.html`` / ``report.json``.

Two references:

- **aov**: Mitsuba's built-in ``aov`` integrator reports, for the very same
  camera samples, the hit position, shading normal and shape of each pixel;
  the float64 model is evaluated there.  This isolates *shading* error.
  Only at 1 spp (an average of positions means nothing).
- **analytic**: the float64 ray caster finds the surface point itself, so it
  checks everything end to end (camera, geometry, shading).  Pixels on a
  silhouette may hit different surfaces in float32 and float64; the pass rule
  allows a small fraction of such pixels.

Pass rule (documented in the README): no NaN/Inf; aov: max |r - ref| /
max(1, |ref|) <= ``tol`` (:func:`scaled_error`), or with shadows on at most
``shadow_fraction`` of the pixels over ``tol``; analytic: at most
``silhouette_fraction`` of its pixels over ``tol``.  Physical scenes are
rendered deterministically by :func:`render_per_light` on the part of the
scene the reference models (:func:`physical_validation_scene`).
"""
from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Optional, Sequence

import numpy as np

from .errors import SceneError
from .model import Scene

if TYPE_CHECKING:  # imported lazily at run time: Mitsuba needs a variant first
    from .mitsuba.build import BuildOptions
    from .mitsuba.render import RenderResult

DEFAULT_TOL = {"classic": 1e-4, "physical": 2e-3}
DEFAULT_SPP = {"classic": 1, "physical": 16}
SILHOUETTE_FRACTION = 0.01
SHADOW_FRACTION = 0.001


@dataclass(frozen=True)
class ValidateOptions:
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
    shadow_fraction: float = SHADOW_FRACTION


@dataclass
class ValidationResult:
    name: str
    scene_path: str
    mode: str
    variant: str
    integrator: str
    spp: int
    tol: float
    passed: bool
    criterion: str
    primary: str
    metrics: dict[str, dict]
    render: np.ndarray
    reference: np.ndarray
    reference_kind: str
    timings: dict[str, float]
    features: list[str]
    notes: list[str]
    global_render: Optional[np.ndarray] = None
    global_direct: Optional[np.ndarray] = None
    global_metrics: Optional[dict] = None
    images: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "scene": self.scene_path, "mode": self.mode, "variant": self.variant,
                "integrator": self.integrator, "spp": self.spp, "tol": self.tol, "passed": self.passed,
                "criterion": self.criterion, "primary": self.primary, "metrics": self.metrics,
                "reference_kind": self.reference_kind, "timings": self.timings, "features": self.features,
                "notes": self.notes, "global_metrics": self.global_metrics, "images": self.images,
                "width": int(self.render.shape[1]), "height": int(self.render.shape[0])}


def _aov_reference(scene: Scene, mscene_opts, mode: str) -> tuple[np.ndarray, float]:
    """Float64 model at the hit points Mitsuba's built-in ``aov`` integrator reports (1 spp)."""
    import mitsuba as mi
    from .mitsuba.build import BuildOptions, load_scene
    from .mitsuba.render import model_shape_index
    from .reference import shade_points
    t0 = time.perf_counter()
    opts = BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=mscene_opts.seed)
    ms = load_scene(scene, opts)
    textured = any(m.textured for m in scene.materials)
    # the texture coordinates at the same hits, for textured materials (Mitsuba's interpolated mesh uvs)
    aovs = "pp:position,nn:sh_normal,si:shape_index" + (",uv:uv" if textured else "")
    aov = mi.load_dict({"type": "aov", "aovs": aovs})
    img = np.array(mi.render(ms, integrator=aov, spp=1, seed=mscene_opts.seed), dtype=np.float64)
    h, w = img.shape[:2]
    pos = img[..., 0:3].reshape(-1, 3)
    nrm = img[..., 3:6].reshape(-1, 3)
    shape_index = model_shape_index(ms, img[..., 6]).reshape(-1)
    uvs = img[..., 7:9].reshape(-1, 2) if textured else None
    out = shade_points(scene, pos, nrm, shape_index, mode=mode, uvs=uvs)
    return np.asarray(out, dtype=np.float64).reshape(h, w, 3), time.perf_counter() - t0


def validate_scene(path: str, options: ValidateOptions = ValidateOptions(),
                   overrides: Sequence[tuple[str, str, Any]] = ()) -> ValidationResult:
    """Render ``path``, compare with the float64 reference(s), return the numbers and images.

    ``overrides``: (prim path, attribute name, value) triples applied in the
    stage's session layer (the user's file is never rewritten), for sweeps.
    """
    from .compare import compare
    from .mitsuba.build import BuildOptions
    from .mitsuba.render import render_scene
    from .mitsuba.variants import set_variant
    from .reference import reference_image
    from .usd import read_stage

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    extra = {"overrides": tuple(overrides)} if overrides else {}
    scene = read_stage(path, time=options.time, camera=options.camera, width=options.width,
                       height=options.height, mode=options.mode, **extra)
    if options.headlight and not scene.lights:
        from .api import with_headlight
        scene = with_headlight(scene)
    timings["read_usd"] = time.perf_counter() - t0
    mode = scene.light_model.mode
    full_scene = scene
    notes = [f"{i.prim_path}: {i.feature}: {i.reason}" for i in scene.ignored + scene.approximations]
    if mode == "physical":
        scene, excluded = physical_validation_scene(scene)
        notes += excluded
        if not scene.lights and not any(m.has_emission for m in scene.materials):
            warnings.warn(f"{path}: physical mode: no delta light and no emission left to validate (see the notes); "
                          "the comparison is of two black images", RuntimeWarning, stacklevel=2)
    spp = options.spp or default_spp(scene)
    # A deterministic render (no sampling noise) is held to the classic tolerance.
    deterministic = mode == "physical" or spp == 1
    tol = options.tol if options.tol is not None else (DEFAULT_TOL["classic"] if deterministic else DEFAULT_TOL[mode])
    variant = set_variant(options.variant)
    integrator = "phong_local" if mode == "classic" else "direct"
    bopts = BuildOptions(mode=mode, integrator=integrator, spp=spp, seed=options.seed)
    if mode == "physical":
        res = render_per_light(scene, bopts)
    else:
        res = render_scene(scene, bopts, warmup=True)
    timings["compile"] = res.compile_seconds
    timings["render"] = res.render_seconds

    metrics: dict[str, dict] = {}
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
    for k, ref in refs.items():
        metrics[k] = compare(res.image, ref, tol=tol).to_dict()
        metrics[k]["max_scaled_error"] = scaled_error(res.image, ref)
    primary = "aov" if "aov" in refs else "analytic"
    m = metrics[primary]
    if primary == "aov":
        if scene.light_model.shadows:
            # A point on a shadow terminator can be visible in float32 and occluded in float64.
            ok = _finite_ok(m) and m["fraction_over_tol"] <= options.shadow_fraction
            crit = (f"aov (shadows on): no NaN/Inf and at most {options.shadow_fraction:.1%} of pixels over tol "
                    "(points on shadow boundaries may flip visibility between float32 and float64)")
        else:
            ok = _finite_ok(m) and m["max_scaled_error"] <= tol
            crit = "aov: max |render - reference| / max(1, |reference|) <= tol and no NaN/Inf"
    else:
        ok = _finite_ok(m) and m["fraction_over_tol"] <= options.silhouette_fraction
        crit = (f"analytic: no NaN/Inf and at most {options.silhouette_fraction:.0%} of pixels over tol "
                "(sub-pixel samples on silhouettes may hit different surfaces in float32 and float64)")
    if primary != "analytic" and "analytic" in metrics:
        a = metrics["analytic"]
        ok = ok and _finite_ok(a) and a["fraction_over_tol"] <= options.silhouette_fraction
        crit += f"; analytic: at most {options.silhouette_fraction:.0%} of pixels over tol (silhouettes)"

    g_render = g_direct = g_metrics = None
    if options.global_:
        from .compare import compare as _cmp
        t2 = time.perf_counter()
        g_spp = max(spp, 64)
        # The whole scene (area lights and environment included), as Monte Carlo estimates.
        gp = render_scene(full_scene, BuildOptions(mode="physical", integrator="path", spp=g_spp,
                                                   seed=options.seed, jitter=True))
        gd = render_scene(full_scene, BuildOptions(mode="physical", integrator="direct", spp=g_spp,
                                                   seed=options.seed, jitter=True))
        g_render, g_direct = gp.image, gd.image
        diff = g_render.astype(np.float64) - g_direct.astype(np.float64)
        g_metrics = {"spp": g_spp, "mean_added": float(np.mean(diff)), "max_added": float(np.max(diff)),
                     "fraction_of_light_from_gi": float(np.sum(diff) / max(np.sum(g_render), 1e-30)),
                     **{f"vs_direct_{k}": v for k, v in _cmp(g_render, g_direct, tol=tol).to_dict().items()
                        if k in ("rmse", "max_abs", "mean_abs", "psnr")}}
        timings["global"] = time.perf_counter() - t2
    name = os.path.splitext(os.path.basename(path))[0]
    return ValidationResult(name=name, scene_path=os.fspath(path), mode=mode, variant=variant,
                            integrator=res.integrator, spp=spp, tol=tol, passed=bool(ok), criterion=crit,
                            primary=primary, metrics=metrics, render=res.image, reference=refs[primary],
                            reference_kind=primary, timings=timings, features=sorted(scene.features), notes=notes,
                            global_render=g_render, global_direct=g_direct, global_metrics=g_metrics)


def scaled_error(render: np.ndarray, reference: np.ndarray) -> float:
    """max |render - reference| / max(1, |reference|): absolute for values up to 1 (every clamped
    image), relative above 1, so one tolerance serves unclamped HDR values (1e24 at a light at the
    shading point) too.  Non-finite pixels give inf."""
    r = np.asarray(render, np.float64)
    ref = np.asarray(reference, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        e = np.abs(r - ref) / np.maximum(1.0, np.abs(ref))
    if not np.all(np.isfinite(e)):
        return float("inf")
    return float(e.max()) if e.size else 0.0


def default_spp(scene: Scene) -> int:
    """1 spp: pixel centres.  Classic renders are deterministic; physical ones are made so by
    :func:`render_per_light`.  Larger square counts give stratum centres, matched by the reference."""
    return 1


def physical_validation_scene(scene: Scene) -> tuple[Scene, list[str]]:
    """The part of a physical scene the float64 reference models: delta lights (point, spot,
    directional) and emission.  USD area lights and the DomeLight environment are left out of the
    validation render and reference (they need integrals over area and solid angle that the
    direct-lighting reference does not do) and named in the notes."""
    from dataclasses import replace
    from .model import BLACK
    notes = []
    kept = tuple(l for l in scene.lights if l.area is None)
    for l in scene.lights:
        if l.area is not None:
            notes.append(f"{l.prim_path}: area light ({l.area.kind}) not validated in physical mode: the "
                         "reference computes direct lighting from delta lights only")
    lm = scene.light_model
    if any(m.has_emission for m in scene.materials):
        notes.append("emission is validated as seen directly; the light emissive surfaces cast on others is "
                     "not in the direct-lighting reference")
    if any(c != 0 for c in lm.ambient):
        notes.append("DomeLight environment not validated in physical mode (not in the direct-lighting reference)")
        lm = replace(lm, ambient=BLACK)
    return replace(scene, lights=kept, light_model=lm), notes


def render_per_light(scene: Scene, opts: "BuildOptions") -> "RenderResult":
    """Physical mode, deterministically: every delta light (and the emission seen directly) in one
    ``phong_direct`` render (:mod:`scenecompiler.physical_direct`; no light sampling, so no noise;
    checked against Mitsuba's ``direct`` light by light in tests/test_phong_direct.py)."""
    from .physical_direct import render_all_delta_lights
    return render_all_delta_lights(scene, opts)


def _finite_ok(m: dict) -> bool:
    return m.get("nan_pixels", 0) == 0 and m.get("inf_pixels", 0) == 0


def write_images(result: ValidationResult, directory: str) -> None:
    """EXR render/reference/error beside the report (linear, for people who want the numbers)."""
    from .mitsuba.render import write_image
    os.makedirs(directory, exist_ok=True)
    for kind, img in (("render", result.render), ("reference", result.reference),
                      ("error", np.abs(result.render.astype(np.float64) - result.reference))):
        p = os.path.join(directory, f"{result.name}_{kind}.exr")
        write_image(p, np.asarray(img, dtype=np.float32))
        result.images[kind] = os.path.basename(p)


def validate_files(paths: Sequence[str], options: ValidateOptions = ValidateOptions(),
                   report: Optional[str] = None) -> list[ValidationResult]:
    """Validate each scene (in order) and write the report when ``report`` is a directory."""
    results = [validate_scene(p, options) for p in paths]
    if report:
        from .report.html import write_report
        for r in results:
            write_images(r, report)
        write_report(results, report)
    return results
