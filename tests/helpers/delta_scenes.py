"""Random scenes of many delta lights over a floor and spheres (physical mode), written as usda text.

Each scene: a 20 x 20 m floor (y = 0), 9 spheres on and above it, and ``lights`` point or spot
lights (SphereLight with treatAsPoint; spots with ShapingAPI about the light's -Z): a share of
them inside a sphere, a share within a few millimetres outside a sphere's surface, a share a few
millimetres above the floor, the rest anywhere over the floor.  Used by the delta-light regression
tests (tests/validation/test_delta_many.py).
"""
from __future__ import annotations

import numpy as np

__all__ = ["delta_scene_usda", "spheres"]


def spheres(rng: np.random.Generator, count: int = 9) -> list[tuple[np.ndarray, float]]:
    """(centre, radius) of ``count`` spheres over the floor, some resting on it, some floating."""
    out = []
    for i in range(count):
        r = float(rng.uniform(0.3, 1.2))
        x, z = rng.uniform(-6, 6, 2)
        y = r if i % 2 == 0 else r + float(rng.uniform(0.2, 2.0))
        out.append((np.array([x, y, z]), r))
    return out


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _light_positions(rng: np.random.Generator, balls, n: int) -> list[tuple[str, np.ndarray]]:
    """(where, position) of n lights: 'inside', 'outside' (1-5 mm off a sphere), 'floor' (1-5 mm
    above it) and 'free' (anywhere over the floor, outside every sphere)."""
    out = []
    for i in range(n):
        c, r = balls[int(rng.integers(len(balls)))]
        k = i % 8
        if k == 0:
            out.append(("inside", c + _unit(rng) * r * float(rng.uniform(0.0, 0.95))))
        elif k == 1:
            out.append(("outside", c + _unit(rng) * (r + float(rng.uniform(1e-3, 5e-3)))))
        elif k == 2:
            out.append(("floor", np.array([rng.uniform(-8, 8), rng.uniform(1e-3, 5e-3), rng.uniform(-8, 8)])))
        else:
            while True:
                p = np.array([rng.uniform(-8, 8), rng.uniform(0.05, 5.0), rng.uniform(-8, 8)])
                if all(np.linalg.norm(p - cc) > rr + 0.05 for cc, rr in balls):
                    break
            out.append(("free", p))
    return out


def delta_scene_usda(seed: int, lights: int = 512, width: int = 48, height: int = 32,
                     spots: float = 0.5, intensity: float = 0.4, only: str | None = None) -> str:
    """The usda text of one random scene (module docstring), physical mode, ``width`` x ``height``;
    ``only``: the first ``lights`` lights of that placement ('inside', 'outside', 'floor', 'free') of
    8 x ``lights`` placed."""
    rng = np.random.default_rng(seed)
    balls = spheres(rng)
    h = 10.0
    parts = [f'''    def Mesh "Floor" {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({-h}, 0, {h}), ({h}, 0, {h}), ({h}, 0, {-h}), ({-h}, 0, {-h})]
        normal3f[] normals = [(0, 1, 0)] (interpolation = "constant")
        uniform token subdivisionScheme = "none"
        color3f[] primvars:displayColor = [(0.6, 0.6, 0.6)]
    }}''']
    for i, (c, r) in enumerate(balls):
        col = rng.uniform(0.2, 0.9, 3)
        parts.append(f'''    def Sphere "Ball{i}" {{
        double radius = {r:.17g}
        color3f[] primvars:displayColor = [({col[0]:.3f}, {col[1]:.3f}, {col[2]:.3f})]
        double3 xformOp:translate = ({c[0]:.17g}, {c[1]:.17g}, {c[2]:.17g})
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}''')
    placed = _light_positions(rng, balls, lights * 8 if only else lights)
    if only:
        placed = [w_p for w_p in placed if w_p[0] == only][:lights]
    for i, (where, p) in enumerate(placed):
        col = rng.uniform(0.3, 1.0, 3)
        spot = rng.uniform() < spots
        api = ' (prepend apiSchemas = ["ShapingAPI"])' if spot else ""
        body = [f"bool treatAsPoint = true", f"float inputs:intensity = {intensity * rng.uniform(0.5, 2.0):.4f}",
                f"color3f inputs:color = ({col[0]:.3f}, {col[1]:.3f}, {col[2]:.3f})"]
        ops = ['"xformOp:translate"']
        body.append(f"double3 xformOp:translate = ({p[0]:.17g}, {p[1]:.17g}, {p[2]:.17g})")
        if spot:
            rot = rng.uniform(-180, 180, 3)
            body += [f"float inputs:shaping:cone:angle = {rng.uniform(15, 90):.2f}",
                     f"float inputs:shaping:cone:softness = {rng.uniform(0, 0.5):.3f}",
                     f"float inputs:shaping:focus = {rng.uniform(0, 3):.3f}",
                     f"float3 xformOp:rotateXYZ = ({rot[0]:.2f}, {rot[1]:.2f}, {rot[2]:.2f})"]
            ops.append('"xformOp:rotateXYZ"')
        body.append(f"uniform token[] xformOpOrder = [{', '.join(ops)}]")
        parts.append(f'    def SphereLight "L{i}_{where}"{api} {{\n        ' + "\n        ".join(body) + "\n    }")
    return f'''#usda 1.0
(
upAxis = "Y"
metersPerUnit = 1.0
)
def Xform "World" {{
{chr(10).join(parts)}
    def Camera "Camera" {{
        float2 clippingRange = (0.01, 1000)
        double3 xformOp:translate = (0, 9, 18)
        float3 xformOp:rotateXYZ = (-26, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }}
}}
def RenderSettings "Settings" {{
    rel camera = </World/Camera>
    uniform int2 resolution = ({width}, {height})
    token phong:mode = "physical"
}}
'''
