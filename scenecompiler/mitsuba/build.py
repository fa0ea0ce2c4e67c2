"""Scene model -> Mitsuba scene dict (``mi.load_dict``), choosing only what the scene needs.

Functions
---------
- :func:`build_scene` -- the whole scene for a mode (classic: ``phong_local``;
  physical: Mitsuba's ``direct``/``path``/``prb`` with the physical ``phong`` BSDF), as a
  :class:`BuiltScene`: the plugin dicts and the id of every model shape, light and material.
- :func:`load_built`, :func:`load_scene` -- the ``mi.Scene`` of a BuiltScene / of a model scene.
- :func:`sensor_dict` -- the model camera -> Mitsuba ``perspective``/``thinlens``/``orthographic``.
- :func:`material_dict`, :func:`light_dict`, :func:`shape_dict` -- one model object each.

Conventions: Mitsuba sensors look along +Z of ``to_world``; ``look_at``
builds it from the model camera's position/forward/up.  The film uses a box
filter and, for square sample counts, a stratified sampler without jitter, so
a deterministic 1 spp render samples pixel centres exactly as the float64 reference does
(docs/model.md §2: "a pixel's value is I at the first surface hit by the ray
through the pixel").

Needs an active Mitsuba variant (``scenecompiler.mitsuba.variants.set_variant``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Optional

import numpy as np

from ..model import (Camera, Disk, Environment, Light, Material, Rectangle, Scene, Sphere, Texture,
                     TriangleMesh, distant_size_factor)
from .ies_params import ies_params
from .light_power import emitted_power
from .light_texture import textured_rect_emitter
from .linking import LINKABLE as _LINKABLE, bsdf_fields, light_fields, link_classes

CLASSIC_INTEGRATOR = "phong_local"


def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def _is_zero(c) -> bool:
    return all(float(x) == 0.0 for x in c)


def look_at_matrix(position, forward, up) -> np.ndarray:
    """The 4 x 4 float64 camera-to-world matrix of Mitsuba's ``look_at(origin, origin + forward, up)``:
    columns (left, up', dir, origin) with dir = forward / |forward|, left = normalize(up x dir),
    up' = dir x left (Mitsuba's sensors look along +Z; film x runs along -left)."""
    p = np.asarray(position, dtype=np.float64)
    f = np.asarray(forward, dtype=np.float64)
    f = f / np.linalg.norm(f)
    left = np.cross(np.asarray(up, dtype=np.float64), f)
    left = left / np.linalg.norm(left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, np.cross(f, left), f, p
    return m


def look_at(position, forward, up):
    """:func:`look_at_matrix` as a Mitsuba transform, each entry rounded to float32 once.

    Not ``ScalarTransform4f().look_at(origin, origin + forward, up)``: that forms origin + forward in
    float32 and subtracts origin again, so the view direction is off by up to ulp(|origin|) / |forward|
    (6.7e-7 rad, 1.4e-4 pixel, for a camera 150 m from the origin: the 4096-light bench), and the float64
    reference's camera rays (docs/model.md §6 "Camera") hit points up to 0.3 mm away on a floor seen at
    grazing incidence; rounding the float64 frame gives directions within an ulp (6e-8)."""
    return _matrix(look_at_matrix(position, forward, up))


def sampler_dict(spp: int, seed: int = 0, monte_carlo: bool = False) -> dict:
    """The one sampler rule (docs/model.md §5).  A deterministic render (classic, and physical
    validation's delta lights): stratified without jitter for square ``spp`` (the stratum centres the
    reference samples), else independent.  ``monte_carlo`` (every estimate that is averaged: ``render``
    and ``compile`` in physical mode, validation's Monte Carlo part): ``independent``, the sampler
    whose image mean is unbiased at every spp (tests/test_sampler_bias.py).  Mitsuba's jittered
    ``stratified`` correlates the dimensions of a path (pixel position, light choice, BSDF and light
    samples): on scenes_usd/lecture/14_physical.usda with ``path`` its image mean is -2.1% at 4 spp,
    +0.59% at 16, +0.07% at 64 off an independent 2,048 spp render, with Mitsuba's own ``diffuse``
    and ``point`` too; an unjittered one puts every random choice on fixed strata."""
    if monte_carlo:
        return {"type": "independent", "sample_count": spp, "seed": seed}
    root = int(round(math.sqrt(spp)))
    if root * root == spp:
        return {"type": "stratified", "sample_count": spp, "jitter": False, "seed": seed}
    return {"type": "independent", "sample_count": spp, "seed": seed}


def sensor_dict(camera: Camera, spp: int = 1, seed: int = 0, extra_film: Optional[dict] = None,
                monte_carlo: bool = False, thin_lens: bool = False) -> dict:
    """Mitsuba sensor for ``camera``'s screen window (xmin, ymin, xmax, ymax) on its film (W, H)
    (docs/model.md §6 "Camera").

    Perspective: fov = 2 atan((xmax - xmin) / 2) on the x axis and Mitsuba's principal point offset
    for the window's centre, in fractions of the film: principal_point_offset_x = centre_x / (xmax - xmin)
    (positive: the view moves right) and principal_point_offset_y = -centre_y / (ymax - ymin) (Mitsuba's
    positive y offset moves the view down); square pixels required (the USD reader guarantees them).
    ``thin_lens`` and a camera with ``aperture_radius`` > 0: Mitsuba's ``thinlens`` (aperture_radius,
    focus_distance; it has no principal point offset, so the window must be centred).  Orthographic:
    the window's size by a to_world scale (Mitsuba's orthographic sensor spans x in [-1, 1],
    y in [-1/aspect, 1/aspect] before to_world), any pixel aspect, a centred window.  A data window is
    the film's crop (crop_offset_x/y, crop_width/height): the same pixels as the uncropped render.
    """
    import mitsuba as mi
    fw, fh = camera.film
    film = {"type": "hdrfilm", "width": int(fw), "height": int(fh),
            "rfilter": {"type": "box"}, "pixel_format": "rgb", "component_format": "float32"}
    if (fw, fh) != (camera.width, camera.height) or tuple(camera.crop_offset) != (0, 0):
        film.update(crop_offset_x=int(camera.crop_offset[0]), crop_offset_y=int(camera.crop_offset[1]),
                    crop_width=int(camera.width), crop_height=int(camera.height))
    if extra_film:
        film.update(extra_film)
    to_world = look_at(camera.position, camera.forward, camera.up)
    d: dict[str, Any] = {"film": film, "sampler": sampler_dict(spp, seed, monte_carlo),
                         "near_clip": float(camera.near), "far_clip": float(camera.far)}
    x0, y0, x1, y1 = (float(v) for v in camera.screen_window)
    wx, wy = x1 - x0, y1 - y0
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    if camera.projection == "orthographic":
        if abs(cx) > 1e-12 * wx or abs(cy) > 1e-12 * wy:
            raise ValueError(f"orthographic window {camera.screen_window} is not centred (the USD reader moves "
                             "the camera instead)")
        sx = wx / 2.0
        sy = wy * (fw / fh) / 2.0
        d.update(type="orthographic", to_world=to_world @ mi.ScalarTransform4f().scale([sx, sy, 1.0]))
        return d
    if abs(wy * fw / (wx * fh) - 1.0) > 1e-9:
        raise ValueError(f"perspective window {camera.screen_window} on a {fw}x{fh} film needs non-square pixels")
    d.update(type="perspective", fov=math.degrees(2.0 * math.atan(wx / 2.0)), fov_axis="x", to_world=to_world)
    ppx, ppy = cx / wx, -cy / wy
    if thin_lens and camera.aperture_radius > 0:
        if ppx or ppy:
            raise ValueError("Mitsuba's thinlens sensor has no principal point offset")
        d.update(type="thinlens", aperture_radius=float(camera.aperture_radius),
                 focus_distance=float(camera.focus_distance))
        return d
    if ppx:
        d["principal_point_offset_x"] = ppx
    if ppy:
        d["principal_point_offset_y"] = ppy
    return d


_MI_WRAP = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror", "black": "clamp"}
_CHANNEL = {"r": 0, "g": 1, "b": 2, "a": 3}


def texture_texels(tex: Texture) -> np.ndarray:
    """(H', W', 3) float32 linear texels of ``tex`` as Mitsuba's bitmap gets them (``raw=True``).

    Decoded by Mitsuba's own image reader and sRGB conversion (``mi.Bitmap``; the float64 reference
    uses Pillow and its own transfer function: two independent decoders), then: the channel read,
    value = texel * scale + bias (baked in: the bitmap has no bias; bilinear weights sum to 1, so
    baking before filtering equals applying after), rows flipped (USD's t = 0 is the image's bottom
    row, Mitsuba's v = 0 the bitmap's first row), and for a 'black' axis one border texel of value
    ``bias`` on both sides (clamp then reaches 0 * scale + bias outside, as OpenGL's clamp-to-border;
    :func:`texture_dict` shifts the uvs onto the inner texels).
    """
    import mitsuba as mi
    bmp = mi.Bitmap(tex.file)
    bmp.set_srgb_gamma(tex.color_space == "sRGB")
    # RGBA keeps alpha linear (Mitsuba never gamma-decodes alpha) and broadcasts greyscale to RGB
    a = np.array(bmp.convert(mi.Bitmap.PixelFormat.RGBA, mi.Struct.Type.Float32, srgb_gamma=False),
                 dtype=np.float32).reshape(bmp.height(), bmp.width(), 4)
    a = a * np.asarray(tex.scale, np.float32) + np.asarray(tex.bias, np.float32)
    bias = np.asarray(tex.bias, np.float32)
    if tex.channel == "rgb":
        a, bias = a[..., :3], bias[:3]
    else:
        c = _CHANNEL[tex.channel]
        a, bias = np.repeat(a[..., c:c + 1], 3, axis=2), np.repeat(bias[c:c + 1], 3)
    a = a[::-1]
    pad = ((1 if tex.wrap_t == "black" else 0,) * 2, (1 if tex.wrap_s == "black" else 0,) * 2, (0, 0))
    if any(p[0] for p in pad):
        out = np.empty((a.shape[0] + 2 * pad[0][0], a.shape[1] + 2 * pad[1][0], 3), np.float32)
        out[:] = bias
        out[pad[0][0]:out.shape[0] - pad[0][0], pad[1][0]:out.shape[1] - pad[1][0]] = a
        a = out
    return np.ascontiguousarray(a, dtype=np.float32)


def texture_dict(tex: Texture, cache: Optional[dict] = None) -> dict:
    """A Mitsuba ``bitmap`` texture for ``tex``: linear float32 data (:func:`texture_texels`),
    ``raw``, bilinear, the wrap mode ('black' = clamp on a border texel, ``to_uv`` mapping [0, 1]
    onto the inner texels: u' = (u W + 1) / (W + 2)).  ``cache``: texels per Texture, shared."""
    import mitsuba as mi
    if cache is not None and tex in cache:
        data = cache[tex]
    else:
        data = texture_texels(tex)
        if cache is not None:
            cache[tex] = data
    h, w = data.shape[:2]
    d: dict[str, Any] = {"type": "bitmap", "bitmap": mi.Bitmap(data), "raw": True, "filter_type": "bilinear",
                         "wrap_mode": _MI_WRAP[tex.wrap_s]}
    ps, pt = tex.wrap_s == "black", tex.wrap_t == "black"
    if ps or pt:
        iw, ih = w - 2 * ps, h - 2 * pt
        sx, sy = iw / w, ih / h
        m = [[sx, 0.0, ps / w], [0.0, sy, pt / h], [0.0, 0.0, 1.0]]
        d["to_uv"] = mi.ScalarTransform3f(m)
    return d


def material_dict(m: Material, *, two_sided: bool = False, textures: Optional[dict] = None) -> dict:
    """A ``phong`` BSDF; zero coefficients are left out (the plugin's default is 0).  A textured kd /
    ka becomes a ``bitmap`` texture (:func:`texture_dict`); ka following the same texture is left to
    the plugin's default (ambient_reflectance = diffuse_reflectance)."""
    d: dict[str, Any] = {"type": "phong", "diffuse_reflectance": _rgb(m.kd)}
    if m.kd_texture is not None:
        d["diffuse_reflectance"] = texture_dict(m.kd_texture, textures)
    if m.ka_texture is not None:
        if m.ka_texture != m.kd_texture:
            d["ambient_reflectance"] = texture_dict(m.ka_texture, textures)
    elif m.kd_texture is not None or tuple(m.ka) != tuple(m.kd):
        d["ambient_reflectance"] = _rgb(m.ka)
    if m.has_specular:
        d["specular_reflectance"] = _rgb(m.ks)
        d["exponent"] = float(m.exponent)
        d["lobe"] = m.lobe
    if m.has_emission:
        d["emission"] = _rgb(m.emission)
    if two_sided:
        d["two_sided"] = True
    return d


def _frame(normal) -> np.ndarray:
    """3x3 rotation whose third column is ``normal`` (Frisvad/Duff et al. orthonormal basis)."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    sign = math.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    s = np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    t = np.array([b, sign + n[1] * n[1] * a, -n[1]])
    return np.stack([s, t, n], axis=1)


def _matrix(m: np.ndarray):
    import mitsuba as mi
    return mi.ScalarTransform4f(np.asarray(m, dtype=np.float64).tolist())


def disk_to_world(d: Disk) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _frame(d.normal) * d.radius
    m[:3, 3] = d.center
    return m


def rectangle_to_world(r: Rectangle) -> np.ndarray:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = r.u, r.v, r.normal
    m[:3, 3] = r.center
    return m


#: how far (unit vectors) a vertex normal may be from its triangle's own normal and still be dropped
FLAT_NORMAL_TOL = 1e-6


def without_redundant_normals(mesh: TriangleMesh) -> TriangleMesh:
    """``mesh`` with ``normals=None`` where its normals say nothing that flat shading does not.

    That holds when, at every corner of every triangle, the unit vertex normal is the triangle's own
    unit normal (its winding order's, which Mitsuba's flat shading uses) within
    :data:`FLAT_NORMAL_TOL`: a plane authored with a constant normal, a cube with faceVarying normals.
    Mitsuba then gives the geometric normal as the shading normal (docs/model.md §2: N), which differs
    by float32 rounding, and skips interpolating three normals per hit (about a tenth of a ``phong_local``
    render of a floor).  Any other mesh, or one with a degenerate triangle, is returned as it is."""
    N, tri = mesh.normals, mesh.indices
    if N is None or tri.shape[0] == 0:
        return mesh
    P = np.asarray(mesh.positions, np.float64)
    c = np.cross(P[tri[:, 1]] - P[tri[:, 0]], P[tri[:, 2]] - P[tri[:, 0]])
    cl = np.linalg.norm(c, axis=1)
    n = np.asarray(N, np.float64)
    nl = np.linalg.norm(n, axis=1)
    if not (np.all(cl > 0) and np.all(np.isfinite(cl)) and np.all(nl > 0) and np.all(np.isfinite(nl))):
        return mesh
    f = c / cl[:, None]
    u = n / nl[:, None]
    for k in range(3):
        if np.abs(u[tri[:, k]] - f).max() > FLAT_NORMAL_TOL:
            return mesh
    return replace(mesh, normals=None)


def mesh_object(mesh: TriangleMesh, bsdf: Any, emitter: Any = None, shape_id: Optional[str] = None):
    """An ``mi.Mesh`` filled straight from the model's numpy arrays (no file round trip)."""
    import mitsuba as mi
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    has_n = mesh.normals is not None
    has_uv = mesh.texcoords is not None
    m = mi.Mesh(shape_id or mesh.prim_path or "mesh", mesh.positions.shape[0], mesh.indices.shape[0], props,
                has_vertex_normals=has_n, has_vertex_texcoords=has_uv)
    params = mi.traverse(m)
    # The buffers' own types: mi.Float is a Python float in scalar variants, a JIT array elsewhere.
    ftype, itype = type(params["vertex_positions"]), type(params["faces"])
    params["vertex_positions"] = ftype(np.ascontiguousarray(mesh.positions, dtype=np.float32).ravel())
    params["faces"] = itype(np.ascontiguousarray(mesh.indices, dtype=np.uint32).ravel())
    if has_n:
        params["vertex_normals"] = ftype(np.ascontiguousarray(mesh.normals, dtype=np.float32).ravel())
    if has_uv:
        params["vertex_texcoords"] = ftype(np.ascontiguousarray(mesh.texcoords, dtype=np.float32).ravel())
    params.update()
    return m


def shape_dict(shape, bsdf_ref: dict, emitter: Optional[dict] = None) -> Any:
    """A Mitsuba shape dict for a sphere, disk or rectangle."""
    if isinstance(shape, TriangleMesh):
        raise TypeError("triangle meshes are built with mesh_object(), not as a dict")
    if isinstance(shape, Sphere):
        d = {"type": "sphere", "center": list(map(float, shape.center)), "radius": float(shape.radius)}
    elif isinstance(shape, Disk):
        d = {"type": "disk", "to_world": _matrix(disk_to_world(shape))}
    elif isinstance(shape, Rectangle):
        d = {"type": "rectangle", "to_world": _matrix(rectangle_to_world(shape))}
    else:  # pragma: no cover - the model has no other shapes
        raise TypeError(f"unknown shape {type(shape).__name__}")
    d["bsdf"] = bsdf_ref
    if emitter is not None:
        d["emitter"] = emitter
    return d


def light_dict(light: Light, mode: str = "classic") -> dict:
    """A ``phong_point`` / ``phong_spot`` / ``phong_directional`` emitter (docs/model.md §2, §4).

    In physical mode the attenuation modes are dropped (docs/model.md §3: the
    physical falloff is inverse-square) and the OpenGL colours are not used; a directional light
    with angle > 0 is a ``phong_distant`` cone of radiance L = E / sizeFactor(angle / 2)
    (docs/model.md §4.2; ``light.color`` is the illuminance E).
    """
    if mode == "physical" and light.kind == "directional" and light.angle > 0.0:
        half = min(light.angle / 2.0, 180.0)
        L = np.asarray(light.color, np.float64) / distant_size_factor(math.radians(half))
        return {"type": "phong_distant", "direction": list(map(float, light.direction)), "radiance": _rgb(L),
                "half_angle": float(half)}
    d: dict[str, Any] = {"type": f"phong_{light.kind}", "intensity": _rgb(light.color)}
    if light.kind == "directional":
        d["direction"] = list(map(float, light.direction))
    else:
        d["position"] = list(map(float, light.position))
    if light.kind == "spot":
        d["direction"] = list(map(float, light.direction))
        d["cutoff_angle"] = float(light.cutoff_angle)
        d["exponent"] = float(light.spot_exponent)
        if light.softness:
            d["softness"] = float(light.softness)
        if _tinted(light):
            d["focus_tint"] = _rgb(light.focus_tint)
    if light.ies is not None and light.kind != "directional":
        d.update(ies_params(light.ies))
    if mode == "physical":
        # Mitsuba's direct/path choose a light in proportion to this (default 1: uniform).
        d["sampling_weight"] = emitted_power(light)
    if mode == "classic":
        if not _is_zero(light.ambient):
            d["ambient"] = _rgb(light.ambient)
        if light.diffuse is not None:
            d["diffuse"] = _rgb(light.diffuse)
        if light.specular is not None:
            d["specular"] = _rgb(light.specular)
        if light.kind != "directional" and light.attenuation != "none":
            import mitsuba as mi
            d["attenuation"] = light.attenuation
            d["radius"] = float(light.radius)
            if light.attenuation == "gl":
                d["gl_attenuation"] = mi.ScalarVector3f(*map(float, light.gl_attenuation))
    return d


def _tinted(light: Light) -> bool:
    """A focusTint that changes the spot factor (docs/model.md §2: not black, and a focus to tint)."""
    return light.focus_tint is not None and bool(light.spot_exponent) and any(x != 0.0 for x in light.focus_tint)


def sphere_emitter(emitter: dict, center, radius: float) -> dict:
    """The emitter dict of a sphere: ``phong_area`` (from Mitsuba's ``area`` where given one) with the
    sphere's centre and radius, so that the density of its cone of directions has no float32
    cancellation: Mitsuba's sphere forms its 1 - cos theta_max in float32, about 2^-24 / (1 - cos
    theta_max) wrong, +0.14% at the sun's angular radius (docs/model.md §4, "other lights";
    :mod:`phong_plugin.area`)."""
    if emitter["type"] == "area":
        emitter = {"type": "phong_area", "radiance": emitter["radiance"]}
    return dict(emitter, sphere_center=[float(x) for x in center], sphere_radius=float(radius))


def area_light_shape(light: Light) -> Optional[dict]:
    """Physical mode: the Mitsuba area emitter for a USD area light (docs/model.md §4, 'other lights')."""
    a = light.area
    if a is None:
        return None
    m = np.asarray(a.to_world, dtype=np.float64)
    emitter = {"type": "area", "radiance": _rgb(a.radiance)}
    if a.texture is not None and a.kind == "rect":
        emitter = textured_rect_emitter(a)   # docs/model.md §4.2: L times the texel
    if light.kind == "spot" and (light.cutoff_angle < 180.0 or light.spot_exponent or light.softness):
        # ShapingAPI on an area light: our phong_area (Mitsuba's area cannot shape), about the light's -Z
        emitter = {"type": "phong_area", "radiance": _rgb(a.radiance), "axis": list(map(float, light.direction)),
                   "cutoff_angle": float(light.cutoff_angle), "exponent": float(light.spot_exponent),
                   "softness": float(light.softness)}
        if _tinted(light):
            emitter["focus_tint"] = _rgb(light.focus_tint)
    if light.ies is not None:
        if emitter["type"] == "area":
            emitter = {"type": "phong_area", "radiance": _rgb(a.radiance)}
        emitter.update(ies_params(light.ies))
    black = {"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))}
    if a.kind == "sphere":
        emitter = sphere_emitter(emitter, m[:3, 3], a.radius)
        return {"type": "sphere", "center": m[:3, 3].tolist(), "radius": float(a.radius),
                "emitter": emitter, "bsdf": black}
    if a.kind == "rect":
        # UsdLux RectLight: width along X, height along Y, emits along -Z: flip Z so Mitsuba's +Z normal faces it.
        s = np.diag([a.width / 2.0, a.height / 2.0, -1.0, 1.0])
        return {"type": "rectangle", "to_world": _matrix(m @ s), "emitter": emitter, "bsdf": black}
    if a.kind == "disk":
        s = np.diag([a.radius, a.radius, -1.0, 1.0])
        return {"type": "disk", "to_world": _matrix(m @ s), "emitter": emitter, "bsdf": black}
    if a.kind == "cylinder":
        # UsdLux CylinderLight: axis X of its transform, centred, `length` long.
        p0 = m @ np.array([-a.length / 2.0, 0.0, 0.0, 1.0])
        p1 = m @ np.array([a.length / 2.0, 0.0, 0.0, 1.0])
        return {"type": "cylinder", "p0": p0[:3].tolist(), "p1": p1[:3].tolist(), "radius": float(a.radius),
                "emitter": emitter, "bsdf": black}
    return None


def environment_dict(env: Environment, ambient=(0.0, 0.0, 0.0)) -> dict:
    """Physical mode: a textured DomeLight as Mitsuba's ``envmap`` (docs/model.md §4.2).

    The texels are decoded by Mitsuba (``mi.Bitmap``; 8-bit files as sRGB), times ``env.scale``,
    plus the constant DomeLights' radiance ``ambient`` (Mitsuba takes one environment emitter per
    scene, so the two are baked into one map); ``to_world`` is the dome's rotation.  Mitsuba's
    envmap reads the OpenEXR latlong layout (model.Environment states the lookup).
    """
    import mitsuba as mi
    bmp = mi.Bitmap(env.file)
    bmp.set_srgb_gamma(env.color_space == "sRGB")
    a = np.array(bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False),
                 dtype=np.float32).reshape(bmp.height(), bmp.width(), 3)
    a = a * np.asarray(env.scale, np.float32) + np.asarray(ambient, np.float32)
    m = np.eye(4)
    m[:3, :3] = np.asarray(env.to_world, np.float64)
    return {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(a)), "to_world": _matrix(m)}


