"""``scenecompiler peer cycles SCENE...``: Blender's USD importer and Cycles as an independent renderer (docs/peers.md).

- :func:`bpy_python` / :func:`bpy_available` -- the interpreter that imports ``bpy`` (``$SCENECOMPILER_BPY_PYTHON``,
  else this one) and whether it does.
- :func:`surfaces_agree` -- whether Blender's materials express the scene's (Lambertian UsdPreviewSurface only).
- :func:`render_cycles` -- K seeds of one scene, one Blender process (:mod:`.blender_job`), EXR files.
- :func:`peer_scene` -- render and judge one scene (:func:`scenecompiler.peers.judge.judge_images`).

Blender runs in a subprocess, one per scene: its process state (its own USD libraries, its numpy pin) never
mixes with Mitsuba's or usd-core's.  Cycles renders on the CPU with no denoiser, no clamping, a box pixel
filter 0.01 pixel wide (Cycles' minimum: the rays pass through the pixel centres, as the reference evaluates
them, docs/model.md §5), and, where the model is direct light (physical mode, docs/model.md §3), 0 bounces:
the camera ray's hit, lit by light sampling and MIS, direct light only.  Nothing in Cycles' output is
rescaled: what Blender's importer makes of UsdLux's units is what the comparison measures.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Optional

from ..util.errors import SceneError
from ..load import load_scene
from ..model import Scene
from ..validation.scene import ValidationResult
from .judge import judge_images

__all__ = ["IMPORT_OPTIONS", "DEFAULT_SEEDS", "DEFAULT_SPP", "bpy_python", "bpy_available", "surfaces_agree",
           "render_cycles", "peer_scene", "CyclesRender", "BPY_ENV"]

#: ``bpy.ops.wm.usd_import`` keywords, stated in every record (Blender 5.0's defaults, written out).
IMPORT_OPTIONS = {"import_usd_preview": True, "import_lights": True, "import_cameras": True,
                  "import_materials": True, "create_world_material": True, "light_intensity_scale": 1.0,
                  "apply_unit_conversion_scale": True, "scale": 1.0, "import_subdivision": False,
                  "mtl_purpose": "MTL_FULL"}
#: Independent renders (seeds) per scene and Cycles samples per pixel in each: K = 16 x 16 spp, as our own
#: Monte Carlo check (scenecompiler/validation/statistics.py).
DEFAULT_SEEDS = 16
DEFAULT_SPP = 16
#: The environment variable naming a Python that imports bpy (bpy pins numpy < 2: it may live in its own venv).
BPY_ENV = "SCENECOMPILER_BPY_PYTHON"
_JOB = os.path.join(os.path.dirname(os.path.abspath(__file__)), "blender_job.py")
_MARK = "SCENECOMPILER_PEER "


def bpy_python() -> str:
    """``$SCENECOMPILER_BPY_PYTHON``, else this interpreter."""
    return os.environ.get(BPY_ENV) or sys.executable


def bpy_available(python: Optional[str] = None) -> bool:
    """Whether ``python`` (default :func:`bpy_python`) can import bpy (found, not imported: 1 s saved)."""
    code = "import importlib.util, sys; sys.exit(0 if importlib.util.find_spec('bpy') else 1)"
    try:
        return subprocess.run([python or bpy_python(), "-c", code], capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def surfaces_agree(scene: Scene, path: str) -> list[str]:
    """What Blender's materials cannot express as our model does ([] = every surface agrees): every shape
    must be bound to a UsdPreviewSurface with no specular lobe (ks = 0: F0 of ior 1, metallic 0), no texture
    and no emission, whose Principled BSDF is then Lambertian, as our kd / pi (docs/model.md §3)."""
    from pxr import Usd, UsdShade
    stage = Usd.Stage.Open(path)
    out = []
    for s in scene.shapes:
        m = s.material
        why = []
        if m.has_specular:
            why.append(f"a specular lobe ks = {tuple(round(v, 4) for v in m.ks)}")
        if m.textured:
            why.append("a texture")
        if any(c != 0 for c in m.emission):
            why.append("emission")
        prim = stage.GetPrimAtPath(m.name) if m.name.startswith("/") else None
        shader = None
        if prim is not None and prim.IsValid():
            src = UsdShade.Material(prim).ComputeSurfaceSource()
            shader = src[0] if src and src[0] else None
        sid = shader.GetIdAttr().Get() if shader else None
        if sid != "UsdPreviewSurface":
            why.append(f"material {m.name} is {sid or 'not a UsdPreviewSurface'}")
        if why:
            out.append(f"{getattr(s, 'prim_path', None) or m.name}: {', '.join(why)}")
    return out


@dataclass(frozen=True)
class CyclesRender:
    """K Cycles images of one scene: their paths, the seeds, spp, what Blender made of the lights and the
    camera (``info``, :mod:`.blender_job`), and the wall time of the Blender process."""

    images: tuple[str, ...]
    seeds: tuple[int, ...]
    spp: int
    direct: bool
    info: dict
    seconds: float


def render_cycles(path: str, scene: Scene, out_dir: str, *, seeds: int = DEFAULT_SEEDS, spp: int = DEFAULT_SPP,
                  python: Optional[str] = None, timeout: float = 1800.0) -> CyclesRender:
    """Render ``path`` (read as ``scene``) with Cycles, ``seeds`` times, into ``out_dir/<name>_cycles_<k>.exr``."""
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.splitext(os.path.basename(path))[0]
    seed_list = list(range(1, seeds + 1))
    outputs = [os.path.abspath(os.path.join(out_dir, f"{stem}_cycles_{k}.exr")) for k in seed_list]
    direct = scene.light_model.mode == "physical"
    has_dome = any(c != 0 for c in scene.light_model.ambient) or scene.light_model.environment is not None
    job = {"scene": os.path.abspath(path), "camera": scene.camera.prim_path, "width": int(scene.camera.width),
           "height": int(scene.camera.height), "spp": int(spp), "seeds": seed_list, "outputs": outputs,
           "direct": direct, "has_dome": has_dome, "import_options": IMPORT_OPTIONS}
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(job, f)
        job_path = f.name
    t = time.perf_counter()
    try:
        # -P: the job's directory is not put on sys.path (this package's cycles.py would hide Blender's add-on)
        p = subprocess.run([python or bpy_python(), "-P", _JOB, job_path], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise SceneError(f"Blender did not finish in {timeout:g} s", file=path) from None
    finally:
        os.unlink(job_path)
    seconds = time.perf_counter() - t
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith(_MARK)]
    if p.returncode != 0 or not lines or not all(os.path.isfile(o) for o in outputs):
        tail = " ".join((p.stderr or p.stdout or "").strip().splitlines()[-3:])[:300]
        raise SceneError(f"Blender's import or render failed (exit {p.returncode}): {tail}", file=path)
    return CyclesRender(images=tuple(outputs), seeds=tuple(seed_list), spp=spp, direct=direct,
                        info=json.loads(lines[-1][len(_MARK):]), seconds=seconds)


def describe(r: CyclesRender) -> list[str]:
    """The record's notes: how the images were made and what Blender read (docs/peers.md)."""
    opts = ", ".join(f"{k}={v}" for k, v in IMPORT_OPTIONS.items())
    notes = [f"Cycles (Blender {r.info.get('blender', '?')}), CPU, {len(r.seeds)} seeds x {r.spp} spp, no denoiser, "
             f"box filter 0.01 px (pixel centres), {'0 bounces (direct light only)' if r.direct else 'default bounces'}; "
             f"bpy.ops.wm.usd_import({opts}); Cycles' output is not rescaled"]
    for li in r.info.get("lights", []):
        size = {k: li[k] for k in ("shadow_soft_size", "angle", "size", "size_y", "spot_size", "spot_blend")
                if k in li}
        temp = f", temperature {li.get('temperature'):.6g} K" if li.get("use_temperature") else ""
        notes.append(f"Blender light {li['name']}: {li['type']}, energy {li['energy']:.6g}, colour "
                     f"{tuple(round(c, 4) for c in li['color'])}{temp}, normalize {li.get('normalize')}, exposure "
                     f"{li.get('exposure')}, " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                                           for k, v in size.items()))
    cam = r.info.get("camera")
    if cam:
        notes.append(f"Blender camera {cam['name']}: {cam['type']}, lens {cam['lens']:.4g} mm, sensor "
                     f"{cam['sensor_width']:.4g} x {cam['sensor_height']:.4g} mm ({cam['sensor_fit']}), ortho_scale "
                     f"{cam['ortho_scale']:.4g}, clip {cam['clip_start']:.4g}..{cam['clip_end']:.4g}")
    else:
        notes.append("Blender imported no camera: its render has none (the image is black)")
    if r.info.get("world"):
        notes.append(f"Blender world: {r.info['world']}")
    return notes


