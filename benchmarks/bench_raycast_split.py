"""Where ``phong_local``'s cost over a bare ray cast goes: trivial integrators that read only the hit.

Scene: the many-lights bench's 8-light scene (``scenecompiler.bench.lights.lights_scene_usda(8)``: a
floor and nine spheres, point and spot lights, smooth attenuation), shadows off, RES x RES (default
1024: one megapixel), 1 spp, llvm_ad_rgb.  Each integrator returns kd * (N.E) at the first hit:

- ``triv``: ``scene.ray_intersect`` (the hit record phong_local asks for: p and the shading frame) and
  the BSDF dispatch for kd, as phong_local reads them;
- ``trivt``: the same hit, kd gathered from a per-shape table by the shape's registry id;
- ``pre``: ``scene.ray_intersect_preliminary`` only, p = o + t d, the normal from a per-shape table
  (spheres: normalize(p - centre); the floor: +Y), kd from the table: Mitsuba's per-shape
  ``compute_surface_interaction`` call bypassed (an experiment: these p and N are not Mitsuba's);
- ``phong``: phong_local itself (its one-sample film pass, ``phong_plugin.film_pass``: the film written by
  the render kernel); ``phong_mi``: phong_local through Mitsuba's own render pass (a cleared block,
  scatter-adds, a develop kernel), as the trivial integrators above go; ``aov``: the bare ray cast
  (``aov`` integrator, depth AOV, which develops one channel).

In one process, after two warm-up renders of each, interleaved repeats, each followed by
``dr.sync_thread()``; the median and the ratio to the ray cast are printed (docs/performance.md).

    python benchmarks/bench_raycast_split.py --res 1024 --repeats 11
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import warnings
from dataclasses import replace

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=1024, help="image width and height (default: 1024)")
    ap.add_argument("--repeats", type=int, default=11, help="interleaved timed renders of each (default: 11)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import drjit as dr
    import mitsuba as mi
    import numpy as np
    from scenecompiler.mitsuba.variants import set_variant
    set_variant("llvm_ad_rgb")
    from scenecompiler.bench.lights import lights_scene_usda
    from scenecompiler.mitsuba.build import BuildOptions
    from scenecompiler.mitsuba.loading import build_and_load
    from scenecompiler.usd import read_stage

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "lights_8.usda")
        with open(path, "w") as f:
            f.write(lights_scene_usda(8, args.res, args.res, shadows=False))
        sc = read_stage(path, mode="classic", width=args.res, height=args.res)
    sc = replace(sc, light_model=replace(sc.light_model, shadows=False))
    ms = build_and_load(sc, BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0))

    # per-shape rows by registry id: (centre, is_sphere), (kd, 0)
    rows = np.zeros((64, 8), np.float32)
    for s in ms.shapes():
        rid = int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s))[0])
        kd = np.array(s.bsdf().eval_attribute_3("diffuse_reflectance", dr.zeros(mi.SurfaceInteraction3f), True)).ravel()
        bb = s.bbox()
        c = (np.array(bb.min) + np.array(bb.max)).ravel() / 2.0
        rows[rid] = [c[0], c[1], c[2], 0.0 if s.is_mesh() else 1.0, kd[0], kd[1], kd[2], 0.0]
    table = mi.Float(rows.ravel())
    eye = mi.Point3f(*(float(v) for v in sc.camera.position))

    def kd_dispatch(si, active):
        return dr.dispatch(si.bsdf(), lambda b, si, a: mi.Color3f(b.eval_attribute_3("diffuse_reflectance", si, a)),
                           si, active)

    def kd_table(shape, active):
        r = dr.gather(mi.Vector4f, table, dr.reinterpret_array(mi.UInt32, shape) * 2 + 1, active)
        return mi.Color3f(r.x, r.y, r.z)

    class Triv(mi.SamplingIntegrator):
        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(ray, mi.RayFlags.Minimal | mi.RayFlags.ShadingFrame, True, active)
            valid = si.is_valid()
            v = kd_dispatch(si, valid) * dr.dot(si.sh_frame.n, dr.normalize(eye - si.p))
            return mi.Spectrum(dr.select(valid, v, 0.0)), valid, []

    class TrivT(mi.SamplingIntegrator):
        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(ray, mi.RayFlags.Minimal | mi.RayFlags.ShadingFrame, True, active)
            valid = si.is_valid()
            v = kd_table(si.shape, valid) * dr.dot(si.sh_frame.n, dr.normalize(eye - si.p))
            return mi.Spectrum(dr.select(valid, v, 0.0)), valid, []

    class Pre(mi.SamplingIntegrator):
        def sample(self, scene, sampler, ray, medium=None, active=True):
            pi = scene.ray_intersect_preliminary(ray, True, active)
            valid = pi.is_valid()
            r = dr.gather(mi.Vector4f, table, dr.reinterpret_array(mi.UInt32, pi.shape) * 2, valid)
            p = ray.o + pi.t * ray.d
            n = dr.select(r.w > 0.5, dr.normalize(p - mi.Point3f(r.x, r.y, r.z)), mi.Vector3f(0.0, 1.0, 0.0))
            v = kd_table(pi.shape, valid) * dr.dot(n, dr.normalize(eye - p))
            return mi.Spectrum(dr.select(valid, v, 0.0)), valid, []

    for name, cls in (("bench_triv", Triv), ("bench_trivt", TrivT), ("bench_pre", Pre)):
        mi.register_integrator(name, lambda props, cls=cls: cls(props))
    from phong_plugin import film_pass
    integs = {"phong": None, "phong_mi": None, "triv": mi.load_dict({"type": "bench_triv"}),
              "trivt": mi.load_dict({"type": "bench_trivt"}), "pre": mi.load_dict({"type": "bench_pre"}),
              "aov": mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})}

    def run(name: str) -> float:
        film_pass.ENABLED = name != "phong_mi"
        t = time.perf_counter()
        dr.eval(mi.render(ms, integrator=integs[name], spp=1, seed=0))
        dr.sync_thread()
        t = time.perf_counter() - t
        film_pass.ENABLED = True
        return t

    for n in integs:
        run(n)
        run(n)
    times = {n: [] for n in integs}
    for _ in range(args.repeats):
        for n in integs:
            times[n].append(run(n))
    base = statistics.median(times["aov"])
    print(f"{args.res}x{args.res}, median of {args.repeats} interleaved renders each (llvm_ad_rgb)")
    for n, ts in times.items():
        m = statistics.median(ts)
        print(f"  {n:8s} {m * 1e3:7.1f} ms  {m / base:.2f}x the ray cast")


if __name__ == "__main__":
    main()
