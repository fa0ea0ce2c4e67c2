"""Deterministic quadrature rules over light sources (float64, numpy only).

Every rule is a tensor product of Gauss-Legendre nodes (exact for polynomials of degree 2n - 1)
in the non-periodic variable and the midpoint rule in an angle (spectrally accurate for smooth
periodic integrands), with an order ``n``: the physical reference (:mod:`.area`) evaluates each
integral at n and at 2n and reports |I_2n - I_n| as the error estimate of I_2n (docs/model.md §5).

Surface rules return local positions, local unit normals (the emitting side) and area weights dA;
direction rules return local unit directions and solid-angle weights dw (local +Z = the axis).

- :func:`rect` -- [-w/2, w/2] x [-h/2, h/2] in the XY plane, normal -Z (UsdLux: a RectLight emits
  along its -Z), n x n nodes.
- :func:`disk` -- radius R in the XY plane, normal -Z; r = R sqrt(u) so dA = R^2/2 du dphi (no
  1/r singularity), n Gauss nodes in u times 2n angles.
- :func:`cylinder` -- radius R, length l along X, outward normals, no end caps (UsdLux
  CylinderLight); n nodes along X times 2n angles, dA = R dphi dx.
- :func:`cone` -- directions within half-angle alpha of +Z: cos(theta) = 1 - u (1 - cos(alpha)),
  dw = (1 - cos(alpha)) du dphi; alpha may differ per point (a SphereLight's visible cap).
- :func:`hemisphere` -- cosine-weighted directions about +Z: sin^2(theta) = u, so
  cos(theta) dw = 1/2 du dphi; the weight returned is dw itself (the caller multiplies cos).
"""
from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["gauss_legendre", "rect", "disk", "cylinder", "cone", "hemisphere"]


@functools.lru_cache(maxsize=64)
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the n-point Gauss-Legendre rule on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (x + 1.0), 0.5 * w


def _angles(m: int) -> tuple[np.ndarray, float]:
    return (np.arange(m) + 0.5) * (2.0 * math.pi / m), 2.0 * math.pi / m


def rect(width: float, height: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u, wu = gauss_legendre(n)
    xs, ys = (u - 0.5) * width, (u - 0.5) * height
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    W = np.outer(wu * width, wu * height)
    pos = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=-1)
    nrm = np.broadcast_to(np.array([0.0, 0.0, -1.0]), pos.shape)
    return pos, nrm, W.ravel()


def disk(radius: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u, wu = gauss_legendre(n)
    phi, dphi = _angles(2 * n)
    U, PH = np.meshgrid(u, phi, indexing="ij")
    r = radius * np.sqrt(U)
    pos = np.stack([(r * np.cos(PH)).ravel(), (r * np.sin(PH)).ravel(), np.zeros(U.size)], axis=-1)
    nrm = np.broadcast_to(np.array([0.0, 0.0, -1.0]), pos.shape)
    W = np.broadcast_to((wu * 0.5 * radius * radius)[:, None] * dphi, U.shape)
    return pos, nrm, W.ravel()


def cylinder(radius: float, length: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u, wu = gauss_legendre(n)
    phi, dphi = _angles(2 * n)
    U, PH = np.meshgrid(u, phi, indexing="ij")
    c, s = np.cos(PH).ravel(), np.sin(PH).ravel()
    pos = np.stack([((U - 0.5) * length).ravel(), radius * c, radius * s], axis=-1)
    nrm = np.stack([np.zeros(c.size), c, s], axis=-1)
    W = np.broadcast_to((wu * length)[:, None] * (radius * dphi), U.shape)
    return pos, nrm, W.ravel()


def cone(one_minus_cos_alpha: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions (K, M, 3) and weights (K, M) for K cones given by 1 - cos(alpha) (K,) (passed
    that way so tiny cones keep their precision)."""
    omc = np.asarray(one_minus_cos_alpha, np.float64).reshape(-1, 1)
    u, wu = gauss_legendre(n)
    phi, dphi = _angles(2 * n)
    U, PH = np.meshgrid(u, phi, indexing="ij")
    U, PH = U.ravel()[None, :], PH.ravel()[None, :]
    one_minus_ct = U * omc                                  # 1 - cos(theta)
    ct = 1.0 - one_minus_ct
    st = np.sqrt(np.maximum(0.0, one_minus_ct * (1.0 + ct)))
    d = np.stack([st * np.cos(PH), st * np.sin(PH), np.broadcast_to(ct, st.shape)], axis=-1)
    W = np.broadcast_to(np.outer(wu, np.full(2 * n, dphi)).ravel()[None, :], st.shape) * omc
    return d, W


def hemisphere(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions (M, 3) about +Z and solid-angle weights (M,) of the cosine-weighted rule."""
    u, wu = gauss_legendre(n)
    phi, dphi = _angles(2 * n)
    U, PH = np.meshgrid(u, phi, indexing="ij")
    st = np.sqrt(U).ravel()
    ct = np.sqrt(1.0 - U).ravel()
    d = np.stack([st * np.cos(PH.ravel()), st * np.sin(PH.ravel()), ct], axis=-1)
    # cos(theta) dw = 1/2 du dphi  ->  dw = du dphi / (2 cos(theta))
    W = (np.outer(wu, np.full(2 * n, dphi)).ravel()) / (2.0 * np.maximum(ct, 1e-300))
    return d, W
