"""The lighting model of docs/model.md, evaluated in float64 at given surface points.

Inputs are arrays: points P (K, 3), unit shading normals N (K, 3) and a
material index per point into a material table (default ``scene.materials``).
Everything else (lights, light model, camera for E) comes from the Scene.

Classic mode (docs/model.md §2)::

    I = e + ka*A + sum_i att_i * spot_i * [ka*Ca_i + Cd_i*kd*(L_i.N) + Cs_i*ks*S_i]

- S_i = max(0, R_i.E)^n (phong) or max(0, N.H_i)^n (blinn), with 0^0 = 1;
  when L_i = -E exactly, H is undefined and N.H is taken as 0.
- One-sided rule: where L_i.N <= 0 (or, with shadows on, where the light is
  blocked) the light adds only att_i*spot_i*ka*Ca_i.
- Two-sided (light_model.two_sided): N := -N where N.E < 0, before anything.
- E: local viewer E = normalize(camera.position - p) (either projection);
  infinite viewer E = -camera.forward (docs/model.md §1).
- Lights: point/spot L = normalize(position - p), d = |position - p|;
  directional L = -normalize(direction), att = 1.  The diffuse term uses
  ``light.diffuse_color`` (Cd, default C), the specular ``light.specular_color``.
- Attenuation att(d, r) per light.attenuation: none 1; linear max(0, 1-d/r);
  quadratic max(0, 1-d^2/r^2); smooth max(0, 1-d^2/r^2)^2; gaussian
  exp(-d^2/r^2); gl 1/(kc + kl d + kq d^2); inverse_square 1/d^2.
- Clamp (light_model.clamp): each channel of I clipped to [0, 1] at the end.
- Textures (``Material.kd_texture`` / ``ka_texture``): kd / ka at a point are the texture's
  bilinear value at the point's texture coordinates ``uvs`` (:mod:`.texture`), in both modes.

**The d = 0 rule** (docs/model.md §7; a point light exactly at the
shaded point): d < 1e-12 m (:data:`D_ZERO`) counts as d = 0; L is undefined
there, so L := N (the light lights the point head-on: L.N = 1, R = N).
Attenuation uses d_eff = max(d, 1e-12) in inverse_square (1/d_eff^2 <= 1e24)
and in gl where kc + kl d + kq d^2 = 0 (kc = 0 at d = 0); the other modes use
d = 0 (they are finite there).  The spot factor uses the same L (so
-L.A_s = -N.A_s).  Shadow rays are not cast at d = 0 (nothing can lie
between).  **No Inf/NaN out**: the final I per channel is clipped to [0, 1]
when clamping, else to [0, 3.4028235e38] (float32 max, what the float32
render can hold) with NaN -> 0 -- a guard, as 0 * inf := 0 is in
:func:`_safe_mul`.

**Spot factor** (docs/model.md §2 with the UsdLux ShapingAPI softness rule): with
A_s = normalize(light.direction), c = -L.A_s, theta_c = cutoff_angle and
s = clamp(softness, 0, 1)::

    theta_c >= 180 deg:   spot = 1 (OpenGL's cutoff 180: no cone, no exponent)
    c < cos(theta_c):     spot = 0
    otherwise:            spot = max(0, c)^alpha * (1 - smoothstep(theta_off; theta_c*(1 - s), theta_c))

where theta_off = acos(c), smoothstep(x; a, b) = 3t^2 - 2t^3 with
t = clamp((x - a)/(b - a), 0, 1), and the softness factor is 1 when s = 0.
This is the UsdLux rule (OpenUSD schema doc for ``inputs:shaping:cone:softness``:
theta_smoothStart = lerp(softness, theta_cutoff, 0), emission multiplied by
1 - smoothStep(theta_offAxis, theta_smoothStart, theta_cutoff)), in angle
space, not cosine space, with softness clamped to [0, 1].

Shadows (classic: when light_model.shadows; physical: always, as Mitsuba's
direct integrator traces visibility): a float64 shadow ray from
p + eps*N toward the light (eps = ``shadow_epsilon``, default 1e-5 x the
scene scale, enough to step off float32 hit points from Mitsuba), with
t in (eps, d - eps] for point/spot lights and (eps, inf) for directional.
Where the shading normal and the surface disagree about the light's side
(smooth normals on a folded or coarsely tessellated mesh), p + eps*N can lie
across the point's own triangle; Mitsuba's spawn_ray_to offsets along the
geometric normal toward the light instead.  So a second ray from p + eps*L
decides with the first: the light is blocked when both rays are blocked
(the own plane is behind the second ray: a fold does not shadow itself), or
when the second ray is blocked beyond SELF_HIT_EPS * eps (the far side of a
closed mesh whose facet faces away from the light; the second ray's own
near hits at grazing angles, from float32 points just inside a surface, do
not count).  docs/model.md §2: only what lies between p and the light
blocks it.

Physical mode (docs/model.md §3), direct lighting only, no clamp, no ambient::

    L_o = e + sum_i f(wi, wo) (wi.N) Li_i,
    f = kd/pi + ks (n+2)/(2 pi) max(0, R(wi).wo)^n,   R(wi) = 2 (wi.N) N - wi

- wi = L_i; wo = the true direction back along the camera ray
  (perspective: toward camera.position; orthographic: -forward); the
  local_viewer flag is classic-only.  A material with lobe = blinn uses
  ks (n+2)(n+4)/(8 pi (2^(-n/2) + n)) max(0, N.H)^n, H = normalize(wi + wo),
  the exactly normalised Blinn lobe the physical ``phong`` BSDF documents.
- Li = C_i / d^2 * spot_i for point/spot lights (C_i = light.color, the
  radiant intensity; attenuation modes and Cd/Cs/Ca are classic-only and
  ignored), C_i for directional lights (irradiance); the same d = 0 rule.
- f = 0 unless wi.N > 0 and wo.N > 0; two-sided (light_model.two_sided)
  first flips N where wo.N < 0.
- e is added as emitted radiance where wo.N > 0 (or everywhere when
  two-sided), as a one-sided Mitsuba area emitter would show it.
- Area sources (``light.area``) are not integrated: the light is treated as
  the point light the model holds; DomeLight radiance (ambient A) is
  dropped (no environment integration).
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..errors import SceneError
from ..model import ATTENUATION_MODES, Light, Material, Scene
from .camera import eye_vectors, view_vectors
from .caster import DEFAULT_MAX_TESTS, occluded, scene_scale
from .texture import lookup

_SHADOW_EPS_REL = 1e-5
#: below this distance (metres) a light is at the shading point (docs/model.md §7)
D_ZERO = 1e-12
#: float32's largest finite value: the ceiling of an unclamped I (docs/model.md §7)
FLOAT32_MAX = 3.4028234663852886e38


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _unit(v, what: str, light: Light) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = float(np.linalg.norm(v))
    if not (np.isfinite(n) and n > 0):
        raise SceneError(f"{what} {tuple(v)} has no direction", prim=light.prim_path)
    return v / n


def attenuation(light: Light, d: np.ndarray) -> np.ndarray:
    """att(d, r) of docs/model.md §2 for ``light`` at distances ``d`` (K,); see the module docstring for d = 0."""
    d = np.asarray(d, np.float64)
    # hard case: light at the shading point: d < 1e-12 m counts as 0 (docs/model.md §7)
    d = np.where(d < D_ZERO, 0.0, d)
    mode = light.attenuation
    if light.kind == "directional" or mode == "none":
        return np.ones_like(d)
    if mode not in ATTENUATION_MODES:
        raise SceneError(f"unknown attenuation mode {mode!r}", prim=light.prim_path, attribute="phong:attenuation")
    r = float(light.radius)
    if mode in ("linear", "quadratic", "smooth", "gaussian") and not r > 0:
        raise SceneError(f"attenuation radius {r} must be > 0", prim=light.prim_path,
                         attribute="phong:attenuationRadius")
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        if mode == "linear":
            return np.maximum(0.0, 1.0 - d / r)
        if mode == "quadratic":
            return np.maximum(0.0, 1.0 - d * d / (r * r))
        if mode == "smooth":
            return np.maximum(0.0, 1.0 - d * d / (r * r)) ** 2
        if mode == "gaussian":
            return np.exp(-d * d / (r * r))
        if mode == "gl":
            kc, kl, kq = (float(x) for x in light.gl_attenuation)
            den = kc + kl * d + kq * d * d
            # hard case: gl with kc = 0 at d = 0: a zero denominator uses d_eff = 1e-12
            den_eff = kc + kl * D_ZERO + kq * D_ZERO * D_ZERO
            return 1.0 / np.where(den == 0, den_eff, den)
        # inverse_square; hard case: d = 0 uses d_eff = max(d, 1e-12)
        de = np.maximum(d, D_ZERO)
        return 1.0 / (de * de)


def _smoothstep(x: np.ndarray, a: float, b: float) -> np.ndarray:
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def spot_factor(light: Light, L: np.ndarray) -> np.ndarray:
    """spot_i of docs/model.md §2 with UsdLux softness (module docstring) for unit L (K, 3)."""
    k = L.shape[0]
    if light.kind != "spot" or light.cutoff_angle >= 180.0:
        return np.ones(k)
    axis = _unit(light.direction, "spot direction", light)
    c = -(L @ axis)
    theta_c = math.radians(float(light.cutoff_angle))
    # hard case: the view exactly at the cutoff cosine is lit (addendum); cos(radians(90)) = 6e-17 in
    # float64 would put c = 0 outside, so exact angles get exact cosines (cos 90 = 0, cos 60 = 0.5)
    inside = c >= round(math.cos(theta_c), 15)
    alpha = float(light.spot_exponent)
    base = np.power(np.clip(c, 0.0, 1.0), alpha)  # numpy: 0.0 ** 0.0 == 1; a cosine is <= 1
    s = min(1.0, max(0.0, float(light.softness)))
    # hard case: cutoff 0 with softness > 0 gives theta_0 == theta_c: the hard rule (addendum), not 0/0
    if s > 0.0 and theta_c * s > 0.0:
        theta = np.arccos(np.clip(c, -1.0, 1.0))
        base = base * (1.0 - _smoothstep(theta, theta_c * (1.0 - s), theta_c))
    return np.where(inside, base, 0.0)


def _light_geometry(light: Light, P: np.ndarray, N: np.ndarray):
    """(L (K,3), d (K,) or None): unit vectors toward the light and distances (d = 0 rule: L := N)."""
    if light.kind == "directional":
        L = np.broadcast_to(-_unit(light.direction, "directional light direction", light), P.shape).copy()
        return L, None
    if light.kind not in ("point", "spot"):
        raise SceneError(f"unknown light kind {light.kind!r}", prim=light.prim_path)
    v = np.asarray(light.position, np.float64) - P
    d = np.sqrt(np.einsum("ij,ij->i", v, v))
    zero = d < D_ZERO  # hard case: the light at the shading point (docs/model.md §7): L := N
    if not zero.any():
        return v / d[:, None], d
    L = np.where(zero[:, None], N, v / np.where(zero, 1.0, d)[:, None])
    return L, np.where(zero, 0.0, d)


#: the second shadow ray's hits nearer than this many eps are its own surface (see the module docstring)
SELF_HIT_EPS = 10.0


def _visible(scene: Scene, light: Light, P, N, L, d, active, eps, max_tests) -> np.ndarray:
    """(K,) bool: the light is unblocked (only tested where ``active``)."""
    vis = np.ones(P.shape[0], bool)
    if d is not None:
        active = active & (d > 0)
    count = int(np.count_nonzero(active))
    if count == 0 or not scene.shapes:
        return vis
    if count > 0.6 * active.size:
        # Most points need a shadow ray: trace them all (no gathers), keep the answers where active.
        o = P + eps * N
        tmax = np.inf if d is None else np.maximum(d - eps, eps)
        blocked = occluded(scene.shapes, o, L, t_min=eps, t_max=tmax, max_tests=max_tests)
        blocked &= active
    else:
        idx = np.nonzero(active)[0]
        o = P[idx] + eps * N[idx]
        tmax = np.inf if d is None else np.maximum(d[idx] - eps, eps)
        blocked = np.zeros(P.shape[0], bool)
        blocked[idx] = occluded(scene.shapes, o, L[idx], t_min=eps, t_max=tmax, max_tests=max_tests)
    # the second ray, from p + eps*L (module docstring): needed where the first is blocked (both must be)
    # and where it is not (a far hit still blocks)
    idx = np.nonzero(active)[0]
    o2 = P[idx] + eps * L[idx]
    tmax2 = np.inf if d is None else np.maximum(d[idx] - 2.0 * eps, eps)
    first = blocked[idx]
    t_min2 = np.where(first, eps, SELF_HIT_EPS * eps)
    blocked[idx] = occluded(scene.shapes, o2, L[idx], t_min=t_min2, t_max=np.maximum(tmax2, t_min2),
                            max_tests=max_tests)
    return ~blocked


def _safe_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a * b with 0 * inf := 0 (the d = 0 rule)."""
    with np.errstate(invalid="ignore"):
        return np.where((a == 0) | (b == 0), 0.0, a * b)


