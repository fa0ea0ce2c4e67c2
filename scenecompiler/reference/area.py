"""Direct light from extended sources in the physical reference (float64, numpy only).

docs/model.md §3, §4.2: every UsdLux light is light transport.  The sources here are the ones
that are not delta lights:

| source | from the model | emits |
|---|---|---|
| rect, disk | ``Light.area`` kind rect / disk | radiance L along the light's -Z only |
| (any of the above with ShapingAPI) | ``Light.kind`` spot | L times the spot factor of the emission direction about the light's -Z (cone, focus, softness) |
| sphere | ``Light.area`` kind sphere | L from its whole outer surface |
| cylinder | ``Light.area`` kind cylinder (axis X) | L from its side, no end caps |
| cone | a directional ``Light`` with angle > 0 | L = E / sizeFactor(theta_max) from every direction within theta_max of the source |
| dome | ``light_model.ambient`` (+ ``light_model.environment``) in physical mode | radiance A (+ the latlong texture's scale * texel(w), :func:`environment_lookup`) from every direction |
| sphere, disk, mesh | an emissive shape (:mod:`.emissive`) | its emission e from its front (both sides when two-sided) |

Outgoing radiance at a point p (normal N, view direction wo) from one source, with the
energy-scaled kd, ks of docs/model.md §3 (the caller scales them)::

    L_o = L * [ kd/pi * D + ks * c_n * S ]
    D = integral max(0, N.w) V(p, w) dw,   S = integral lobe(w) max(0, N.w) V(p, w) dw

c_n = (n+2)/(2 pi) (Phong, lobe = max(0, R(w).wo)^n) or the Blinn normalisation of
:func:`.factors.blinn_normalisation` (lobe = max(0, N.H)^n); V is the visibility of the source
along w, traced as float64 shadow rays against the scene's shapes (the two-ray rule of the delta
lights, :mod:`.shading`) and the other sources' own surfaces (Mitsuba renders an area light as an
opaque black shape that emits).  Surface sources
are integrated over their area (dw = cos_l dA / d^2), the sphere over its visible cap and the cone
over its directions, the dome over the hemisphere of N, each with the rules of :mod:`.quadrature`.
Every source's specular integral is also evaluated on nodes that follow the lobe, and the value of
the rule that the other confirms is kept (:func:`_lobe_specular`, :func:`_choose_specular`).

Closed forms where they are exact (:mod:`.irradiance`): for the rect (Lambert's formula with
horizon clipping), the sphere and the cone (every horizon case) and the dome (pi), D is computed as
the closed form plus the quadrature of (V - 1) max(0, N.w): exact wherever nothing occludes the
source, quadrature only in the penumbra.  Each integral is evaluated at orders n and 2n; the
2n value is returned and |I_2n - I_n| (times the material factors) is the per-pixel error
estimate.

A surface source seen directly (by a camera ray) shows L on its emitting side and 0 on the other
(its black BSDF): :func:`camera_hits`.
"""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..model import Disk, Environment, Light, Material, Rectangle, Scene, Shape, Sphere, Texture, TriangleMesh
from . import dome_fast, emissive, irradiance, quadrature, texture
from .factors import is_shaped, spot_factor, tint_split
from .hdr_images import is_hdr_image, read_hdr_rgb
from .ies import ies_toward
from .light_texture import rect_texture_at, textured_rect_nodes
from .caster import DEFAULT_MAX_TESTS, SELF_HIT_EPS, intersect, occluded

#: Default quadrature order n (the estimate compares n with 2n per dimension).
DEFAULT_ORDER = 8
#: (points x nodes) per block: bounds the (block, nodes, 3) float64 temporaries to a few MB.
_BLOCK_ELEMENTS = 1 << 17
_BLACK = Material(name="__area_light__", ka=(0.0, 0.0, 0.0), kd=(0.0, 0.0, 0.0))


@dataclass(frozen=True)
class Source:
    """One extended source in world space (module docstring)."""

    prim_path: str
    kind: str
    radiance: tuple[float, float, float]
    frame: Optional[np.ndarray] = None      # 4x4 rigid (rect, disk, sphere, cylinder)
    width: float = 0.0
    height: float = 0.0
    radius: float = 0.0
    length: float = 0.0
    toward: Optional[np.ndarray] = None     # unit direction toward the source (cone)
    half_angle: float = 0.0                 # radians (cone)
    shaping: Optional[Light] = None         # the spot Light whose cone/focus/softness shape the emission
    env: Optional[Environment] = None       # dome: a latlong texture, radiance A + scale * texel(w)
    texture: Optional[Texture] = None       # rect: L times the texel (.light_texture)
    shape: Optional[Shape] = None           # an emissive shape of the scene (:mod:`.emissive`)
    triangles: Optional[np.ndarray] = None  # (T, 3, 3) a mesh source's triangles
    two_sided: bool = False                 # a shape source of a two-sided scene emits on both sides

    @property
    def shaped(self) -> bool:
        return self.shaping is not None

    @property
    def center(self) -> np.ndarray:
        return np.asarray(self.frame[:3, 3], np.float64)

    def axis(self, i: int) -> np.ndarray:
        return np.asarray(self.frame[:3, i], np.float64)