@dataclass(frozen=True)
class BuildOptions:
    """How to build: ``mode`` classic|physical, ``integrator`` (None: phong_local / path), ``spp``, ``seed``,
    ``aovs`` (hit position and shading normal channels, classic only), ``max_depth`` for path tracers,
    ``monte_carlo`` (an estimate to be averaged: the independent sampler, :func:`sampler_dict`), ``terms`` (``phong_local``'s
    per-term AOVs, docs/model.md §9)."""

    mode: str = "classic"
    integrator: Optional[str] = None
    spp: int = 1
    seed: int = 0
    aovs: bool = False
    max_depth: int = -1
    monte_carlo: bool = False
    # Mitsuba ``direct``: light and BSDF samples per pixel sample (None: Mitsuba's default).
    emitter_samples: Optional[int] = None
    bsdf_samples: Optional[int] = None
    terms: bool = False


def integrator_dict(scene: Scene, opts: BuildOptions) -> dict:
    lm = scene.light_model
    name = opts.integrator or (CLASSIC_INTEGRATOR if opts.mode == "classic" else "path")
    if name == CLASSIC_INTEGRATOR:
        d: dict[str, Any] = {"type": CLASSIC_INTEGRATOR}
        if not _is_zero(lm.ambient):
            d["ambient"] = _rgb(lm.ambient)
        if not _is_zero(lm.background):
            d["background"] = _rgb(lm.background)
        d.update(shadows=bool(lm.shadows), two_sided=bool(lm.two_sided), local_viewer=bool(lm.local_viewer),
                 clamp=bool(lm.clamp))
        if opts.aovs:
            d["aovs"] = True
        if opts.terms:
            d["terms"] = True
        return d
    d = {"type": name}
    if name == "phong_direct" and opts.terms:
        d["terms"] = True
    if name in ("path", "prb", "prb_basic", "volpath", "prb_projective") and opts.max_depth != -1:
        d["max_depth"] = int(opts.max_depth)
    if name == "direct":
        d["hide_emitters"] = False
        if opts.emitter_samples is not None:
            d["emitter_samples"] = int(opts.emitter_samples)
        if opts.bsdf_samples is not None:
            d["bsdf_samples"] = int(opts.bsdf_samples)
    return d


