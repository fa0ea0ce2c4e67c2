"""The Phong BSDF of physical mode (docs/model.md §3), float64, as the arbiter evaluates it.

    f(wi, wo) = kd/pi + ks * c_n * lobe,   zero where N.wi <= 0 or N.wo <= 0,
    Phong: lobe = max(0, R(wi).wo)^n, R(wi) = 2 (N.wi) N - wi, c_n = (n + 2) / (2 pi);
    Blinn: lobe = max(0, N.H)^n, H = normalize(wi + wo), c_n = (n + 2)(n + 4) / (8 pi (2^(-n/2) + n))
    (the normalisation the physical ``phong`` BSDF documents: a Blinn lobe of albedo 1 at normal incidence).
Per channel where kd + ks > 1 both are scaled by 1 / (kd + ks).  N is the shading normal, already
turned toward wo in a two-sided scene (the caller does that, docs/model.md §2).
"""
from __future__ import annotations

import math

import numpy as np

from ..model import Material

__all__ = ["phong_f"]


def phong_f(m: Material, N: np.ndarray, wo: np.ndarray, wi: np.ndarray) -> np.ndarray:
    """(..., 3) f for unit vectors N, wo, wi broadcast against each other (..., 3)."""
    kd = np.asarray(m.kd, float)
    ks = np.asarray(m.ks, float)
    s = 1.0 / np.maximum(kd + ks, 1.0)
    kd, ks = kd * s, ks * s
    n = float(m.exponent)
    cos_i = np.einsum("...i,...i->...", N, wi)
    cos_o = np.einsum("...i,...i->...", N, wo)
    if m.lobe == "blinn":
        h = wi + wo
        h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-300)
        x = np.clip(np.einsum("...i,...i->...", N, h), 0.0, 1.0)
        cn = (n + 2) * (n + 4) / (8 * math.pi * (2.0 ** (-n / 2) + n))
    else:
        r = 2 * cos_i[..., None] * N - wi
        x = np.clip(np.einsum("...i,...i->...", r, wo), 0.0, 1.0)
        cn = (n + 2) / (2 * math.pi)
    lobe = np.ones_like(x) if n == 0 else x ** n
    f = kd / math.pi + ks * cn * lobe[..., None]
    return np.where(((cos_i > 0) & (cos_o > 0))[..., None], f, 0.0)
