"""Bench configurations: options, the classic equivalent and physical variants of a scene, built-in baselines, scene dicts."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..util.errors import SceneError
from ..mitsuba.build import BuildOptions, build_scene
from ..mitsuba.loading import load_built
from ..mitsuba.sensor import look_at, sensor_dict
from ..model import BLACK, Light, LightModel, Material, Scene

CONFIGS: tuple[str, ...] = ("phong_local", "direct", "path", "direct_builtin", "path_builtin")
#: Each configuration's built-in baseline for the ratios.
BASELINE: dict[str, str] = {"phong_local": "direct_builtin", "direct": "direct_builtin", "path": "path_builtin"}
SAMPLERS: tuple[str, ...] = ("stratified", "independent")
VARIANT_ORDER: tuple[str, ...] = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
RMSE_TARGET = 1e-3
PATH_MAX_DEPTH = 2
#: Camera samples per render pass (Mitsuba's samples_per_pass): bounds the JIT wavefront's memory.
MAX_WAVEFRONT = 1 << 22
EQUIVALENCE_TOL = 1e-9

FULL = dict(width=64, spp=(1, 4, 16, 64, 256, 1024), scalar_width=32, scalar_spp=(1, 4, 16),
            reference_cost_width=1024, repeats=3)
QUICK = dict(width=32, spp=(1, 4, 16, 64), scalar_width=8, scalar_spp=(1, 4), reference_cost_width=128,
             repeats=1)


@dataclass(frozen=True)
class BenchOptions:
    """What to run; ``None`` fields take the FULL (or, with ``quick``, the QUICK) defaults.

    width: image width of the JIT variants (the height keeps the scene's
    aspect); spp: their sweep (perfect squares for the stratified sampler).
    scalar_width / scalar_spp: the scalar_rgb sweep (Python plugins are
    called per ray there, so it is small); the JIT variants are rendered at
    that size too, for the scalar/JIT ratios.  variants: None = every
    variant that works here.  reference_cost_width: the square image for
    the reference-cost measurement (0: skip).
    """

    quick: bool = False
    variants: Optional[tuple[str, ...]] = None
    width: Optional[int] = None
    spp: Optional[tuple[int, ...]] = None
    scalar_width: Optional[int] = None
    scalar_spp: Optional[tuple[int, ...]] = None
    samplers: tuple[str, ...] = SAMPLERS
    configs: tuple[str, ...] = CONFIGS
    repeats: Optional[int] = None
    seed: int = 0
    reference_cost_width: Optional[int] = None
    progress: bool = True

    def resolved(self, name: str):
        v = getattr(self, name)
        return (QUICK if self.quick else FULL)[name] if v is None else v


# ---------------------------------------------------------------------------------------------------------
# Scene variants (model level)
# ---------------------------------------------------------------------------------------------------------

def resized(scene: Scene, width: int) -> Scene:
    """``scene`` with its film ``width`` pixels wide, the height keeping the aspect."""
    cam = scene.camera
    h = max(1, int(round(width * cam.height / cam.width)))
    return dataclasses.replace(scene, camera=dataclasses.replace(cam, width=int(width), height=h))


def physical_scene(scene: Scene) -> Scene:
    """The scene in physical mode without the DomeLight ambient (the reference has no environment)."""
    lm = dataclasses.replace(scene.light_model, mode="physical", ambient=BLACK, environment=None)
    return dataclasses.replace(scene, light_model=lm)


def classic_equivalent(scene: Scene) -> Scene:
    """The classic scene whose docs/model.md §2 image is docs/model.md §3's direct lighting (module docstring).

    kd' = kd/pi, ks' = ks (n+2)/(2 pi), lobe 'phong', emission kept; lights
    with inverse_square attenuation (directional: none), no Ca/Cd/Cs; no
    ambient, shadows on, clamp off, local viewer iff perspective.  Where a
    ks' exceeds 1 (the BSDF accepts reflectances in [0, 1]) all kd', ks' are
    divided by the largest coefficient and all light colours multiplied by it.
    """
    coeffs = {m: (tuple(c / math.pi for c in m.kd), tuple(c * (m.exponent + 2.0) / (2.0 * math.pi) for c in m.ks))
              for m in scene.materials}
    # The BSDF takes reflectances in [0, 1] only: when ks (n+2)/(2 pi) exceeds 1, every kd, ks is divided and
    # every light colour multiplied by the same factor, which leaves each product C kd, C ks unchanged.
    scale = max([1.0] + [max(kd + ks) for kd, ks in coeffs.values()])
    mats: dict[Material, Material] = {}
    for m, (kd, ks) in coeffs.items():
        kd = tuple(c / scale for c in kd)
        mats[m] = dataclasses.replace(m, ka=kd, kd=kd, ks=tuple(c / scale for c in ks), lobe="phong")
    shapes = tuple(dataclasses.replace(s, material=mats[s.material]) for s in scene.shapes)
    lights = tuple(dataclasses.replace(l, attenuation="none" if l.kind == "directional" else "inverse_square",
                                       color=tuple(c * scale for c in l.color), ambient=BLACK, diffuse=None,
                                       specular=None) for l in scene.lights)
    lm = scene.light_model
    lm2 = LightModel(ambient=BLACK, local_viewer=scene.camera.projection == "perspective", two_sided=lm.two_sided,
                     shadows=True, clamp=False, mode="classic", background=lm.background)
    return dataclasses.replace(scene, shapes=shapes, lights=lights, light_model=lm2)


def builtin_exact(scene: Scene) -> bool:
    """True when the built-in scene has the model's BRDF and emitters (diffuse only; point/directional)."""
    return (all(not m.has_specular for m in scene.materials)
            and all(l.kind in ("point", "directional") and l.area is None for l in scene.lights))


