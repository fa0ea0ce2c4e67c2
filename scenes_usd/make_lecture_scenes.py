"""Writes the lecture's figures as small, hand-editable USD scenes (scenes_usd/lecture/*.usda).

Run ``python scenes_usd/make_lecture_scenes.py`` to regenerate; the .usda
files are committed and meant to be read and edited by hand: each is a few
prims (a sphere or two, a floor, lights, PhongSurface materials, a camera,
and the light model on /Render/Settings, docs/model.md §4).
"""
from __future__ import annotations

import os
import textwrap

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lecture")


def _v(t) -> str:
    return "(" + ", ".join(repr(float(x)) if not float(x).is_integer() else str(int(x)) if abs(x) < 1e15 else repr(float(x)) for x in t) + ")"


def header(doc: str) -> str:
    return textwrap.dedent(f'''\
        #usda 1.0
        (
            doc = """{doc}"""
            defaultPrim = "World"
            upAxis = "Y"
            metersPerUnit = 1
        )

        ''')


def sphere(name: str, center=(0, 1, 0), radius=1.0, material: str | None = None) -> str:
    bind = f'\n        rel material:binding = </World/Looks/{material}>' if material else ""
    api = '(\n        prepend apiSchemas = ["MaterialBindingAPI"]\n    )\n    ' if material else ""
    return f'''    def Sphere "{name}" {api}{{
        double radius = {radius}
        double3 xformOp:translate = {_v(center)}
        uniform token[] xformOpOrder = ["xformOp:translate"]{bind}
    }}
'''


def floor(name="Floor", size=4.0, y=0.0, material="Grey", center=(0, 0)) -> str:
    x0, z0 = center
    s = size
    pts = [(x0 - s, y, z0 + s), (x0 + s, y, z0 + s), (x0 + s, y, z0 - s), (x0 - s, y, z0 - s)]
    return f'''    def Mesh "{name}" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [{", ".join(_v(p) for p in pts)}]
        normal3f[] normals = [(0, 1, 0)] (interpolation = "constant")
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/{material}>
    }}
'''


def point_light(name: str, pos, color=(1, 1, 1), intensity=1.0, extra: str = "", api: str = "") -> str:
    api_s = f' (\n        prepend apiSchemas = [{api}]\n    )\n   ' if api else ""
    return f'''    def SphereLight "{name}"{api_s} {{
        bool treatAsPoint = true
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {intensity}
        double3 xformOp:translate = {_v(pos)}
        uniform token[] xformOpOrder = ["xformOp:translate"]{extra}
    }}
'''


def distant_light(name: str, rotate=(-45, 30, 0), color=(1, 1, 1), intensity=1.0) -> str:
    return f'''    def DistantLight "{name}"
    {{
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {intensity}
        float inputs:angle = 0  # an ideal directional light: illuminance E = intensity (docs/model.md §4.2)
        float3 xformOp:rotateXYZ = {_v(rotate)}
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }}
'''


def dome(intensity=0.15, color=(1, 1, 1)) -> str:
    return f'''    def DomeLight "Ambient"
    {{
        color3f inputs:color = {_v(color)}
        float inputs:intensity = {intensity}
    }}
'''


def camera(pos=(0, 2.2, 7), rotate=(-10, 0, 0), focal=35, projection: str | None = None, aperture=(36, 27)) -> str:
    proj = f'\n        token projection = "{projection}"' if projection else ""
    return f'''    def Camera "Camera"
    {{
        float focalLength = {focal}
        float horizontalAperture = {aperture[0]}
        float verticalAperture = {aperture[1]}
        float2 clippingRange = (0.1, 100){proj}
        double3 xformOp:translate = {_v(pos)}
        float3 xformOp:rotateXYZ = {_v(rotate)}
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }}
'''


def phong(name: str, kd=(0.6, 0.6, 0.6), ka=None, ks=None, n=None, e=None, lobe=None) -> str:
    lines = []
    if ka is not None:
        lines.append(f"color3f inputs:ambientColor = {_v(ka)}")
    lines.append(f"color3f inputs:diffuseColor = {_v(kd)}")
    if ks is not None:
        lines.append(f"color3f inputs:specularColor = {_v(ks)}")
    if n is not None:
        lines.append(f"float inputs:shininess = {n}")
    if e is not None:
        lines.append(f"color3f inputs:emissiveColor = {_v(e)}")
    if lobe is not None:
        lines.append(f'token inputs:lobe = "{lobe}"')
    body = "\n".join("                " + l for l in lines)
    return f'''        def Material "{name}"
        {{
            token outputs:surface.connect = </World/Looks/{name}/Phong.outputs:surface>
            def Shader "Phong"
            {{
                uniform token info:id = "PhongSurface"
{body}
                token outputs:surface
            }}
        }}
'''


