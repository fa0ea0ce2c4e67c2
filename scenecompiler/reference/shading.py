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
- Many lights (classic): a linear, quadratic or smooth light is exactly 0 in
  float64 at d >= r, so it is evaluated only at the points within r of it
  (found through the points binned in a uniform grid); elsewhere it would add
  an exact 0, so the result is the same to the bit (:mod:`.classic`, ``classic_culling``).
- Many lights (physical): a spot light is evaluated only at the points its cone may reach (spot is
  exactly 0 elsewhere: :func:`.light_geometry._spot_cone_points`), and the shadow rays of several lights are traced
  in one caster call (:func:`.shadow_rays._shadow_blocked`), their second rays culled against spheres by the cone
  from the light (:func:`.shadow_rays._sphere_cone_masks`) and against flat meshes by the plane's slab
  (:func:`.shadow_rays._plane_slab_masks`) instead of the caster's segment boxes; the result is the same to the bit.
  The loop keeps vectors and colours by component, (3, K) arrays (:func:`.caster.dot_t`), and evaluates the
  lobe's power only where it can change the sum (:func:`.physical._lobe_power`): the same per-point
  arithmetic (:mod:`.physical`; ``sphere_cones``).
- Textures (``Material.kd_texture`` / ``ka_texture``): kd / ka at a point are the texture's
  bilinear value at the point's texture coordinates ``uvs`` (:mod:`.texture`), in both modes.

**The d = 0 rule** (docs/model.md §7; a point light exactly at the
shaded point): d < 1e-12 m (:data:`.constants.D_ZERO`) counts as d = 0; L is undefined
there, so L := N (the light lights the point head-on: L.N = 1, R = N).
Attenuation uses d_eff = max(d, 1e-12) in inverse_square (1/d_eff^2 <= 1e24)
and in gl where kc + kl d + kq d^2 = 0 (kc = 0 at d = 0); the other modes use
d = 0 (they are finite there).  The spot factor uses the same L (so
-L.A_s = -N.A_s).  Shadow rays are not cast at d = 0 (nothing can lie
between).  **No Inf/NaN out**: the final I per channel is clipped to [0, 1]
when clamping, else to [0, 3.4028235e38] (float32 max, what the float32
render can hold) with NaN -> 0 -- a guard, as 0 * inf := 0 is in
:func:`.light_geometry._safe_mul`.

**Spot factor** (docs/model.md §2, the UsdLux ShapingAPI rule as hdEmbree evaluates it): with
A_s = normalize(light.direction) (the light's -Z), c = -L.A_s, theta = acos(c), theta_c = cutoff_angle
and s = clamp(softness, 0, 1)::

    spot = F * (1 - smoothstep(theta; theta_c*(1 - s), theta_c)),   F = T + (1 - T) |c|^alpha

a ramp of zero width being the hard cone (spot = 0 for c < cos(theta_c)); theta_c = 180 with s = 0
has no cone but keeps F; T is the focusTint (per channel; 0 by default).  One function states it,
:func:`.factors.spot_of_cosine`; the tint is a sum of two lights (:func:`.factors.tint_split`).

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
- Energy rule (docs/model.md §3): where kd + ks > 1 in a channel, kd and ks are both scaled by
  1/(kd + ks) in that channel (:func:`.factors.energy_scaled`) before f is formed.
- f = 0 unless wi.N > 0 and wo.N > 0; two-sided (light_model.two_sided)
  first flips N where wo.N < 0.
- e is added as emitted radiance where wo.N > 0 (or everywhere when
  two-sided), as a one-sided Mitsuba area emitter would show it.
- Extended sources (area lights, DistantLights with angle > 0, the DomeLight radiance A) are
  integrated by :mod:`.area` (closed forms and quadrature with shadow rays, with an error
  estimate); their own surfaces block the delta lights' shadow rays, as in the render.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..util.errors import SceneError
from ..model import Material, Scene
from .caster import DEFAULT_MAX_TESTS, scene_scale
from .classic import _classic
from .constants import SHADOW_EPS_REL
from .factors import tints_split
from .materials import _MaterialArrays
from .physical import _physical


def shade(scene: Scene, points: np.ndarray, normals: np.ndarray, material_ids: np.ndarray, *,
          mode: Optional[str] = None, materials: Optional[Sequence[Material]] = None,
          shadow_epsilon: Optional[float] = None, max_tests: int = DEFAULT_MAX_TESTS,
          uvs: Optional[np.ndarray] = None, with_error: bool = False, order: Optional[int] = None,
          signed_error: bool = False, terms: bool = False, light_terms: Optional[list] = None,
          float32_origins: bool = False, classic_culling: bool = True, classic_batch: bool = True,
          sphere_cones: bool = True):
    """Colour at every point: (K, 3) float64 (module docstring; docs/model.md §2, §3).

    points (K, 3), normals (K, 3) (normalised here), material_ids (K,) into
    ``materials`` (default ``scene.materials``).  mode: 'classic' or
    'physical' (default ``scene.light_model.mode``).  uvs: (K, 2) texture
    coordinates, needed where a point's material is textured.  with_error: return
    (colour, error estimate) where the error is the quadrature estimate of the extended
    sources (:mod:`.area`; 0 in classic mode and for delta lights); order: their quadrature order;
    signed_error: the signed refinement I_2n - I_n instead of its absolute value (:func:`.area.direct`).
    float32_origins: the extended sources' shadow rays start where a float32 renderer starts them
    (:func:`.area.direct`; a diagnosis, not the model).
    terms (docs/model.md §9): return a dict instead: ``total`` (the colour) and its parts (K, 3).
    Classic, :data:`.classic.TERMS`, unclamped: ``emission`` e, ``ambient`` ka*A + sum_i att_i spot_i ka Ca_i,
    ``diffuse`` sum_i att_i spot_i Cd_i kd (L_i.N) and ``specular`` sum_i att_i spot_i Cs_i ks S_i
    (both only where lit).  Physical, :data:`.physical.PHYSICAL_TERMS`: ``emission`` (e where seen), ``diffuse``
    sum_i kd/pi (wi.N) Li_i V_i, ``specular`` the lobe's part of the same sum, and ``extended`` (the
    area lights, DistantLight cones and dome) when the scene has one.  with_error adds ``error``.
    light_terms (physical only): a list that receives each delta light's own unshadowed term and its
    two-ray visibility per point instead of their sum (:func:`.physical._physical`; the returned colour is then
    the emission and extended sources alone).
    classic_culling, classic_batch, sphere_cones: the exact shortcuts for many lights (module docstring;
    :func:`.classic._classic`, :func:`.physical._physical`); False evaluates without them, to the same bits.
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
    scene = tints_split(scene)   # focusTint: docs/model.md §2, a sum of two lights
    mode = scene.light_model.mode if mode is None else mode
    eps = SHADOW_EPS_REL * scene_scale(scene) if shadow_epsilon is None else float(shadow_epsilon)
    if mode == "classic":
        out = _classic(scene, P, N, m, eps, max_tests, terms, classic_culling, classic_batch)
        if terms:
            return {**out, "error": np.zeros_like(out["total"])} if with_error else out
        return (out, np.zeros_like(out)) if with_error else out
    if mode == "physical":
        parts: Optional[dict] = {} if terms else None
        out, err = _physical(scene, P, N, m, eps, max_tests, order, signed_error, parts, light_terms,
                             float32_origins, sphere_cones)
        if terms:
            res = {"total": out, **parts}
            return {**res, "error": err} if with_error else res
        return (out, err) if with_error else out
    raise SceneError(f"unknown mode {mode!r} (classic or physical)")
