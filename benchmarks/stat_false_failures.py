"""False-failure rate and power of the statistical pass rule (docs/model.md §5) over many seeds.

Scene: tests/validation/test_statistics.py's floor under a point light and a sphere area light (Mitsuba
``path``, independent sampler), RES x RES, against its exact float64 reference (the sphere light
replaced by the point light of intensity pi r^2 Le, which lights the floor identically).  For each
of SEEDS base seeds it renders the default K passes (``render_passes``) of the unbiased scene and of
the same scene with kd * 1.01 (render only), runs ``statistical_check`` on both and prints:

- the false-failure rate (unbiased renders that fail; the rule's nominal rate is 1e-3, the
  requirement at most 1%) with its 95% upper bound (Clopper-Pearson: 1 - (alpha/2)^(1/n) at 0 fails);
- the detection rate of the 1% bias (docs/model.md §5: it must fail at the default sample count);
- the pooled share of pixels with |t| > t_crit (nominal ``pixel_alpha`` = 1%), the mean and spread
  of the image-mean z (t_15: mean 0, sd 1.07), the per-sample coefficient of variation, the minimum
  detectable bias, and the time of one K-pass render after the warm-up.

``--ball`` adds a glossy ball on the floor (penumbrae, silhouettes, interreflections: no exact
reference), compared with a 16 x 2048 spp render of the same scene (its per-pixel standard error
as the reference error, its image-mean standard error as ``reference_mean_error``): how well the t
statistic holds on a harsher estimator.

``--shipped`` instead prints, for the shipped physical scenes rendered with ``path`` at the default
count, the smallest image-mean bias the rule detects with 99% probability (no reference needed:
it follows from the passes' own spread) and the render time: is the default count enough there?

``--sampler stratified`` (or multijitter, orthogonal, ldsampler) renders with another Mitsuba
sampler, to show the bias that made ``render_passes`` use the independent one.

    python benchmarks/stat_false_failures.py [--seeds 200] [--res 96] [--passes 16] [--spp 16] [--ball] [--shipped]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--res", type=int, default=96)
    ap.add_argument("--passes", type=int, default=None, help="K (default: statistics.DEFAULT_PASSES)")
    ap.add_argument("--spp", type=int, default=None, help="spp per pass (default: statistics.DEFAULT_SPP_PER_PASS)")
    ap.add_argument("--sampler", choices=("independent", "stratified", "multijitter", "orthogonal", "ldsampler"),
                    default="independent", help="a Mitsuba sampler other than render_passes' independent one "
                    "(stratified and multijitter jittered)")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--ball", action="store_true", help="add a glossy ball; reference: a 16 x 2048 spp render")
    ap.add_argument("--shipped", action="store_true", help="power of the default count on the shipped scenes")
    args = ap.parse_args(argv)
    if args.shipped:
        return shipped(args)

    import dataclasses

    import numpy as np
    import drjit as dr
    from scenecompiler.model import Material, Sphere
    from scenecompiler.validation import statistics as st
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.mitsuba.loading import load_built
    from scenecompiler.mitsuba.passes import monte_carlo_build, render_passes
    from scenecompiler.mitsuba.variants import set_variant
    from test_statistics import FLOOR_KD, area_floor_scene, exact_reference

    passes = args.passes or st.DEFAULT_PASSES
    spp = args.spp or st.DEFAULT_SPP_PER_PASS
    variant = set_variant(args.variant)

    def with_ball(scene):
        ball = Sphere("/Ball", (0.9, 0.35, 0.2), 0.35, Material(name="ball", ka=(0.7,) * 3, kd=(0.7,) * 3,
                                                              ks=(0.2,) * 3, exponent=30.0))
        return dataclasses.replace(scene, shapes=scene.shapes + (ball,)) if args.ball else scene

    def load(kd):
        d = monte_carlo_build(build_scene(with_ball(area_floor_scene(args.res, kd)),
                                          BuildOptions(mode="physical", integrator="path")), spp)
        if args.sampler != "independent":
            d.plugins["sensor"]["sampler"] = {"type": args.sampler, "sample_count": spp}
            if args.sampler in ("stratified", "multijitter"):
                d.plugins["sensor"]["sampler"]["jitter"] = True
        return load_built(d)

    t0 = time.perf_counter()
    scenes = {"unbiased": load(FLOOR_KD), "kd*1.01": load(tuple(1.01 * k for k in FLOOR_KD))}
    if args.ball:
        rp = render_passes(scenes["unbiased"], passes=16, spp=2048, seed=10 ** 7)
        ref, err = rp.mean, rp.stderr
        ref_mean_err = rp.pass_image_means.std(axis=0, ddof=1) / math.sqrt(rp.passes)
    else:
        ref, err = exact_reference(args.res)
        ref_mean_err = None
    t_ref = time.perf_counter() - t0
    for ms in scenes.values():  # warm-up: trace and compile once per scene
        render_passes(ms, passes=2, spp=spp, seed=10 ** 6)
    dr.sync_thread()
    fails = {k: 0 for k in scenes}
    shares, zs, mdbs, cvs, times = [], [], [], [], []
    examples = []
    for seed in range(args.seeds):
        for name, ms in scenes.items():
            t = time.perf_counter()
            p = render_passes(ms, passes=passes, spp=spp, seed=seed)
            times.append(time.perf_counter() - t)
            r = st.statistical_check(p.mean, p.stderr, ref, err, passes=passes, pass_image_means=p.pass_image_means,
                                     reference_mean_error=ref_mean_err)
            fails[name] += not r.passed
            if name == "unbiased":
                shares.append(np.mean(r.exceed_share))
                zs.append(np.mean(r.bias_z))
                mdbs.append(r.min_detectable_bias)
                cvs.append(math.sqrt(np.mean((p.stderr * math.sqrt(p.spp)) ** 2)) / float(np.mean(ref)))
                if not r.passed and len(examples) < 3:
                    examples.append((seed, r.reasons))
    n = args.seeds
    upper = 1.0 - 0.025 ** (1.0 / n) if fails["unbiased"] == 0 else float("nan")
    print(f"scene: floor{' + glossy ball' if args.ball else ''} + point light + sphere area light, "
          f"{args.res}x{args.res}, path, {args.sampler} sampler, "
          f"{variant}; K = {passes} passes x {spp} spp = {passes * spp} spp; {n} seeds")
    ref_kind = "16 x 2048 spp render" if args.ball else "64 + 16 strata"
    print(f"machine: {os.cpu_count()} CPU threads; reference ({ref_kind}) {t_ref:.2f} s; "
          f"one K-pass render {np.median(times):.3f} s (median, after warm-up)")
    print(f"false failures (unbiased): {fails['unbiased']}/{n} = {fails['unbiased'] / n:.2%}"
          + (f" (95% upper bound {upper:.2%})" if fails["unbiased"] == 0 else "")
          + f"; rule's nominal rate {st.DEFAULT_FALSE_ALARM:.1%}, requirement <= 1%")
    print(f"1% bias (kd*1.01 in the render) detected: {fails['kd*1.01']}/{n} = {fails['kd*1.01'] / n:.1%}")
    print(f"pixel share |t| > t_crit: {np.mean(shares):.4%} (nominal {st.DEFAULT_PIXEL_ALPHA:.0%}); "
          f"image-mean z: mean {np.mean(zs):+.3f}, sd {np.std(zs, ddof=1):.3f} (t_{passes - 1}: 0, "
          f"{math.sqrt((passes - 1) / (passes - 3)):.3f})")
    print(f"per-sample cv {np.mean(cvs):.3f}; min detectable bias (99% power) {np.mean(mdbs):.3%} of the image mean")
    for seed, reasons in examples:
        print(f"  seed {seed}: {reasons[0]}")
    return 0


SHIPPED = ("default.usda", "physical_mix.usda", "lecture/14_physical.usda", "bench/eight_lights.usda")


def shipped(args) -> int:
    """min_detectable_bias of each shipped scene (physical mode, ``path``, default K x spp)."""
    import warnings

    import drjit as dr
    from scenecompiler.validation import statistics as st
    from scenecompiler.load import load_scene as load
    from scenecompiler.mitsuba.build import BuildOptions, build_scene
    from scenecompiler.mitsuba.passes import render_passes
    from scenecompiler.mitsuba.variants import set_variant

    variant = set_variant(args.variant)
    passes = args.passes or st.DEFAULT_PASSES
    spp = args.spp or st.DEFAULT_SPP_PER_PASS
    print(f"{variant}, {os.cpu_count()} CPU threads; physical mode, path, K = {passes} x {spp} spp")
    for name in SHIPPED:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = load(os.path.join(ROOT, "scenes_usd", name), mode="physical")
        d = build_scene(s, BuildOptions(mode="physical", integrator="path"))
        t = time.perf_counter()
        p = render_passes(d, passes=passes, spp=spp, seed=0)
        dr.sync_thread()
        dt = time.perf_counter() - t
        se = p.pass_image_means.std(axis=0, ddof=1) / math.sqrt(passes)
        mdb = st.min_detectable_bias(float(se.max() / p.mean.mean()), passes)
        print(f"  {name}: {s.camera.width}x{s.camera.height}, {len(s.lights)} light(s): min detectable bias "
              f"{mdb:.3%} of the image mean; {dt:.1f} s (compile {p.warmup_seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
