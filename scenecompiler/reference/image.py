"""The two entry points: a whole reference image, or colours at given hit points.

- :func:`reference_image`: trace the camera's rays (``camera.py``) through the
  analytic caster (``caster.py``), shade the hits (``shading.py``), give the
  background to misses, and average the spp stratum-centre samples of each
  pixel (per-sample values are clamped first, as a film averages what the
  integrator returns).
- :func:`shade_points`: the same shading at points and normals someone else
  found (the hit positions / shading normals a Mitsuba AOV render reports),
  so a render can be checked against the model without re-tracing.

Both work in blocks of at most ``_CHUNK_SAMPLES`` samples, at least one per thread
(per-sample work only, so blocks change no value) on a few threads, so memory stays bounded for any
image size; with many lights, the classic shading of a block evaluates each
linear/quadratic/smooth light only where it is not exactly 0 (``classic.py``).
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Optional

import numpy as np

from ..util.errors import SceneError
from ..model import Scene
from . import area
from .camera import rays_from_film, stratum_offsets
from .caster import DEFAULT_MAX_TESTS, cast, triangle_budget_check
from .linking import shade_linked
from .classic import TERMS
from .physical import PHYSICAL_TERMS

#: Camera samples traced and shaded per block: small enough that the ~40 float64 temporaries of a block
#: stay in the CPU caches, large enough that numpy's per-call overhead does not matter.
_CHUNK_SAMPLES = 1 << 16
#: The smallest block an image is split into so that every thread gets one (below it numpy's per-call
#: overhead, paid once per light and block, outweighs a second core).
_MIN_BLOCK = 1 << 12


def _threads(threads: Optional[int]) -> int:
    """``threads`` (at least 1), or :func:`reference_threads` where it is None."""
    return reference_threads() if threads is None else max(1, int(threads))


def _block_size(n: int, per_item: int = 1, threads: Optional[int] = None) -> int:
    """Samples per block for ``n`` samples: at most ``_CHUNK_SAMPLES``, and small enough that each of
    ``threads`` (default :func:`reference_threads`) threads gets a block (an image of 40,000 pixels is
    not one block on one core), but not below ``_MIN_BLOCK``; a multiple of ``per_item`` (a whole row
    of pixels x spp)."""
    threads = _threads(threads)
    size = min(_CHUNK_SAMPLES, max(_MIN_BLOCK, -(-n // threads)))
    return max(per_item, size // per_item * per_item)


def reference_threads() -> int:
    """Worker threads for :func:`reference_image`: ``SCENECOMPILER_REFERENCE_THREADS``, else the cores (<= 8)."""
    v = os.environ.get("SCENECOMPILER_REFERENCE_THREADS")
    if v:
        try:
            return max(1, int(v))
        except ValueError:
            pass
    return max(1, min(8, os.cpu_count() or 1))


def _mode(scene: Scene, mode: Optional[str]) -> str:
    mode = scene.light_model.mode if mode is None else mode
    if mode not in ("classic", "physical"):
        raise SceneError(f"unknown mode {mode!r} (classic or physical)")
    return mode


def reference_image(scene: Scene, *, spp: int = 1, mode: Optional[str] = None,
                    shadow_epsilon: Optional[float] = None, max_tests: int = DEFAULT_MAX_TESTS,
                    with_error: bool = False, order: Optional[int] = None, signed_error: bool = False,
                    float32_origins: bool = False, threads: Optional[int] = None, classic_culling: bool = True):
    """The float64 model image of ``scene``: (H, W, 3), row 0 at the top.

    spp: samples per pixel, a perfect square N^2 (the stratum centres of
    Mitsuba's stratified sampler without jitter; 1 = pixel centres).
    mode: 'classic' (docs/model.md §2) or 'physical' (docs/model.md §3, direct light
    only); default ``scene.light_model.mode``.  Raises SceneError when the
    meshes are too big for the caster's budget (``max_tests``, :func:`.caster.triangle_budget_check`).
    Physical mode: camera rays that reach an area light's surface first see its emitting side
    (L) or its black back; rays that hit nothing see the DomeLight radiance (``.area``).
    with_error: return (image, error) where error (H, W, 3) is the per-pixel quadrature error
    estimate of the extended sources (|I_2n - I_n|, 0 where the model is exact); order: their
    quadrature order n (default ``area.DEFAULT_ORDER``); signed_error: the error as the signed
    I_2n - I_n (:func:`.area.direct`); float32_origins: the extended sources' shadow rays start where a
    float32 renderer starts them (:func:`.area.direct`; a diagnosis, not the model).  threads: worker
    threads for its blocks of rows (default :func:`reference_threads`; the values do not depend on it).
    classic_culling: as in :func:`.shading.shade` (False: every light at every point, the same values).
    """
    mode = _mode(scene, mode)
    cam = scene.camera
    w, h = int(cam.width), int(cam.height)
    if w < 1 or h < 1:
        raise SceneError(f"camera resolution {w}x{h} is empty", prim=cam.prim_path)
    off = stratum_offsets(spp)
    # The budget is checked once for the whole image (the chunks below would each pass it).
    triangle_budget_check(scene.shapes, w * h * spp, max_tests)
    rows = max(1, _block_size(w * h * spp, w * spp, threads) // (w * spp))
    bg = np.asarray(scene.light_model.background, np.float64)
    out = np.empty((h, w, 3))
    err_img = np.zeros((h, w, 3))
    srcs = area.sources(scene) if mode == "physical" else []
    dome = mode == "physical" and any(s.kind == "dome" for s in srcs)  # seen by camera rays that escape

    def rows_block(y0: int) -> None:
        # Per-pixel work only, so chunking changes no value: film coordinates as film_samples()
        # computes them, for rows y0 .. y1 - 1.
        y1 = min(h, y0 + rows)
        ys, xs = np.meshgrid(np.arange(y0, y1, dtype=np.float64), np.arange(w, dtype=np.float64), indexing="ij")
        film = np.stack([(xs[..., None] + off[None, None, :, 0]) / w,
                         (ys[..., None] + off[None, None, :, 1]) / h], axis=-1)
        rays = rays_from_film(cam, film)
        o = rays.origins.reshape(-1, 3)
        d = rays.directions.reshape(-1, 3)
        hits = cast(scene, o, d, t_min=0.0, t_max=rays.t_max.reshape(-1), max_tests=max_tests)
        val = np.empty((o.shape[0], 3))
        val[:] = bg
        err = np.zeros((o.shape[0], 3))
        hit = hits.hit
        if dome and not hit.all():
            val[~hit] += area.escaped_radiance(scene, d[~hit])
        if srcs:
            t_src, seen = area.camera_hits(srcs, o, d, rays.t_max.reshape(-1))
            on_src = t_src < hits.t
            val[on_src] = seen[on_src]
            hit = hit & ~on_src
        if hit.any():
            val[hit], err[hit] = shade_linked(scene, hits.position[hit], hits.shading_normal[hit],
                                       hits.material_index[hit], hits.shape_index[hit], mode=mode,
                                       shadow_epsilon=shadow_epsilon,
                                       max_tests=max_tests, uvs=None if hits.uv is None else hits.uv[hit],
                                       with_error=True, order=order, signed_error=signed_error,
                                       float32_origins=float32_origins, classic_culling=classic_culling)
        out[y0:y1] = val.reshape(y1 - y0, w, spp, 3).mean(axis=2)
        err_img[y0:y1] = err.reshape(y1 - y0, w, spp, 3).mean(axis=2)

    _run_blocks(rows_block, list(range(0, h, rows)), threads)
    return (out, err_img) if with_error else out


def shade_points(scene: Scene, positions: np.ndarray, normals: np.ndarray,
                 shape_ids: Optional[np.ndarray] = None, *, material_ids: Optional[np.ndarray] = None,
                 mode: Optional[str] = None, shadow_epsilon: Optional[float] = None,
                 max_tests: int = DEFAULT_MAX_TESTS, uvs: Optional[np.ndarray] = None,
                 terms: bool = False, threads: Optional[int] = None, classic_culling: bool = True):
    """Model colours at given surface points, e.g. Mitsuba's AOV hit points.

    positions, normals: (..., 3) world-space hit points and shading normals
    (any leading shape, e.g. (H, W, 3) AOV planes).  Give exactly one of
    shape_ids (positional or keyword): (...) int, index into ``scene.shapes``
    (its material is used, and the lights' links: :mod:`.linking`), or material_ids: (...) int, index
    into ``scene.materials`` (a point of no known shape: every light lights it, docs/model.md §4.2);
    a negative id marks a miss: it gets ``light_model.background`` (its
    position/normal are ignored and may be NaN).  mode as in
    :func:`reference_image`.  uvs: (..., 2) texture coordinates (e.g. the
    ``aov`` integrator's ``uv`` channels), needed at hits on textured
    materials.  Returns (..., 3) float64.  terms (docs/model.md §9): a dict of (..., 3) images instead,
    ``total`` and each part (:func:`.shading.shade`; 0 at misses).  threads: as in
    :func:`reference_image`; classic_culling as there.
    """
    mode = _mode(scene, mode)
    P = np.asarray(positions, np.float64)
    N = np.asarray(normals, np.float64)
    lead = P.shape[:-1]
    if P.shape[-1:] != (3,) or N.shape != P.shape:
        raise SceneError(f"positions {P.shape} and normals {N.shape} must both be (..., 3) of the same shape")
    if (shape_ids is None) == (material_ids is None):
        raise SceneError("shade_points needs exactly one of shape_ids or material_ids")
    mats = scene.materials
    if shape_ids is not None:
        ids = np.asarray(shape_ids, np.int64)
        if ids.shape != lead:
            raise SceneError(f"shape_ids shape {ids.shape} does not match positions {lead}")
        if ids.size and ids.max() >= len(scene.shapes):
            raise SceneError(f"shape id {int(ids.max())} out of range (scene has {len(scene.shapes)} shapes)")
        table = np.array([mats.index(s.material) for s in scene.shapes], np.int64)
        mat = np.where(ids >= 0, table[np.maximum(ids, 0)] if len(table) else -1, -1)
    else:
        mat = np.asarray(material_ids, np.int64)
        if mat.shape != lead:
            raise SceneError(f"material_ids shape {mat.shape} does not match positions {lead}")
        if mat.size and mat.max() >= len(mats):
            raise SceneError(f"material id {int(mat.max())} out of range (scene has {len(mats)} materials)")
    P = P.reshape(-1, 3)
    N = N.reshape(-1, 3)
    mat = mat.reshape(-1)
    sid = None if shape_ids is None else ids.reshape(-1)   # light linking needs the shape (.linking)
    UV = None
    if uvs is not None:
        UV = np.asarray(uvs, np.float64)
        if UV.shape != lead + (2,):
            raise SceneError(f"uvs {UV.shape} must be (..., 2) matching positions {lead}")
        UV = UV.reshape(-1, 2)
    out = np.empty((P.shape[0], 3))
    out[:] = np.asarray(scene.light_model.background, np.float64)
    names = (TERMS if mode == "classic" else PHYSICAL_TERMS + (("extended",) if area.sources(scene) else ()))
    parts = {k: np.zeros((P.shape[0], 3)) for k in names} if terms else {}
    hit = np.nonzero(mat >= 0)[0]
    if hit.size:

        size = _block_size(hit.size, threads=threads)

        def block(k0: int) -> None:
            # Per-point work only, so blocks change no value; memory stays bounded by the block size.
            sel = hit[k0:k0 + size]
            res = shade_linked(scene, P[sel], N[sel], mat[sel], None if sid is None else sid[sel], mode=mode,
                               shadow_epsilon=shadow_epsilon, max_tests=max_tests,
                               uvs=None if UV is None else UV[sel], terms=terms, classic_culling=classic_culling)
            if terms:
                out[sel] = res["total"]
                for k in names:
                    parts[k][sel] = res[k]
            else:
                out[sel] = res

        _run_blocks(block, list(range(0, hit.size, size)), threads)
    if terms:
        return {"total": out.reshape(lead + (3,)), **{k: v.reshape(lead + (3,)) for k, v in parts.items()}}
    return out.reshape(lead + (3,))


def _run_blocks(fn, starts: list, threads: Optional[int] = None) -> None:
    """fn(start) for every start, on ``threads`` (default :func:`reference_threads`) threads (numpy
    releases the GIL in its loops)."""
    workers = min(len(starts), _threads(threads))
    if workers <= 1:
        for s in starts:
            fn(s)
        return
    pool = ThreadPoolExecutor(max_workers=workers)
    try:
        for f in [pool.submit(fn, s) for s in starts]:
            f.result()
    except BaseException:
        # an interrupt (Ctrl-C, a time limit) drops the blocks not started; those running finish
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
