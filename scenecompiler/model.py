"""The scene model: plain, typed, immutable data shared by every stage.

USD stage --read--> **scene model** --build--> Mitsuba scene --render--> image
                        \\--reference (float64)--> image --compare--> metrics

Everything here is in world space and metres (``metersPerUnit`` already
applied), right-handed, with the stage's own up axis recorded in
:attr:`Scene.up_axis`.  Colours are linear RGB triples of floats.  Meshes are
numpy arrays (float64 positions/normals, int64 indices) made read-only so the
dataclasses are immutable in fact, not only in name.

Classes
-------
- :class:`Texture`   -- a UsdUVTexture image read as a reflectance (file, wrap, scale/bias, colour space).
- :class:`Material`  -- docs/model.md §2/3 coefficients ka, kd, ks, n, e, lobe (kd/ka optionally textured).
- :class:`Sphere`, :class:`Disk`, :class:`Rectangle`, :class:`TriangleMesh`
  -- the shapes (each with a material and the USD prim path it came from).
- :class:`Light` -- point, spot or directional light (docs/model.md §2, §4).
- :class:`Camera` -- a pinhole or orthographic camera and the film size.
- :class:`LightModel` -- ambient A, local viewer, two-sided, shadows, clamp, mode.
- :class:`Scene` -- all of the above plus the features used and what was ignored.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Optional, Union

import numpy as np

from .ies import IESShaping

RGB = tuple[float, float, float]
Vec3 = tuple[float, float, float]

BLACK: RGB = (0.0, 0.0, 0.0)

AttenuationMode = Literal["none", "linear", "quadratic", "smooth", "gaussian", "gl", "inverse_square"]
ATTENUATION_MODES: tuple[str, ...] = ("none", "linear", "quadratic", "smooth", "gaussian", "gl", "inverse_square")
Lobe = Literal["phong", "blinn"]
Mode = Literal["classic", "physical"]


def frozen_array(a, dtype) -> np.ndarray:
    """Copy ``a`` into a C-contiguous read-only numpy array of ``dtype``."""
    out = np.array(a, dtype=dtype, copy=True, order="C")
    out.setflags(write=False)
    return out


def rgb(value) -> RGB:
    """Normalise a scalar or 3-sequence to an RGB tuple of floats."""
    if np.isscalar(value):
        v = float(value)
        return (v, v, v)
    r, g, b = (float(x) for x in value)
    return (r, g, b)


WrapMode = Literal["repeat", "clamp", "mirror", "black"]
WRAP_MODES: tuple[str, ...] = ("repeat", "clamp", "mirror", "black")


@dataclass(frozen=True)
class Texture:
    """An image texture (a UsdUVTexture read through a UsdPrimvarReader_float2), used as a reflectance.

    file: absolute path of the image (resolved by USD's asset resolver).  wrap_s / wrap_t:
    'repeat', 'clamp', 'mirror' or 'black' (outside [0, 1] the texel value is 0 before scale and
    bias, as OpenGL's clamp-to-border).  scale, bias: UsdUVTexture inputs:scale / inputs:bias
    (RGBA), value = texel * scale + bias per channel.  color_space: 'sRGB' (texels decoded with the
    sRGB transfer function first; alpha never) or 'raw' -- USD's 'auto' is resolved by the reader.
    channel: which output feeds the input: 'rgb', or one of 'r', 'g', 'b', 'a' (broadcast to RGB).
    primvar: the texture-coordinate primvar the st input reads (``TriangleMesh.texcoords`` holds it).

    Lookup (both the Mitsuba backend and the float64 reference): texture coordinates (s, t) with t
    up (USD: (0, 0) is the image's lower-left corner); bilinear between texel centres,
    x = s * W - 0.5, y = t * H - 0.5 counted from the bottom row (docs/model.md §6, "Textures").
    """

    file: str
    wrap_s: WrapMode = "repeat"
    wrap_t: WrapMode = "repeat"
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    color_space: Literal["sRGB", "raw"] = "sRGB"
    channel: Literal["rgb", "r", "g", "b", "a"] = "rgb"
    primvar: str = "st"


@dataclass(frozen=True)
class Material:
    """Phong material (docs/model.md §2, §3).

    ka: ambient reflectance, kd: diffuse reflectance, ks: specular
    reflectance, exponent: n >= 0, emission: e, lobe: 'phong' uses
    max(0, R.E)^n, 'blinn' uses max(0, N.H)^n.  ``name`` is the USD prim path
    of the material (or a synthetic name such as ``displayColor:/World/Ball``).
    kd_texture / ka_texture: optional image textures replacing kd / ka at shapes that have
    texture coordinates (``TriangleMesh.texcoords``); kd / ka then hold the constant fallback.
    """

    name: str = "default"
    ka: RGB = (0.5, 0.5, 0.5)
    kd: RGB = (0.5, 0.5, 0.5)
    ks: RGB = BLACK
    exponent: float = 32.0
    emission: RGB = BLACK
    lobe: Lobe = "phong"
    kd_texture: Optional[Texture] = None
    ka_texture: Optional[Texture] = None

    @property
    def textured(self) -> bool:
        return self.kd_texture is not None or self.ka_texture is not None

    @property
    def has_specular(self) -> bool:
        return any(c != 0.0 for c in self.ks)

    @property
    def has_ambient(self) -> bool:
        return any(c != 0.0 for c in self.ka)

    @property
    def has_emission(self) -> bool:
        return any(c != 0.0 for c in self.emission)


DEFAULT_MATERIAL = Material()


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` around ``center`` (metres, world space)."""

    prim_path: str
    center: Vec3
    radius: float
    material: Material = DEFAULT_MATERIAL


@dataclass(frozen=True)
class Disk:
    """A one-sided-geometry disk: centre, unit normal, radius (world space)."""

    prim_path: str
    center: Vec3
    normal: Vec3
    radius: float
    material: Material = DEFAULT_MATERIAL


@dataclass(frozen=True)
class Rectangle:
    """A parallelogram ``center + s*u + t*v`` for s, t in [-1, 1].

    ``u`` and ``v`` are the half-edge vectors (world space, metres); the
    geometric normal is normalize(u x v).
    """

    prim_path: str
    center: Vec3
    u: Vec3
    v: Vec3
    material: Material = DEFAULT_MATERIAL

    @property
    def normal(self) -> Vec3:
        n = np.cross(self.u, self.v)
        n = n / np.linalg.norm(n)
        return (float(n[0]), float(n[1]), float(n[2]))


@dataclass(frozen=True)
class TriangleMesh:
    """A triangle mesh in world space.

    positions: (V, 3) float64; indices: (F, 3) int64, counter-clockwise
    (right-handed) winding seen from the front; normals: (V, 3) float64 unit
    shading normals per vertex, or None for flat (geometric) normals.
    texcoords: (V, 2) float64 texture coordinates (s, t) per vertex (USD convention, t up), or None.
    faceVarying data has already been split into separate vertices.
    """

    prim_path: str
    positions: np.ndarray
    indices: np.ndarray
    normals: Optional[np.ndarray] = None
    material: Material = DEFAULT_MATERIAL
    texcoords: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", frozen_array(self.positions, np.float64).reshape(-1, 3))
        object.__setattr__(self, "indices", frozen_array(self.indices, np.int64).reshape(-1, 3))
        if self.normals is not None:
            object.__setattr__(self, "normals", frozen_array(self.normals, np.float64).reshape(-1, 3))
        if self.texcoords is not None:
            object.__setattr__(self, "texcoords", frozen_array(self.texcoords, np.float64).reshape(-1, 2))

    @property
    def triangle_count(self) -> int:
        return int(self.indices.shape[0])


Shape = Union[Sphere, Disk, Rectangle, TriangleMesh]


@dataclass(frozen=True)
class AreaSource:
    """The USD area light a classic point light stands in for (docs/model.md §4).

    kind: 'sphere', 'rect', 'disk' or 'cylinder'; the sizes are in metres
    (radius for sphere/disk/cylinder, width/height for rect, length for
    cylinder); ``radiance`` is the UsdLux emitted radiance (already divided by
    the area when inputs:normalize is on); ``to_world`` the light's 4x4
    transform (row-major, column-vector convention, metres); ``texture``: a
    RectLight's inputs:texture:file (L times the texel, docs/model.md §4.2).
    """

    kind: Literal["sphere", "rect", "disk", "cylinder"]
    radiance: RGB
    to_world: tuple[tuple[float, ...], ...]
    radius: float = 0.0
    width: float = 0.0
    height: float = 0.0
    length: float = 0.0
    texture: Optional[Texture] = None


@dataclass(frozen=True)
class Light:
    """A light of docs/model.md §2, §4.

    kind: 'point', 'spot' or 'directional'.
    position: world position (point and spot); direction: unit vector the
    light shines along (spot axis A_s, or the travel direction of a
    directional light; L = -direction for a directional light).
    color: C = color * intensity * 2^exposure (* blackbody colour).
    ambient: Ca (OpenGL light_ambient, default black).  diffuse / specular:
    Cd / Cs, None meaning "use ``color``".
    attenuation, radius (r > 0), gl_attenuation (kc, kl, kq): docs/model.md §2.
    cutoff_angle: spot cone half-angle theta in degrees (180: no cone, the focus still applies);
    spot_exponent: alpha (UsdLux shaping:focus, |c|^alpha); softness: UsdLux shaping:cone:softness in
    [0, 1] (the factor of every shaped light, point or area: docs/model.md §2).
    area: the USD area light this point light approximates, if any.
    angle: a directional light's angular diameter in degrees (UsdLux DistantLight inputs:angle,
    clamped to [0, 360]; theta_max = angle / 2); ``color`` is then its illuminance E
    (docs/model.md §4.2) and, for angle > 0, the physical source is a cone of directions of
    uniform radiance E / size_factor(theta_max) (:func:`distant_size_factor`).
    ies_file: an authored ``shaping:ies:file``; ies: its profile, angleScale, normalize and the
    light's frame (docs/model.md §4.2 "IES"; None where the file is a type A profile, which
    ``scenecompiler.reference.coverage`` lists as left out); focus_tint: an authored ``shaping:focusTint``
    T, the focus factor T + (1 - T) |c|^alpha per channel (docs/model.md §2).
    light_link: the indices into ``Scene.shapes`` of the shapes this light lights (UsdLux
    ``collection:lightLink``), None for every shape; shadow_link: the indices of the shapes that
    shadow it (``collection:shadowLink``), None for every shape (docs/model.md §4.2).
    """

    prim_path: str
    kind: Literal["point", "spot", "directional"]
    color: RGB = (1.0, 1.0, 1.0)
    position: Vec3 = (0.0, 0.0, 0.0)
    direction: Vec3 = (0.0, 0.0, -1.0)
    ambient: RGB = BLACK
    diffuse: Optional[RGB] = None
    specular: Optional[RGB] = None
    attenuation: AttenuationMode = "none"
    radius: float = 1.0
    gl_attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0)
    cutoff_angle: float = 180.0
    spot_exponent: float = 0.0
    softness: float = 0.0
    area: Optional[AreaSource] = None
    angle: float = 0.0
    ies_file: Optional[str] = None
    focus_tint: Optional[RGB] = None
    ies: Optional[IESShaping] = None
    light_link: Optional[frozenset[int]] = None
    shadow_link: Optional[frozenset[int]] = None

    @property
    def diffuse_color(self) -> RGB:
        return self.color if self.diffuse is None else self.diffuse

    @property
    def specular_color(self) -> RGB:
        return self.color if self.specular is None else self.specular


def distant_size_factor(theta_max: float) -> float:
    """UsdLux's DistantLight sizeFactor (docs/model.md §4.2) for half-angle ``theta_max`` (radians):
    1 at 0; pi sin^2(theta_max) up to 90 degrees; pi (2 - sin^2(theta_max)) above (the integral of
    |cos| over the cone), so E = L * sizeFactor."""
    if theta_max <= 0.0:
        return 1.0
    s2 = math.sin(theta_max) ** 2
    return math.pi * s2 if theta_max <= math.pi / 2 else math.pi * (2.0 - s2)


@dataclass(frozen=True)
class Camera:
    """Camera in world space and the film it exposes (docs/model.md §4.4, §6 "Camera"; UsdGeom.Camera).

    position: eye; forward: unit viewing direction; up: unit up vector
    (orthogonal to forward); right = forward x up.  width, height: the
    image in pixels (the data window's pixels when ``film_size`` is set).

    The screen window (xmin, ymin, xmax, ymax), x along right and y along
    up, is what the whole film covers: for 'perspective' on the image plane
    at distance 1 (tangents of the view angles), for 'orthographic' in
    metres on the camera's plane.  ``window`` None means the centred
    horizontal fit of ``fov_x`` (full horizontal angle, degrees) or of
    ``ortho_width`` x ``ortho_height`` (metres): (-t, -t H/W, t, t H/W) with
    t = tan(fov_x / 2), or (-ow/2, -oh/2, ow/2, oh/2).  The USD reader
    writes the conformed aperture window there when it is centred and
    uncropped (so a copy with another width/height keeps the old meaning),
    else in ``window`` (a lens shift or a data window), with fov_x /
    ortho_width / ortho_height filled from its size for display.

    film_size: the whole film (W, H) in pixels that the window maps to
    (None: (width, height)); crop_offset: (column, row from the top) of the
    image's first pixel in that film.  A film pixel (i, j) covers
    x in xmin + [i, i + 1] (xmax - xmin) / W, y in ymax - [j, j + 1] (ymax - ymin) / H.

    aperture_radius, focus_distance: a thin lens in metres (0: pinhole);
    conform_policy, pixel_aspect: how the window was chosen (informational).
    """

    position: Vec3 = (0.0, 0.0, 5.0)
    forward: Vec3 = (0.0, 0.0, -1.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    projection: Literal["perspective", "orthographic"] = "perspective"
    fov_x: float = 40.0
    ortho_width: float = 2.0
    ortho_height: float = 2.0
    near: float = 0.01
    far: float = 10000.0
    width: int = 256
    height: int = 256
    prim_path: Optional[str] = None
    window: Optional[tuple[float, float, float, float]] = None
    film_size: Optional[tuple[int, int]] = None
    crop_offset: tuple[int, int] = (0, 0)
    aperture_radius: float = 0.0
    focus_distance: float = 0.0
    conform_policy: str = ""
    pixel_aspect: float = 1.0

    @property
    def aspect(self) -> float:
        """width / height of the image in pixels."""
        return self.width / self.height

    @property
    def film(self) -> tuple[int, int]:
        """(W, H) of the whole film the screen window covers."""
        return self.film_size if self.film_size is not None else (int(self.width), int(self.height))

    @property
    def screen_window(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) the whole film covers (see the class docstring)."""
        if self.window is not None:
            return self.window
        w, h = self.film
        if self.projection == "orthographic":
            return (-self.ortho_width / 2.0, -self.ortho_height / 2.0, self.ortho_width / 2.0, self.ortho_height / 2.0)
        t = math.tan(math.radians(self.fov_x) / 2.0)
        return (-t, -t * h / w, t, t * h / w)


@dataclass(frozen=True)
class Environment:
    """A DomeLight with a latlong texture (docs/model.md §4.2): radiance L(w) = scale * texel(w).

    file: absolute image path; scale: C = colour * intensity * 2^exposure (* blackbody); to_world:
    the dome's rotation (3x3, dome frame -> world, column-vector convention); color_space: 'sRGB'
    for 8-bit images, 'raw' otherwise.  Latlong lookup of a world direction w (local v = R^T w): the
    layout of Mitsuba's ``envmap`` (+Y up, the image's top row at +Y, its left edge toward -Z, x
    growing toward +X; measured on Mitsuba 3.9): u = atan2(v.x, -v.z) / 2 pi (mod 1), column
    x = u W - 0.5 (periodic), row y = acos(v.y) / pi (H - 1) from the top, bilinear.
    """

    prim_path: str
    file: str
    scale: RGB = (1.0, 1.0, 1.0)
    to_world: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    color_space: Literal["sRGB", "raw"] = "sRGB"


@dataclass(frozen=True)
class LightModel:
    """Global lighting options (docs/model.md §2, §4).

    ambient: A, the scene ambient intensity (from DomeLights), RGB.
    background: the value of pixels whose ray hits nothing.
    environment: a textured DomeLight (physical mode: an environment of radiance A + L(w)).
    """

    ambient: RGB = BLACK
    local_viewer: bool = True
    two_sided: bool = False
    shadows: bool = False
    clamp: bool = True
    mode: Mode = "classic"
    background: RGB = BLACK
    environment: Optional[Environment] = None


@dataclass(frozen=True)
class Ignored:
    """A USD feature that the compiler did not model, with where and why.

    ``emits``: the feature is a light source that emits (a mesh light, a light type the compiler does
    not model): neither the render nor the reference has its light, so a validation of the scene is
    INCOMPLETE and names it (docs/model.md §5).
    """

    prim_path: str
    feature: str
    reason: str
    emits: bool = False


@dataclass(frozen=True)
class Scene:
    """A compiled scene: everything later stages read (never USD).

    features: the model features the scene uses, e.g. {'ambient',
    'diffuse', 'specular', 'blinn', 'point', 'spot', 'directional',
    'attenuation:gl', 'two_sided', 'shadows', 'infinite_viewer', 'emission',
    'clamp'}; see :func:`scene_features`.
    """

    camera: Camera
    shapes: tuple[Shape, ...] = ()
    lights: tuple[Light, ...] = ()
    light_model: LightModel = field(default_factory=LightModel)
    source: str = ""
    up_axis: Literal["Y", "Z"] = "Y"
    meters_per_unit: float = 1.0
    time_code: Optional[float] = None
    ignored: tuple[Ignored, ...] = ()
    approximations: tuple[Ignored, ...] = ()
    # what the compiler chose where the file says nothing, e.g. the automatic camera (--explain, report notes)
    notes: tuple[str, ...] = ()

    @property
    def features(self) -> frozenset[str]:
        return scene_features(self)

    @property
    def materials(self) -> tuple[Material, ...]:
        seen: dict[Material, None] = {}
        for s in self.shapes:
            seen.setdefault(s.material, None)
        return tuple(seen)


def scene_features(scene: Scene) -> frozenset[str]:
    """The set of model features ``scene`` uses (drives "model only what is needed")."""
    f: set[str] = set()
    lm = scene.light_model
    mats = scene.materials
    if any(m.has_ambient for m in mats) and (any(c != 0 for c in lm.ambient)
                                             or any(any(c != 0 for c in l.ambient) for l in scene.lights)):
        f.add("ambient")
    if any(any(c != 0 for c in m.kd) for m in mats) and scene.lights:
        f.add("diffuse")
    if any(m.has_specular for m in mats) and scene.lights:
        f.add("specular")
        if any(m.lobe == "blinn" and m.has_specular for m in mats):
            f.add("blinn")
    if any(m.has_emission for m in mats):
        f.add("emission")
    if any(m.textured for m in mats):
        f.add("texture")
    for l in scene.lights:
        f.add(l.kind)
        if l.attenuation != "none" and l.kind != "directional":
            f.add("attenuation:" + l.attenuation)
        if l.diffuse is not None or l.specular is not None:
            f.add("light_colors")
        if l.area is not None:
            f.add("area_light")
    if lm.two_sided:
        f.add("two_sided")
    if lm.shadows:
        f.add("shadows")
    if lm.mode == "classic":  # the viewer model and clamping are classic-only (docs/model.md §2)
        if not lm.local_viewer:
            f.add("infinite_viewer")
        if lm.clamp:
            f.add("clamp")
    else:
        f.discard("ambient")  # no physical meaning (docs/model.md §3)
    f.add("mode:" + lm.mode)
    kinds = {type(s).__name__.lower() for s in scene.shapes}
    f.update("shape:" + k for k in kinds)
    return frozenset(f)
