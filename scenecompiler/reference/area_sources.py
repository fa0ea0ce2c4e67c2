"""The extended sources of a scene in the physical reference (docs/model.md §3, §4.2).

:func:`sources` lists them as :class:`Source` records in world space, one per emitter that is not a
delta light: rect, disk, sphere and cylinder lights (``Light.area``; ShapingAPI and IES shape the
emission of a shaped light, a rect may carry a texture), a DistantLight with angle > 0 (a cone of
directions of radiance L = E / sizeFactor(theta_max), :func:`size_factor`), the dome (ambient A plus
a readable latlong texture, :mod:`.environment`) and the emissive shapes (:mod:`.emissive`).  The
table of what each source emits is :mod:`.area`'s module docstring.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..util.errors import SceneError
from ..model import Environment, Light, Scene, Shape, Texture
from . import emissive
from .environment import environment_readable
from .factors import is_shaped, tint_split


@dataclass(frozen=True)
class Source:
    """One extended source in world space (the table of :mod:`.area`)."""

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
    triangle_normals: Optional[np.ndarray] = None  # (T, 3, 3) their vertex shading normals (None: flat)
    two_sided: bool = False                 # a shape source of a two-sided scene emits on both sides
    convex: bool = False                    # a mesh source that is a closed convex body (:mod:`.convex`)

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
    """The extended sources of ``scene`` in physical mode (the table of :mod:`.area`)."""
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


def has_sources(scene: Scene) -> bool:
    return bool(sources(scene))
