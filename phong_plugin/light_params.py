"""Shared maths and parameter parsing of the phong plugins (docs/model.md §2, §8).

The spot factor (used by the emitters' physical face and by ``phong_local``),
the parsing of the classic light parameters into plain Python attributes
(``read_classic``) and of the plugins' boolean and colour options (``bool_param``,
``rgb_param``), kept apart from the per-variant classes in :mod:`phong_plugin.emitters`
and the other plugin modules.  The spot factor (UsdLux ShapingAPI, docs/model.md §2), with
c = w.A the cosine between the emission direction w and the light's axis A (its -Z), theta_c the
cone angle, s the softness, alpha the focus and T the focus tint (per channel)::

    spot(c) = F(c) * (1 - smoothstep(acos(c); theta_c (1 - s), theta_c))
    F(c)    = T + (1 - T) |c|^alpha                 (1 for alpha = 0)
    smoothstep(x; a, b) = t^2 (3 - 2 t),  t = clamp((x - a) / (b - a), 0, 1)

A ramp of zero width (s = 0 or theta_c = 0) is the hard cone: spot = 0 for c < cos(theta_c);
theta_c = 180 with s = 0 is no cone, F still applies.  :func:`shaping_core` states it once, for the
emitters (:func:`spot_factor`) and for the light tables of ``phong_local`` / ``phong_direct``.
"""
from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

__all__ = ["ATTENUATION_MODES", "FALLBACK_RADIUS", "RAY_EPSILON", "scene_bounding_sphere", "spot_factor", "shaping_core", "pow_abs_cos", "cone_cuts", "cone_geometry", "pow_cos", "cone_angle",
           "zeros_record", "emitter_ptr", "bool_param", "rgb_param", "read_classic", "describe"]

ATTENUATION_MODES = ("none", "linear", "quadratic", "smooth", "gaussian", "gl", "inverse_square")

#: Bounding-sphere radius a directional source (phong_directional, phong_distant) assumes before it knows
#: the scene (scene units).
FALLBACK_RADIUS = 1.0e5
#: Mitsuba's RayEpsilon for float32 (dr.epsilon(Float32) * 1500); a constant because dr.epsilon refuses
#: the plain Python float that mi.Float is in scalar variants.
RAY_EPSILON = 2.0 ** -24 * 1500.0


def scene_bounding_sphere(scene) -> tuple[tuple[float, float, float], float]:
    """(centre, radius) a directional source samples from, as Mitsuba's ``directional.cpp`` ``set_scene``:
    the bounding sphere of the scene's box with its radius grown by RAY_EPSILON (relative) and at least
    RAY_EPSILON; an empty scene (an invalid box): the origin and RAY_EPSILON."""
    bb = scene.bbox()
    if not bb.valid():
        return (0.0, 0.0, 0.0), RAY_EPSILON
    bs = bb.bounding_sphere()
    c = bs.center
    return (float(c[0]), float(c[1]), float(c[2])), max(RAY_EPSILON, float(bs.radius) * (1.0 + RAY_EPSILON))


def cone_cuts(cutoff_rad: float) -> tuple[float, float, float]:
    """(cut_minus, cut_cos, cut_plus) of a cone of half-angle theta_c in (0, pi), in float64: a unit
    direction w is inside (w.A >= cos theta_c, docs/model.md §2) iff 1 - w.A <= cut_minus and
    w.A >= cut_cos and 1 + w.A >= cut_plus, each test written where it keeps float32's digits and the
    other two always true (inf, -inf, 0):

    - theta_c < 45 degrees: 1 - w.A <= 2 sin^2(theta_c / 2) (1 - w.A = |w - A|^2 / 2, :func:`cone_geometry`);
    - 45 to 135 degrees: w.A >= cos theta_c (the cosine is far from +-1: full relative precision,
      and 90 degrees is exactly 0);
    - above 135 degrees: 1 + w.A >= 2 cos^2(theta_c / 2).

    The cosine alone cannot decide a narrow or a nearly closed cone in float32: cos(0.01 deg) and
    cos(179.99 deg) round to 1 and -1, which lit a cone 2.4 times too wide and every direction of a
    179.99-degree cone; 1 - w.A alone loses the sign of a cosine near 0 at a 90-degree cutoff."""
    if cutoff_rad < 0.25 * math.pi:
        return _exact(2.0 * math.sin(0.5 * cutoff_rad) ** 2), -math.inf, 0.0
    if cutoff_rad <= 0.75 * math.pi:
        return math.inf, round(math.cos(cutoff_rad), 15), 0.0
    return math.inf, -math.inf, _exact(2.0 * math.cos(0.5 * cutoff_rad) ** 2)