class _MaterialArrays:
    """Per-point material coefficients gathered from a table by index."""

    def __init__(self, materials: Sequence[Material], index: np.ndarray) -> None:
        if len(materials) == 0:
            raise SceneError("no materials to shade with")
        index = np.asarray(index, np.int64)
        if index.size and (index.min() < 0 or index.max() >= len(materials)):
            raise SceneError(f"material index out of range 0..{len(materials) - 1}")
        tab = lambda f: np.array([f(m) for m in materials], np.float64)  # noqa: E731
        self.ka = tab(lambda m: m.ka)[index]
        self.kd = tab(lambda m: m.kd)[index]
        self.ks = tab(lambda m: m.ks)[index]
        self.e = tab(lambda m: m.emission)[index]
        self.n = tab(lambda m: m.exponent)[index]
        self.blinn = np.array([m.lobe == "blinn" for m in materials], bool)[index]
        if np.any(self.n < 0) or not np.all(np.isfinite(self.n)):
            raise SceneError("specular exponent must be finite and >= 0")
        self._materials, self._index = materials, index

    def apply_textures(self, uvs: Optional[np.ndarray]) -> None:
        """kd / ka from the textures at ``uvs`` (K, 2) where a point's material is textured."""
        for k, mat in enumerate(self._materials):
            if not mat.textured:
                continue
            sel = np.nonzero(self._index == k)[0]
            if sel.size == 0:
                continue
            if uvs is None:
                raise SceneError(f"material {mat.name} is textured: shading needs texture coordinates (uvs)")
            uv = uvs[sel]
            if mat.kd_texture is not None:
                self.kd[sel] = lookup(mat.kd_texture, uv)
            if mat.ka_texture is not None:
                self.ka[sel] = self.kd[sel] if mat.ka_texture == mat.kd_texture else lookup(mat.ka_texture, uv)


