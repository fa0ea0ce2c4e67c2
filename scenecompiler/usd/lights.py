"""UsdLux lights -> model.Light and the ambient term A (docs/model.md §2, §4).

A light shines along the -Z axis of its own transform (UsdLux).  Mapping:

| USD | model |
|---|---|
| SphereLight, treatAsPoint = true or inputs:radius = 0 | point light at the origin of its transform |
| ... with UsdLux.ShapingAPI | spot: cutoff_angle = shaping:cone:angle (deg), spot_exponent = shaping:focus, softness = shaping:cone:softness, focus_tint = shaping:focusTint; axis = the light's world -Z |
| DistantLight | directional, direction = the light's world -Z (travel direction); ``color`` = the illuminance E of docs/model.md §4.2 (normalize on: C; off: C * sizeFactor(angle / 2)), ``angle`` kept (> 0: a cone source in physical mode) |
| DomeLight / DomeLight_1 without texture | adds C to the ambient A (summed over dome lights) |
| DomeLight with inputs:texture:file (latlong) | an :class:`Environment` (physical mode: the environment's radiance; classic: ignored) |
| SphereLight radius > 0, RectLight, DiskLight, CylinderLight | a point (or spot) light at the light's centre with ``area`` = an :class:`AreaSource`; listed in Scene.approximations |

Colour (docs/model.md §4):  C = inputs:color * inputs:intensity * 2^inputs:exposure,
times the blackbody colour of inputs:colorTemperature when
inputs:enableColorTemperature is on (see :func:`blackbody_rgb`).  Attributes
are read through the UsdLux API (``inputs:`` names); files written before
UsdLux 21 that use the un-prefixed names (``intensity``, ``color``...) are read
too.  ``inputs:diffuse`` / ``inputs:specular`` (UsdLux multipliers, default 1)
give Cd = C * diffuse and Cs = C * specular when they are not 1 and no
phong:diffuseColor / phong:specularColor is authored.

Phong attributes: ``token phong:attenuation`` (none, linear, quadratic,
smooth, gaussian, gl, inverse_square), ``float phong:attenuationRadius`` r
(scene units, > 0; 1 when not authored), ``float3 phong:glAttenuation`` (kc,
kl, kq; each >= 0, not all 0), ``color3f phong:ambientColor`` (Ca),
``phong:diffuseColor`` (Cd), ``phong:specularColor`` (Cs), used as given.
Units: r is converted to metres (r * metersPerUnit) and (kc, kl, kq) to
(kc, kl / mpu, kq / mpu^2), so the attenuation of a point at a given
scene-unit distance is unchanged by the conversion.

Area sources: sizes in metres (the local size times the world scale along
the relevant axes, times metersPerUnit); ``to_world`` is the light's world
frame with the scale removed (rotation + translation, metres; the light
emits along its -Z, UsdLux convention; CylinderLight's axis is X);
``radiance`` = C, divided by the world-space area (m^2) when inputs:normalize
is on (sphere 4 pi r^2, rect w h, disk pi r^2, cylinder 2 pi r l: UsdLux's
cylinder caps do not emit).
"""
from __future__ import annotations

import functools
import math
import os
from typing import Optional

import numpy as np
from pxr import Usd, UsdLux

from ..util import thirdparty
from ..util.errors import SceneError
from ..model import ATTENUATION_MODES, AreaSource, Environment, Light, distant_size_factor, rgb
from .context import ReadContext
from .ies_light import read_ies_shaping, rect_texture

NEEDS_RADIUS = ("linear", "quadratic", "smooth", "gaussian")

#: UsdLux light types we model, and the ones we list as ignored
LIGHT_TYPES = ("SphereLight", "DistantLight", "DomeLight", "DomeLight_1", "RectLight", "DiskLight", "CylinderLight")


