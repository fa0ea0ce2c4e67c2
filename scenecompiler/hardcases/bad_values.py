"""NaN / Inf in USD attributes: edits of one valid base scene that the reader must refuse with a
SceneError naming prim and attribute (docs/model.md §7)."""
from __future__ import annotations

from .cases import LIT, MAT_N
from .spec import Case
from .usda_text import persp_camera, quad, usda

#: (name, prim path, attribute, text to find in the base scene, replacement)
BAD_VALUES: list[tuple[str, str, str, str, str]] = [
    ("intensity_nan", "/World/Light", "inputs:intensity", "float inputs:intensity = 1", "float inputs:intensity = nan"),
    ("intensity_inf", "/World/Light", "inputs:intensity", "float inputs:intensity = 1", "float inputs:intensity = inf"),
    ("color_nan", "/World/Light", "inputs:color", "color3f inputs:color = (1, 1, 1)",
     "color3f inputs:color = (1, nan, 1)"),
    ("exposure_inf", "/World/Light", "inputs:exposure", "float inputs:intensity = 1",
     "float inputs:intensity = 1\n        float inputs:exposure = inf"),
    ("translate_nan", "/World/Light", "xformOp:translate", "double3 xformOp:translate = (0.4, 0.2, 1)",
     "double3 xformOp:translate = (0.4, nan, 1)"),
    ("points_inf", "/World/Floor", "points", "point3f[] points = [(-5, -5, 0)",
     "point3f[] points = [(-5, -inf, 0)"),
    ("normals_nan", "/World/Floor", "normals", "normal3f[] normals = [(0, 0, 1)]",
     "normal3f[] normals = [(0, nan, 1)]"),
    ("shininess_inf", "/World/Looks/M/Phong", "inputs:shininess", "float inputs:shininess = 8",
     "float inputs:shininess = inf"),
    ("diffuse_nan", "/World/Looks/M/Phong", "inputs:diffuseColor", "color3f inputs:diffuseColor = (0.6, 0.5, 0.4)",
     "color3f inputs:diffuseColor = (nan, 0.5, 0.4)"),
    ("radius_nan", "/World/Light", "phong:attenuationRadius", "float inputs:intensity = 1",
     'float inputs:intensity = 1\n        token phong:attenuation = "linear"\n'
     "        float phong:attenuationRadius = nan"),
    ("gl_inf", "/World/Light", "phong:glAttenuation", "float inputs:intensity = 1",
     'float inputs:intensity = 1\n        token phong:attenuation = "gl"\n'
     "        float3 phong:glAttenuation = (1, inf, 0)"),
    ("ambient_color_nan", "/World/Light", "phong:ambientColor", "float inputs:intensity = 1",
     "float inputs:intensity = 1\n        color3f phong:ambientColor = (nan, 0, 0)"),
    ("dome_intensity_inf", "/World/Ambient", "inputs:intensity", "float inputs:intensity = 0.1",
     "float inputs:intensity = inf"),
    ("camera_focal_nan", "/World/Cam", "focalLength", "float focalLength = 18", "float focalLength = nan"),
    ("camera_clip_inf", "/World/Cam", "clippingRange", "float2 clippingRange = (0.001, 1000)",
     "float2 clippingRange = (0.001, inf)"),
]


def bad_base() -> str:
    """A valid scene the BAD_VALUES edits break (one edit each)."""
    c = Case("bad_base", "valid base for the NaN/Inf cases", LIT + quad(normals=[(0, 0, 1)]) + MAT_N,
             camera=persp_camera())
    return usda(c)
