"""Render a scene model with Mitsuba and return numpy images.

- :func:`render_scene` -- build, load and render; returns a :class:`RenderResult`
  with the RGB image (float32, linear), any AOV channels, and the compile and
  render times measured apart (render time waits for the kernels with
  ``dr.sync_thread()``).
- :func:`warm_render` -- a render timed without JIT compilation: rendered again only where Dr.Jit's
  kernel history shows that the first render compiled a kernel.
- :func:`write_image` -- EXR (linear) or PNG (sRGB-encoded, 8 bit), written
  atomically (a temporary file renamed into place: never a half-written file);
  an output path that cannot be written is a SceneError naming the user's path.
- :func:`check_render_size` -- the size guard: the memory a render would need,
  estimated before anything is allocated, against what the machine has and
  against Dr.Jit's 32-bit array sizes; refused with those figures.
"""
from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional

import numpy as np

from ..util.errors import SceneError, output_error
from ..util.fsutil import write_atomically
from ..model import Scene
from .build import BuildOptions, BuiltScene, build_scene
from .loading import load_built
from .sampling import PASS_SPP, render_image, render_passes_count


@dataclass(frozen=True)
class RenderResult:
    image: np.ndarray                      # (H, W, 3) float32, linear
    aovs: dict = field(default_factory=dict)  # name -> (H, W, k) float32
    variant: str = ""
    integrator: str = ""
    spp: int = 1
    compile_seconds: float = 0.0
    render_seconds: float = 0.0
    # The build and the loaded ``mi.Scene`` that rendered it (``render_scene``), so that a caller can
    # render the same scene again with another integrator (validate's aov reference) without loading
    # N emitters a second time; not part of the result's value.
    built: Optional[BuiltScene] = field(default=None, repr=False, compare=False)
    mscene: Any = field(default=None, repr=False, compare=False)


def render_scene(scene: Scene, opts: BuildOptions = BuildOptions(), *, warmup: bool = False,
                 progress: Optional[Callable[[int], None]] = None) -> RenderResult:
    """Render ``scene`` as ``render`` does (:func:`scenecompiler.mitsuba.sampling.render_image`: one
    render, or passes of PASS_SPP for a long Monte Carlo one, ``progress(k)`` after pass k); with
    ``warmup`` the time is a warm render's (:func:`warm_render`: no JIT compilation in it), else the
    first render's, compilation included."""
    import mitsuba as mi
    t0 = time.perf_counter()
    built, mscene = load_checked_built(scene, opts)
    t1 = time.perf_counter()
    integrator = opts.integrator or ("phong_local" if opts.mode == "classic" else "path")
    if integrator == "phong_local" and len(mscene.shapes()) == 0:
        # A stage with no drawable geometry (a material library, a camera layer, an empty mesh): every
        # ray misses, so the image is the background.  Rendered directly because a JIT dispatch over
        # the BSDFs of a scene that has none fails inside phong_local (no BSDF instance to call).
        return _background_only(scene, mscene, opts, integrator, t1 - t0)
    render = lambda: render_image(mscene, opts, progress)  # noqa: E731
    arr, render_s = warm_render(render) if warmup else timed(render)
    if arr.ndim == 2:
        arr = arr[..., None]
    rgb = arr[..., :3] if arr.shape[-1] >= 3 else np.repeat(arr[..., :1], 3, axis=-1)
    aovs = {}
    integ = mscene.integrator()
    names = list(integ.aov_names()) if hasattr(integ, "aov_names") else []
    if names and arr.shape[-1] >= 3 + len(names):
        extra = arr[..., arr.shape[-1] - len(names):]
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            groups.setdefault(n.split(".")[0], []).append(i)
        aovs = {g: extra[..., idx] for g, idx in groups.items()}
    return RenderResult(image=np.ascontiguousarray(rgb), aovs=aovs, variant=mi.variant(),
                        integrator=integrator, spp=opts.spp, compile_seconds=t1 - t0, render_seconds=render_s,
                        built=built, mscene=mscene)


def timed(render: Callable[[], Any]) -> tuple[np.ndarray, float]:
    """``render()`` as a float32 numpy array, and its wall time up to the end of its kernels."""
    import drjit as dr
    t0 = time.perf_counter()
    arr = np.array(render(), dtype=np.float32)
    dr.sync_thread()
    return arr, time.perf_counter() - t0