@functools.lru_cache(maxsize=256)
def _blackbody_xyz(kelvin: float) -> tuple[float, float, float]:
    colour = thirdparty.colour()

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    sd = colour.sd_blackbody(kelvin, cmfs.shape)
    xyz = np.asarray(colour.sd_to_XYZ(sd, cmfs, method="Integration"), dtype=np.float64)
    xyz = xyz / xyz[1]  # luminance 1: only the chromaticity matters, brightness comes from intensity
    return tuple(float(v) for v in xyz)  # type: ignore[return-value]


_XYZ_TO_SRGB = np.array([[3.2404542, -1.5371385, -0.4985314],
                         [-0.9692660, 1.8760108, 0.0415560],
                         [0.0556434, -0.2040259, 1.0572252]])  # IEC 61966-2-1 linear sRGB (D65)


@functools.lru_cache(maxsize=256)
def blackbody_rgb(kelvin: float) -> tuple[float, float, float]:
    """Linear-sRGB colour of a blackbody at ``kelvin``, normalised so 6500 K is (1, 1, 1).

    Method: Planck's law sampled 360-830 nm (1 nm) integrated against the CIE
    1931 2-degree colour-matching functions (colour-science ``sd_blackbody``,
    ``sd_to_XYZ``), scaled to luminance Y = 1, converted to linear sRGB, then
    divided per channel by the same RGB of 6500 K, so a 6500 K light is
    exactly white and the result is a tint.  Negative channels (out of the
    sRGB gamut, below ~1200 K) are clamped to 0.
    """
    rgb_t = _XYZ_TO_SRGB @ np.array(_blackbody_xyz(float(kelvin)))
    rgb_w = _XYZ_TO_SRGB @ np.array(_blackbody_xyz(6500.0))
    out = np.maximum(rgb_t / rgb_w, 0.0)
    return (float(out[0]), float(out[1]), float(out[2]))


def _vec(M: np.ndarray, v) -> np.ndarray:
    d = M[:3, :3] @ np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(d)
    return d / n if n > 0 else d


