"""The UsdLux conformance suite: one small generated scene per light feature (docs/peers.md).

Every scene is the same stage: a 4 m x 4 m Lambertian floor (UsdPreviewSurface, diffuseColor 0.5,
metallic 0, roughness 1, ior 1: F0 = 0, so no specular lobe in our model, docs/model.md §4, nor in
Blender's Principled BSDF), a perspective camera 1.5 m above it looking straight down (under the light), physical mode
(docs/model.md §3) at 48 x 36 pixels, and one light whose attributes are the row's feature.  What the
floor receives is direct light only, so every renderer that reads UsdLux as specified agrees with the
float64 reference up to its noise.

- :data:`CASES` -- feature name -> the light's prim type, attributes, position and rotation.
- :func:`write_case` -- one case as a .usda file.

The camera sees 2.7 m x 2.0 m of the floor and nothing else.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Case", "CASES", "write_case", "WIDTH", "HEIGHT"]

WIDTH, HEIGHT = 48, 36
ALBEDO = 0.5
#: Below the lights (at 2 m): the camera sees the floor only, never a light's shape (whether that shape is
#: seen, and blocks what is behind it, is this project's choice, docs/model.md §6, not UsdLux's).
CAMERA_HEIGHT = 1.5


@dataclass(frozen=True)
class Case:
    """One row of the table: the light's prim type, its ``inputs:`` attributes (name -> value) and
    other attributes (``treatAsPoint``), its translation and rotateXYZ (degrees); ``shaping``: it
    carries ShapingAPI; ``dome_texture``: a lat-long texture written beside the scene."""

    light: str
    inputs: dict[str, Any] = field(default_factory=dict)
    translate: tuple[float, float, float] = (0.0, 2.0, 0.0)
    rotate: tuple[float, float, float] = (-90.0, 0.0, 0.0)   # the light's -Z (its axis) down onto the floor
    shaping: bool = False
    treat_as_point: bool = False
    dome_texture: bool = False


CASES: dict[str, Case] = {
    "distant": Case("DistantLight", {"intensity": 2.0, "angle": 0.0}),
    "distant angle": Case("DistantLight", {"intensity": 2.0, "angle": 10.0}, rotate=(-60.0, 0.0, 0.0)),
    "sphere (point)": Case("SphereLight", {"intensity": 10.0, "radius": 0.05}, treat_as_point=True),
    "sphere radius": Case("SphereLight", {"intensity": 10.0, "radius": 0.3}),
    "sphere normalize": Case("SphereLight", {"intensity": 10.0, "radius": 0.3, "normalize": True}),
    "intensity": Case("SphereLight", {"intensity": 40.0, "radius": 0.1}),
    "exposure": Case("SphereLight", {"intensity": 10.0, "radius": 0.1, "exposure": 1.5}),
    "color": Case("SphereLight", {"intensity": 10.0, "radius": 0.1, "color": (1.0, 0.5, 0.25)}),
    "color temperature": Case("SphereLight", {"intensity": 10.0, "radius": 0.1, "enableColorTemperature": True,
                                               "colorTemperature": 3000.0}),
    "rect": Case("RectLight", {"intensity": 10.0, "width": 0.8, "height": 0.4}),
    "rect normalize": Case("RectLight", {"intensity": 10.0, "width": 0.8, "height": 0.4, "normalize": True}),
    "disk": Case("DiskLight", {"intensity": 10.0, "radius": 0.3}),
    "cylinder": Case("CylinderLight", {"intensity": 10.0, "radius": 0.1, "length": 0.8}),
    "cone": Case("SphereLight", {"intensity": 20.0, "radius": 0.05, "shaping:cone:angle": 30.0},
                 treat_as_point=True, shaping=True),
    "cone softness": Case("SphereLight", {"intensity": 20.0, "radius": 0.05, "shaping:cone:angle": 30.0,
                                          "shaping:cone:softness": 0.5}, treat_as_point=True, shaping=True),
    "focus": Case("SphereLight", {"intensity": 20.0, "radius": 0.05, "shaping:focus": 4.0},
                  treat_as_point=True, shaping=True),
    "dome": Case("DomeLight", {"intensity": 0.5}),
    # the same dome with its default colour authored: Blender's importer writes the colour only when authored
    "dome color authored": Case("DomeLight", {"intensity": 0.5, "color": (1.0, 1.0, 1.0)}),
    "dome textured": Case("DomeLight", {"intensity": 0.5}, dome_texture=True),
}

_TYPES = {"intensity": "Float", "exposure": "Float", "radius": "Float", "width": "Float", "height": "Float",
          "length": "Float", "angle": "Float", "colorTemperature": "Float", "normalize": "Bool",
          "enableColorTemperature": "Bool", "color": "Color3f", "shaping:cone:angle": "Float",
          "shaping:cone:softness": "Float", "shaping:focus": "Float"}


def _dome_texture(path: str) -> None:
    """A 32 x 16 lat-long PNG (sRGB, as both the reference and Blender decode it): a sky brighter towards
    the zenith.  PNG, not EXR: the reference decodes Pillow's formats only (docs/model.md §6 "Textures")."""
    import numpy as np
    from ..mitsuba.render import write_image
    v = (np.arange(16) + 0.5) / 16.0
    sky = np.clip(np.cos(v * np.pi), 0.0, None)[:, None, None] * np.array([0.6, 0.8, 1.0]) + 0.2
    write_image(path, np.broadcast_to(sky, (16, 32, 3)).astype(np.float32))


