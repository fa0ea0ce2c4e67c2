"""Light sampling for the arbiter: every light kind of docs/model.md §4.2, float64, with exact pdfs.

Each sampler returns, for K points and n samples each, the direction wi toward the light (K, n, 3),
the distance to the sampled point (inf for a direction), and the weight Le / pdf (K, n, 3) by solid
angle, so that f(wi, wo) max(0, N.wi) V * weight is an unbiased estimate of that light's direct
light (delta lights: one exact "sample", pdf 1, weight = intensity / d^2 or the illuminance).

| light | sampled | weight |
|---|---|---|
| point, spot | its position | C spot(-wi) / d^2 |
| DistantLight, angle 0 | -direction | E |
| DistantLight, angle > 0 | uniform in its cone of half-angle theta_max | L 2 pi (1 - cos theta_max), L = E / sizeFactor |
| SphereLight | uniform in the cone it subtends, 1 - cos theta_max = s^2 / (1 + sqrt(1 - s^2)), s = r / d | L spot(-wi) 2 pi (1 - cos theta_max) |
| RectLight, DiskLight | uniform over its area; emits where -wi.(-Z) > 0 | L spot(-wi) A cos_l / d^2 (a textured RectLight: times the texel at the point, :mod:`.light_texture`) |
| CylinderLight | uniform over its side; emits where n_q.(-wi) > 0 | L spot(-wi) A cos_l / d^2 |
| DomeLight | cosine-weighted about N; for a glossy material half of them from its Phong lobe about R | L(wi) / pdf, the mixture's pdf |

spot(-wi) is :func:`.shaping.shaping_factor` of the emission direction (from the light toward the
point) about the light's -Z; L is the UsdLux radiance (``AreaSource.radiance``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..util.errors import SceneError
from ..model import Environment, Light, Scene, distant_size_factor
from .light_texture import read_texels, rect_texel
from .shaping import shaping_factor

__all__ = ["Sampled", "delta_lights", "extended_lights", "sample_light", "delta_light", "environment_radiance",
           "dome_radiance"]


@dataclass
class Sampled:
    """Directions (K, n, 3), distances (K, n) (inf: a direction), weights Le / pdf (K, n, 3), the index
    of the light whose own surface the shadow rays ignore and of the shape they ignore (-1: none), and
    ``occluders``: the only shapes that shadow it (the light's shadow link, None: every shape)."""

    wi: np.ndarray
    dist: np.ndarray
    weight: np.ndarray
    light: int = -1
    shape: int = -1
    occluders: Optional[frozenset] = None


def delta_lights(scene: Scene) -> list[int]:
    """Indices of the point, spot and ideal directional lights."""
    return [i for i, l in enumerate(scene.lights) if l.area is None and not (l.kind == "directional" and l.angle > 0)]


def extended_lights(scene: Scene) -> list[int]:
    """Indices of the area lights and the DistantLights with an angle."""
    return [i for i, l in enumerate(scene.lights) if l.area is not None or (l.kind == "directional" and l.angle > 0)]


def _frame(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing unit vectors z (..., 3) to orthonormal frames."""
    a = np.where(np.abs(z[..., :1]) > 0.9, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    x = np.cross(a, z)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return x, np.cross(z, x)


def _cone(z: np.ndarray, one_minus_cos: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Directions uniform in the cones about z (K, 3) with 1 - cos theta_max (K,), for samples (K, n)."""
    omc = u1 * one_minus_cos[:, None]
    cos = 1.0 - omc
    sin = np.sqrt(np.maximum(omc * (2.0 - omc), 0.0))
    phi = 2 * math.pi * u2
    x, y = _frame(z)
    return (x[:, None] * (sin * np.cos(phi))[..., None] + y[:, None] * (sin * np.sin(phi))[..., None]
            + z[:, None] * cos[..., None])


def _emission(light: Light, L: np.ndarray, e: np.ndarray) -> np.ndarray:
    """L times the spot factor of emission directions e (K, n, 3)."""
    s = shaping_factor(light, e)
    return np.broadcast_to(L, e.shape) if s is None else L * s


def delta_light(light: Light, P: np.ndarray) -> Sampled:
    """The one exact sample of a point, spot or ideal directional light at points P (K, 3)."""
    if light.kind == "directional":
        d = np.asarray(light.direction, float)
        wi = np.broadcast_to(-d / np.linalg.norm(d), P.shape)[:, None].copy()
        return Sampled(wi, np.full(wi.shape[:2], np.inf), np.broadcast_to(np.asarray(light.color, float),
                                                                            wi.shape).copy())
    v = np.asarray(light.position, float) - P
    dist = np.linalg.norm(v, axis=1)
    wi = (v / np.maximum(dist, 1e-300)[:, None])[:, None]
    w = _emission(light, np.asarray(light.color, float), -wi) / np.maximum(dist, 1e-12)[:, None, None] ** 2
    return Sampled(wi, dist[:, None], w)


def sample_light(index: int, light: Light, P: np.ndarray, n: int, rng: np.random.Generator) -> Sampled:
    """n samples of an extended light (module table) at each of the points P (K, 3)."""
    k = P.shape[0]
    u1, u2 = rng.random((k, n)), rng.random((k, n))
    if light.area is None:  # a DistantLight with an angle
        theta = math.radians(min(light.angle / 2.0, 180.0))
        d = np.asarray(light.direction, float)
        z = np.broadcast_to(-d / np.linalg.norm(d), P.shape)
        omc = 2 * math.sin(theta / 2) ** 2
        wi = _cone(z, np.full(k, omc), u1, u2)
        L = np.asarray(light.color, float) / distant_size_factor(theta)
        return Sampled(wi, np.full((k, n), np.inf), np.broadcast_to(L * 2 * math.pi * omc, wi.shape).copy())
    a = light.area
    M = np.asarray(a.to_world, float)
    c, X, Y, Z = M[:3, 3], M[:3, 0], M[:3, 1], M[:3, 2]
    X, Y, Z = X / np.linalg.norm(X), Y / np.linalg.norm(Y), Z / np.linalg.norm(Z)
    L = np.asarray(a.radiance, float)
    if a.kind == "sphere":
        v = c - P
        dc = np.linalg.norm(v, axis=1)
        outside = dc > a.radius
        s = np.where(outside, a.radius / np.maximum(dc, 1e-300), 0.0)
        omc = s * s / (1.0 + np.sqrt(np.maximum(1.0 - s * s, 0.0)))
        wi = _cone(v / np.maximum(dc, 1e-300)[:, None], omc, u1, u2)
        cos = np.einsum("knj,kj->kn", wi, v) / np.maximum(dc, 1e-300)[:, None]
        t = dc[:, None] * cos - np.sqrt(np.maximum(a.radius ** 2 - dc[:, None] ** 2 * (1 - cos * cos), 0.0))
        w = _emission(light, L, -wi) * (2 * math.pi * omc * outside)[:, None, None]
        return Sampled(wi, np.maximum(t, 0.0), w, index)
    if a.kind in ("rect", "disk"):
        if a.kind == "rect":
            q = c + ((2 * u1 - 1) * a.width / 2)[..., None] * X + ((2 * u2 - 1) * a.height / 2)[..., None] * Y
            area = a.width * a.height
        else:
            r, phi = a.radius * np.sqrt(u1), 2 * math.pi * u2
            q = c + (r * np.cos(phi))[..., None] * X + (r * np.sin(phi))[..., None] * Y
            area = math.pi * a.radius ** 2
        normal = np.broadcast_to(-Z, q.shape)   # the emitting side
    elif a.kind == "cylinder":
        x, phi = (u1 - 0.5) * a.length, 2 * math.pi * u2
        normal = np.cos(phi)[..., None] * Y + np.sin(phi)[..., None] * Z
        q = c + x[..., None] * X + a.radius * normal
        area = 2 * math.pi * a.radius * a.length
    else:
        raise SceneError(f"the arbiter has no sampler for area light kind {a.kind!r}", prim=light.prim_path)
    v = q - P[:, None]
    dist = np.linalg.norm(v, axis=-1)
    wi = v / np.maximum(dist, 1e-300)[..., None]
    cos_l = -np.einsum("knj,knj->kn", wi, normal)
    g = np.where(cos_l > 0, area * cos_l / np.maximum(dist, 1e-300) ** 2, 0.0)
    w = _emission(light, L, -wi) * g[..., None]
    if a.kind == "rect" and a.texture is not None:   # docs/model.md §4.2: L times the texel at q
        w = w * rect_texel(a, q)
    return Sampled(wi, dist, w, index)


def _texels(env: Environment) -> np.ndarray:
    """(H, W, 3) linear texels of the dome image, row 0 its top row (Pillow; 8- or 16-bit)."""
    return read_texels(env.file, env.color_space, "the dome image", env.prim_path)


def environment_radiance(env: Environment, w: np.ndarray) -> np.ndarray:
    """scale * texel(w) (..., 3) for world directions w (..., 3), by model.Environment's latlong rule:
    v = R^T w, u = atan2(v.x, -v.z) / 2 pi (mod 1), column u W - 0.5 (periodic), row acos(v.y) / pi (H - 1)."""
    tex = _texels(env)
    h, wd = tex.shape[:2]
    v = np.asarray(w, float) @ np.asarray(env.to_world, float)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    u = np.arctan2(v[..., 0], -v[..., 2]) / (2 * math.pi)
    x = (u - np.floor(u)) * wd - 0.5
    y = np.arccos(np.clip(v[..., 1], -1, 1)) / math.pi * (h - 1)
    x0 = np.floor(x)
    fx = (x - x0)[..., None]
    x0 = x0.astype(np.int64) % wd
    y0 = np.clip(np.floor(y), 0, h - 1).astype(np.int64)
    fy = np.clip(y - y0, 0, 1)[..., None]
    y1 = np.minimum(y0 + 1, h - 1)
    x1 = (x0 + 1) % wd
    val = ((1 - fx) * (1 - fy) * tex[y0, x0] + fx * (1 - fy) * tex[y0, x1] + (1 - fx) * fy * tex[y1, x0]
           + fx * fy * tex[y1, x1])
    return val * np.asarray(env.scale, float)


def dome_radiance(scene: Scene, w: np.ndarray) -> Optional[np.ndarray]:
    """The DomeLight's radiance A (+ the latlong image) along w (..., 3), or None without a dome."""
    lm = scene.light_model
    if lm.environment is None and not any(c != 0 for c in lm.ambient):
        return None
    out = np.broadcast_to(np.asarray(lm.ambient, float), w.shape).copy()
    if lm.environment is not None:
        out = out + environment_radiance(lm.environment, w)
    return out


def sample_dome(scene: Scene, N: np.ndarray, n: int, rng: np.random.Generator, wo: Optional[np.ndarray] = None,
                exponent: Optional[float] = None) -> Optional[Sampled]:
    """n directions for the DomeLight at points of normal N (K, 3), weight L(wi) / pdf(wi).

    Without ``exponent``: cosine-weighted about N, pdf = max(0, N.wi) / pi.  With a glossy material's
    ``exponent`` n_s and the view directions ``wo``: half of the samples (at random) from the cosine,
    half from the Phong lobe about R = 2 (wo.N) N - wo, pdf_l = (n_s + 1) / (2 pi) max(0, R.wi)^n_s, and
    every sample weighted by the mixture pdf (pdf_c + pdf_l) / 2 (exact, so unbiased; a lobe sample
    below the horizon contributes 0)."""
    lm = scene.light_model
    if lm.environment is None and not any(c != 0 for c in lm.ambient):
        return None
    k = N.shape[0]
    u1, u2 = rng.random((k, n)), rng.random((k, n))
    r, phi = np.sqrt(u1), 2 * math.pi * u2
    cz = np.sqrt(np.maximum(1 - u1, 0.0))
    x, y = _frame(N)
    wi = (x[:, None] * (r * np.cos(phi))[..., None] + y[:, None] * (r * np.sin(phi))[..., None]
          + N[:, None] * cz[..., None])
    if exponent is None:
        L = dome_radiance(scene, wi)
        return Sampled(wi, np.full((k, n), np.inf), L * (math.pi / np.maximum(cz, 1e-300))[..., None])
    ns = float(exponent)
    R = 2 * np.einsum("kj,kj->k", wo, N)[:, None] * N - wo
    R = R / np.linalg.norm(R, axis=1, keepdims=True)
    ca = rng.random((k, n)) ** (1.0 / (ns + 1.0))
    sa = np.sqrt(np.maximum(1 - ca * ca, 0.0))
    ph = 2 * math.pi * rng.random((k, n))
    rx, ry = _frame(R)
    lobe = (rx[:, None] * (sa * np.cos(ph))[..., None] + ry[:, None] * (sa * np.sin(ph))[..., None]
            + R[:, None] * ca[..., None])
    wi = np.where((rng.random((k, n)) < 0.5)[..., None], wi, lobe)
    pc = np.maximum(np.einsum("knj,kj->kn", wi, N), 0.0) / math.pi
    cr = np.einsum("knj,kj->kn", wi, R)
    # the lobe's samples lie in the hemisphere about R: its pdf is 0 outside, also at n_s = 0 (0^0 = 1)
    pl = np.where(cr > 0, (ns + 1) / (2 * math.pi) * np.clip(cr, 0.0, 1.0) ** ns, 0.0)
    pdf = 0.5 * (pc + pl)
    L = dome_radiance(scene, wi)
    return Sampled(wi, np.full((k, n), np.inf), L / np.maximum(pdf, 1e-300)[..., None])