@dataclass(frozen=True)
class MeshShape:
    """A triangle mesh of the built scene: created from numpy when the scene is loaded (or written as PLY)."""

    id: str
    mesh: TriangleMesh
    bsdf_id: str
    emitter: Optional[dict] = None


@dataclass(frozen=True)
class BuiltScene:
    """The Mitsuba scene of a model scene, as :func:`build_scene` makes it.

    plugins: the top-level plugin dicts by Mitsuba id (``type``, integrator, sensor, analytic
    shapes, lights, environment); analytic shapes refer to their BSDF as ``{"type": "ref", "id":
    ...}``.  bsdfs: BSDF id -> BSDF dict, one per model material.  meshes: the triangle meshes.
    shape_ids / light_ids / bsdf_ids: the Mitsuba id of each entry of ``Scene.shapes``,
    ``Scene.lights`` and ``Scene.materials``, in order.  The dicts may be edited before loading
    (bench swaps in Mitsuba's built-in BSDFs and emitters by these ids).
    """

    plugins: dict[str, Any]
    bsdfs: dict[str, dict] = field(default_factory=dict)
    meshes: tuple[MeshShape, ...] = ()
    shape_ids: tuple[str, ...] = ()
    light_ids: tuple[str, ...] = ()
    bsdf_ids: tuple[str, ...] = ()

    @property
    def shape_index(self) -> dict[str, int]:
        """Mitsuba shape id -> index into ``Scene.shapes``."""
        return {sid: i for i, sid in enumerate(self.shape_ids)}


