"""UsdGeom analytic gprims (Sphere, Cube, Plane, Cylinder, Cone, Capsule) -> model shapes.

- :func:`read_gprim` -- one gprim prim -> Sphere, Rectangle or a tessellated TriangleMesh.
- :func:`sphere_mesh`, :func:`frustum_mesh`, :func:`capsule_mesh`, :func:`lathe`, :func:`disk_cap` --
  the tessellations (smooth side normals, flat caps; outward, counter-clockwise outside).

The mapping table is in :mod:`scenecompiler.usd.geometry`'s docstring.
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdGeom

from ..model import Material, Rectangle, Sphere
from .context import ReadContext
from .geometry import emit_mesh, is_similarity, untextured

#: tessellation of analytic prims that cannot stay analytic (segments around, rings along)
SEGMENTS = 64
RINGS = 32

# ---------------------------------------------------------------------------------------------
# analytic prims
# ---------------------------------------------------------------------------------------------

def _positive(ctx: ReadContext, prim: Usd.Prim, attr, name: str, *, allow_zero: bool = True) -> float:
    v = float(ctx.get(prim, attr))
    if v < 0.0 or (not allow_zero and v == 0.0):
        raise ctx.error(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v:g}", prim, attr.GetName())
    return v


def _axis_matrix(axis: str) -> np.ndarray:
    """Rotation taking the canonical +Z-axis primitive to the USD ``axis`` (a cyclic permutation)."""
    if axis == "X":
        return np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], np.float64)  # (x,y,z) -> (z,x,y)
    if axis == "Y":
        return np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], np.float64)  # (x,y,z) -> (y,z,x)
    return np.eye(3)


def lathe(profile: np.ndarray, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface of revolution about +Z of a profile of rows (r, z, nr, nz), outward normals, CCW outside."""
    K = profile.shape[0]
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    c, s = np.cos(phi), np.sin(phi)
    r, z, nr, nz = (profile[:, i][:, None] for i in range(4))
    P = np.stack([r * c, r * s, np.broadcast_to(z, (K, segments + 1))], axis=-1).reshape(-1, 3)
    N = np.stack([nr * c, nr * s, np.broadcast_to(nz, (K, segments + 1))], axis=-1).reshape(-1, 3)
    k, j = np.meshgrid(np.arange(K - 1), np.arange(segments), indexing="ij")
    a = (k * (segments + 1) + j).ravel()
    b, cc, d = a + 1, a + segments + 2, a + segments + 1
    tri = np.concatenate([np.stack([a, b, cc], 1), np.stack([a, cc, d], 1)])
    return P, tri.astype(np.int64), N


def disk_cap(radius: float, z: float, up: bool, segments: int = SEGMENTS):
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)[:-1]
    P = np.concatenate([[[0.0, 0.0, z]], np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full(segments, z)], 1)])
    j = np.arange(segments)
    a, b = 1 + j, 1 + (j + 1) % segments
    tri = np.stack([np.zeros(segments, np.int64), a, b], 1) if up else np.stack([np.zeros(segments, np.int64), b, a], 1)
    N = np.tile([0.0, 0.0, 1.0 if up else -1.0], (segments + 1, 1))
    return P, tri.astype(np.int64), N


def _merge(parts):
    Ps, Ts, Ns, off = [], [], [], 0
    for P, T, N in parts:
        Ps.append(P); Ts.append(T + off); Ns.append(N); off += P.shape[0]
    return np.concatenate(Ps), np.concatenate(Ts), np.concatenate(Ns)


def sphere_mesh(radius: float, rings: int = RINGS, segments: int = SEGMENTS):
    th = np.linspace(-math.pi / 2, math.pi / 2, rings + 1)
    prof = np.stack([radius * np.cos(th), radius * np.sin(th), np.cos(th), np.sin(th)], 1)
    return lathe(prof, segments)


def frustum_mesh(r_bottom: float, r_top: float, height: float, segments: int = SEGMENTS):
    """Cylinder/cone/frustum along +Z from -h/2 (r_bottom) to +h/2 (r_top), smooth side, flat caps."""
    h2 = height / 2.0
    n = np.array([height, r_bottom - r_top])
    n = n / (np.linalg.norm(n) or 1.0)
    prof = np.array([[r_bottom, -h2, n[0], n[1]], [r_top, h2, n[0], n[1]]])
    parts = [lathe(prof, segments)]
    if r_bottom > 0:
        parts.append(disk_cap(r_bottom, -h2, False, segments))
    if r_top > 0:
        parts.append(disk_cap(r_top, h2, True, segments))
    return _merge(parts)