def size_factor(theta_max: float) -> float:
    """UsdLux DistantLight sizeFactor (docs/model.md §4.2): pi sin^2 up to 90 degrees,
    pi (2 - sin^2) above, 1 at 0."""
    if theta_max <= 0.0:
        return 1.0
    s2 = math.sin(theta_max) ** 2
    return math.pi * s2 if theta_max <= math.pi / 2 else math.pi * (2.0 - s2)


def sources(scene: Scene) -> list[Source]:
    """The extended sources of ``scene`` in physical mode (module docstring's table)."""
    out: list[Source] = []
    for light in (x for l in scene.lights for x in tint_split(l)):
        a = light.area
        if a is not None:
            shaped = is_shaped(light) or light.ies is not None
            out.append(Source(light.prim_path, a.kind, tuple(float(x) for x in a.radiance),
                              frame=np.asarray(a.to_world, np.float64), width=a.width, height=a.height,
                              radius=a.radius, length=a.length, shaping=light if shaped else None,
                              texture=a.texture if a.kind == "rect" else None))
        elif light.kind == "directional" and light.angle > 0.0:
            theta = math.radians(min(light.angle / 2.0, 180.0))
            d = np.asarray(light.direction, np.float64)
            nd = float(np.linalg.norm(d))
            if not nd > 0:
                raise SceneError("directional light direction has no length", prim=light.prim_path)
            L = np.asarray(light.color, np.float64) / size_factor(theta)
            out.append(Source(light.prim_path, "cone", tuple(float(x) for x in L), toward=-d / nd, half_angle=theta))
    A = scene.light_model.ambient
    env = scene.light_model.environment
    env = env if env is not None and environment_readable(env) else None
    if env is not None or any(c != 0 for c in A):
        out.append(Source(env.prim_path if env is not None else "DomeLight", "dome", tuple(float(x) for x in A),
                          env=env))
    out += [Source(**emissive.source_fields(s, scene.light_model.two_sided)) for s in emissive.emitting_shapes(scene)]
    return out


# -- the textured dome ---------------------------------------------------------------------------

def _env_texels(env: Environment) -> np.ndarray:
    """(H, W, 3) linear texels, row 0 = the image's top row (the +Y pole of the dome); EXR and HDR by
    :mod:`.hdr_images` (OpenEXR's reader, our RGBE decoder), other formats by Pillow."""
    if is_hdr_image(env.file):
        try:
            stamp = os.path.getmtime(env.file)
        except OSError:
            stamp = None   # read_hdr_rgb names the file
        return _hdr_texels(env.file, stamp)
    return texture.texels(Texture(file=env.file, color_space=env.color_space))[::-1]


@functools.lru_cache(maxsize=8)
def _hdr_texels(path: str, _stamp) -> np.ndarray:
    a = read_hdr_rgb(path)
    a.setflags(write=False)
    return a


def environment_readable(env: Environment) -> bool:
    """Whether the reference can decode the dome's image (Pillow's formats, EXR, HDR)."""
    try:
        _env_texels(env)
    except SceneError:
        return False
    return True


def environment_lookup(env: Environment, dirs: np.ndarray) -> np.ndarray:
    """scale * texel(w) for world directions ``dirs`` (..., 3): the latlong lookup of model.Environment
    (u = atan2(v.x, -v.z) / 2 pi, column u W - 0.5 periodic; row acos(v.y) / pi (H - 1) from the top;
    bilinear), v = R^T w."""
    tex = _env_texels(env)
    h, w = tex.shape[:2]
    R = np.asarray(env.to_world, np.float64)
    d = np.asarray(dirs, np.float64)
    lead = d.shape[:-1]
    v = d.reshape(-1, 3) @ R                                   # R^T w, row vectors
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    u = np.arctan2(v[:, 0], -v[:, 2]) / (2.0 * math.pi)
    u = u - np.floor(u)
    x = u * w - 0.5
    y = np.arccos(np.clip(v[:, 1], -1.0, 1.0)) / math.pi * (h - 1)
    x0 = np.floor(x)
    fx = (x - x0)[:, None]
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 1)
    fy = np.clip(y - y0, 0.0, 1.0)[:, None]
    y1 = np.minimum(y0 + 1, h - 1)
    val = ((1 - fx) * (1 - fy) * tex[y0, x0] + fx * (1 - fy) * tex[y0, x1]
           + (1 - fx) * fy * tex[y1, x0] + fx * fy * tex[y1, x1])
    return (val * np.asarray(env.scale, np.float64)).reshape(lead + (3,))