def shade(scene: Scene, points: np.ndarray, normals: np.ndarray, material_ids: np.ndarray, *,
          mode: Optional[str] = None, materials: Optional[Sequence[Material]] = None,
          shadow_epsilon: Optional[float] = None, max_tests: int = DEFAULT_MAX_TESTS,
          uvs: Optional[np.ndarray] = None) -> np.ndarray:
    """Colour at every point: (K, 3) float64 (module docstring; docs/model.md §2, §3).

    points (K, 3), normals (K, 3) (normalised here), material_ids (K,) into
    ``materials`` (default ``scene.materials``).  mode: 'classic' or
    'physical' (default ``scene.light_model.mode``).  uvs: (K, 2) texture
    coordinates, needed where a point's material is textured.
    """
    P = np.asarray(points, np.float64).reshape(-1, 3)
    N = np.asarray(normals, np.float64).reshape(-1, 3)
    if N.shape != P.shape:
        raise SceneError(f"{P.shape[0]} points but {N.shape[0]} normals")
    ln = np.linalg.norm(N, axis=-1, keepdims=True)
    if np.any(~(ln > 0)):
        raise SceneError("a shading normal is zero or not finite")
    N = N / ln
    mats = scene.materials if materials is None else tuple(materials)
    m = _MaterialArrays(mats, np.asarray(material_ids).reshape(-1))
    if m.ka.shape[0] != P.shape[0]:
        raise SceneError(f"{P.shape[0]} points but {m.ka.shape[0]} material ids")
    if uvs is not None:
        uvs = np.asarray(uvs, np.float64).reshape(-1, 2)
        if uvs.shape[0] != P.shape[0]:
            raise SceneError(f"{P.shape[0]} points but {uvs.shape[0]} uvs")
    m.apply_textures(uvs)
    mode = scene.light_model.mode if mode is None else mode
    eps = _SHADOW_EPS_REL * scene_scale(scene) if shadow_epsilon is None else float(shadow_epsilon)
    if mode == "classic":
        return _classic(scene, P, N, m, eps, max_tests)
    if mode == "physical":
        return _physical(scene, P, N, m, eps, max_tests)
    raise SceneError(f"unknown mode {mode!r} (classic or physical)")