def _exact(x: float) -> float:
    """x snapped to 12 decimals where it is that within rounding (2 sin^2(45 deg) = 1 - 2e-16 -> 1, so a
    direction exactly on a 90-degree cone is inside, as cos 90 = 0 is; a small cut keeps its digits)."""
    r = round(x, 12)
    return r if abs(x - r) <= 1e-15 * max(1.0, abs(x)) else x


def cone_geometry(w, axis):
    """(c, 1 - c, 1 + c) for c = w.A of unit vectors: 1 -+ c as |w -+ A|^2 / 2, without the
    cancellation of 1 -+ c where w is near +-A (the BSDF's lobe does the same)."""
    return dr.dot(w, axis), 0.5 * dr.squared_norm(w - axis), 0.5 * dr.squared_norm(w + axis)


def _log1p_neg(d):
    # log(1 - d) for d in [0, 0.5] without cancellation (Goldberg's trick): for a lobe of n = 1e9 the
    # relevant d = 1 - cos ~ 1e-9, where float32 1 - d rounds to 1 and log(1 - d) would be 0, not -d.
    # (Scalar variants evaluate both select branches, Python floats: no 0/0 at w = 1.)
    w = 1.0 - d
    return dr.select(w == 1.0, -d, dr.log(w) * (-d) / dr.select(w == 1.0, 1.0, w - 1.0))


def pow_cos(c, one_minus, exponent):
    """max(0, c)^exponent for exponent > 0, as exp(exponent * log(1 - (1 - c))) with ``one_minus`` =
    1 - c from :func:`cone_geometry` (or the BSDF's |a - b|^2 / 2): ``dr.power`` of a float32 c within
    1e-7 of 1 was up to 9% off for a focus of 1e6.  At most 1 (1 - c >= 0, also where the float32 c
    rounds above 1), 0 for c <= 0 (a select: n * log(0) is not evaluated into the result)."""
    lg = dr.select(one_minus < 0.5, _log1p_neg(dr.minimum(one_minus, 0.5)), dr.log(dr.maximum(c, 1e-30)))
    return dr.select(c > 0.0, dr.exp(exponent * lg), 0.0)


def cone_angle(one_minus, one_plus):
    """The angle between w and A, 2 atan2(|w - A|, |w + A|): accurate at every angle, where acos(w.A)
    loses half its digits near 0 and 180 degrees."""
    return 2.0 * dr.atan2(dr.sqrt(one_minus), dr.sqrt(one_plus))


def pow_abs_cos(c, one_minus, one_plus, exponent):
    """|c|^exponent for exponent > 0 (:func:`pow_cos` of |c|, with 1 - |c| from ``one_minus`` or
    ``one_plus``, so a cosine near -1 keeps its digits as one near +1 does)."""
    neg = c < 0.0
    return pow_cos(dr.select(neg, -c, c), dr.select(neg, one_plus, one_minus), exponent)


def shaping_core(c, one_minus, one_plus, in_cone, exponent=None, theta0=None, inv_width=None, tint=None):
    """The spot factor of the module docstring from c = w.A and 1 -+ c (:func:`cone_geometry`) and the
    cone test ``in_cone`` (the caller's: :func:`cone_cuts`, or True).  ``exponent`` None: no focus;
    ``theta0``/``inv_width`` None: no ramp (else its start theta_c (1 - s) and 1 / (theta_c - theta0));
    ``tint`` None: T = 0 (else a Color3f, and so is the result).  Python floats or Dr.Jit values alike
    (constants of an emitter, or columns of a light table)."""
    f = 1.0
    if exponent is not None:
        f = pow_abs_cos(c, one_minus, one_plus, exponent)
        if tint is not None:
            f = tint + (1.0 - tint) * f
    if inv_width is not None:
        t = dr.clip((cone_angle(one_minus, one_plus) - theta0) * inv_width, 0.0, 1.0)
        f = f * (1.0 - t * t * (3.0 - 2.0 * t))
    if in_cone is True:
        return f
    return dr.select(in_cone, f, 0.0)