def escaped_radiance(scene: Scene, dirs: np.ndarray) -> np.ndarray:
    """What a ray escaping the scene along ``dirs`` (K, 3) sees in physical mode: the dome (A + texture)."""
    out = np.broadcast_to(np.asarray(scene.light_model.ambient, np.float64), np.shape(dirs)).copy()
    env = scene.light_model.environment
    if env is not None and environment_readable(env):
        out += environment_lookup(env, dirs)
    return out


def has_sources(scene: Scene) -> bool:
    return bool(sources(scene))


# -- the sources' own surfaces: occluders and what camera rays see ------------------------------

def proxy_shape(s: Source):
    """The model shape of a surface source (rect, disk, sphere), or None (cylinder, cone, dome, and an
    emissive shape: the scene's caster traces that shape itself)."""
    if s.shape is not None:
        return None
    if s.kind == "rect":
        return Rectangle(s.prim_path, tuple(s.center), tuple(s.axis(0) * s.width / 2.0),
                         tuple(s.axis(1) * s.height / 2.0), _BLACK)
    if s.kind == "disk":
        return Disk(s.prim_path, tuple(s.center), tuple(s.axis(2)), s.radius, _BLACK)
    if s.kind == "sphere":
        return Sphere(s.prim_path, tuple(s.center), s.radius, _BLACK)
    return None


def _cylinder_t(s: Source, o: np.ndarray, d: np.ndarray, tmin, tmax) -> tuple[np.ndarray, np.ndarray]:
    """First hit t (K,) of rays with a cylinder source's side (inf for a miss) and its outward normal."""
    c, a = s.center, s.axis(0)
    oc = o - c
    oa, da = oc @ a, d @ a
    op, dp = oc - oa[:, None] * a, d - da[:, None] * a
    A = np.einsum("ij,ij->i", dp, dp)
    B = 2.0 * np.einsum("ij,ij->i", op, dp)
    C = np.einsum("ij,ij->i", op, op) - s.radius ** 2
    disc = B * B - 4.0 * A * C
    ok = (disc >= 0) & (A > 0)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    Ae = np.where(A > 0, A, 1.0)
    best = np.full(o.shape[0], np.inf)
    for t in ((-B - sq) / (2.0 * Ae), (-B + sq) / (2.0 * Ae)):
        x = oa + t * da
        good = ok & (t > tmin) & (t <= tmax) & (np.abs(x) <= s.length / 2.0) & (t < best)
        best = np.where(good, t, best)
    hitp = oc + np.where(np.isfinite(best), best, 0.0)[:, None] * d
    nrm = hitp - (hitp @ a)[:, None] * a
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=-1, keepdims=True), 1e-300)
    return best, nrm


def blocker(srcs: Sequence[Source], exclude: Optional[str] = None) -> Optional[Callable]:
    """occluded(o, d, tmin, tmax) -> (K,) bool for the sources' own surfaces (but ``exclude``), or None."""
    shapes = [p for s in srcs if s.prim_path != exclude for p in [proxy_shape(s)] if p is not None]
    cyl = [s for s in srcs if s.kind == "cylinder" and s.prim_path != exclude]
    if not shapes and not cyl:
        return None

    def blocked(o, d, tmin, tmax) -> np.ndarray:
        o = np.asarray(o, np.float64).reshape(-1, 3)
        d = np.asarray(d, np.float64).reshape(-1, 3)
        k = o.shape[0]
        lo = np.broadcast_to(np.asarray(tmin, np.float64), (k,))
        hi = np.broadcast_to(np.asarray(tmax, np.float64), (k,))
        out = occluded(shapes, o, d, t_min=lo, t_max=hi) if shapes else np.zeros(k, bool)
        for s in cyl:
            out |= np.isfinite(_cylinder_t(s, o, d, lo, hi)[0])
        return out
    return blocked