def peer_scene(path: str, out_dir: str, *, seeds: int = DEFAULT_SEEDS, spp: int = DEFAULT_SPP,
               any_material: bool = False, name: Optional[str] = None, python: Optional[str] = None,
               camera: Optional[str] = None, mode: Optional[str] = None
               ) -> tuple[Optional[ValidationResult], Optional[CyclesRender], list[str]]:
    """Render ``path`` with Cycles and judge it.  Returns (result, render, disagreements): where Blender's
    materials cannot express the scene's (:func:`surfaces_agree`) and ``any_material`` is off, no render is
    made and the result is None; with ``any_material`` it is judged all the same, the disagreements noted.
    ``mode``: the model to judge by (default the scene's phong:mode); physical renders direct light only."""
    scene = load_scene(path, camera=camera, mode=mode)
    disagree = surfaces_agree(scene, path)
    if disagree and not any_material:
        return None, None, disagree
    r = render_cycles(path, scene, out_dir, seeds=seeds, spp=spp, python=python)
    notes = describe(r)
    notes += [f"surfaces Blender renders differently (compared anyway): {d}" for d in disagree]
    res = judge_images(path, list(r.images), camera=camera, mode=mode, name=name, renderer="cycles", notes=notes)
    res = ValidationResult(record=res.record.replace(timings={**res.record.timings, "cycles": r.seconds}),
                           render=res.render, reference=res.reference, extended=res.extended)
    return res, r, disagree