def write_case(name: str, directory: str) -> str:
    """Write the case ``name`` of :data:`CASES` as ``directory/<name>.usda`` (spaces as ``_``); returns the path."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade, Vt
    case = CASES[name]
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, name.replace(" ", "_").replace("(", "").replace(")", "") + ".usda")
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    floor.CreatePointsAttr(Vt.Vec3fArray([(-2, 0, 2), (2, 0, 2), (2, 0, -2), (-2, 0, -2)]))
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    floor.CreateSubdivisionSchemeAttr("none")
    mat = UsdShade.Material.Define(stage, "/World/Looks/Lambert")
    sh = UsdShade.Shader.Define(stage, "/World/Looks/Lambert/Surface")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(ALBEDO, ALBEDO, ALBEDO))
    sh.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    sh.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
    sh.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(1.0)
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(floor.GetPrim()).Bind(mat)
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(20.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(27.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    cx = UsdGeom.XformCommonAPI(cam)
    cx.SetTranslate(Gf.Vec3d(0, CAMERA_HEIGHT, 0))
    cx.SetRotate(Gf.Vec3f(-90, 0, 0))
    light_path = "/World/Light"
    light = getattr(UsdLux, case.light).Define(stage, light_path)
    prim = light.GetPrim()
    if case.shaping:
        UsdLux.ShapingAPI.Apply(prim)
    for k, v in case.inputs.items():
        prim.CreateAttribute(f"inputs:{k}", getattr(Sdf.ValueTypeNames, _TYPES[k])).Set(
            Gf.Vec3f(*v) if isinstance(v, tuple) else v)
    if case.treat_as_point:
        prim.CreateAttribute("treatAsPoint", Sdf.ValueTypeNames.Bool).Set(True)
    if case.dome_texture:
        tex = os.path.splitext(path)[0] + "_sky.png"
        _dome_texture(tex)
        prim.CreateAttribute("inputs:texture:file", Sdf.ValueTypeNames.Asset).Set(os.path.basename(tex))
        prim.CreateAttribute("inputs:texture:format", Sdf.ValueTypeNames.Token).Set("latlong")
    if case.light != "DomeLight":
        lx = UsdGeom.XformCommonAPI(prim)
        lx.SetTranslate(Gf.Vec3d(*case.translate))
        lx.SetRotate(Gf.Vec3f(*case.rotate))
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateCameraRel().SetTargets([cam.GetPath()])
    settings.CreateResolutionAttr(Gf.Vec2i(WIDTH, HEIGHT))
    settings.GetPrim().CreateAttribute("phong:mode", Sdf.ValueTypeNames.Token).Set("physical")
    stage.GetRootLayer().Save()
    return path
