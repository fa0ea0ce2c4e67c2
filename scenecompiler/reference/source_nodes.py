"""Quadrature nodes per extended source and the closed forms of their unoccluded irradiance
(docs/model.md §4.2, the physical reference's integrals of :mod:`.area`).

:func:`_nodes` gives, from points P, the unit directions w, the distances and the solid-angle weights
of a source's rule (:mod:`.quadrature`): surface sources over their area (dw = cos_l dA / d^2, the
emitting side only unless two-sided), the sphere over its visible cap, the cone over its directions,
the dome over the hemisphere of N.  :func:`_closed_form` is the unoccluded D = integral max(0, N.w) dw
where :mod:`.irradiance` has it exactly (the rect by Lambert's formula with horizon clipping, the sphere
and the cone, the constant dome: pi).  :func:`_to_frame` maps local directions about an axis z to
world space (the orthonormal basis of Duff et al. 2017).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..util.errors import SceneError
from . import emissive, irradiance, quadrature
from .area_sources import Source
from .light_texture import textured_rect_nodes


def _basis(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal x, y for unit z (K, 3) (Duff et al. 2017)."""
    sign = np.where(z[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z[:, 2])
    b = z[:, 0] * z[:, 1] * a
    x = np.stack([1.0 + sign * z[:, 0] ** 2 * a, sign * b, -sign * z[:, 0]], axis=-1)
    y = np.stack([b, sign + z[:, 1] ** 2 * a, -z[:, 1]], axis=-1)
    return x, y


def _to_frame(local: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Local directions (K, M, 3) or (M, 3) about per-point axes z (K, 3) -> world (K, M, 3)."""
    x, y = _basis(z)
    if local.ndim == 2:
        local = local[None]
    return (local[..., 0:1] * x[:, None] + local[..., 1:2] * y[:, None] + local[..., 2:3] * z[:, None])


def _nodes(s: Source, P: np.ndarray, N: np.ndarray, order: int):
    """(w (K, M, 3) unit directions from P, dist (K, M) to the source, weight (K, M) in solid angle
    including the emitting-side test)."""
    k = P.shape[0]
    if s.kind == "mesh":
        return emissive.mesh_nodes(s, P, order)
    if s.kind in ("rect", "disk", "cylinder"):
        if s.kind == "rect":
            pos, nrm, dA = (quadrature.rect(s.width, s.height, order) if s.texture is None else
                            textured_rect_nodes(s.texture, s.width, s.height, order))
        elif s.kind == "disk":
            pos, nrm, dA = quadrature.disk(s.radius, order)
        else:
            pos, nrm, dA = quadrature.cylinder(s.radius, s.length, order)
        R = s.frame[:3, :3]
        Y = pos @ R.T + s.center
        NY = nrm @ R.T
        v = Y[None, :, :] - P[:, None, :]
        dist = np.sqrt(np.einsum("kmi,kmi->km", v, v))
        w = v / np.maximum(dist, 1e-300)[..., None]
        cos_l = -np.einsum("kmi,mi->km", w, NY)
        cos_l = np.abs(cos_l) if s.two_sided else cos_l
        wgt = np.where(cos_l > 0, cos_l * dA[None, :] / np.maximum(dist * dist, 1e-300), 0.0)
        return w, dist, wgt
    if s.kind == "sphere":
        dc = s.center[None, :] - P
        dcen = np.sqrt(np.einsum("ki,ki->k", dc, dc))
        outside = dcen > s.radius
        de = np.where(outside, dcen, 1.0)
        s2 = np.where(outside, (s.radius / de) ** 2, 0.0)
        omc = s2 / (1.0 + np.sqrt(1.0 - s2))               # 1 - cos(alpha), no cancellation
        z = dc / de[:, None]
        local, dw = quadrature.cone(omc, order)
        w = _to_frame(local, z)
        b = np.einsum("kmi,ki->km", w, dc)
        disc = np.maximum(b * b - (de * de - s.radius ** 2)[:, None], 0.0)
        dist = b - np.sqrt(disc)
        return w, dist, np.where(outside[:, None], dw, 0.0)
    if s.kind == "cone":
        omc = 2.0 * math.sin(s.half_angle / 2.0) ** 2
        local, dw = quadrature.cone(np.full(k, omc), order)
        w = _to_frame(local, np.broadcast_to(s.toward, (k, 3)).copy())
        return w, np.full(w.shape[:2], np.inf), dw
    if s.kind == "dome":
        local, dw = quadrature.hemisphere(order)
        w = _to_frame(local, N)
        return w, np.full(w.shape[:2], np.inf), np.broadcast_to(dw[None, :], w.shape[:2])
    raise SceneError(f"unknown source kind {s.kind!r}", prim=s.prim_path)


def _closed_form(s: Source, P: np.ndarray, N: np.ndarray, order: Optional[int] = None) -> Optional[np.ndarray]:
    """Unoccluded D (K,) where :mod:`.irradiance` has it exactly, else None (also for shaped sources);
    ``order``: a mesh's varying-normal triangles as closed form plus a quadrature of that order
    (:func:`.emissive.mesh_closed_form`)."""
    if s.shaped or s.texture is not None:
        return None
    if s.kind == "mesh":
        return emissive.mesh_closed_form(s, P, N, order)
    if s.kind == "rect":
        c, ex, ey = s.center, s.axis(0) * s.width / 2.0, s.axis(1) * s.height / 2.0
        V = np.array([c - ex - ey, c + ex - ey, c + ex + ey, c - ex + ey])
        lit = (P - c) @ (-s.axis(2)) > 0                    # the emitting side (the light's -Z)
        return np.where(lit, irradiance.polygon(P, N, V), 0.0)
    if s.kind == "sphere":
        dc = s.center[None, :] - P
        dcen = np.sqrt(np.einsum("ki,ki->k", dc, dc))
        outside = dcen > s.radius
        de = np.where(outside, dcen, 1.0)
        alpha = np.arcsin(np.clip(np.where(outside, s.radius / de, 0.0), 0.0, 1.0))
        cb = np.einsum("ki,ki->k", dc, N) / de
        return np.where(outside, irradiance.cone(cb, alpha), 0.0)
    if s.kind == "cone":
        return irradiance.cone(N @ s.toward, np.full(P.shape[0], s.half_angle))
    if s.kind == "dome" and s.env is None:
        return np.full(P.shape[0], math.pi)
    return None