def _scale(factor: np.ndarray, x: np.ndarray) -> np.ndarray:
    """factor[:, None] * x, with 0 * inf := 0 only where it can occur (the d = 0 rule)."""
    if np.all(np.isfinite(factor)):
        return factor[:, None] * x
    return _safe_mul(factor[:, None], x)


def _powered(base: np.ndarray, n: np.ndarray) -> np.ndarray:
    """max(0, min(base, 1))^n with 0^0 = 1 (numpy's 0.0 ** 0.0 == 1)."""
    return np.power(np.clip(base, 0.0, 1.0), n)


def _classic(scene: Scene, P, N, m: _MaterialArrays, eps: float, max_tests: int) -> np.ndarray:
    lm = scene.light_model
    E = eye_vectors(scene.camera, P, local=lm.local_viewer)
    if lm.two_sided:
        N = np.where((_dot(N, E) < 0)[:, None], -N, N)
    I = m.e + m.ka * np.asarray(lm.ambient, np.float64)
    # Terms no material uses are skipped (the result is the same, the cost is not).
    spec_pts = np.nonzero(np.any(m.ks != 0, axis=-1))[0]  # only these points have a specular term
    specular = spec_pts.size > 0
    if specular:
        Nsp, Esp, blinn_sp, ks_sp = N[spec_pts], E[spec_pts], m.blinn[spec_pts], m.ks[spec_pts]
        n_sp = m.n[spec_pts]
        n_sp = float(n_sp[0]) if np.all(n_sp == n_sp[0]) else n_sp  # a scalar power is cheaper
        ne_sp = _dot(Nsp, Esp)
        blinn_any, phong_any = bool(blinn_sp.any()), bool((~blinn_sp).any())
    ambient_any = bool(np.any(m.ka != 0))
    # The light sums are accumulated per term and multiplied by the material once at the end:
    # I += kd * sum_i w_d,i Cd_i + ks * sum_i w_s,i Cs_i + ka * sum_i att_i spot_i Ca_i
    # (w_d = att*spot*(L.N) where lit, w_s = att*spot*S where lit; the same sum, fewer passes).
    D = np.zeros(P.shape)
    A = np.zeros(P.shape) if ambient_any else None
    Ssum = np.zeros((spec_pts.size, 3)) if specular else None
    for light in scene.lights:
        L, d = _light_geometry(light, P, N)
        factor = np.ones(P.shape[0]) if d is None else attenuation(light, d)
        if light.kind == "spot":
            factor = _safe_mul(factor, spot_factor(light, L))
        ndotl = _dot(L, N)
        lit = ndotl > 0
        if lm.shadows:
            lit &= _visible(scene, light, P, N, L, d, lit & (factor != 0), eps, max_tests)
        # factor is finite (the d = 0 rule), but 0 * inf := 0 is kept for safety
        wlit = _safe_mul(factor, np.where(lit, 1.0, 0.0)) if not np.all(np.isfinite(factor)) else factor * lit
        D += np.multiply.outer(wlit * ndotl, np.asarray(light.diffuse_color, np.float64))
        if specular:
            Lsp = L[spec_pts]
            base = np.zeros(spec_pts.size)
            if phong_any:
                # R.E with R = 2 (L.N) N - L; a cosine of unit vectors, clipped to [0, 1] as in the plugin
                re = 2.0 * ndotl[spec_pts] * ne_sp - _dot(Lsp, Esp)
                base = re if not blinn_any else np.where(blinn_sp, 0.0, re)
            if blinn_any:
                H = Lsp + Esp
                hn = np.sqrt(_dot(H, H))
                nh = np.where(hn > 0, _dot(Nsp, H) / np.where(hn > 0, hn, 1.0), 0.0)
                base = np.where(blinn_sp, nh, base)
            Ssum += np.multiply.outer(_powered(base, n_sp) * wlit[spec_pts],
                                      np.asarray(light.specular_color, np.float64))
        Ca = np.asarray(light.ambient, np.float64)
        if ambient_any and np.any(Ca != 0):
            A += np.multiply.outer(factor, Ca)
    with np.errstate(invalid="ignore"):  # inf * 0 -> NaN is mapped to 0 below, as before
        I += m.kd * D
        if A is not None:
            I += m.ka * A
        if specular:
            I[spec_pts] += ks_sp * Ssum
    # hard case: no Inf/NaN out (docs/model.md §7): [0, 1] when clamping, else [0, float32 max], NaN -> 0
    I = np.where(np.isnan(I), 0.0, I)
    return np.clip(I, 0.0, 1.0 if lm.clamp else FLOAT32_MAX)