def emission_emitter(material: Material, two_sided: bool) -> dict:
    """The emitter of an emissive material in physical mode: radiance e on the shape's front, Mitsuba's
    ``area``; in a two-sided scene on both sides (docs/model.md §6: a two-sided surface's back is a
    front, for its emission too), ``phong_area`` with ``two_sided`` (no cone: cutoff 180)."""
    if two_sided:
        return {"type": "phong_area", "radiance": _rgb(material.emission), "two_sided": True}
    return {"type": "area", "radiance": _rgb(material.emission)}


def build_scene(scene: Scene, opts: BuildOptions = BuildOptions()) -> BuiltScene:
    """The Mitsuba scene for ``scene`` (docs/model.md §2 for classic, §3 for physical mode).

    Classic: ``phong_local`` with the light model's options; every light a
    ``phong_*`` emitter with its classic parameters; area lights become point
    lights (docs/model.md §4).  Physical: the same BSDFs (their physical eval),
    point/spot/directional emitters with inverse-square falloff, area lights as
    Mitsuba ``area`` emitters, DomeLight ambient as a ``constant`` environment,
    material emission as an emitter on the shape (:func:`emission_emitter`).
    """
    mode = opts.mode
    plugins: dict[str, Any] = {"type": "scene", "integrator": integrator_dict(scene, opts),
                               "sensor": sensor_dict(scene.camera, opts.spp, opts.seed, monte_carlo=opts.monte_carlo,
                                                     thin_lens=mode == "physical")}
    two_sided = scene.light_model.two_sided
    textures: dict = {}
    bsdf_ids = tuple(f"mat{i}" for i in range(len(scene.materials)))
    id_of = dict(zip(scene.materials, bsdf_ids))
    bsdfs = {id_of[m]: material_dict(m, two_sided=two_sided, textures=textures) for m in scene.materials}
    meshes = []
    shape_ids = tuple(f"shape{i}" for i in range(len(scene.shapes)))
    links = link_classes(scene)   # light linking (docs/model.md §4.2): a BSDF per material and link class
    for i, (sid, s) in enumerate(zip(shape_ids, scene.shapes)):
        bid = id_of[s.material]
        if links is not None:
            extra = bsdf_fields(links, i)
            bid, base = bid + "".join(f"_{k}{int(v)}" for k, v in extra.items()), bid
            bsdfs.setdefault(bid, dict(bsdfs[base], **extra))
        emitter = None
        if mode == "physical" and s.material.has_emission:
            emitter = emission_emitter(s.material, two_sided)
            if isinstance(s, Sphere):
                emitter = sphere_emitter(emitter, s.center, s.radius)
        if isinstance(s, TriangleMesh):
            meshes.append(MeshShape(sid, without_redundant_normals(s), bid, emitter))
        else:
            plugins[sid] = shape_dict(s, {"type": "ref", "id": bid}, emitter)
    light_ids = tuple(f"light{i}" for i in range(len(scene.lights)))
    for j, (lid, l) in enumerate(zip(light_ids, scene.lights)):
        shp = area_light_shape(l) if mode == "physical" and l.area is not None else None
        plugins[lid] = shp if shp is not None else light_dict(l, mode)
        if links is not None and plugins[lid]["type"] in _LINKABLE:
            plugins[lid].update(light_fields(links, j))
    if mode == "physical" and scene.light_model.environment is not None:
        plugins["ambient_env"] = environment_dict(scene.light_model.environment, scene.light_model.ambient)
    elif mode == "physical" and not _is_zero(scene.light_model.ambient):
        plugins["ambient_env"] = {"type": "constant", "radiance": _rgb(scene.light_model.ambient)}
    return BuiltScene(plugins=plugins, bsdfs=bsdfs, meshes=tuple(meshes), shape_ids=shape_ids, light_ids=light_ids,
                      bsdf_ids=bsdf_ids)


