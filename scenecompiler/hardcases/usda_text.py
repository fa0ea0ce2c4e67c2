"""USD text of the hard cases: snippets (lights, shapes, looks, cameras) and :func:`usda`, the whole
layer of one :class:`.spec.Case` with its property, tolerance and guard in ``customLayerData``."""
from __future__ import annotations

import math
import textwrap

from .spec import Case


def _f(x: float) -> str:
    if isinstance(x, bool):
        return "1" if x else "0"
    x = float(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def _v(t) -> str:
    return "(" + ", ".join(_f(x) for x in t) + ")"


def _norm(v):
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def frame(minus_z, pos=(0.0, 0.0, 0.0)) -> str:
    """``xformOp:transform`` whose local -Z axis is ``minus_z`` (a light's shine / a camera's view)."""
    z = _norm(tuple(-x for x in minus_z))
    helper = (0.0, 1.0, 0.0) if abs(z[1]) < 0.9 else (1.0, 0.0, 0.0)
    x = _norm(_cross(helper, z))
    y = _cross(z, x)
    rows = (x + (0.0,), y + (0.0,), z + (0.0,), tuple(pos) + (1.0,))
    return (f"matrix4d xformOp:transform = ({', '.join(_v(r) for r in rows)})\n"
            f'uniform token[] xformOpOrder = ["xformOp:transform"]')


def _indent(s: str, n: int = 8) -> str:
    return textwrap.indent(textwrap.dedent(s).strip("\n"), " " * n)


def material(name="M", kd=(0.5, 0.5, 0.5), ka=None, ks=(0.0, 0.0, 0.0), n=32.0, lobe="phong") -> str:
    ka_line = f"\n            color3f inputs:ambientColor = {_v(ka)}" if ka is not None else ""
    return f'''
        def Material "{name}"
        {{
            token outputs:surface.connect = </World/Looks/{name}/Phong.outputs:surface>
            def Shader "Phong"
            {{
                uniform token info:id = "PhongSurface"
                color3f inputs:diffuseColor = {_v(kd)}{ka_line}
                color3f inputs:specularColor = {_v(ks)}
                float inputs:shininess = {_f(n)}
                token inputs:lobe = "{lobe}"
                token outputs:surface
            }}
        }}'''


def looks(*mats: str) -> str:
    return "    def Scope \"Looks\"\n    {" + "".join(mats) + "\n    }\n"


def plane(name="Floor", mat="M", size=10.0) -> str:
    """UsdGeom.Plane z = 0, normal +Z (a Mitsuba rectangle: exact hit points on the pixel grid)."""
    return f'''    def Plane "{name}" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        double width = {_f(size)}
        double length = {_f(size)}
        uniform token axis = "Z"
        rel material:binding = </World/Looks/{mat}>
    }}
'''


def mesh(name, points, counts, indices, normals=None, interp="constant", mat="M", scheme="none",
         extra="") -> str:
    nl = ""
    if normals is not None:
        nl = f'\n        normal3f[] normals = [{", ".join(_v(n) for n in normals)}] (interpolation = "{interp}")'
    return f'''    def Mesh "{name}" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        int[] faceVertexCounts = {list(counts)}
        int[] faceVertexIndices = {list(indices)}
        point3f[] points = [{", ".join(_v(p) for p in points)}]{nl}
        uniform token subdivisionScheme = "{scheme}"{extra}
        rel material:binding = </World/Looks/{mat}>
    }}
'''


QUAD = [(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)]


def quad(name="Floor", normals=None, interp="constant", mat="M", pts=QUAD, ccw=True) -> str:
    idx = [0, 1, 2, 3] if ccw else [0, 3, 2, 1]
    return mesh(name, pts, [4], idx, normals, interp, mat)


def _phong_attrs(att=None, r=None, gl=None, ambient=None) -> str:
    s = ""
    if att is not None:
        s += f'\n        token phong:attenuation = "{att}"'
    if r is not None:
        s += f"\n        float phong:attenuationRadius = {_f(r)}"
    if gl is not None:
        s += f"\n        float3 phong:glAttenuation = {_v(gl)}"
    if ambient is not None:
        s += f"\n        color3f phong:ambientColor = {_v(ambient)}"
    return s


def point(pos, name="Light", intensity=1.0, color=(1, 1, 1), **kw) -> str:
    return f'''    def SphereLight "{name}"
    {{
        bool treatAsPoint = true
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {_f(intensity)}
        double3 xformOp:translate = {_v(pos)}
        uniform token[] xformOpOrder = ["xformOp:translate"]{_phong_attrs(**kw)}
    }}
'''


def spot(pos, axis, angle, focus=0.0, softness=0.0, name="Spot", intensity=1.0, color=(1, 1, 1), **kw) -> str:
    return f'''    def SphereLight "{name}" (
        prepend apiSchemas = ["ShapingAPI"]
    )
    {{
        bool treatAsPoint = true
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {_f(intensity)}
        float inputs:shaping:cone:angle = {_f(angle)}
        float inputs:shaping:focus = {_f(focus)}
        float inputs:shaping:cone:softness = {_f(softness)}
{_indent(frame(axis, pos))}{_phong_attrs(**kw)}
    }}
'''


def distant(travel, name="Sun", intensity=1.0, color=(1, 1, 1)) -> str:
    return f'''    def DistantLight "{name}"
    {{
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {_f(intensity)}
        float inputs:angle = 0
{_indent(frame(travel))}
    }}
'''


def dome(intensity=0.1, color=(1, 1, 1)) -> str:
    return f'''    def DomeLight "Ambient"
    {{
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {_f(intensity)}
    }}
'''


def ortho_camera(half=1.5, height=2.0, view=None, pos=None, clip=(0.001, 1000)) -> str:
    xf = ('double3 xformOp:translate = (0, 0, ' + _f(height) + ')\n'
          'uniform token[] xformOpOrder = ["xformOp:translate"]') if view is None else frame(view, pos)
    return f'''    def Camera "Cam"
    {{
        token projection = "orthographic"
        float horizontalAperture = {_f(20.0 * half)}
        float verticalAperture = {_f(20.0 * half)}
        float2 clippingRange = {_v(clip)}
{_indent(xf)}
    }}
'''


def persp_camera(pos=(0, 0, 2), view=(0, 0, -1), fov_aperture=36.0, focal=18.0, clip=(0.001, 1000)) -> str:
    return f'''    def Camera "Cam"
    {{
        float focalLength = {_f(focal)}
        float horizontalAperture = {_f(fov_aperture)}
        float verticalAperture = {_f(fov_aperture)}
        float2 clippingRange = {_v(clip)}
{_indent(frame(view, pos))}
    }}
'''


def usda(case: Case) -> str:
    cam = case.camera if case.camera is not None else ortho_camera(case.half)
    data = {"hard:property": case.prop, "hard:tolerance": case.tol.text(), "hard:guard": case.guard}
    cld = "\n".join(f'        string "{k}" = "{v}"' for k, v in data.items())
    doc = f"{case.name}: {case.prop}\nTolerance: {case.tol.text()}\nGuard: {case.guard}"
    return f'''#usda 1.0
(
    doc = """{doc}"""
    customLayerData = {{
{cld}
    }}
    defaultPrim = "World"
    metersPerUnit = {_f(case.mpu) if case.mpu >= 1e-3 else repr(case.mpu)}
    upAxis = "Z"
)

def Xform "World"
{{
{case.body.rstrip()}
{cam.rstrip()}
}}

def Scope "Render"
{{
    def RenderSettings "Settings"
    {{
        rel camera = </World/Cam>
        uniform int2 resolution = ({case.res}, {case.res})
        bool phong:localViewer = {_f(case.local)}
        bool phong:twoSided = {_f(case.two_sided)}
        bool phong:shadows = 0
        bool phong:clamp = {_f(case.clamp)}
        token phong:mode = "classic"
    }}
}}
'''