def capsule_mesh(r_bottom: float, r_top: float, height: float, rings: int = RINGS // 2, segments: int = SEGMENTS):
    """Capsule along +Z: a spine of ``height`` between two hemispheres."""
    h2 = height / 2.0
    tb = np.linspace(-math.pi / 2, 0.0, rings + 1)
    tt = np.linspace(0.0, math.pi / 2, rings + 1)
    bot = np.stack([r_bottom * np.cos(tb), -h2 + r_bottom * np.sin(tb), np.cos(tb), np.sin(tb)], 1)
    top = np.stack([r_top * np.cos(tt), h2 + r_top * np.sin(tt), np.cos(tt), np.sin(tt)], 1)
    return lathe(np.concatenate([bot, top]), segments)


_CUBE_P = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
# quads (outward CCW) over the vertex numbering i = 4*(x>0) + 2*(y>0) + (z>0)
_CUBE_Q = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
_CUBE_T = np.concatenate([_CUBE_Q[:, [0, 1, 2]], _CUBE_Q[:, [0, 2, 3]]])


def read_gprim(ctx: ReadContext, prim: Usd.Prim, M: np.ndarray, material: Material, type_name: str):
    """Sphere, Cube, Plane, Cylinder(_1), Cone, Capsule(_1) -> model shapes (see the module table).

    Textures are modelled on meshes only: these prims keep the material's constant fallback (noted).
    """
    material = untextured(ctx, prim, material, f"textures are modelled on Mesh prims only, not on {type_name}")
    if type_name == "Sphere":
        g = UsdGeom.Sphere(prim)
        r = _positive(ctx, prim, g.GetRadiusAttr(), "radius")
        s = is_similarity(M[:3, :3])
        if s is not None:
            c = M[:3, 3]
            return [Sphere(str(prim.GetPath()), (float(c[0]), float(c[1]), float(c[2])), r * s, material)]
        P, T, N = sphere_mesh(r)
        return [emit_mesh(ctx, prim, M, P, T, N, material)]
    if type_name == "Cube":
        size = _positive(ctx, prim, UsdGeom.Cube(prim).GetSizeAttr(), "size")
        return [emit_mesh(ctx, prim, M, _CUBE_P * (size / 2.0), _CUBE_T, None, material)]
    if type_name == "Plane":
        g = UsdGeom.Plane(prim)
        w = _positive(ctx, prim, g.GetWidthAttr(), "width")
        l = _positive(ctx, prim, g.GetLengthAttr(), "length")
        axis = ctx.get(prim, g.GetAxisAttr())
        ex, ey, ez = np.eye(3)
        # UsdGeom.Plane: width along x (z for axis X), length along y (z for axis Y); normal = +axis.
        if axis == "X":
            u, v = ey * (l / 2), ez * (w / 2)
        elif axis == "Y":
            u, v = ez * (l / 2), ex * (w / 2)
        else:
            u, v = ex * (w / 2), ey * (l / 2)
        m3 = M[:3, :3]
        U, V = m3 @ u, m3 @ v
        if np.linalg.det(m3) < 0:  # a mirror flips u x v; swap to keep the front face
            U, V = V, U
        c = M[:3, 3]
        return [Rectangle(str(prim.GetPath()), tuple(map(float, c)), tuple(map(float, U)), tuple(map(float, V)),
                          material)]
    if type_name in ("Cylinder", "Cone", "Cylinder_1"):
        g = {"Cylinder": UsdGeom.Cylinder, "Cone": UsdGeom.Cone, "Cylinder_1": UsdGeom.Cylinder_1}[type_name](prim)
        h = _positive(ctx, prim, g.GetHeightAttr(), "height")
        if type_name == "Cylinder_1":
            rb = _positive(ctx, prim, g.GetRadiusBottomAttr(), "radiusBottom")
            rt = _positive(ctx, prim, g.GetRadiusTopAttr(), "radiusTop")
        else:
            rb = _positive(ctx, prim, g.GetRadiusAttr(), "radius")
            rt = rb if type_name == "Cylinder" else 0.0
        P, T, N = frustum_mesh(rb, rt, h)
        R = _axis_matrix(ctx.get(prim, g.GetAxisAttr()))
        return [emit_mesh(ctx, prim, M, P @ R.T, T, N @ R.T, material)]
    if type_name in ("Capsule", "Capsule_1"):
        g = UsdGeom.Capsule(prim) if type_name == "Capsule" else UsdGeom.Capsule_1(prim)
        h = _positive(ctx, prim, g.GetHeightAttr(), "height")
        if type_name == "Capsule_1":
            rb = _positive(ctx, prim, g.GetRadiusBottomAttr(), "radiusBottom")
            rt = _positive(ctx, prim, g.GetRadiusTopAttr(), "radiusTop")
        else:
            rb = rt = _positive(ctx, prim, g.GetRadiusAttr(), "radius")
        P, T, N = capsule_mesh(rb, rt, h)
        R = _axis_matrix(ctx.get(prim, g.GetAxisAttr()))
        return [emit_mesh(ctx, prim, M, P @ R.T, T, N @ R.T, material)]
    raise AssertionError(type_name)  # pragma: no cover
