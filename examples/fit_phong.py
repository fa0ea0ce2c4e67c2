"""Recover kd and n of a Phong sphere from a target render by gradient descent.

A sphere with the ``phong`` BSDF (kd, ks = 0.3, n) is lit by two point lights
and rendered with ``prb`` (max_depth 2, llvm_ad_rgb). The target is rendered
once at 512 spp: the noise of a cheap target would shift the optimum of n
(a few percent at 64 spp).
Starting from kd = 0.5 grey and n = 8, Adam (``mi.ad.Adam``) minimises the mean
squared error to a render of the true material (kd = (0.6, 0.3, 0.15), n = 60).

n is optimised through log(n): a step in log n is a relative change of the lobe
width, which keeps one learning rate sensible from n = 8 to n = 60 (in n itself
the gradient is tiny for large n and a fixed step would be far too small, or
too large at small n). kd is clamped to [0, 1] after each step.

The learning rate drops to a fifth for the last third of the iterations, and the
printed result is the average of the iterates of the last quarter (log n averaged).

    python examples/fit_phong.py [--iterations 120] [--res 64] [--spp 16]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

TRUE_KD = (0.6, 0.3, 0.15)
TRUE_N = 60.0


def make_scene(mi, kd, n, res: int, spp: int):
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "prb", "max_depth": 2},
        "sensor": {"type": "perspective", "fov": 30,
                   "to_world": T().look_at(origin=[0, 0, 4.5], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "mat": {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": list(kd)},
                "specular_reflectance": 0.3, "exponent": float(n)},
        "sphere": {"type": "sphere", "bsdf": {"type": "ref", "id": "mat"}},
        "light": {"type": "point", "position": [2.0, 2.0, 4.0], "intensity": {"type": "rgb", "value": [25, 25, 25]}},
        "light2": {"type": "point", "position": [-2.5, 1.0, 3.0], "intensity": {"type": "rgb", "value": [10, 10, 10]}},
    })


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=120)
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--lr", type=float, default=0.05)
    args = ap.parse_args(argv)

    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    from phong_plugin import bsdf as phong_bsdf
    phong_bsdf.register()

    t0 = time.perf_counter()
    target = mi.render(make_scene(mi, TRUE_KD, TRUE_N, args.res, args.spp), spp=512, seed=12345)  # a clean target: its noise would shift the optimum
    scene = make_scene(mi, (0.5, 0.5, 0.5), 8.0, args.res, args.spp)
    params = mi.traverse(scene)
    k_kd, k_n = "mat.diffuse_reflectance.value", "mat.exponent.value"

    opt = mi.ad.Adam(lr=args.lr)
    opt["kd"] = mi.Color3f(params[k_kd])
    opt["log_n"] = mi.Float(math.log(8.0))

    def apply():
        opt["kd"] = dr.clip(opt["kd"], 0.0, 1.0)
        params[k_kd] = opt["kd"]
        params[k_n] = dr.exp(opt["log_n"])
        params.update()

    apply()
    avg_from = (3 * args.iterations) // 4
    kd_sum, log_n_sum, avg_count = [0.0, 0.0, 0.0], 0.0, 0
    for it in range(args.iterations):
        img = mi.render(scene, params, spp=args.spp, seed=it)
        loss = dr.mean(dr.square(img - target), axis=None)
        dr.backward(loss)
        opt.step()
        if it == (2 * args.iterations) // 3:
            opt.set_learning_rate(args.lr * 0.2)  # settle: a smaller step averages the noise
        apply()
        if it >= avg_from:
            # Polyak averaging of the last quarter: the iterates jitter with the MC noise.
            kd_sum = [a + float(x[0]) for a, x in zip(kd_sum, opt["kd"])]
            log_n_sum += float(opt["log_n"][0])
            avg_count += 1
        if it % 10 == 0 or it == args.iterations - 1:
            kd = [float(x[0]) for x in opt["kd"]]
            n = float(dr.exp(opt["log_n"])[0])
            print(f"iter {it:3d}  loss {float(loss.array[0]):.3e}  kd ({kd[0]:.3f}, {kd[1]:.3f}, {kd[2]:.3f})  n {n:7.2f}")

    kd = [a / avg_count for a in kd_sum]
    n = math.exp(log_n_sum / avg_count)
    print(f"averaged over the last {avg_count} iterations:")
    print(f"recovered kd = ({kd[0]:.3f}, {kd[1]:.3f}, {kd[2]:.3f})  (true {TRUE_KD})")
    print(f"recovered n  = {n:.2f}  (true {TRUE_N})")
    print(f"time {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