def spot_factor(w, axis, cutoff_rad: float, exponent: float, softness: float, tint=None):
    """The spot factor of the module docstring for the unit emission direction ``w`` (-L) and the unit
    axis ``axis``; ``tint`` an RGB triple or None (black: no tint).

    The Python floats ``cutoff_rad``, ``exponent``, ``softness`` and ``tint`` specialise the code at trace
    time (:func:`shaping_core`); the cone test, power and ramp use 1 -+ w.A (:func:`cone_geometry`,
    :func:`cone_cuts`, :func:`pow_cos`, :func:`cone_angle`), so narrow, nearly closed and very focused
    spots keep float32's precision.
    """
    c, one_minus, one_plus = cone_geometry(w, axis)
    s = min(max(softness, 0.0), 1.0)
    start = cutoff_rad * (1.0 - s)
    # hard case: cutoff 0 with softness > 0 (theta_0 == theta_c): (phi - a) / (b - a) = 0/0; the
    # addendum's hard rule applies whenever theta_0 == theta_c.
    ramp = s > 0.0 and cutoff_rad - start > 0.0
    tinted = tint is not None and exponent != 0.0 and any(float(x) != 0.0 for x in tint)
    if cutoff_rad >= math.pi and exponent == 0.0 and not ramp:
        return dr.full(type(c), 1.0) if dr.is_array_v(c) else 1.0
    if cutoff_rad >= math.pi:
        in_cone = True
    else:
        cut_minus, cut_cos, cut_plus = cone_cuts(cutoff_rad)
        # only the test cone_cuts writes for this cutoff is traced
        in_cone = (one_minus <= cut_minus) if cut_minus < math.inf else \
            (c >= cut_cos) if cut_cos > -math.inf else (one_plus >= cut_plus)
    f = shaping_core(c, one_minus, one_plus, in_cone, exponent if exponent != 0.0 else None,
                     start if ramp else None, 1.0 / (cutoff_rad - start) if ramp else None,
                     mi.Color3f(*(float(x) for x in tint)) if tinted else None)
    if not dr.is_array_v(f) and dr.is_array_v(c):
        f = dr.full(type(c), f)
    return f


def zeros_record(T):
    """A zero-initialised record (dr.zeros in JIT variants; scalar records are built zeroed)."""
    return dr.zeros(T) if dr.is_jit_v(mi.Float) else T()


def emitter_ptr(obj):
    """What a record's ``emitter`` field takes: an EmitterPtr in JIT variants, the object in scalar ones."""
    return mi.EmitterPtr(obj) if dr.is_jit_v(mi.Float) else obj


def _fail(plugin: str, msg: str) -> None:
    raise ValueError(f"{plugin}: {msg}")


def bool_param(plugin: str, props, name: str, default: bool) -> bool:
    """A boolean option: a bool (XML ``<boolean>``, a Python bool), or the strings "true" / "false" in any
    case (XML ``<string>``); anything else is an error naming the plugin and the option.  (``bool("false")``
    is True: a string read that way once made ``two_sided = "false"`` two-sided.)"""
    if name not in props:
        return default
    v = props[name]
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.strip().lower() in ("true", "false"):
        return v.strip().lower() == "true"
    _fail(plugin, f"'{name}' must be a boolean (true or false), got {v!r}")


def rgb_param(plugin: str, props: mi.Properties, name: str, default) -> tuple[float, float, float]:
    """A constant RGB parameter: float, 3-vector, rgb colour or a constant texture."""
    if name not in props:
        return default
    v = props[name]
    try:
        if isinstance(v, (int, float)):
            return (float(v),) * 3
        if isinstance(v, mi.Texture):
            if v.is_spatially_varying():
                _fail(plugin, f"'{name}' must be a constant colour, not a spatially varying texture")
            c = v.eval(zeros_record(mi.SurfaceInteraction3f))
            vals = [float(dr.slice(c[i])) if dr.is_array_v(c[i]) else float(c[i]) for i in range(len(c))]
            return (vals[0],) * 3 if len(vals) == 1 else tuple(vals[:3])
        if hasattr(v, "__len__") and len(v) == 3:
            return (float(v[0]), float(v[1]), float(v[2]))
        if hasattr(v, "__len__") and len(v) == 1:
            return (float(v[0]),) * 3
    except (TypeError, ValueError):
        pass
    _fail(plugin, f"'{name}' must be a float or an RGB colour (got {type(v).__name__})")


