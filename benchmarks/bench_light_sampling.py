"""Error at equal time: Mitsuba's ``direct`` choosing lights uniformly vs in proportion to their power.

Scene: a floor with nine spheres (diffuse + glossy ``phong``), N delta lights (half ``phong_point``,
half ``phong_spot`` with cone 40 degrees), radiant intensities log-normal (sigma 1.5: two decades
apart), positions random over the floor; physical mode.  The exact image is one ``phong_direct``
render (every light, no sampling; checked against ``direct`` light by light in the test suite).
Two runs of ``direct`` with the independent sampler: every emitter's ``sampling_weight`` = 1
(uniform) and = its power (:func:`scenecompiler.mitsuba.light_power.emitted_power`, what
``scenecompiler`` now writes).  For each spp: median render time (after warm-up, dr.sync_thread())
and RMSE against the exact image (the mean squared error over ``repeats`` seeds); then RMSE at equal time (log-log interpolation of the uniform
curve at the power-weighted times) and the time uniform selection needs for the same RMSE.

    python benchmarks/bench_light_sampling.py --lights 64 --res 256
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def scene_dict(mi, n: int, res: int, spp: int, integrator: dict, weighted: bool, seed: int = 3) -> dict:
    from scenecompiler.mitsuba.emitters import light_dict
    from scenecompiler.model import Light
    T = mi.ScalarTransform4f
    rng = np.random.default_rng(seed)
    S = max(8.0, 2.0 * math.sqrt(n))
    d = {"type": "scene", "integrator": integrator,
         "sensor": {"type": "perspective", "fov": 55, "to_world": T().look_at([0, 0.75 * S, 0.95 * S], [0, 0, 0], [0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                             "pixel_format": "rgb"},
                    "sampler": {"type": "independent", "sample_count": spp}},
         "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(S / 2),
                   "bsdf": {"type": "phong", "diffuse_reflectance": 0.6}}}
    for i in range(9):
        d[f"ball{i}"] = {"type": "sphere", "center": [(i % 3 - 1) * S / 3, S / 12, (i // 3 - 1) * S / 3],
                         "radius": S / 12, "bsdf": {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.7, 0.3, 0.2]},
                                                     "specular_reflectance": 0.3, "exponent": 30.0}}
    for i in range(n):
        p = (float(rng.uniform(-S / 2, S / 2)), float(rng.uniform(0.5, 2.0)), float(rng.uniform(-S / 2, S / 2)))
        c = tuple(float(x) for x in rng.uniform(0.3, 1.0, 3) * math.exp(rng.normal(0.0, 1.5)))
        if i % 2:
            a = (float(rng.uniform(-0.3, 0.3)), -1.0, float(rng.uniform(-0.3, 0.3)))
            l = Light(f"/l{i}", "spot", color=c, position=p, direction=a, cutoff_angle=40.0, spot_exponent=2.0)
        else:
            l = Light(f"/l{i}", "point", color=c, position=p)
        ld = light_dict(l, "physical")
        if not weighted:
            ld.pop("sampling_weight")
        d[f"light{i}"] = ld
    return d


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lights", type=int, default=64)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", default="16,64,256,1024")
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    a = ap.parse_args()
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    import phong_plugin
    phong_plugin.register()
    # The independent sampler jitters inside each pixel, so the exact value is the pixel average: a
    # phong_direct render at 16 x 16 stratum centres (its own quadrature error is far below the noise).
    ex = scene_dict(mi, a.lights, a.res, 256, {"type": "phong_direct"}, True)
    ex["sensor"]["sampler"] = {"type": "stratified", "sample_count": 256, "jitter": False}
    exact = np.array(mi.render(mi.load_dict(ex), spp=256), dtype=np.float64)
    rows = []
    for weighted in (False, True):
        for spp in (int(x) for x in a.spp.split(",")):
            scene = mi.load_dict(scene_dict(mi, a.lights, a.res, spp, {"type": "direct"}, weighted))
            dr.eval(mi.render(scene, spp=spp, seed=0))
            dr.sync_thread()
            times, errs = [], []
            for r in range(a.repeats):
                t = time.perf_counter()
                img = mi.render(scene, spp=spp, seed=r + 1)
                dr.eval(img)
                dr.sync_thread()
                times.append(time.perf_counter() - t)
                errs.append(float(np.mean((np.array(img, dtype=np.float64) - exact) ** 2)))
            # RMSE over all repeats (the MSE averaged: single renders have heavy-tailed 1/d^2 fireflies)
            rows.append((weighted, spp, statistics.median(times), math.sqrt(statistics.mean(errs))))
            print(f"{'power' if weighted else 'uniform':8s} spp {spp:5d}  time {rows[-1][2]:.4f} s  RMSE {rows[-1][3]:.5g}",
                  flush=True)
    uni = [(t, e) for w, _, t, e in rows if not w]
    pw = [(t, e) for w, _, t, e in rows if w]
    lt, le = np.log([t for t, _ in uni]), np.log([e for _, e in uni])
    print(f"\n{a.lights} lights, {a.res}x{a.res}, {mi.variant()}; exact image: phong_direct at 16x16 stratum centres")
    for t, e in pw:
        if not lt[0] <= math.log(t) <= lt[-1]:
            print(f"at {t:.4f} s: outside the uniform sweep's times (no extrapolation)")
            continue
        e_uni = float(np.exp(np.interp(np.log(t), lt, le)))
        print(f"at {t:.4f} s: RMSE uniform {e_uni:.5g} / power {e:.5g} = {e_uni / e:.3g}x; "
              f"uniform needs ~{(e_uni / e) ** 2:.3g}x the time for the same RMSE")


if __name__ == "__main__":
    main()