def blinn_normalisation(n: np.ndarray) -> np.ndarray:
    """(n+2)(n+4) / (8 pi (2^(-n/2) + n)): the exact normalisation of a cosine-weighted Blinn lobe
    (its albedo at normal incidence is 1; Giesen), as the physical ``phong`` BSDF documents it."""
    return (n + 2.0) * (n + 4.0) / (8.0 * math.pi * (np.exp2(-0.5 * n) + n))


def _physical(scene: Scene, P, N, m: _MaterialArrays, eps: float, max_tests: int) -> np.ndarray:
    lm = scene.light_model
    wo = view_vectors(scene.camera, P)
    front = _dot(N, wo) > 0
    if lm.two_sided:
        N = np.where(front[:, None], N, -N)
        front = np.ones_like(front)
    Lo = np.where(front[:, None], m.e, 0.0)   # a one-sided emitter is dark from behind
    specular = bool(np.any(m.ks != 0))
    blinn_any = bool(m.blinn.any())
    norm = np.where(m.blinn, blinn_normalisation(m.n), (m.n + 2.0) / (2.0 * math.pi))
    for light in scene.lights:
        wi, d = _light_geometry(light, P, N)
        C = np.asarray(light.color, np.float64)
        if d is None:
            factor = np.ones(P.shape[0])
        else:
            de = np.maximum(d, D_ZERO)  # the d = 0 rule's d_eff, as in classic inverse_square
            factor = 1.0 / (de * de)
        if light.kind == "spot":
            factor = _safe_mul(factor, spot_factor(light, wi))
        cos_i = _dot(wi, N)
        active = front & (cos_i > 0) & (factor != 0)
        active &= _visible(scene, light, P, N, wi, d, active, eps, max_tests)
        f = np.broadcast_to(m.kd / math.pi, P.shape)
        if specular:
            # Phong: max(0, R(wi).wo)^n; Blinn (the BSDF's lobe = blinn): max(0, N.H)^n
            base = 2.0 * cos_i * _dot(N, wo) - _dot(wi, wo)
            if blinn_any:
                H = wi + wo
                hn = np.sqrt(_dot(H, H))
                base = np.where(m.blinn, np.where(hn > 0, _dot(N, H) / np.where(hn > 0, hn, 1.0), 0.0), base)
            f = f + m.ks * (norm * _powered(base, m.n))[:, None]
        term = f * (cos_i * active)[:, None] * C
        Lo += _scale(factor, term)
    return Lo