def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def builtin_bsdf(m: Material, two_sided: bool = False) -> dict:
    """``diffuse`` (ks = 0) or ``roughplastic`` (module docstring for the mapping)."""
    if not m.has_specular:
        d: dict[str, Any] = {"type": "diffuse", "reflectance": _rgb(m.kd)}
    else:
        f0 = min(0.95, max(1e-4, float(np.mean(m.ks))))
        s = math.sqrt(f0)
        d = {"type": "roughplastic", "distribution": "beckmann",
             "alpha": float(math.sqrt(2.0 / (float(m.exponent) + 2.0))),
             "diffuse_reflectance": _rgb(m.kd), "int_ior": float((1.0 + s) / (1.0 - s)), "ext_ior": 1.0}
    return {"type": "twosided", "bsdf": d} if two_sided else d


def builtin_light(light: Light) -> dict:
    """Mitsuba's ``point`` / ``spot`` / ``directional`` for a model light (physical: C in W/sr or W/m^2)."""
    if light.kind == "directional":
        return {"type": "directional", "direction": list(map(float, light.direction)),
                "irradiance": _rgb(light.color)}
    if light.kind == "point":
        return {"type": "point", "position": list(map(float, light.position)), "intensity": _rgb(light.color)}
    p = np.asarray(light.position, np.float64)
    a = np.asarray(light.direction, np.float64)
    a = a / np.linalg.norm(a)
    up = [0.0, 1.0, 0.0] if abs(a[1]) < 0.9 else [1.0, 0.0, 0.0]
    cutoff = min(float(light.cutoff_angle), 90.0)
    theta0 = cutoff * (1.0 - min(1.0, max(0.0, float(light.softness))))
    # the float64 frame rounded once (sensor.look_at), as for our own sensor: not origin + axis in float32
    return {"type": "spot", "to_world": look_at(p, a, up),
            "intensity": _rgb(light.color), "cutoff_angle": cutoff, "beam_width": max(1e-3, min(theta0, cutoff - 1e-3))}


def builtin_scene_dict(scene: Scene, integrator: dict, sensor: dict):
    """The built-in-only Mitsuba build of ``scene`` (physical): same shapes and camera, Mitsuba's own
    BSDFs and emitters swapped in by the build's ids (a :class:`scenecompiler.mitsuba.build.BuiltScene`)."""
    b = build_scene(physical_scene(scene), BuildOptions(mode="physical", integrator="direct"))
    b.plugins["integrator"], b.plugins["sensor"] = integrator, sensor
    two = scene.light_model.two_sided
    for bid, m in zip(b.bsdf_ids, scene.materials):
        b.bsdfs[bid] = builtin_bsdf(m, two)
    for lid, l in zip(b.light_ids, scene.lights):
        if str(b.plugins[lid].get("type", "")).startswith("phong_"):
            b.plugins[lid] = builtin_light(l)
    return b


def load_mitsuba(built):
    """Load a (possibly edited) build (:func:`scenecompiler.mitsuba.loading.load_built`)."""
    return load_built(built)


def _sampler(kind: str, spp: int, seed: int) -> dict:
    if kind == "stratified":
        root = int(round(math.sqrt(spp)))
        if root * root != spp:
            raise SceneError(f"spp = {spp} is not a perfect square (the stratified sampler needs N x N)")
        return {"type": "stratified", "sample_count": spp, "jitter": False, "seed": seed}
    if kind == "independent":
        return {"type": "independent", "sample_count": spp, "seed": seed}
    raise SceneError(f"unknown sampler {kind!r} (stratified or independent)")


def _spp_per_pass(scene: Scene, spp: int) -> int:
    px = scene.camera.width * scene.camera.height
    per = max(1, MAX_WAVEFRONT // max(1, px))
    if per >= spp:
        return spp
    while spp % per:   # whole passes only
        per -= 1
    return per


def config_dict(config: str, scene: Scene, spp: int, sampler: str, seed: int):
    """The Mitsuba build (:class:`scenecompiler.mitsuba.build.BuiltScene`) of one bench configuration
    (module docstring of :mod:`scenecompiler.bench`)."""
    sensor = sensor_dict(scene.camera, spp, seed)
    sensor["sampler"] = _sampler(sampler, spp, seed)
    spp_pass = _spp_per_pass(scene, spp)
    if config == "phong_local":
        d = build_scene(classic_equivalent(scene), BuildOptions(mode="classic", spp=spp, seed=seed))
    elif config in ("direct", "path"):
        d = build_scene(physical_scene(scene), BuildOptions(
            mode="physical", integrator=config, spp=spp, seed=seed,
            max_depth=PATH_MAX_DEPTH if config == "path" else -1))
    elif config in ("direct_builtin", "path_builtin"):
        integ = {"type": "direct"} if config == "direct_builtin" else {"type": "path", "max_depth": PATH_MAX_DEPTH}
        d = builtin_scene_dict(scene, integ, sensor)
    else:
        raise SceneError(f"unknown bench configuration {config!r} (one of {', '.join(CONFIGS)})")
    d.plugins["sensor"] = sensor
    if spp_pass < spp:
        d.plugins["integrator"] = dict(d.plugins["integrator"], samples_per_pass=spp_pass)
    return d


# ---------------------------------------------------------------------------------------------------------
# Measuring
# ---------------------------------------------------------------------------------------------------------