def looks(*materials: str) -> str:
    return '    def Scope "Looks"\n    {\n' + "".join(materials) + "    }\n"


def settings(res=(240, 180), local_viewer=True, two_sided=False, shadows=False, clamp=True, mode="classic") -> str:
    b = lambda x: "true" if x else "false"
    return f'''
def Scope "Render"
{{
    def RenderSettings "Settings"
    {{
        rel camera = </World/Camera>
        uniform int2 resolution = {_v(res)}
        bool phong:localViewer = {b(local_viewer)}
        bool phong:twoSided = {b(two_sided)}
        bool phong:shadows = {b(shadows)}
        bool phong:clamp = {b(clamp)}
        token phong:mode = "{mode}"
    }}
}}
'''


def world(*children: str) -> str:
    return 'def Xform "World"\n{\n' + "\n".join(children) + "}\n"


RED = dict(kd=(0.8, 0.1, 0.1), ka=(0.8, 0.1, 0.1))
KEY = (3, 5, 4)

SCENES: dict[str, str] = {}

SCENES["01_ambient_only"] = header("Ambient only: I = ka*A (lecture: 'Ambient Light'). No other light.") + world(
    sphere("Ball", material="Red"), floor(), dome(0.6), camera(),
    looks(phong("Red", **RED), phong("Grey", kd=(0.6, 0.6, 0.6)))) + settings()

SCENES["02_diffuse_point"] = header("Ambient + diffuse with a point light: I = ka*A + C*kd*(L.N) (lecture: 'Total Illumination').") + world(
    sphere("Ball", material="Red"), floor(), point_light("Key", KEY), dome(0.15), camera(),
    looks(phong("Red", **RED), phong("Grey"))) + settings()

SCENES["03_diffuse_directional"] = header("Ambient + diffuse with a directional light: the infinite-distance case, L is constant.") + world(
    sphere("Ball", material="Red"), floor(), distant_light("Sun", rotate=(-50, 35, 0)), dome(0.15), camera(),
    looks(phong("Red", **RED), phong("Grey"))) + settings()

for n in (5, 50, 500):
    SCENES[f"04_specular_n{n}"] = header(f"The specular series: the same sphere with n = {n}, I = ka*A + C*(kd*(L.N) + ks*max(0,R.E)^n).") + world(
        sphere("Ball", material="Shiny"), floor(), point_light("Key", KEY), dome(0.1), camera(),
        looks(phong("Shiny", kd=(0.6, 0.1, 0.1), ka=(0.6, 0.1, 0.1), ks=(0.4, 0.4, 0.4), n=n), phong("Grey"))) + settings()

SCENES["05_multiple_lights"] = header("Multiple lights: one ambient term, additive diffuse and specular contributions of three coloured lights.") + world(
    sphere("Ball", material="White"), floor(),
    point_light("Red", (-4, 4, 3), color=(1, 0.2, 0.2), intensity=0.6),
    point_light("Green", (0, 6, 4), color=(0.2, 1, 0.2), intensity=0.6),
    point_light("Blue", (4, 4, 3), color=(0.2, 0.2, 1), intensity=0.6),
    dome(0.1), camera(),
    looks(phong("White", kd=(0.7, 0.7, 0.7), ks=(0.3, 0.3, 0.3), n=40), phong("Grey"))) + settings()

_att = []
for i, (mode, x) in enumerate((("linear", -4.5), ("quadratic", -1.5), ("smooth", 1.5), ("gaussian", 4.5))):
    _att.append(floor(f"Tile_{mode}", size=1.4, center=(x, 0), material="Grey"))
    _att.append(point_light(f"Light_{mode}", (x, 1.0, 0), intensity=1.0,
                            extra=f'\n        token phong:attenuation = "{mode}"\n        float phong:attenuationRadius = 1.8'))
SCENES["06_attenuation_four"] = header("The four attenuation functions side by side (left to right: linear, quadratic, smooth, gaussian), r = 1.8, each light 1 above its tile.") + world(
    *_att, camera(pos=(0, 9.5, 8.5), rotate=(-48, 0, 0), focal=28), looks(phong("Grey", kd=(0.9, 0.9, 0.9)))) + settings(res=(320, 180))