def load_scene(scene: Scene, opts: BuildOptions = BuildOptions()):
    """Build and load the Mitsuba scene (``mi.Scene``) of a model scene."""
    return load_built(build_scene(scene, opts))


#: the phong_plugin emitters (Python classes) that load_built instantiates itself
_PYTHON_EMITTERS = ("phong_point", "phong_spot", "phong_directional", "phong_distant")


def _preload_emitters(built: BuiltScene, d: dict) -> None:
    """Instantiate the scene's phong_* emitters one by one, in ``d``: the scene's load_dict would build
    them on its worker threads, which contend for the GIL (about 40% slower with thousands of lights).
    Each is created from the ``mi.Properties`` load_dict would parse (:func:`_emitter_properties`).

    Only when every emitter of the scene is such a light: Mitsuba lists the emitters of objects given to
    load_dict before those it builds from dicts, so mixing the two would reorder them (and change the
    light a physical integrator picks for a sample).  Then the order, ids and objects are those of the
    scene's own load.  When one fails, all stay dicts, so that the scene load reports it as before
    (with its node name)."""
    import mitsuba as mi
    ours = [k for k in built.light_ids if isinstance(d.get(k), dict) and d[k].get("type") in _PYTHON_EMITTERS]
    if not ours or len(ours) != len(built.light_ids) or any(m.emitter is not None for m in built.meshes) or any(
            isinstance(v, dict) and (k == "ambient_env" or "emitter" in v) for k, v in d.items()):
        return
    loaded = {}
    create = mi.PluginManager.instance().create_object
    try:
        for k in ours:
            props = _emitter_properties(d[k], k)
            if props is None:
                loaded[k] = mi.load_dict(dict(d[k], id=k))
                continue
            loaded[k] = create(props)
            if props.unqueried():
                return  # a key the plugin does not read: the scene load reports it, as load_dict does
    except Exception:  # noqa: BLE001 - reported by the scene load
        return
    d.update(loaded)