def _float(plugin: str, props: mi.Properties, name: str, default: float) -> float:
    if name not in props:
        return default
    v = props[name]
    try:
        return float(v)
    except (TypeError, ValueError):
        _fail(plugin, f"'{name}' must be a number (got {type(v).__name__})")


def _vec3(plugin: str, props: mi.Properties, name: str) -> tuple[float, float, float]:
    v = props[name]
    try:
        out = (float(v[0]), float(v[1]), float(v[2]))
    except (TypeError, ValueError, IndexError):
        _fail(plugin, f"'{name}' must be a 3-vector (got {v!r})")
    return out


def _normalized(plugin: str, name: str, v) -> tuple[float, float, float]:
    n = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if not n > 0.0 or not math.isfinite(n):
        _fail(plugin, f"'{name}' must be a non-zero finite vector (got {tuple(v)})")
    return (v[0] / n, v[1] / n, v[2] / n)


def _coordinate_system(n):
    """Mitsuba's coordinate_system(n) (Duff et al. 2017), in float64."""
    sign = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    return ((n[0] * n[0] * a * sign + 1.0, b * sign, -n[0] * sign), (b, sign + n[1] * n[1] * a, -n[1]))


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _look_at_frame(axis):
    """The (x, y) axes of Transform4f.look_at(0, axis, up) with up from coordinate_system(axis),
    i.e. the frame Mitsuba's directional emitter builds from 'direction'."""
    up, _ = _coordinate_system(axis)
    left = _normalized("frame", "axis", _cross(up, axis))
    return left, _cross(axis, left)


def _placement(plugin: str, props: mi.Properties, need_position: bool, need_direction: bool):
    """(position, axis, (x, y) frame axes) from 'position'/'direction' or 'to_world' (+Z axis, origin)."""
    pos = (0.0, 0.0, 0.0)
    axis = (0.0, 0.0, 1.0)
    frame = None
    has_tw = "to_world" in props
    if has_tw and (("position" in props and need_position) or ("direction" in props and need_direction)):
        _fail(plugin, "give either 'to_world' or 'position'/'direction', not both")
    if has_tw:
        m = props["to_world"].matrix
        mm = [[float(m[r][c]) for c in range(4)] for r in range(4)]
        pos = (mm[0][3], mm[1][3], mm[2][3])
        axis = _normalized(plugin, "to_world", (mm[0][2], mm[1][2], mm[2][2]))
        frame = (_normalized(plugin, "to_world", (mm[0][0], mm[1][0], mm[2][0])),
                 _normalized(plugin, "to_world", (mm[0][1], mm[1][1], mm[2][1])))
    if need_position and "position" in props:
        pos = _vec3(plugin, props, "position")
    if need_direction and "direction" in props:
        axis = _normalized(plugin, "direction", _vec3(plugin, props, "direction"))
        frame = None
    if frame is None:
        frame = _look_at_frame(axis)
    return pos, axis, frame


#: Link classes a light's ``link_mask`` can name: its bits are float32-exact integers (2^24).
LINK_CLASSES = 24
LINK_CLASSES_MAX_MASK = float(2 ** LINK_CLASSES)