def camera_hits(srcs: Sequence[Source], o: np.ndarray, d: np.ndarray, t_max: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Camera rays against the surface sources: (t (K,), radiance seen (K, 3)); t = inf for a miss.

    The emitting side shows L (rect, disk: the side the light's -Z points to; sphere and cylinder:
    outside) times the ShapingAPI factor of the emission direction -d about the light's -Z
    (docs/model.md §2), the other side 0 (a black, opaque shape, as Mitsuba renders it).  The two
    sources of one tinted light (:func:`.factors.tint_split`, the same prim and surface) add up."""
    o = np.asarray(o, np.float64).reshape(-1, 3)
    d = np.asarray(d, np.float64).reshape(-1, 3)
    k = o.shape[0]
    best_t = np.full(k, np.inf)
    val = np.zeros((k, 3))
    tmax = np.broadcast_to(np.asarray(t_max, np.float64), (k,))
    prev = None
    for s in srcs:
        L = np.asarray(s.radiance, np.float64)
        if s.kind == "cylinder":
            t, nrm = _cylinder_t(s, o, d, 0.0, tmax)
            front = np.einsum("ij,ij->i", d, nrm) < 0
        else:
            shp = proxy_shape(s)
            if shp is None:
                continue
            h = intersect([shp], o, d, t_min=0.0, t_max=tmax)
            t = h.t
            if s.kind == "sphere":
                front = np.einsum("ij,ij->i", d, h.geometric_normal) < 0
            else:  # emits along the light's -Z: seen from the side -Z points to, the ray runs along +Z
                front = d @ s.axis(2) > 0
        Lk = L
        if s.texture is not None:   # docs/model.md §4.2: L times the texel at the hit
            hit = np.isfinite(t)
            Lk = np.zeros((k, 3))
            Lk[hit] = L * rect_texture_at(s.texture, s.frame, s.width, s.height, o[hit] + t[hit, None] * d[hit])
        seen = np.where(front[:, None], Lk, 0.0)
        if s.shaped:
            seen = seen * (spot_factor(s.shaping, d) * ies_toward(s.shaping, d))[:, None]
        if prev is not None and prev == s.prim_path:
            val = np.where(((t == best_t) & np.isfinite(t))[:, None], val + seen, val)
        closer = t < best_t
        best_t = np.where(closer, t, best_t)
        val = np.where(closer[:, None], seen, val)
        prev = s.prim_path
    return best_t, val


# -- quadrature nodes per source ------------------------------------------------------------------

def _basis(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal x, y for unit z (K, 3) (Duff et al. 2017)."""
    sign = np.where(z[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z[:, 2])
    b = z[:, 0] * z[:, 1] * a
    x = np.stack([1.0 + sign * z[:, 0] ** 2 * a, sign * b, -sign * z[:, 0]], axis=-1)
    y = np.stack([b, sign + z[:, 1] ** 2 * a, -z[:, 1]], axis=-1)
    return x, y


def _to_frame(local: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Local directions (K, M, 3) or (M, 3) about per-point axes z (K, 3) -> world (K, M, 3)."""
    x, y = _basis(z)
    if local.ndim == 2:
        local = local[None]
    return (local[..., 0:1] * x[:, None] + local[..., 1:2] * y[:, None] + local[..., 2:3] * z[:, None])


def _nodes(s: Source, P: np.ndarray, N: np.ndarray, order: int):
    """(w (K, M, 3) unit directions from P, dist (K, M) to the source, weight (K, M) in solid angle
    including the emitting-side test)."""
    k = P.shape[0]
    if s.kind == "mesh":
        return emissive.mesh_nodes(s, P, order)
    if s.kind in ("rect", "disk", "cylinder"):
        if s.kind == "rect":
            pos, nrm, dA = (quadrature.rect(s.width, s.height, order) if s.texture is None else
                            textured_rect_nodes(s.texture, s.width, s.height, order))
        elif s.kind == "disk":
            pos, nrm, dA = quadrature.disk(s.radius, order)
        else:
            pos, nrm, dA = quadrature.cylinder(s.radius, s.length, order)
        R = s.frame[:3, :3]
        Y = pos @ R.T + s.center
        NY = nrm @ R.T
        v = Y[None, :, :] - P[:, None, :]
        dist = np.sqrt(np.einsum("kmi,kmi->km", v, v))
        w = v / np.maximum(dist, 1e-300)[..., None]
        cos_l = -np.einsum("kmi,mi->km", w, NY)
        cos_l = np.abs(cos_l) if s.two_sided else cos_l
        wgt = np.where(cos_l > 0, cos_l * dA[None, :] / np.maximum(dist * dist, 1e-300), 0.0)
        return w, dist, wgt
    if s.kind == "sphere":
        dc = s.center[None, :] - P
        dcen = np.sqrt(np.einsum("ki,ki->k", dc, dc))
        outside = dcen > s.radius
        de = np.where(outside, dcen, 1.0)
        s2 = np.where(outside, (s.radius / de) ** 2, 0.0)
        omc = s2 / (1.0 + np.sqrt(1.0 - s2))               # 1 - cos(alpha), no cancellation
        z = dc / de[:, None]
        local, dw = quadrature.cone(omc, order)
        w = _to_frame(local, z)
        b = np.einsum("kmi,ki->km", w, dc)
        disc = np.maximum(b * b - (de * de - s.radius ** 2)[:, None], 0.0)
        dist = b - np.sqrt(disc)
        return w, dist, np.where(outside[:, None], dw, 0.0)
    if s.kind == "cone":
        omc = 2.0 * math.sin(s.half_angle / 2.0) ** 2
        local, dw = quadrature.cone(np.full(k, omc), order)
        w = _to_frame(local, np.broadcast_to(s.toward, (k, 3)).copy())
        return w, np.full(w.shape[:2], np.inf), dw
    if s.kind == "dome":
        local, dw = quadrature.hemisphere(order)
        w = _to_frame(local, N)
        return w, np.full(w.shape[:2], np.inf), np.broadcast_to(dw[None, :], w.shape[:2])
    raise SceneError(f"unknown source kind {s.kind!r}", prim=s.prim_path)


def _closed_form(s: Source, P: np.ndarray, N: np.ndarray) -> Optional[np.ndarray]:
    """Unoccluded D (K,) where :mod:`.irradiance` has it exactly, else None (also for shaped sources)."""
    if s.shaped or s.texture is not None:
        return None
    if s.kind == "mesh":
        return emissive.mesh_closed_form(s, P, N)
    if s.kind == "rect":
        c, ex, ey = s.center, s.axis(0) * s.width / 2.0, s.axis(1) * s.height / 2.0
        V = np.array([c - ex - ey, c + ex - ey, c + ex + ey, c - ex + ey])
        lit = (P - c) @ (-s.axis(2)) > 0                    # the emitting side (the light's -Z)
        return np.where(lit, irradiance.polygon(P, N, V), 0.0)
    if s.kind == "sphere":
        dc = s.center[None, :] - P
        dcen = np.sqrt(np.einsum("ki,ki->k", dc, dc))
        outside = dcen > s.radius
        de = np.where(outside, dcen, 1.0)
        alpha = np.arcsin(np.clip(np.where(outside, s.radius / de, 0.0), 0.0, 1.0))
        cb = np.einsum("ki,ki->k", dc, N) / de
        return np.where(outside, irradiance.cone(cb, alpha), 0.0)
    if s.kind == "cone":
        return irradiance.cone(N @ s.toward, np.full(P.shape[0], s.half_angle))
    if s.kind == "dome" and s.env is None:
        return np.full(P.shape[0], math.pi)
    return None


# -- the integrals ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Shading:
    """What :func:`direct` needs of the points: N already flipped for two-sided, ``front`` the
    points that see light (wo.N > 0 or two-sided), kd / ks energy-scaled (docs/model.md §3),
    ``norm`` the lobe normalisation c_n per point, ``blinn`` per point."""

    P: np.ndarray
    N: np.ndarray
    wo: np.ndarray
    front: np.ndarray
    kd: np.ndarray
    ks: np.ndarray
    n: np.ndarray
    blinn: np.ndarray
    norm: np.ndarray


def _integrals(s: Source, P, N, wo, n, blinn, spec, order: int, occ: Callable, eps: float):
    """(L * D (K, 3), L * S (K, 3), omega (K,)) of one source at order ``order`` (module docstring);
    omega is the solid angle the source's rule covers from each point (the sum of its weights)."""
    w, dist, wgt = _nodes(s, P, N, order)
    omega = np.sum(wgt, axis=1)
    if s.shaped:
        # ShapingAPI (docs/model.md §2): the factor of the emission direction -w about the light's -Z,
        # the same rule as a spot light's (factors.spot_factor with L = w)
        km = w.shape[:2]
        w3 = w.reshape(-1, 3)
        wgt = wgt * (spot_factor(s.shaping, w3) * ies_toward(s.shaping, w3)).reshape(km)
    cos_p = np.einsum("kmi,ki->km", w, N)
    cw = np.where(cos_p > 0, cos_p, 0.0) * wgt
    need = cw > 0
    V = np.ones(cw.shape)
    if need.any():
        idx = np.nonzero(need)
        V[idx] = np.where(occ(P[idx[0]], N[idx[0]], w[idx], dist[idx]), 0.0, 1.0)
    L = np.asarray(s.radiance, np.float64)
    if s.env is not None or s.texture is not None:
        # per-node radiance A + scale * texel(w) (dome) or L * texel(node) (textured rect): the
        # integrals carry it, channel by channel
        rad = (L + environment_lookup(s.env, w) if s.env is not None else
               L * rect_texture_at(s.texture, s.frame, s.width, s.height, P[:, None, :] + w * dist[..., None]))
        D = np.einsum("km,kmc->kc", cw * V, rad)
        S = np.zeros((P.shape[0], 3))
        if spec.any():
            S = np.where(spec[:, None], np.einsum("km,kmc->kc", cw * V * _lobe(w, N, wo, cos_p, n, blinn), rad), 0.0)
        return D, S, omega
    closed = _closed_form(s, P, N)
    if closed is None:
        D = np.sum(cw * V, axis=1)
    else:
        D = closed + np.sum(cw * (V - 1.0), axis=1)
    S = np.zeros(P.shape[0])
    if spec.any():
        S = np.where(spec, np.sum(cw * V * _lobe(w, N, wo, cos_p, n, blinn), axis=1), 0.0)
    return D[:, None] * L, S[:, None] * L, omega


#: Exponents from which a source's specular integral is also evaluated on the lobe's own nodes
#: (:func:`_lobe_specular`).
LOBE_NODES_MIN_EXPONENT = 4.0


def _radiance_along(s: Source, P: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(radiance (K, M, 3), distance (K, M)) that a ray from P (K, 3) along the unit w (K, M, 3) receives
    from ``s`` alone: 0 (and an infinite distance) where it misses the source or meets its back.

    dome: A + the texture's texel(w); cone: L within theta_max of the source's direction; surface sources:
    L on their emitting side (:func:`camera_hits`), times the ShapingAPI factor of the emission direction
    -w about the light's -Z (the rule of :func:`_integrals`)."""
    km = w.shape[:2]
    L = np.asarray(s.radiance, np.float64)
    if s.kind == "dome":
        rad = np.broadcast_to(L, km + (3,))
        if s.env is not None:
            rad = rad + environment_lookup(s.env, w)
        return np.array(rad), np.full(km, np.inf)
    if s.kind == "cone":
        inside = np.einsum("kmi,i->km", w, s.toward) >= math.cos(s.half_angle)
        return np.where(inside[..., None], L, 0.0), np.full(km, np.inf)
    o = np.broadcast_to(P[:, None, :], w.shape).reshape(-1, 3)
    if s.shape is not None:
        t, val = emissive.hits(s, o, w.reshape(-1, 3))
    else:   # camera_hits applies the ShapingAPI factor, the IES profile and the texture
        t, val = camera_hits([s], o, w.reshape(-1, 3), np.full(o.shape[0], np.inf))
    return val.reshape(km + (3,)), t.reshape(km)


def _lobe_specular(s: Source, P, N, wo, n, blinn, spec, order: int, occ: Callable, S_area: np.ndarray) -> np.ndarray:
    """S = integral lobe(w) max(0, N.w) V(w) L(w) dw (K, 3) of one source on nodes that follow the lobe.

    The source's own rule (its area, its cap, its cone, the hemisphere about N) puts its nodes where
    the source is, evenly; a narrow lobe (large n) falls between them: at n = 500, 80 degrees, the
    dome's orders 8 and 16 both found ~0 of a lobe worth 0.017, and a 4 x 4 m RectLight 2 m from a
    floor of n = 30000 gave 0.120 at order 16 for an image mean of 0.104 (so the difference of the
    two orders, the error estimate, did not bound the error).  Here the variable is the lobe's own,
    t = cos^(n+1)(theta) about the lobe axis (the substitution the BSDF's sampling makes,
    docs/model.md §3), so that integral cos^n(theta) g dw = integral g dt dphi / (n + 1) with t
    Gauss-Legendre, phi midpoint:

    - Phong: theta about R = 2 (N.wo) N - wo, lobe = max(0, R.w)^n, g = max(0, N.w) V L;
    - Blinn: theta of the half vector H about N, lobe = (N.H)^n, w = 2 (wo.H) H - wo,
      dw = 4 (wo.H) dH, g = 4 (wo.H) max(0, N.w) V L (0 where wo.H <= 0).

    L(w) is :func:`_radiance_along` (0 off the source: for a source smaller than the lobe this rule
    is the coarse one, and :func:`_choose_specular` keeps the source's rule there).  Points with
    n < ``LOBE_NODES_MIN_EXPONENT`` keep ``S_area`` (a wide lobe is smooth on the source's rule, and
    Phong's n = 0 lobe is 1 beyond R's hemisphere too)."""
    use = spec & (n >= LOBE_NODES_MIN_EXPONENT)
    if not use.any():
        return S_area
    u, wu = quadrature.gauss_legendre(order)
    phi = (np.arange(2 * order) + 0.5) * (math.pi / order)
    dphi = math.pi / order
    U, PH = np.meshgrid(u, phi, indexing="ij")
    U, PH, Wt = U.ravel(), PH.ravel(), np.outer(wu, np.full(2 * order, dphi)).ravel()
    idx = np.nonzero(use)[0]
    Pu, Nu, wou, nu, bl = P[idx], N[idx], wo[idx], n[idx], blinn[idx]
    ct = np.power(U[None, :], 1.0 / (nu[:, None] + 1.0))                # cos(theta) (K, M)
    st = np.sqrt(np.maximum(0.0, 1.0 - ct * ct))
    local = np.stack([st * np.cos(PH)[None], st * np.sin(PH)[None], ct], axis=-1)
    R = 2.0 * np.einsum("ki,ki->k", Nu, wou)[:, None] * Nu - wou
    axis = np.where(bl[:, None], Nu, R / np.maximum(np.linalg.norm(R, axis=-1, keepdims=True), 1e-300))
    d = _to_frame(local, axis)                                           # w (Phong) or H (Blinn)
    wgt = np.broadcast_to(Wt[None, :] / (nu[:, None] + 1.0), ct.shape)
    woh = np.einsum("kmi,ki->km", d, wou)
    w = np.where(bl[:, None, None], 2.0 * woh[..., None] * d - wou[:, None, :], d)
    wgt = np.where(bl[:, None], np.where(woh > 0, 4.0 * woh, 0.0) * wgt, wgt)
    cos_p = np.einsum("kmi,ki->km", w, Nu)
    cw = np.where(cos_p > 0, cos_p, 0.0) * wgt
    rad, dist = _radiance_along(s, Pu, w)
    V = np.ones(cw.shape)
    need = (cw > 0) & np.any(rad > 0, axis=-1)
    if need.any():
        k, m = np.nonzero(need)
        V[k, m] = np.where(occ(Pu[k], Nu[k], w[k, m], dist[k, m]), 0.0, 1.0)
    out = np.array(S_area, dtype=np.float64, copy=True)
    out[idx] = np.einsum("km,kmc->kc", cw * V, rad)
    return out


def _source_is_narrower(omega_s: np.ndarray, N, wo, n, blinn) -> np.ndarray:
    """(K,) bool: the source subtends less solid angle from the points than the lobe spreads over.

    The source's, ``omega_s``: the sum of its rule's solid-angle weights (its emitting side, its cap, its
    cone; 2 pi for the dome), from :func:`_integrals`.  The lobe's: integral cos^n dw = 2 pi / (n + 1)
    about R (Phong); about N in the half vector for Blinn, 4 (wo.N) times that in w (dw = 4 (wo.H) dH
    near H = N)."""
    omega_l = 2.0 * math.pi / (n + 1.0) * np.where(blinn, 4.0 * np.maximum(np.einsum("ki,ki->k", N, wo), 0.0), 1.0)
    return omega_s < omega_l


def _choose_specular(S1, S2, L1, L2, source_narrower):
    """(S at order n, S at 2n) per point from the source's rule (S1, S2) and the lobe rule (L1, L2).

    Where the two agree within their own estimates, |S2 - L2| <= |S2 - S1| + |L2 - L1| in every
    channel, the rule of the smaller estimate; where they do not, one rule's nodes have missed the
    narrower of the two features, the lobe or the source, at both orders (so that its own estimate
    says nothing), and the rule that follows that feature is kept: the source's where the source is
    narrower (``source_narrower``, :func:`_source_is_narrower`), else the lobe's.  A lobe narrower
    than a RectLight escapes the light's nodes (n = 30000 under 4 x 4 m: 0.120 for 0.104); a
    DistantLight of 0.53 degrees escapes the nodes of an n = 50 lobe (both orders found 0)."""
    eS, eL = np.abs(S2 - S1), np.abs(L2 - L1)
    agree = np.all(np.abs(S2 - L2) <= eS + eL, axis=1)
    keep = np.where(agree, np.all(eS <= eL, axis=1), source_narrower)[:, None]
    return np.where(keep, S1, L1), np.where(keep, S2, L2)


def _lobe(w, N, wo, cos_p, n, blinn) -> np.ndarray:
    """(K, M) max(0, R(w).wo)^n (Phong) or max(0, N.H)^n (Blinn), clipped to [0, 1] before the power."""
    wn = np.einsum("ki,ki->k", N, wo)[:, None]
    base = 2.0 * cos_p * wn - np.einsum("kmi,ki->km", w, wo)
    if blinn.any():
        H = w + wo[:, None, :]
        hn = np.sqrt(np.einsum("kmi,kmi->km", H, H))
        nh = np.where(hn > 0, np.einsum("kmi,ki->km", H, N) / np.where(hn > 0, hn, 1.0), 0.0)
        base = np.where(blinn[:, None], nh, base)
    return np.power(np.clip(base, 0.0, 1.0), n[:, None])


def _float32_occ(scene: Scene, extra: Optional[Callable], max_tests: int) -> Callable:
    """occluded(p, n, d, dist) for shadow rays started as a float32 renderer starts them (Mitsuba's
    ``spawn_ray_to``: o = p + delta(p) n toward the node's side of n, to the node's point, stopping
    (1 - SHADOW_EPSILON) of the way; an escaping direction unbounded)."""
    from .float32 import SHADOW_EPSILON, float32_origin

    def occ(p, nrm, d, dist):
        o = float32_origin(p, nrm, d)
        fin = np.isfinite(dist)
        w = np.where(fin[:, None], p + np.where(fin, dist, 0.0)[:, None] * d - o, d)
        length = np.where(fin, np.sqrt(np.einsum("ij,ij->i", w, w)), 1.0)
        dirs = w / np.where(length > 0, length, 1.0)[:, None]
        tmax = np.where(fin, length * (1.0 - SHADOW_EPSILON), np.inf)
        b = occluded(scene.shapes, o, dirs, t_min=0.0, t_max=tmax, max_tests=max_tests) if scene.shapes \
            else np.zeros(p.shape[0], bool)
        return b | extra(o, dirs, 0.0, tmax) if extra is not None else b
    return occ


def _proxies(srcs: Sequence[Source], exclude: str) -> list:
    """The other sources' surfaces as occluders for :mod:`.dome_fast` (a cylinder as its bounding sphere)."""
    out = [p for s in srcs if s.prim_path != exclude for p in [proxy_shape(s)] if p is not None]
    return out + [(s.center, math.hypot(s.radius, s.length / 2.0)) for s in srcs
                  if s.kind == "cylinder" and s.prim_path != exclude]


def direct(scene: Scene, sh: Shading, *, eps: float, order: int = DEFAULT_ORDER,
           max_tests: int = DEFAULT_MAX_TESTS, srcs: Optional[Sequence[Source]] = None, signed: bool = False,
           float32_origins: bool = False, closed_dome: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(L_o (K, 3), error estimate (K, 3)) from every extended source at the points of ``sh``.

    The estimate is sum |I_2n - I_n| over sources and terms; ``signed``: sum (I_2n - I_n) instead (its
    mean over an image estimates the error of the image mean, where per-pixel errors partly cancel).
    ``float32_origins``: every shadow ray starts where a float32 renderer starts it instead, at
    p + delta(p) n on the node's side of the normal n of ``sh`` and stopping (1 - SHADOW_EPSILON) of the
    way to the node (:mod:`.visibility`, docs/model.md §7 "Visibility ambiguity"): a diagnosis of a
    failed statistical check, not the model.  ``closed_dome``: a constant dome's points that
    :func:`.dome_fast.constant_dome` covers take its closed forms (False: the quadrature everywhere)."""
    srcs = sources(scene) if srcs is None else list(srcs)
    k = sh.P.shape[0]
    Lo = np.zeros((k, 3))
    err = np.zeros((k, 3))
    if not srcs or k == 0:
        return Lo, err
    tris = sum(s.triangle_count for s in scene.shapes if isinstance(s, TriangleMesh))
    spec_all = np.any(sh.ks != 0, axis=1)
    for s in srcs:
        extra = blocker(srcs, exclude=s.prim_path)

        def occ(p, nrm, d, dist, _extra=extra):
            # the two-ray rule of the delta lights (reference/shading.py's module docstring), so that a
            # smooth or authored normal that disagrees with the surface about the source's side is
            # shadowed as Mitsuba's spawn_ray_to (offset along the geometric normal) shadows it: the
            # first ray from p + eps*N over (eps, d - eps], the second from p + eps*w over
            # (t_min2, d - 2 eps] with t_min2 = eps where the first is blocked, else SELF_HIT_EPS*eps;
            # the second decides.  The other sources' surfaces are not the point's own: the first decides.
            fin = np.isfinite(dist)
            o1 = p + eps * nrm
            tmax1 = np.where(fin, np.maximum(dist - eps, eps), np.inf)
            b = np.zeros(p.shape[0], bool)
            if scene.shapes:
                first = occluded(scene.shapes, o1, d, t_min=eps, t_max=tmax1, max_tests=max_tests)
                tmin2 = np.where(first, eps, SELF_HIT_EPS * eps)
                tmax2 = np.where(fin, np.maximum(dist - 2.0 * eps, eps), np.inf)
                b = occluded(scene.shapes, p + eps * d, d, t_min=tmin2, t_max=np.maximum(tmax2, tmin2),
                             max_tests=max_tests)
            return b | _extra(o1, d, eps, tmax1) if _extra is not None else b

        if float32_origins:
            occ = _float32_occ(scene, extra, max_tests)
        todo = sh.front
        if closed_dome and s.kind == "dome" and s.env is None and not float32_origins:
            done, add, e = dome_fast.constant_dome(scene, sh, s, _proxies(srcs, s.prim_path), eps=eps,
                                                   order=order, signed=signed)
            Lo += add
            err += e
            todo = sh.front & ~done
        m_max = _nodes(s, sh.P[:1], sh.N[:1], 2 * order)[0].shape[1]
        block = max(1, _BLOCK_ELEMENTS // m_max)
        if tris:
            block = max(1, min(block, max_tests // max(1, tris * m_max)))
        for b0 in range(0, k, block):
            sl = slice(b0, min(k, b0 + block))
            act = np.nonzero(todo[sl])[0] + b0
            if act.size == 0:
                continue
            P, N, wo = sh.P[act], sh.N[act], sh.wo[act]
            n, blinn, spec = sh.n[act], sh.blinn[act], spec_all[act]
            D1, S1, _ = _integrals(s, P, N, wo, n, blinn, spec, order, occ, eps)
            D2, S2, omega = _integrals(s, P, N, wo, n, blinn, spec, 2 * order, occ, eps)
            if spec.any():
                S1, S2 = _choose_specular(S1, S2, _lobe_specular(s, P, N, wo, n, blinn, spec, order, occ, S1),
                                          _lobe_specular(s, P, N, wo, n, blinn, spec, 2 * order, occ, S2),
                                          _source_is_narrower(omega, N, wo, n, blinn))
            kd, ks, c = sh.kd[act], sh.ks[act], sh.norm[act][:, None]
            Lo[act] += kd / math.pi * D2 + ks * c * S2
            if signed:
                err[act] += kd / math.pi * (D2 - D1) + ks * c * (S2 - S1)
            else:
                err[act] += kd / math.pi * np.abs(D2 - D1) + ks * c * np.abs(S2 - S1)
    return Lo, err