def _emitter_properties(spec: dict, ident: str):
    """The ``mi.Properties`` that ``mi.load_dict`` would build from a light's dict (numbers, strings,
    3-lists, Mitsuba vectors, and ``{"type": "rgb"}`` colours as double-precision colours), or None
    for anything else (then load_dict builds it).  Without load_dict's parsing a light is created in
    about half the time (140 -> 80 us; thousands of lights)."""
    import mitsuba as mi
    props = mi.Properties(spec["type"])
    props.set_id(ident)
    for k, v in spec.items():
        if k == "type":
            continue
        if isinstance(v, dict):
            if v.get("type") != "rgb" or set(v) != {"type", "value"}:
                return None
            props[k] = mi.ScalarColor3d(*(float(x) for x in v["value"]))
        elif isinstance(v, (bool, int, float, str, mi.ScalarVector3f, mi.ScalarPoint3f)) or (
                isinstance(v, list) and len(v) == 3):
            props[k] = v
        else:
            return None
    return props


def load_built(built: BuiltScene):
    """``mi.load_dict`` of a :class:`BuiltScene` (possibly edited by the caller).

    Every BSDF is instantiated once and handed to its shapes: meshes built from numpy need the
    object at construction, and a top-level object cannot be the target of a ``{'type': 'ref'}``.
    """
    import mitsuba as mi
    from phong_plugin import attach_scene
    bsdfs = {k: mi.load_dict(v) for k, v in built.bsdfs.items()}
    d = {}
    for k, v in built.plugins.items():
        if isinstance(v, dict) and isinstance(v.get("bsdf"), dict) and v["bsdf"].get("type") == "ref":
            v = dict(v, bsdf=bsdfs[v["bsdf"]["id"]])
        d[k] = v
    for m in built.meshes:
        em = mi.load_dict(m.emitter) if m.emitter is not None else None
        d[m.id] = mesh_object(m.mesh, bsdfs[m.bsdf_id], em, shape_id=m.id)
    _preload_emitters(built, d)
    # Not optimize: Mitsuba's parser would merge nodes of equal properties, sparing only its own
    # emitters and shapes, and it takes a Python emitter for neither: two equal phong_point lights
    # became one object listed twice (one id, one set of parameters for both), and two shapes with
    # equal phong_area dicts (two emissive spheres of one colour in a two-sided scene, two equal shaped
    # RectLights) one emitter, which it then refused ("an endpoint can only be attached to a single
    # shape"). Every BSDF and mesh here is an object already: there is nothing else to merge.
    mscene = mi.load_dict(d, optimize=False)
    attach_scene(mscene)  # Mitsuba does not forward set_scene to Python emitters
    return mscene