SCENES["07_attenuation_gl"] = header("OpenGL attenuation 1/(kc + kl*d + kq*d^2) with kc = 1, kl = 0.2, kq = 0.05.") + world(
    sphere("Ball", material="Red"), floor(size=6),
    point_light("Key", (0, 2.5, 2), intensity=1.5, extra='\n        token phong:attenuation = "gl"\n        float3 phong:glAttenuation = (1, 0.2, 0.05)'),
    dome(0.05), camera(), looks(phong("Red", **RED), phong("Grey"))) + settings()

SCENES["08_spot"] = header("A spot light: cone half-angle 25 degrees and exponent 8 (spot = (-L.A)^alpha inside the cone, 0 outside).") + world(
    floor(size=5),
    f'''    def SphereLight "Spot" (
        prepend apiSchemas = ["ShapingAPI"]
    )
    {{
        bool treatAsPoint = true
        color3f inputs:color = (1, 1, 0.9)
        float inputs:intensity = 1
        float inputs:shaping:cone:angle = 25
        float inputs:shaping:focus = 8
        float inputs:shaping:cone:softness = 0
        double3 xformOp:translate = (0, 4, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }}
''', dome(0.05), camera(pos=(0, 5, 7), rotate=(-35, 0, 0)), looks(phong("Grey", kd=(0.8, 0.8, 0.8)))) + settings()


def _bowl() -> str:
    """An open hemisphere (a bowl, opening toward +Z) as a mesh with smooth normals pointing outward."""
    import math
    rings, segs = 8, 24
    pts, nrm = [], []
    for i in range(rings + 1):
        th = (math.pi / 2) * i / rings  # 0 at the pole (back), pi/2 at the rim
        for j in range(segs):
            ph = 2 * math.pi * j / segs
            n = (math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), -math.cos(th))
            pts.append(tuple(round(1.5 * c, 6) for c in n)); nrm.append(tuple(round(c, 6) for c in n))
    counts, idx = [], []
    for i in range(rings):
        for j in range(segs):
            a, b = i * segs + j, i * segs + (j + 1) % segs
            c, d = (i + 1) * segs + (j + 1) % segs, (i + 1) * segs + j
            counts.append(4); idx += [a, d, c, b]
    return f'''    def Mesh "Bowl" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        int[] faceVertexCounts = {counts}
        int[] faceVertexIndices = {idx}
        point3f[] points = [{", ".join(_v(p) for p in pts)}]
        normal3f[] normals = [{", ".join(_v(p) for p in nrm)}] (interpolation = "vertex")
        uniform token subdivisionScheme = "none"
        double3 xformOp:translate = (0, 1.5, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        rel material:binding = </World/Looks/Orange>
    }}
'''


for sided in ("one", "two"):
    SCENES[f"09_open_surface_{sided}_sided"] = header(
        f"{sided.capitalize()}-sided lighting of an open surface (a bowl) seen partly from behind: the light is in front of its "
        "outside; one-sided back faces get only ambient, two-sided ones are lit with the flipped normal.") + world(
        _bowl(), point_light("Key", (0, 3, -5), intensity=1.0), dome(0.1),
        camera(pos=(2.5, 2.5, 6), rotate=(-12, 20, 0)),
        looks(phong("Orange", kd=(0.9, 0.5, 0.1), ka=(0.9, 0.5, 0.1), ks=(0.3, 0.3, 0.3), n=30))) + settings(two_sided=(sided == "two"))

for viewer in ("local", "infinite"):
    SCENES[f"10_viewer_{viewer}"] = header(
        f"{viewer.capitalize()} viewer: E = {'normalize(eye - p)' if viewer == 'local' else 'minus the viewing direction, constant'}; "
        "the highlights on the floor move.") + world(
        sphere("Left", center=(-1.6, 1, 0), material="Shiny"), sphere("Right", center=(1.6, 1, 0), material="Shiny"),
        floor(material="ShinyFloor"), point_light("Key", (0, 4, 2)), dome(0.1), camera(pos=(0, 3, 6.5), rotate=(-20, 0, 0), focal=24),
        looks(phong("Shiny", kd=(0.2, 0.3, 0.7), ks=(0.6, 0.6, 0.6), n=60),
              phong("ShinyFloor", kd=(0.4, 0.4, 0.4), ks=(0.5, 0.5, 0.5), n=20))) + settings(local_viewer=(viewer == "local"))