def _t(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def light_color(ctx: ReadContext, prim: Usd.Prim) -> np.ndarray:
    """C = color * intensity * 2^exposure (* blackbody), docs/model.md §4."""
    # by name (UsdLux's LightAPI names): ReadContext.get looks a light's authored attributes up once
    color = rgb(ctx.get(prim, "inputs:color", legacy="color"))
    intensity = float(ctx.get(prim, "inputs:intensity", legacy="intensity"))
    exposure = float(ctx.get(prim, "inputs:exposure", legacy="exposure"))
    # in Python floats (the same float64 products as numpy's, without its per-call cost on 3 values)
    scale = 2.0 ** exposure
    c = np.array([x * intensity * scale for x in color], dtype=np.float64)
    if ctx.get(prim, "inputs:enableColorTemperature", legacy="enableColorTemperature"):
        t = float(ctx.get(prim, "inputs:colorTemperature", legacy="colorTemperature"))
        if t <= 0.0:
            raise ctx.error(f"colorTemperature must be > 0 K, got {t:g}", prim, "inputs:colorTemperature")
        c = c * np.array(blackbody_rgb(t))
    if not all(map(math.isfinite, c.tolist())):
        raise ctx.error("light colour * intensity * 2^exposure overflows", prim, "inputs:intensity")
    return c


def emits(ctx: ReadContext, prim: Usd.Prim) -> bool:
    """Whether a light prim the compiler does not model (a mesh or volume light, an unsupported light
    type) emits: C = color * intensity * 2^exposure != 0 (docs/model.md §4), with UsdLux's defaults.
    A PortalLight never does (it only guides a DomeLight's sampling); a value that cannot be read
    counts as emitting, so that a validation leaves nothing out silently (docs/model.md §5)."""
    if prim.IsA(UsdLux.PortalLight):
        return False
    try:
        return bool(np.any(light_color(ctx, prim) != 0.0))
    except (SceneError, TypeError, ValueError):
        return True


def _opt_color(ctx: ReadContext, prim: Usd.Prim, name: str):
    if ctx.authored_attribute(prim, name) is None:
        return None
    v = ctx.get(prim, name)
    try:
        return rgb(v)
    except (TypeError, ValueError):
        raise ctx.error(f"expected a colour, got {v!r}", prim, name) from None


def _phong_attrs(ctx: ReadContext, prim: Usd.Prim, C: np.ndarray, directional: bool) -> dict:
    kw: dict = {}
    mode = "none"
    if ctx.authored_attribute(prim, "phong:attenuation") is not None:
        mode = str(ctx.get(prim, "phong:attenuation"))
        if mode not in ATTENUATION_MODES:
            raise ctx.error(f"unknown attenuation {mode!r} (expected one of {', '.join(ATTENUATION_MODES)})",
                            prim, "phong:attenuation")
    if directional and mode != "none":
        ctx.ignore(prim, "phong:attenuation", "directional lights have no attenuation (att = 1)", warn=False)
        mode = "none"
    kw["attenuation"] = mode
    r = 1.0
    if ctx.authored_attribute(prim, "phong:attenuationRadius") is not None:
        r = float(ctx.get(prim, "phong:attenuationRadius"))
        if r <= 0.0 and mode in NEEDS_RADIUS:
            raise ctx.error(f"attenuationRadius must be > 0 for attenuation {mode!r}, got {r:g}",
                            prim, "phong:attenuationRadius")
        if r <= 0.0:
            r = 1.0  # unused by this mode
    kw["radius"] = r * ctx.mpu
    if ctx.authored_attribute(prim, "phong:glAttenuation") is not None:
        k = np.array(ctx.get(prim, "phong:glAttenuation"), dtype=np.float64).reshape(-1)
        if k.size != 3:
            raise ctx.error("glAttenuation needs 3 values (kc, kl, kq)", prim, "phong:glAttenuation")
        if mode == "gl" and (np.any(k < 0) or not np.any(k > 0)):
            raise ctx.error(f"glAttenuation (kc, kl, kq) must be >= 0 and not all 0, got {tuple(k)}",
                            prim, "phong:glAttenuation")
        kw["gl_attenuation"] = (float(k[0]), float(k[1]) / ctx.mpu, float(k[2]) / ctx.mpu ** 2)
    amb = _opt_color(ctx, prim, "phong:ambientColor")
    if amb is not None:
        kw["ambient"] = amb
    dif = _opt_color(ctx, prim, "phong:diffuseColor")
    spe = _opt_color(ctx, prim, "phong:specularColor")
    if dif is None and ctx.authored(prim, "inputs:diffuse", legacy="diffuse"):
        m = float(ctx.get(prim, "inputs:diffuse", legacy="diffuse"))
        if m != 1.0:
            dif = _t(C * m)
    if spe is None and ctx.authored(prim, "inputs:specular", legacy="specular"):
        m = float(ctx.get(prim, "inputs:specular", legacy="specular"))
        if m != 1.0:
            spe = _t(C * m)
    kw["diffuse"], kw["specular"] = dif, spe
    return kw


def distant_illuminance(ctx: ReadContext, prim: Usd.Prim, C: np.ndarray) -> tuple[float, np.ndarray]:
    """(angle in degrees, illuminance E) of a DistantLight (docs/model.md §4.2).

    theta_max = clamp(angle / 2, 0, 180 degrees).  normalize off: ``C`` (colour * intensity *
    2^exposure) is the radiance L of the source disc and E = L * sizeFactor(theta_max); normalize
    on: E = C.  sizeFactor = 1 at theta_max = 0 (so angle 0 gives E = C either way).
    """
    angle = ctx.get(prim, "inputs:angle", legacy="angle")
    angle = 0.53 if angle is None else float(angle)
    if angle < 0.0:
        raise ctx.error(f"angle must be >= 0 degrees, got {angle:g}", prim, "inputs:angle")
    angle = min(angle, 360.0)
    if ctx.get(prim, "inputs:normalize", legacy="normalize"):
        return angle, C
    return angle, C * distant_size_factor(math.radians(angle / 2.0))


def _ies_and_tint(ctx: ReadContext, prim: Usd.Prim) -> tuple[Optional[str], Optional[tuple]]:
    """An authored shaping:ies:file (its path: what the model leaves out is listed,
    ``scenecompiler.reference.coverage``) and shaping:focusTint (docs/model.md §2)."""
    v = ctx.authored_value(prim, _IES)   # held: _shaping asks for it too
    path = ((getattr(v, "resolvedPath", "") or getattr(v, "path", "")) if v else "") or None
    tint = None
    if ctx.authored_attribute(prim, _TINT) is not None:
        tint = _t(rgb(ctx.get(prim, _TINT)))
    return path, tint


#: the ShapingAPI inputs the light reader reads (UsdLux names; the legacy ones drop ``inputs:``)
_IES, _TINT = "inputs:shaping:ies:file", "inputs:shaping:focusTint"
_SHAPING_INPUTS = ("inputs:shaping:cone:angle", "inputs:shaping:focus", "inputs:shaping:cone:softness")


def _shaping(ctx: ReadContext, prim: Usd.Prim) -> Optional[dict]:
    if not prim.HasAPI(UsdLux.ShapingAPI) and not any(
            ctx.authored(prim, n, legacy=n[len("inputs:"):]) for n in _SHAPING_INPUTS):
        return None  # not a spot, and no shaping input authored on it

    def value(name: str, fallback: float) -> float:
        # Shaping inputs authored without ShapingAPI applied have no schema fallback: use UsdLux's.
        v = ctx.get(prim, name, legacy=name[len("inputs:"):])
        return fallback if v is None else float(v)

    ang, foc, sof = _SHAPING_INPUTS
    angle = value(ang, 90.0)
    if angle < 0.0:
        raise ctx.error(f"cone angle must be >= 0 degrees, got {angle:g}", prim, ang)
    if angle > 180.0:
        angle = 180.0
    focus = value(foc, 0.0)
    if focus < 0.0:
        raise ctx.error(f"focus (the spot exponent) must be >= 0, got {focus:g}", prim, foc)
    soft = value(sof, 0.0)
    if soft < 0.0:
        raise ctx.error(f"cone softness must be in [0, 1], got {soft:g}", prim, sof)
    if soft > 1.0:
        ctx.ignore(prim, sof, f"softness {soft:g} clamped to 1", warn=False)
        soft = 1.0
    ies = ctx.authored_value(prim, _IES)
    if ies and str(ies.path):
        # docs/model.md §4.2: the cone does not limit an IES profile (focus still applies)
        angle, soft = 180.0, 0.0
    return {"cutoff_angle": angle, "spot_exponent": focus, "softness": soft}


def _environment(ctx: ReadContext, prim: Usd.Prim, dome, tex, M: np.ndarray) -> Optional[Environment]:
    """A textured DomeLight -> :class:`Environment` (latlong only), or None (ignored, with the reason)."""
    fmt = dome.GetTextureFormatAttr()
    f = str(ctx.get(prim, fmt) or "automatic") if fmt else "automatic"
    if f not in ("automatic", "latlong"):
        ctx.ignore(prim, "DomeLight", f"textured dome light: texture format {f!r} is not modelled (latlong only); "
                   "ignored")
        return None
    resolved = str(getattr(tex, "resolvedPath", "") or "")
    if not resolved or not os.path.isfile(resolved):
        ctx.ignore(prim, "DomeLight", f"textured dome light: @{tex.path}@ not found; ignored")
        return None
    rot, _s = _frame(M)
    if isinstance(dome, UsdLux.DomeLight_1):
        # DomeLight_1 poleAxis: 'scene' follows the stage's up axis; a +Z pole turns the dome's +Y
        # pole onto +Z first (a +90 degree rotation about X), before the light's own transform
        pole = str(ctx.get(prim, dome.GetPoleAxisAttr()) or "scene")
        if pole == "Z" or (pole == "scene" and ctx.up == "Z"):
            rot = rot @ np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0],
                                  [0.0, 0.0, 0.0, 1.0]])
    eight_bit = os.path.splitext(resolved)[1].lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".gif")
    return Environment(str(prim.GetPath()), os.path.abspath(resolved), _t(light_color(ctx, prim)),
                       tuple(tuple(float(x) for x in row) for row in rot[:3, :3]),
                       "sRGB" if eight_bit else "raw")


