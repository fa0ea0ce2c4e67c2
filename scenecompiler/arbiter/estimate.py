"""The arbiter's estimate of chosen pixels: direct light at the first hit of each pixel's centre ray.

What the validation's physical reference computes (docs/model.md §3, §5, §6): the radiance along
the ray through the pixel's centre = the emission seen there (an emissive surface's e on its front,
both sides in a two-sided scene; an area light's L times its spot factor on its emitting side; the
DomeLight where the ray escapes; a DistantLight is never seen) + the direct light reflected by the
Phong BSDF of §3 from every light that lights the shape (its light link, docs/model.md §4.2) and
every emissive surface (:mod:`.emitters`; shadows always traced, by the shapes of a light's shadow
link only; an area light's shape is opaque and black and blocks the other lights).  Delta lights are evaluated exactly; the extended sources are sampled
(:mod:`.sources`) with independent uniform numbers, so the sum over lights of one sample each is
one unbiased sample of the pixel, and n of them give the mean and its standard error.

Shadow rays start at p + eps n_g (n_g the geometric normal, on the light's side; eps =
1e-7 (1 + max |p_i|) m) and stop eps short of a sampled point; the light aimed at ignores its own
surface.  Pixels whose material is textured are not estimated (``supported`` false).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import Scene
from .bsdf import phong_f
from .camera import pixel_rays
from .emitters import emitting_shapes, sample_emitter
from .geometry import blocked, first_hits, surfaces
from .light_texture import rect_texel
from .shaping import light_axis, shaping_factor
from .sources import Sampled, delta_light, delta_lights, dome_radiance, extended_lights, sample_dome, sample_light

__all__ = ["Pixels", "prepare", "sample"]


@dataclass
class Pixels:
    """The first hits of K pixel-centre rays and their exact part (seen emission + delta lights)."""

    rows: np.ndarray
    cols: np.ndarray
    exact: np.ndarray          # (K, 3)
    supported: np.ndarray      # (K,) bool
    shaded: np.ndarray         # (K,) bool: a scene shape was hit (it reflects light)
    position: np.ndarray
    ng: np.ndarray
    normal: np.ndarray         # shading normal, turned toward the viewer in a two-sided scene
    wo: np.ndarray
    shape: np.ndarray          # (K,) index into scene.shapes, -1 where none
    surfs: list
    stochastic: bool           # whether the scene has sampled sources


def _eps(P: np.ndarray) -> np.ndarray:
    return 1e-7 * (1.0 + np.abs(P).max(axis=-1))


def _visible(px: Pixels, idx: np.ndarray, s: Sampled) -> np.ndarray:
    """(k, n) visibility of the samples ``s`` from the points ``px`` rows ``idx``."""
    P, ng = px.position[idx], px.ng[idx]
    k, n = s.dist.shape
    side = np.sign(np.einsum("kj,knj->kn", ng, s.wi))
    eps = _eps(P)[:, None]
    o = P[:, None] + (side * eps)[..., None] * ng[:, None]
    # toward the sampled point from the offset origin: along wi from o, a plane seen at cos theta is
    # met eps / cos theta early, past the 2 eps margin below 60 degrees (half of a floor's samples of
    # a lamp above it blocked by the lamp itself at 1.2 of its sizes aside)
    fin = np.isfinite(s.dist)
    w = np.where(fin[..., None], P[:, None] + s.wi * np.where(fin, s.dist, 0.0)[..., None] - o, s.wi)
    length = np.where(fin, np.linalg.norm(w, axis=-1), 1.0)
    d = w / np.maximum(length, 1e-300)[..., None]
    tmax = np.where(fin, length - 2 * eps, np.inf)
    skip = None if s.light < 0 else np.full(k * n, s.light)
    b = blocked(px.surfs, o.reshape(-1, 3), d.reshape(-1, 3), 0.0, tmax.reshape(-1), skip_light=skip,
                skip_shape=s.shape, occluders=s.occluders)
    return ~b.reshape(k, n)


def _reflected(scene: Scene, px: Pixels, idx: np.ndarray, s: Sampled) -> np.ndarray:
    """(k, n, 3) f max(0, N.wi) V weight for the points ``idx`` (one shape, one material)."""
    m = scene.shapes[int(px.shape[idx[0]])].material
    N, wo = px.normal[idx][:, None], px.wo[idx][:, None]
    f = phong_f(m, N, wo, s.wi)
    cos = np.maximum(np.einsum("kaj,knj->kn", N, s.wi), 0.0)
    val = f * (cos[..., None] * s.weight)
    live = np.any(val != 0, axis=-1)
    if live.any():
        vis = np.zeros(live.shape, bool)
        vis[live] = _visible(px, idx, s)[live] if live.all() else _visible_sub(px, idx, s, live)
        val = val * vis[..., None]
    return val


def _visible_sub(px: Pixels, idx: np.ndarray, s: Sampled, live: np.ndarray) -> np.ndarray:
    """Visibility of only the samples ``live`` (k, n) (the others contribute nothing)."""
    ks, ns = np.nonzero(live)
    sub = Sampled(s.wi[ks, ns][:, None], s.dist[ks, ns][:, None], s.weight[ks, ns][:, None], s.light, s.shape,
                  s.occluders)
    return _visible(px, idx[ks], sub)[:, 0]


def _linked(scene: Scene, lights: list[int], shape: int) -> list[int]:
    """The ``lights`` whose light link includes ``shape`` (docs/model.md §4.2: a light adds nothing to a
    shape it does not light)."""
    return [j for j in lights if scene.lights[j].light_link is None or shape in scene.lights[j].light_link]


def _groups(px: Pixels):
    """Index arrays of the supported shaded pixels, one per shape."""
    ok = px.supported & px.shaded
    for sh in np.unique(px.shape[ok]):
        yield np.nonzero(ok & (px.shape == sh))[0]


def prepare(scene: Scene, rows, cols) -> Pixels:
    """First hits, seen emission and the delta lights' exact direct light of pixels (rows, cols)."""
    rows, cols = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
    surfs = surfaces(scene)
    o, d = pixel_rays(scene.camera, rows, cols)
    cam = scene.camera
    far = (cam.far - cam.near) / np.maximum(d @ (np.asarray(cam.forward, float) / np.linalg.norm(cam.forward)), 1e-300)
    h = first_hits(surfs, o, d, 0.0, far)
    k = rows.size
    hit = h.surface >= 0
    shape = np.array([surfs[i].shape if i >= 0 else -1 for i in h.surface], np.int64)
    light = np.array([surfs[i].light if i >= 0 else -1 for i in h.surface], np.int64)
    wo = -d
    two = scene.light_model.two_sided
    N = h.ns.copy()
    if two:
        N = np.where((np.einsum("kj,kj->k", N, wo) < 0)[:, None], -N, N)
    exact = np.zeros((k, 3))
    env = dome_radiance(scene, d[~hit])
    if env is not None:
        exact[~hit] = env
    front = np.einsum("kj,kj->k", h.ng, wo) > 0
    supported = np.ones(k, bool)
    for i in np.nonzero(shape >= 0)[0]:
        m = scene.shapes[shape[i]].material
        supported[i] = not m.textured
        # an emissive surface's front is its shading normal's side (docs/model.md §6), as the render's
        if m.has_emission and (h.ns[i] @ wo[i] > 0 or two):
            exact[i] += np.asarray(m.emission, float)
    for i in np.nonzero(light >= 0)[0]:
        lt = scene.lights[light[i]]
        a = lt.area
        if a.kind in ("rect", "disk"):
            seen = wo[i] @ light_axis(lt) > 0
        else:
            seen = front[i]
        if seen:
            s = shaping_factor(lt, -wo[i])  # the emission direction, from the light toward the eye
            tx = rect_texel(a, h.position[i]) if a.kind == "rect" and a.texture is not None else 1.0
            exact[i] += np.asarray(a.radiance, float) * (1.0 if s is None else s) * tx
    lm = scene.light_model
    dome = lm.environment is not None or any(c != 0 for c in lm.ambient)
    px = Pixels(rows, cols, exact, supported, shape >= 0, h.position, h.ng, N, wo, shape, surfs,
                bool(extended_lights(scene) or emitting_shapes(scene)) or dome)
    for idx in _groups(px):
        for j in _linked(scene, delta_lights(scene), int(px.shape[idx[0]])):
            s = delta_light(scene.lights[j], px.position[idx])
            s.occluders = scene.lights[j].shadow_link
            px.exact[idx] += _reflected(scene, px, idx, s)[:, 0]
    return px


def sample(scene: Scene, px: Pixels, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(sum, sum of squares), each (K, 3), of n unbiased samples of each pixel's sampled part."""
    k = px.rows.size
    total = np.zeros((k, n, 3))
    for idx in _groups(px):
        for j in _linked(scene, extended_lights(scene), int(px.shape[idx[0]])):
            s = sample_light(j, scene.lights[j], px.position[idx], n, rng)
            s.occluders = scene.lights[j].shadow_link
            total[idx] += _reflected(scene, px, idx, s)
        for j in emitting_shapes(scene):
            s = sample_emitter(scene, j, px.position[idx], n, rng, px.shape[idx] == j, N=px.normal[idx])
            total[idx] += _reflected(scene, px, idx, s)
        m = scene.shapes[int(px.shape[idx[0]])].material
        s = sample_dome(scene, px.normal[idx], n, rng, wo=px.wo[idx], exponent=m.exponent if m.has_specular else None)
        if s is not None:
            total[idx] += _reflected(scene, px, idx, s)
    return total.sum(axis=1), (total * total).sum(axis=1)