def warm_render(render: Callable[[], Any]) -> tuple[np.ndarray, float]:
    """``render()`` and the time of a warm render: one whose kernels all come from Dr.Jit's kernel cache.

    The first render runs with Dr.Jit's kernel history on.  Where it compiled no kernel (every JIT
    kernel a cache hit, in memory or on disk; or a scalar variant, which has none) it was a warm render,
    and it is the one timed; otherwise ``render()`` runs again and that is timed.  The second render of
    a cached kernel cost as much as the first (the physical validation render of 512 lights: 0.33-0.44 s
    both ways), so rendering twice only doubled the cost.  Where the caller already records the kernel
    history (the flag is on), it is left to them: an untimed render, then the timed one."""
    import drjit as dr
    flag = dr.JitFlag.KernelHistory
    if dr.flag(flag):
        timed(render)
        return timed(render)
    dr.kernel_history()  # dropped: entries left from an earlier time with the flag on, not this render's
    dr.set_flag(flag, True)
    try:
        arr, seconds = timed(render)
        compiled = any(not k.get("cache_hit", 0) for k in dr.kernel_history([dr.KernelType.JIT]))
    finally:
        dr.set_flag(flag, False)
    return timed(render) if compiled else (arr, seconds)


#: Dr.Jit indexes its arrays with 32-bit integers: a wavefront of samples (width*height*spp) and the
#: film's storage (width*height*channels) must each have fewer than 2^32 entries.
DRJIT_MAX_SIZE = 2 ** 32 - 1
#: measured peaks (llvm_ad_rgb, default.usda, ru_maxrss above the loaded interpreter; 2 CPU threads, AMD
#: EPYC): ~47 bytes per pixel (film with alpha and weight, the output tensor, its numpy copy) and 5-12
#: bytes per sample (fused kernels); the figures below have a margin of about 2x for other scenes.
BYTES_PER_PIXEL = 96
BYTES_PER_SAMPLE = 32


def available_memory() -> Optional[int]:
    """Bytes of memory available now: /proc/meminfo's MemAvailable, else os.sysconf; None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def render_memory(width: int, height: int, spp: int, aovs: bool = False) -> int:
    """Estimated peak bytes of one render: pixels * BYTES_PER_PIXEL (+ 6 AOV channels * 8 bytes)
    + width * height * spp * BYTES_PER_SAMPLE."""
    pixels = int(width) * int(height)
    return pixels * (BYTES_PER_PIXEL + (48 if aovs else 0)) + pixels * int(spp) * BYTES_PER_SAMPLE


def _gib(n: float) -> str:
    return f"{n / 2 ** 30:.3g} GiB"


def check_render_size(scene: Scene, opts: BuildOptions) -> None:
    """Refuse a render whose wavefront or film exceeds Dr.Jit's 32-bit sizes, or whose estimated memory
    (:func:`render_memory`) exceeds the memory available; the message gives the figures."""
    # a render in passes holds one pass's samples at a time
    spp = PASS_SPP if render_passes_count(opts) > 1 else max(1, int(opts.spp))
    w, h = scene.camera.width, scene.camera.height
    channels = 5 + (6 if opts.aovs else 0)  # RGB, alpha, weight (+ position and normal AOVs)
    where = dict(file=scene.source or None)
    if w * h * spp > DRJIT_MAX_SIZE:
        raise SceneError(f"{w}x{h} at {spp} spp is {w * h * spp:.3g} samples in one wavefront: more than "
                         f"Dr.Jit's 32-bit limit of {DRJIT_MAX_SIZE + 1:.3g} (lower --width/--height or --spp)",
                         **where)
    if w * h * channels > DRJIT_MAX_SIZE:
        raise SceneError(f"a {w}x{h} film has {w * h * channels:.3g} values: more than Dr.Jit's 32-bit limit of "
                         f"{DRJIT_MAX_SIZE + 1:.3g} (lower --width/--height)", **where)
    need, avail = render_memory(w, h, spp, opts.aovs), available_memory()
    if avail is not None and need > avail:
        raise SceneError(f"a {w}x{h} render at {spp} spp needs about {_gib(need)} of memory, {_gib(avail)} is "
                         "available (lower --width/--height or --spp)", **where)


_MI_REASON = re.compile(r"^(?:\[[^\]]*\]\s*)?(?:At dictionary node [^:]*:\s*)?(?:failed to instantiate[^:]*:\s*)?"
                        r"(?:\[[^\]]*\]\s*)?")


def load_checked(scene: Scene, opts: BuildOptions):
    """:func:`check_render_size`, then ``load_scene``; an integrator the user named that Mitsuba cannot
    build here (``aov`` without channels, ``stokes`` outside polarized variants) is a SceneError."""
    return load_checked_built(scene, opts)[1]


def load_checked_built(scene: Scene, opts: BuildOptions) -> tuple[BuiltScene, Any]:
    """:func:`load_checked`, returning the :class:`BuiltScene` with the loaded ``mi.Scene``."""
    check_render_size(scene, opts)
    try:
        built = build_scene(scene, opts)
        return built, load_built(built)
    except RuntimeError as e:
        text = " ".join(str(e).split())
        if opts.integrator and 'node "integrator"' in text:
            raise SceneError(f"--integrator {opts.integrator}: Mitsuba cannot use it for this render: "
                             f"{_MI_REASON.sub('', text)[:200]}", file=scene.source or None) from None
        node = re.search(r'At dictionary node "([^"]+)"', text)
        if node and node.group(1) in ("sensor", "film"):
            # the camera built from the user's values (e.g. clipping planes that round to the same float32
            # after a huge metersPerUnit): Mitsuba's reason, on one line
            raise SceneError(f"Mitsuba cannot build the camera from this scene: {_MI_REASON.sub('', text)[:200]}",
                             file=scene.source or None, prim=scene.camera.prim_path) from None
        raise


def _background_only(scene: Scene, mscene, opts: BuildOptions, integrator: str, compile_seconds: float) -> RenderResult:
    """The render of a scene without shapes: the light model's background everywhere, AOVs 0 (misses)."""
    import mitsuba as mi
    w, h = scene.camera.width, scene.camera.height
    bg = np.asarray(scene.light_model.background, dtype=np.float32).reshape(1, 1, 3)
    image = np.ascontiguousarray(np.broadcast_to(bg, (h, w, 3)))
    integ = mscene.integrator()
    names = list(integ.aov_names()) if hasattr(integ, "aov_names") else []
    groups: dict[str, int] = {}
    for n in names:
        g = n.split(".")[0]
        groups[g] = groups.get(g, 0) + 1
    aovs = {g: np.zeros((h, w, k), np.float32) for g, k in groups.items()}
    return RenderResult(image=image, aovs=aovs, variant=mi.variant(), integrator=integrator, spp=opts.spp,
                        compile_seconds=compile_seconds, render_seconds=0.0)