def _frame(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split M into (rigid 4x4 with orthonormal axes, per-axis scale)."""
    m3 = M[:3, :3]
    scale = np.linalg.norm(m3, axis=0)
    # nearest rotation (polar decomposition via SVD), keeps a mirror out of the frame
    u, _s, vt = np.linalg.svd(m3)
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = M[:3, 3]
    return out, scale


#: Relative tolerance under which a light's transform counts as free of shear and its scale as uniform.
DISTORTION_TOL = 1e-6
#: The axes whose scales must agree for each sized light's shape to stay itself (docs/model.md §6).
_ROUND_AXES = {"SphereLight": (0, 1, 2), "DiskLight": (0, 1), "CylinderLight": (1, 2), "RectLight": ()}


def _distortion(M: np.ndarray, type_name: str) -> Optional[str]:
    """What of ``M`` a sized light's round shape cannot follow (shear; unequal scales on the axes that
    must agree, :data:`_ROUND_AXES`), in words, or None."""
    m3 = M[:3, :3]
    s = np.linalg.norm(m3, axis=0)
    if not np.all(s > 0.0):
        return None
    u = m3 / s
    what = []
    if np.max(np.abs(u.T @ u - np.eye(3))) > DISTORTION_TOL:
        what.append("a sheared transform")
    axes = _ROUND_AXES[type_name]
    if axes and (np.max(s[list(axes)]) - np.min(s[list(axes)])) > DISTORTION_TOL * np.max(s[list(axes)]):
        what.append("scales " + ", ".join(f"{s[a]:.4g}" for a in axes) + " on its " + "".join("XYZ"[a] for a in axes)
                    + " axes")
    return " and ".join(what) or None


def _size(ctx: ReadContext, prim: Usd.Prim, legacy: str) -> float:
    """The size attribute ``inputs:<legacy>`` (radius, width, height, length), >= 0."""
    v = float(ctx.get(prim, "inputs:" + legacy, legacy=legacy))
    if v < 0.0:
        raise ctx.error(f"{legacy} must be >= 0, got {v:g}", prim, "inputs:" + legacy)
    return v


def read_light(ctx: ReadContext, prim: Usd.Prim, M: np.ndarray, type_name: str):
    """One UsdLux light -> (Light or None, ambient contribution (RGB array) or an Environment or None)."""
    path = str(prim.GetPath())
    if type_name in ("DomeLight", "DomeLight_1"):
        dome = UsdLux.DomeLight(prim) if type_name == "DomeLight" else UsdLux.DomeLight_1(prim)
        tex = ctx.get(prim, dome.GetTextureFileAttr(), legacy="texture:file")
        if tex is not None and getattr(tex, "path", str(tex)):
            return None, _environment(ctx, prim, dome, tex, M)
        return None, light_color(ctx, prim)

    C = light_color(ctx, prim)
    ies, tint = _ies_and_tint(ctx, prim)
    profile = read_ies_shaping(ctx, prim, ctx.authored_value(prim, _IES), _frame(M)[0][:3, :3]) \
        if ies and type_name != "DistantLight" else None
    if type_name == "DistantLight":
        angle, E = distant_illuminance(ctx, prim, C)
        kw = _phong_attrs(ctx, prim, E, directional=True)
        if _shaping(ctx, prim) is not None:
            ctx.ignore(prim, "ShapingAPI", "shaping on a DistantLight has no meaning for a source at infinity "
                       "(ignored)", warn=False)
        return Light(path, "directional", color=_t(E), direction=_t(_vec(M, (0.0, 0.0, -1.0))), angle=angle,
                     ies_file=ies, focus_tint=tint, **kw), None

    kw = _phong_attrs(ctx, prim, C, directional=False)
    position = _t(M[:3, 3])
    shaping = _shaping(ctx, prim)
    area: Optional[AreaSource] = None
    if type_name == "SphereLight":
        radius = _size(ctx, prim, "radius")
        if not ctx.get(prim, "treatAsPoint") and radius > 0.0:
            frame, s = _frame(M)
            r = radius * float(np.cbrt(abs(np.prod(s))))
            area = _area(ctx, prim, "sphere", C, frame, 4.0 * math.pi * r * r, radius=r)
    elif type_name == "RectLight":
        w = _size(ctx, prim, "width")
        h = _size(ctx, prim, "height")
        frame, s = _frame(M)
        w, h = w * s[0], h * s[1]
        area = _area(ctx, prim, "rect", C, frame, w * h, width=w, height=h,
                     texture=rect_texture(ctx, prim, ctx.authored_value(prim, "inputs:texture:file"),
                                          shaped=profile is not None or (shaping is not None and
                                                                  shaping["cutoff_angle"] < 180.0)))
    elif type_name == "DiskLight":
        r = _size(ctx, prim, "radius")
        frame, s = _frame(M)
        r = r * float(math.sqrt(abs(s[0] * s[1])))
        area = _area(ctx, prim, "disk", C, frame, math.pi * r * r, radius=r)
    elif type_name == "CylinderLight":
        r = _size(ctx, prim, "radius")
        length = _size(ctx, prim, "length")
        frame, s = _frame(M)
        r, length = r * float(math.sqrt(abs(s[1] * s[2]))), length * s[0]
        area = _area(ctx, prim, "cylinder", C, frame, 2.0 * math.pi * r * length, radius=r, length=length)
    else:  # pragma: no cover - the walker dispatches only LIGHT_TYPES here
        raise AssertionError(type_name)
    distortion = _distortion(M, type_name) if area is not None else None
    if distortion:
        ctx.approximate(prim, "xformOp", f"{distortion}: the {area.kind} light keeps its own shape, with sizes "
                        f"from the axes' scales (docs/model.md §6)")
    if area is not None:
        ctx.approximate(prim, type_name,
                        f"{area.kind} area light: classic mode uses a point light at its centre; physical mode the "
                        f"matching area emitter")
    if shaping is not None:
        return Light(path, "spot", color=_t(C), position=position, direction=_t(_vec(M, (0.0, 0.0, -1.0))),
                     area=area, ies_file=ies, focus_tint=tint, ies=profile, **shaping, **kw), None
    return Light(path, "point", color=_t(C), position=position, area=area, ies_file=ies, focus_tint=tint,
                 ies=profile, **kw), None


def _area(ctx: ReadContext, prim: Usd.Prim, kind: str, C: np.ndarray, frame: np.ndarray, area_m2: float,
          texture=None, **sizes: float) -> AreaSource:
    L = C
    if ctx.get(prim, "inputs:normalize", legacy="normalize"):
        if area_m2 <= 0.0:
            raise ctx.error("normalize is on but the light has zero area", prim, "inputs:normalize")
        L = C / area_m2
    to_world = tuple(tuple(float(x) for x in row) for row in frame)
    return AreaSource(kind=kind, radiance=_t(L), to_world=to_world, texture=texture, **sizes)  # type: ignore[arg-type]