SCENES["11_opengl_example"] = header(
    "The lecture's OpenGL example: light at (0, -10, 0, 1) with ambient 0.1, diffuse 0.9, specular 1; material ambient and diffuse red, "
    "specular white, shininess 50; LOCAL_VIEWER on, TWO_SIDE off; Blinn lobe (N.H)^n as OpenGL computes it. "
    "The global ambient is OpenGL's default GL_LIGHT_MODEL_AMBIENT (0.2, 0.2, 0.2).") + world(
    sphere("Ball", center=(0, 0, 0), radius=2, material="RedGL"),
    '''    def SphereLight "Light0"
    {
        bool treatAsPoint = true
        color3f inputs:color = (1, 1, 1)
        float inputs:intensity = 1
        color3f phong:ambientColor = (0.1, 0.1, 0.1)
        color3f phong:diffuseColor = (0.9, 0.9, 0.9)
        color3f phong:specularColor = (1, 1, 1)
        double3 xformOp:translate = (0, -10, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
''', dome(0.2), camera(pos=(0, -4, 7), rotate=(30, 0, 0)),
    looks(phong("RedGL", ka=(1, 0, 0), kd=(1, 0, 0), ks=(1, 1, 1), n=50, lobe="blinn"))) + settings()

SCENES["12_preview_surface"] = header("A Phong material made from a UsdPreviewSurface (specular workflow): kd = diffuseColor, ks = specularColor, n = 2/roughness^4 - 2, Phong lobe.") + world(
    '''    def Sphere "Ball" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        double radius = 1
        double3 xformOp:translate = (0, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        rel material:binding = </World/Looks/Preview>
    }
''', floor(material="PreviewFloor"), point_light("Key", KEY), dome(0.1), camera(),
    '''    def Scope "Looks"
    {
        def Material "Preview"
        {
            token outputs:surface.connect = </World/Looks/Preview/Surface.outputs:surface>
            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.1, 0.4, 0.8)
                int inputs:useSpecularWorkflow = 1
                color3f inputs:specularColor = (0.4, 0.4, 0.4)
                float inputs:roughness = 0.35
                token outputs:surface
            }
        }
        def Material "PreviewFloor"
        {
            token outputs:surface.connect = </World/Looks/PreviewFloor/Surface.outputs:surface>
            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.5, 0.5, 0.45)
                float inputs:roughness = 1
                float inputs:metallic = 0
                float inputs:ior = 1.5
                token outputs:surface
            }
        }
    }
''') + settings()

SCENES["13_display_color"] = header("Objects with only displayColor: it becomes kd (and ka, docs/model.md §4); everything else takes the PhongSurface defaults.") + world(
    '''    def Sphere "Ball"
    {
        double radius = 1
        color3f[] primvars:displayColor = [(0.9, 0.7, 0.1)]
        double3 xformOp:translate = (-1.2, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Cube "Box"
    {
        double size = 1.4
        color3f[] primvars:displayColor = [(0.2, 0.7, 0.3)]
        double3 xformOp:translate = (1.4, 0.7, 0)
        float3 xformOp:rotateXYZ = (0, 30, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
    def Mesh "Floor"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]
        color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
        uniform token subdivisionScheme = "none"
    }
''', point_light("Key", KEY), dome(0.15), camera()) + settings()

SCENES["14_physical"] = header(
    "Physical mode (docs/model.md §3): energy-normalised Phong BSDF, a point light of radiant intensity 20 W/sr with inverse-square falloff. "
    "`scenecompiler validate --global` adds a path-traced render: what global illumination adds (light bounced off the floor and walls).") + world(
    sphere("Ball", material="Red"), floor(size=3), floor("FloorFront", size=3, center=(0, 6)),
    '''    def Mesh "Walls" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 1, 2, 3, 4, 5, 6, 7]
        point3f[] points = [(-3, 0, -3), (3, 0, -3), (3, 5, -3), (-3, 5, -3), (-3, 0, 3), (-3, 0, -3), (-3, 5, -3), (-3, 5, 3)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/Grey>
    }
''', point_light("Key", (2, 4, 3), intensity=20), camera(pos=(0, 2.2, 8), rotate=(-8, 0, 0)),
    looks(phong("Red", kd=(0.7, 0.1, 0.1), ks=(0.2, 0.2, 0.2), n=40), phong("Grey", kd=(0.7, 0.7, 0.7)))) + settings(mode="physical")


def main() -> None:
    os.makedirs(HERE, exist_ok=True)
    for name, text in SCENES.items():
        with open(os.path.join(HERE, name + ".usda"), "w") as f:
            f.write(text)
    print(f"wrote {len(SCENES)} scenes to {HERE}")


if __name__ == "__main__":
    main()