def read_classic(self, plugin: str, props: mi.Properties, kind: str) -> None:
    """Parse the parameters of docs/model.md §8 into plain attributes."""
    self.kind = kind
    self.plugin_name = plugin
    if kind == "directional":
        if "intensity" in props and "irradiance" in props:
            _fail(plugin, "give either 'intensity' or its alias 'irradiance', not both")
        name = "irradiance" if "irradiance" in props else "intensity"
        self.intensity = rgb_param(plugin, props, name, (1.0, 1.0, 1.0))
    else:
        self.intensity = rgb_param(plugin, props, "intensity", (1.0, 1.0, 1.0))
    self.ambient = rgb_param(plugin, props, "ambient", (0.0, 0.0, 0.0))
    # Cd and Cs default to C and keep following it when C is changed through mi.traverse.
    self.diffuse_follows_intensity = "diffuse" not in props
    self.specular_follows_intensity = "specular" not in props
    self.diffuse = rgb_param(plugin, props, "diffuse", self.intensity)
    self.specular = rgb_param(plugin, props, "specular", self.intensity)
    pos, axis, frame = _placement(plugin, props, kind != "directional", kind != "point")
    self.frame = frame  # x and y axes around the +Z axis 'direction' (sampling only)
    self.position = pos if kind != "directional" else None
    self.direction = axis if kind != "point" else None

    # light linking (docs/model.md §4.2): bit c set where the light lights the shapes of link class c
    # (the BSDF's ``link_class``); None: every shape
    # shadow linking: bit c set where the shapes of shadow class c (the BSDF's ``shadow_class``) shadow it
    for name in ("link_mask", "shadow_mask"):
        m = None
        if name in props:
            m = _float(plugin, props, name, 0.0)
            if not (0.0 <= m < LINK_CLASSES_MAX_MASK and m == math.floor(m)):
                _fail(plugin, f"'{name}' must be an integer bit mask in [0, 2^{LINK_CLASSES}) (got {m})")
        setattr(self, name, m)

    self.attenuation = "none"
    self.radius = 1.0
    self.gl_attenuation = (1.0, 0.0, 0.0)
    if kind != "directional":
        att = props["attenuation"] if "attenuation" in props else "none"
        if att not in ATTENUATION_MODES:
            _fail(plugin, f"unknown attenuation {att!r}; expected one of {', '.join(ATTENUATION_MODES)}")
        self.attenuation = str(att)
        self.radius = _float(plugin, props, "radius", 1.0)
        if not (self.radius > 0.0 and math.isfinite(self.radius)):
            _fail(plugin, f"'radius' must be > 0 (got {self.radius})")
        if "gl_attenuation" in props:
            self.gl_attenuation = _vec3(plugin, props, "gl_attenuation")
            if min(self.gl_attenuation) < 0.0 or max(self.gl_attenuation) <= 0.0:
                _fail(plugin, f"'gl_attenuation' (kc, kl, kq) must be >= 0 and not all 0 (got {self.gl_attenuation})")
    elif "attenuation" in props:
        _fail(plugin, "a directional light has no attenuation")

    self.cutoff_angle = 180.0
    self.exponent = 0.0
    self.softness = 0.0
    self.focus_tint = (0.0, 0.0, 0.0)
    if kind == "spot":
        self.cutoff_angle = _float(plugin, props, "cutoff_angle", 180.0)
        # hard case: cutoff 0 is valid UsdLux (shaping:cone:angle >= 0): only the axis itself is lit.
        if not (0.0 <= self.cutoff_angle <= 180.0):
            _fail(plugin, f"'cutoff_angle' must be in (0, 180] degrees, or 0 for the axis alone "
                  f"(got {self.cutoff_angle})")
        self.exponent = _float(plugin, props, "exponent", 0.0)
        if not (self.exponent >= 0.0 and math.isfinite(self.exponent)):
            _fail(plugin, f"'exponent' must be a finite number >= 0 (got {self.exponent})")
        self.softness = min(max(_float(plugin, props, "softness", 0.0), 0.0), 1.0)
        # UsdLux shaping:focusTint: F = T + (1 - T) |c|^focus per channel (docs/model.md §2)
        self.focus_tint = rgb_param(plugin, props, "focus_tint", (0.0, 0.0, 0.0))
    self.cutoff_rad = math.radians(self.cutoff_angle)
    # Rounded so that exact angles give exact cosines (cos 90 = 0, cos 60 = 0.5), not 6e-17 / 0.5000000000000001.
    self.cos_cutoff = -1.0 if self.cutoff_angle >= 180.0 else round(math.cos(self.cutoff_rad), 15)


def describe(self) -> str:
    keys = ("position", "direction", "intensity", "ambient", "diffuse", "specular", "attenuation",
            "radius", "gl_attenuation", "cutoff_angle", "exponent", "softness", "focus_tint")
    fields = ", ".join(f"{k}={getattr(self, k)!r}" for k in keys if getattr(self, k, None) is not None)
    return f"{type(self).__name__}[{fields}]"
