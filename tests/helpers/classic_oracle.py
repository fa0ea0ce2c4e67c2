"""The independent float64 classic model (docs/model.md §1-2), written from the text, and the
Mitsuba scene pieces the plugin tests render it with (shared by tests/plugin/)."""
from __future__ import annotations

import math

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

import phong_plugin  # noqa: E402


def use(variant: str) -> None:
    if variant not in mi.variants():
        pytest.skip(f"variant {variant} not available")
    mi.set_variant(variant)
    phong_plugin.register()


def _c3(v, default=None):
    if v is None:
        return None if default is None else np.asarray(default, float)
    return np.full(3, float(v)) if np.isscalar(v) else np.asarray(v, float)


def light_params(l: dict) -> dict:
    """The test's light dicts (Mitsuba format, lists for colours) with the interface defaults."""
    C = _c3(l.get("intensity", l.get("irradiance", 1.0)))
    out = {
        "kind": l["type"].replace("phong_", ""),
        "C": C, "Ca": _c3(l.get("ambient"), (0, 0, 0)),
        "Cd": _c3(l.get("diffuse"), C), "Cs": _c3(l.get("specular"), C),
        "att": l.get("attenuation", "none"), "r": float(l.get("radius", 1.0)),
        "gl": np.asarray(l.get("gl_attenuation", (1.0, 0.0, 0.0)), float),
        "theta": float(l.get("cutoff_angle", 180.0)), "alpha": float(l.get("exponent", 0.0)),
        "soft": float(l.get("softness", 0.0)),
    }
    if "position" in l:
        out["pos"] = np.asarray(l["position"], float)
    if "direction" in l:
        d = np.asarray(l["direction"], float)
        out["dir"] = d / np.linalg.norm(d)
    return out


def mat_params(m: dict) -> dict:
    kd = _c3(m.get("kd", 0.5))
    return {"ka": _c3(m.get("ka"), kd), "kd": kd, "ks": _c3(m.get("ks", 0.0)),
            "n": float(m.get("n", 32.0)), "e": _c3(m.get("e", 0.0)), "lobe": m.get("lobe", "phong")}


def bsdf_dict(m: dict) -> dict:
    rgb = lambda v: {"type": "rgb", "value": list(_c3(v))}  # noqa: E731
    d = {"type": "phong", "diffuse_reflectance": rgb(m.get("kd", 0.5)),
         "specular_reflectance": rgb(m.get("ks", 0.0)), "exponent": float(m.get("n", 32.0)),
         "emission": rgb(m.get("e", 0.0)), "lobe": m.get("lobe", "phong")}
    if "ka" in m:
        d["ambient_reflectance"] = rgb(m["ka"])
    return d


def np_att(mode, d, r, gl):
    """docs/model.md §2 attenuation; d = 0 rule (docs/model.md §7): d < 1e-12 counts as 0, the finite modes
    at 0, inverse_square with d_eff = max(d, 1e-12), gl with d_eff where its denominator is 0."""
    d = np.where(d < 1e-12, 0.0, d)
    if mode == "none":
        return np.ones_like(d)
    if mode == "linear":
        return np.maximum(0.0, 1.0 - d / r)
    if mode == "quadratic":
        return np.maximum(0.0, 1.0 - d ** 2 / r ** 2)
    if mode == "smooth":
        return np.maximum(0.0, 1.0 - d ** 2 / r ** 2) ** 2
    if mode == "gaussian":
        return np.exp(-d ** 2 / r ** 2)
    if mode == "gl":
        den = gl[0] + gl[1] * d + gl[2] * d ** 2
        den_eff = gl[0] + gl[1] * 1e-12 + gl[2] * 1e-24
        return 1.0 / np.where(den > 0, den, den_eff)
    if mode == "inverse_square":
        return 1.0 / np.maximum(d, 1e-12) ** 2
    raise AssertionError(mode)


def np_spot(c, theta_deg, alpha, soft):
    """0 if c < cos(theta) else |c|^alpha * (1 - smoothstep(acos c, theta(1-s), theta)) (docs/model.md §2;
    theta = 180 with no softness: no cone, the focus still applies)."""
    th = math.radians(min(theta_deg, 180.0))
    f = np.abs(c) ** alpha
    if theta_deg >= 180.0 and soft == 0:
        return f
    if soft > 0:
        phi = np.arccos(np.clip(c, -1, 1))
        a = th * (1 - min(soft, 1.0))
        t = np.clip((phi - a) / (th - a), 0, 1)
        f = f * (1 - t * t * (3 - 2 * t))
    return np.where(c >= round(math.cos(th), 15), f, 0.0)


def normalize(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1), 0.0)


def np_model(P, N, mats, lights, A=(0, 0, 0), eye=None, E_inf=None, two_sided=False, clamp=True,
             occluded=None):
    """I of docs/model.md §2 at points P (M,3) with raw normals N (M,3).

    mats: a material dict or a list of them (one per point); lights: test light
    dicts; occluded(P, L, d) -> bool mask (M,) when shadows are on.
    """
    P = np.asarray(P, float)
    N = np.asarray(N, float)
    M = len(P)
    ms = [mat_params(m) for m in (mats if isinstance(mats, list) else [mats] * M)]
    ka = np.array([m["ka"] for m in ms]); kd = np.array([m["kd"] for m in ms])
    ks = np.array([m["ks"] for m in ms]); e = np.array([m["e"] for m in ms])
    n = np.array([m["n"] for m in ms]); blinn = np.array([m["lobe"] == "blinn" for m in ms])
    E = normalize(np.asarray(eye, float) - P) if eye is not None else np.broadcast_to(E_inf, P.shape)
    if two_sided:
        N = np.where((np.sum(N * E, -1) < 0)[:, None], -N, N)
    I = e + ka * np.asarray(A, float)
    for l in map(light_params, lights):
        if l["kind"] == "directional":
            L = np.broadcast_to(-l["dir"], P.shape)
            att = np.ones(M)
            d = None
        else:
            v = l["pos"] - P
            d = np.linalg.norm(v, axis=-1)
            L = np.where((d < 1e-12)[:, None], N, normalize(v))   # d = 0 rule: L := N
            att = np_att(l["att"], d, l["r"], l["gl"])
        spot = np_spot(np.sum(-L * l["dir"], -1), l["theta"], l["alpha"], l["soft"]) \
            if l["kind"] == "spot" else np.ones(M)
        NL = np.sum(N * L, -1)
        lit = NL > 0
        if occluded is not None:
            lit &= ~occluded(P, L, d)
        R = 2 * NL[:, None] * N - L
        H = normalize(L + E)
        x = np.where(blinn, np.maximum(0, np.sum(N * H, -1)), np.maximum(0, np.sum(R * E, -1)))
        S = np.where(n == 0, 1.0, np.power(x, n))
        direct = l["Cd"] * kd * NL[:, None] + l["Cs"] * ks * S[:, None]
        I = I + (att * spot)[:, None] * (ka * l["Ca"] + np.where(lit[:, None], direct, 0.0))
    return np.clip(I, 0, 1) if clamp else I


def ortho_sensor(res, half=1.5, z=2.0):
    T = mi.ScalarTransform4f
    return {"type": "orthographic",
            "to_world": T().look_at([0, 0, z], [0, 0, 0], [0, 1, 0]) @ T().scale([half, half, 1.0]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                     "pixel_format": "rgb"},
            "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}}


def plane(mat, bsdf=None):
    return {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(10.0),
            "bsdf": bsdf if bsdf is not None else bsdf_dict(mat)}
