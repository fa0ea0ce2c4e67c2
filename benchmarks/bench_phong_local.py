"""Render time of ``phong_local`` against Mitsuba's ``direct`` integrator (same geometry, same spp).

Scene: a sphere on a plane lit by 8 point lights, a perspective camera,
RES x RES pixels, 1 sample per pixel (pixel centres, box filter).

- ``phong_local``: our classic integrator with the ``phong`` BSDF (diffuse +
  specular, ambient, 8 ``phong_point`` lights, shadows off as in the classic
  default) and with shadows on.
- ``direct``: Mitsuba's C++ direct integrator with the built-in ``diffuse``
  BSDF and 8 built-in ``point`` emitters, at the same spp.

Both are timed in one process after a warm-up render (kernels compiled and
cached), each render followed by ``dr.sync_thread()`` (Mitsuba renders
asynchronously otherwise); the median of ``--repeats`` runs is reported.

Optional (``--rmse``): how long ``direct`` needs to reach RMSE 1e-3.  The
noise-free reference is exact: ``phong_local`` with ``diffuse`` reflectance
kd/pi, ``inverse_square`` attenuation, shadows on and no clamp computes
sum_i kd/pi * C_i * (N.L_i) / d_i^2 * V_i, which is what ``direct`` estimates
(docs/model.md §3).  The RMSE of ``direct`` at a few spp is measured against it
and extrapolated with RMSE ~ 1/sqrt(spp).

    python benchmarks/bench_phong_local.py --variant llvm_ad_rgb --res 512
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import drjit as dr
import mitsuba as mi

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

LIGHTS = [((2.0 * math.cos(a), 1.5 + 0.5 * math.sin(3 * a), 2.0 * math.sin(a)),
           (0.5 + 0.4 * math.cos(a), 0.5 + 0.4 * math.sin(a), 0.6)) for a in
          (2 * math.pi * k / 8 for k in range(8))]


def scene_dict(res: int, spp: int, kind: str) -> dict:
    """kind: 'classic' (phong BSDF + phong_point), 'direct' (diffuse + point), 'reference' (see module doc)."""
    T = mi.ScalarTransform4f
    kd_ball, kd_floor = [0.7, 0.3, 0.2], [0.3, 0.5, 0.3]
    if kind == "classic":
        b_ball = {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": kd_ball},
                  "specular_reflectance": 0.3, "exponent": 30}
        b_floor = {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": kd_floor}}
    else:
        scale = 1.0 / math.pi if kind == "reference" else 1.0
        b_ball = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [c * scale for c in kd_ball]}}
        b_floor = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [c * scale for c in kd_floor]}}
    d = {
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 45, "to_world": T().look_at([0, 2.0, 4.5], [0, 0.4, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "stratified" if spp == 1 else "independent", "sample_count": spp,
                               **({"jitter": False} if spp == 1 else {})}},
        "ball": {"type": "sphere", "center": [0, 0.6, 0], "radius": 0.6, "bsdf": b_ball},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(4.0), "bsdf": b_floor},
    }
    for i, (p, c) in enumerate(LIGHTS):
        if kind == "direct":
            d[f"light{i}"] = {"type": "point", "position": list(p), "intensity": {"type": "rgb", "value": list(c)}}
        else:
            d[f"light{i}"] = {"type": "phong_point", "position": list(p), "intensity": list(c),
                              **({"attenuation": "inverse_square"} if kind == "reference" else {})}
    return d


def timed(scene, integrator, repeats: int, spp: int | None = None, seed0: int = 0) -> tuple[float, object]:
    img = mi.render(scene, integrator=integrator, spp=spp or 0, seed=seed0)  # warm-up: trace + compile
    dr.eval(img)
    dr.sync_thread()
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        img = mi.render(scene, integrator=integrator, spp=spp or 0, seed=seed0 + r + 1)
        dr.eval(img)
        dr.sync_thread()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), img


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--res", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rmse", action=argparse.BooleanOptionalAction, default=True,
                    help="estimate the time direct needs for RMSE 1e-3 (default on)")
    args = ap.parse_args(argv)

    mi.set_variant(args.variant)
    import phong_plugin
    phong_plugin.register()

    res = args.res
    classic = mi.load_dict(scene_dict(res, 1, "classic"))
    direct_scene = mi.load_dict(scene_dict(res, 1, "direct"))
    integ_classic = mi.load_dict({"type": "phong_local", "ambient": 0.05})
    integ_shadows = mi.load_dict({"type": "phong_local", "ambient": 0.05, "shadows": True})
    integ_direct = mi.load_dict({"type": "direct"})

    t_classic, _ = timed(classic, integ_classic, args.repeats)
    t_shadows, _ = timed(classic, integ_shadows, args.repeats)
    t_direct, _ = timed(direct_scene, integ_direct, args.repeats)
    print(f"variant {args.variant}, {res}x{res}, 1 spp, 8 point lights, sphere + plane, "
          f"median of {args.repeats} after warm-up, {os.cpu_count()} CPU threads")
    print(f"phong_local (no shadows)   : {t_classic * 1e3:8.1f} ms")
    print(f"phong_local (shadows on)   : {t_shadows * 1e3:8.1f} ms")
    print(f"direct (Mitsuba, 1 spp)    : {t_direct * 1e3:8.1f} ms")
    print(f"ratio phong_local / direct : {t_classic / t_direct:8.2f} (no shadows), "
          f"{t_shadows / t_direct:.2f} (shadows)")

    if args.rmse:
        import numpy as np
        integ_ref = mi.load_dict({"type": "phong_local", "shadows": True, "clamp": False})
        rows = []
        for spp in (1, 4, 16):
            # Same sampler, spp and seed for both: the camera rays are identical (phong_local
            # draws no further samples), so the difference is direct's noise alone (its choice
            # of one of the 8 lights per sample), not the pixel-footprint integration.
            d_dir, d_ref = scene_dict(res, 1, "direct"), scene_dict(res, 1, "reference")
            for d in (d_dir, d_ref):
                d["sensor"]["sampler"] = {"type": "independent", "sample_count": spp}
            sc_dir, sc_ref = mi.load_dict(d_dir), mi.load_dict(d_ref)
            t_spp, img = timed(sc_dir, integ_direct, max(1, args.repeats // 2), seed0=7)
            seed = 7 + max(1, args.repeats // 2)  # the seed of the last timed render
            ref = np.array(mi.render(sc_ref, integrator=integ_ref, seed=seed), dtype=np.float64)
            rmse = float(np.sqrt(np.mean((np.array(img, dtype=np.float64) - ref) ** 2)))
            rows.append((spp, rmse, t_spp))
            print(f"direct {spp:3d} spp: {t_spp * 1e3:8.1f} ms, RMSE {rmse:.3e} vs the exact reference")
        spp_n, rmse_n, t_n = rows[-1]
        need = spp_n * (rmse_n / 1e-3) ** 2
        print(f"direct needs ~{need:.0f} spp for RMSE 1e-3 (RMSE ~ 1/sqrt(spp), from {spp_n} spp): "
              f"~{need * t_n / spp_n:.2f} s at {t_n / spp_n * 1e3:.2f} ms per spp; "
              f"phong_local is noise-free in {t_classic * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
