"""Benchmark: reading a 2-million-triangle UsdGeom.Mesh into the scene model vs Mitsuba's own scene build.

What is timed (best of ``--repeat`` interleaved runs after one warm-up each):

- **ours**: ``scenecompiler.usd.read_stage(file)`` on a usdc file holding one
  1000 x 1000 quad grid (1,002,001 points, 1,000,000 quads = 2,000,000
  triangles after triangulation) -- opening the stage, reading the arrays,
  validating them, triangulating, transforming, building the TriangleMesh.
- **mitsuba**: building the same mesh in Mitsuba from numpy
  (``mi.Mesh(...)``, filling ``vertex_positions`` / ``faces`` through
  ``mi.traverse``) and ``mi.load_dict({'type': 'scene', ...})`` (which builds
  the acceleration structure), in ``llvm_ad_rgb``, with ``dr.sync_thread()``.

Target: ours / mitsuba <= 0.25 (reading adds at most 25 percent to the
scene construction).  Run: ``python benchmarks/bench_compile_mesh.py``
(``--n 1000`` grid cells per side, ``--smooth`` to time the no-normals
catmullClark path that computes area-weighted vertex normals).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(points (V, 3) float32, quads (n*n, 4) int32) of an n x n grid on [0, 1]^2, slightly wavy in z."""
    x, y = np.meshgrid(np.linspace(0.0, 1.0, n + 1), np.linspace(0.0, 1.0, n + 1))
    z = 0.05 * np.sin(8 * x) * np.cos(6 * y)
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(np.float32)
    i = np.arange(n * n)
    v0 = (i // n) * (n + 1) + (i % n)
    quads = np.stack([v0, v0 + 1, v0 + n + 2, v0 + n + 1], axis=1).astype(np.int32)
    return pts, quads


def write_usdc(path: str, pts: np.ndarray, quads: np.ndarray, smooth: bool) -> None:
    from pxr import Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    mesh = UsdGeom.Mesh.Define(stage, "/Grid")
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts))
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(quads.shape[0], 4, np.int32)))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(quads.ravel()))
    if not smooth:
        mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    stage.GetRootLayer().Save()


def ours_runner(path: str):
    from scenecompiler.usd import read_stage

    def run() -> int:
        sc = read_stage(path)
        return sc.shapes[0].triangle_count

    return run


def mitsuba_runner(pts: np.ndarray, quads: np.ndarray):
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    # the same triangles our reader produces for a convex quad grid: (0,1,2), (0,2,3)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3).astype(np.uint32)
    P = pts.astype(np.float32)

    def build():
        m = mi.Mesh("grid", P.shape[0], faces.shape[0], has_vertex_normals=False)
        params = mi.traverse(m)
        params["vertex_positions"] = mi.Float(P.ravel())
        params["faces"] = mi.UInt32(faces.ravel())
        params.update()
        scene = mi.load_dict({"type": "scene", "grid": m})
        dr.sync_thread()
        return len(scene.shapes())

    return build


def best_of(runners: dict, repeat: int) -> dict:
    """Best wall time of each runner, interleaved (ours, mitsuba, ours, ...) so that load from other
    processes on a shared machine hits both alike; one untimed warm-up each first."""
    for f in runners.values():
        f()
    best = {k: float("inf") for k in runners}
    for _ in range(repeat):
        for k, f in runners.items():
            t0 = time.perf_counter()
            f()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="grid cells per side (2 n^2 triangles)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--smooth", action="store_true", help="no normals + catmullClark: smooth normals computed")
    args = ap.parse_args(argv)
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

    pts, quads = grid(args.n)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "grid.usdc")
        t0 = time.perf_counter()
        write_usdc(path, pts, quads, args.smooth)
        print(f"wrote {path}: {pts.shape[0]:,} points, {quads.shape[0]:,} quads "
              f"({os.path.getsize(path) / 1e6:.1f} MB) in {time.perf_counter() - t0:.2f} s")
        ours_run = ours_runner(path)
        tris = ours_run()
        best = best_of({"ours": ours_run, "mitsuba": mitsuba_runner(pts, quads)}, args.repeat)
    ours, mits = best["ours"], best["mitsuba"]
    ratio = ours / mits
    print(f"triangles:                     {tris:,}")
    print(f"ours   (read_stage -> model):  {ours * 1e3:8.1f} ms")
    print(f"mitsuba (mi.Mesh + load_dict): {mits * 1e3:8.1f} ms")
    print(f"ratio ours/mitsuba:            {ratio:8.3f}   (target <= 0.25: {'met' if ratio <= 0.25 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