def model_shape_index(mscene, shape_index_image: np.ndarray, shape_index: Mapping[str, int]) -> np.ndarray:
    """Map the ``aov`` integrator's ``shape_index`` channel to indices into ``Scene.shapes`` (-1: miss).

    ``shape_index``: Mitsuba shape id -> model index (:attr:`scenecompiler.mitsuba.build.BuiltScene.shape_index`);
    the aov integrator reports registry ids, which ``Scene.shapes_dr()`` lists in ``Scene.shapes()`` order.
    """
    shapes = list(mscene.shapes())
    try:
        ids = np.array(mscene.shapes_dr(), dtype=np.int64)
    except (AttributeError, TypeError):  # scalar variants have no shapes_dr(): ids follow the shape order
        ids = np.arange(1, len(shapes) + 1)
    lut = {int(ids[k]): shape_index[sh.id()] for k, sh in enumerate(shapes) if sh.id() in shape_index}
    raw = np.rint(np.asarray(shape_index_image, dtype=np.float64)).astype(np.int64)
    keys = np.array(sorted(lut), dtype=np.int64)
    vals = np.array([lut[k] for k in keys], dtype=np.int64)
    out = np.full(raw.shape, -1, dtype=np.int64)
    if keys.size:
        pos = np.clip(np.searchsorted(keys, raw), 0, keys.size - 1)
        hit = keys[pos] == raw
        out[hit] = vals[pos[hit]]
    return out


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function on values clipped to [0, 1]."""
    x = np.clip(np.nan_to_num(linear, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def write_image(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write ``image`` (H, W, 3 linear) as EXR (float32, linear) or PNG (sRGB, 8 bit) atomically."""
    import mitsuba as mi
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".exr", ".png"):
        raise SceneError("output must end in .exr or .png", file=path)
    out_dir = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(out_dir):
        raise SceneError("output directory does not exist", file=path)
    if ext == ".exr":
        data = np.ascontiguousarray(image, dtype=np.float32)
    else:
        data = np.ascontiguousarray(np.round(srgb_encode(np.asarray(image, dtype=np.float64)) * 255.0).astype(np.uint8))
    if os.path.isdir(path):
        raise SceneError("is a directory: give a file name ending in .exr or .png", file=path)
    try:
        write_atomically(path, mi.Bitmap(data, mi.Bitmap.PixelFormat.RGB).write)
    except (OSError, RuntimeError) as e:  # Mitsuba reports a failed write as RuntimeError
        raise output_error(path, e) from None
