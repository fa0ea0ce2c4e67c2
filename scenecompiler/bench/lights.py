"""``scenecompiler bench --lights 1,8,64,512,4096``: how cost grows with the number of lights.

The scene (:func:`lights_scene_usda`): a floor of side S = max(8, 2 sqrt(N)) m
with nine spheres (radius S/12, a 3 x 3 layout; glossy Phong, the floor
diffuse), N lights at random positions over the floor at heights 0.3..1.5 m,
alternately point and spot lights (cone 40 degrees, focus 2, softness 0.2,
aimed down +-20 degrees), every one with smooth attenuation of radius 2.5 m
(docs/model.md §2), colour random in [0.2, 1]; shadows on, 256 x 160, a camera
framing the whole floor.  The floor grows with N so that the light density
(and the number of lights reaching a point, ~5) stays the same: the classic
many-lights case (clustered shading), where the cost should grow gently.

For each N, in one process (llvm_ad_rgb here; the variant the project selects):

- ``read``: USD -> scene model; ``compile``: model -> loaded Mitsuba scene;
- ``first_render``: the first ``phong_local`` render (tracing, JIT compilation
  or Dr.Jit's kernel cache, the culling grid); ``render``: the median of
  max(``repeats``, :data:`RENDER_REPEATS`) further renders (``dr.sync_thread()`` after each);
- ``reference_aov``: the float64 model at Mitsuba's hit points (the classic
  validation's shading check); ``reference_analytic``: the float64 image with
  its own ray caster;
- ``raycast``: ``phong_local`` on the 8-light scene at 1024 x 1024 with shadows off, against a bare
  primary-ray cast of it (Mitsuba's ``aov`` integrator with a depth AOV), same process, medians of at
  least 9 interleaved renders; and ``phong_local`` through Mitsuba's own render pass
  (``phong_plugin.film_pass`` off), so the two parts of the difference show;
- ``validate_classic``: the whole ``validate`` of the scene (classic mode),
  wall time, the median of ``repeats`` runs; ``validate_physical``: the same in
  physical mode (up to ``physical_max`` lights: every light reaches every point
  there, so the float64 references grow with N).

Ratios against the 8-light row (or the smallest N) are printed with the
machine; :func:`write_lights_report` draws the log-log plot
(:func:`scenecompiler.report.plots.loglog_png`) and writes ``lights.json``.
"""
from __future__ import annotations

import json
import math
import os
import statistics
import tempfile
import time
from typing import Optional, Sequence

import numpy as np

from ..util.fsutil import write_bytes_atomically, write_text_atomically
from ..reference import reference_image, shade_points
from ..report.plots import loglog_png
from ..usd import read_stage
from ..validation.scene import ValidateOptions, validate_scene
from .run import machine_info

__all__ = ["lights_scene_usda", "run_lights_bench", "format_lights_table", "write_lights_report", "LIGHT_RADIUS"]

LIGHT_RADIUS = 2.5
#: the least number of timed renders per light count (each takes milliseconds)
RENDER_REPEATS = 9
COLUMNS = ("read", "compile", "first_render", "render", "reference_aov", "reference_analytic",
           "validate_classic", "validate_physical")


def floor_side(n: int) -> float:
    return max(8.0, 2.0 * math.sqrt(n))


def lights_scene_usda(n: int, width: int = 256, height: int = 160, seed: int = 0, shadows: bool = True,
                      mode: str = "classic") -> str:
    """The benchmark stage with ``n`` lights as USDA text (module docstring)."""
    rng = np.random.default_rng(seed)
    S = floor_side(n)
    h = S / 2.0
    out = ['#usda 1.0', '(', f'    doc = "scenecompiler bench --lights: {n} lights over a floor of side {S:.3f} m"',
           '    defaultPrim = "World"', '    upAxis = "Y"', '    metersPerUnit = 1', ')', '', 'def Xform "World"', '{']
    out += ['    def Mesh "Floor" (', '        prepend apiSchemas = ["MaterialBindingAPI"]', '    )', '    {',
            '        int[] faceVertexCounts = [4]', '        int[] faceVertexIndices = [0, 1, 2, 3]',
            f'        point3f[] points = [({-h}, 0, {h}), ({h}, 0, {h}), ({h}, 0, {-h}), ({-h}, 0, {-h})]',
            '        normal3f[] normals = [(0, 1, 0)] (interpolation = "constant")',
            '        uniform token subdivisionScheme = "none"', '        rel material:binding = </World/Looks/Floor>',
            '    }']
    r = S / 12.0
    for i in range(9):
        x, z = (i % 3 - 1) * S / 3.0, (i // 3 - 1) * S / 3.0
        out += [f'    def Sphere "Ball{i}" (', '        prepend apiSchemas = ["MaterialBindingAPI"]', '    )', '    {',
                f'        double radius = {r:.6f}', f'        double3 xformOp:translate = ({x:.6f}, {r:.6f}, {z:.6f})',
                '        uniform token[] xformOpOrder = ["xformOp:translate"]',
                '        rel material:binding = </World/Looks/Glossy>', '    }']
    balls = [((i % 3 - 1) * S / 3.0, r, (i // 3 - 1) * S / 3.0) for i in range(9)]
    for i in range(n):
        # Not inside or within 5 cm of a sphere: a light on a surface makes the float32 and float64
        # shadow epsilons disagree (Mitsuba's ShadowEpsilon-shortened segment misses a hit 2 mm
        # before the light), a numerical edge case, not what this benchmark measures.
        while True:
            p = (rng.uniform(-h, h), rng.uniform(0.3, 1.5), rng.uniform(-h, h))
            if all(math.dist(p, b) > r + 0.05 for b in balls):
                break
        c = rng.uniform(0.2, 1.0, 3)
        tilt, yaw = rng.uniform(-20, 20), rng.uniform(0, 360)
        spot = i % 2 == 1
        out += [f'    def SphereLight "Light{i}"' + (' (' if spot else ''),
                *(['        prepend apiSchemas = ["ShapingAPI"]', '    )'] if spot else []), '    {',
                '        bool treatAsPoint = true',
                f'        color3f inputs:color = ({c[0]:.6f}, {c[1]:.6f}, {c[2]:.6f})',
                '        float inputs:intensity = 1',
                '        token phong:attenuation = "smooth"', f'        float phong:attenuationRadius = {LIGHT_RADIUS}']
        if spot:
            out += ['        float inputs:shaping:cone:angle = 40', '        float inputs:shaping:focus = 2',
                    '        float inputs:shaping:cone:softness = 0.2',
                    f'        double3 xformOp:translate = ({p[0]:.6f}, {p[1]:.6f}, {p[2]:.6f})',
                    f'        float3 xformOp:rotateXYZ = ({-90 + tilt:.4f}, {yaw:.4f}, 0)',
                    '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]']
        else:
            out += [f'        double3 xformOp:translate = ({p[0]:.6f}, {p[1]:.6f}, {p[2]:.6f})',
                    '        uniform token[] xformOpOrder = ["xformOp:translate"]']
        out += ['    }']
    cam_y, cam_z = 0.75 * S, 0.95 * S
    out += ['    def Camera "Camera"', '    {', '        float focalLength = 30', '        float horizontalAperture = 36',
            f'        float verticalAperture = {36.0 * height / width:.4f}', '        float2 clippingRange = (0.1, 10000)',
            f'        double3 xformOp:translate = (0, {cam_y:.6f}, {cam_z:.6f})',
            f'        float3 xformOp:rotateXYZ = ({-math.degrees(math.atan2(cam_y, cam_z)):.6f}, 0, 0)',
            '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]', '    }']
    out += ['    def Scope "Looks"', '    {']
    for name, kd, extra in (("Floor", (0.6, 0.6, 0.6), []),
                            ("Glossy", (0.7, 0.3, 0.2), ['                color3f inputs:specularColor = (0.3, 0.3, 0.3)',
                                                         '                float inputs:shininess = 30'])):
        out += [f'        def Material "{name}"', '        {',
                f'            token outputs:surface.connect = </World/Looks/{name}/Phong.outputs:surface>',
                '            def Shader "Phong"', '            {', '                uniform token info:id = "PhongSurface"',
                f'                color3f inputs:diffuseColor = ({kd[0]}, {kd[1]}, {kd[2]})', *extra,
                '                token outputs:surface', '            }', '        }']
    out += ['    }', '}', '', 'def Scope "Render"', '{', '    def RenderSettings "Settings"', '    {',
            '        rel camera = </World/Camera>', f'        uniform int2 resolution = ({width}, {height})',
            f'        bool phong:shadows = {"true" if shadows else "false"}', '        bool phong:clamp = true',
            f'        token phong:mode = "{mode}"', '    }', '}', '']
    return "\n".join(out)


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _bench_one(path: str, repeats: int, physical: bool, variant: str) -> dict:
    import drjit as dr
    import mitsuba as mi

    from ..mitsuba.build import BuildOptions, build_scene
    from ..mitsuba.loading import load_built
    from ..mitsuba.render import model_shape_index
    row: dict = {}
    row["read"], scene = _timed(lambda: read_stage(path))
    opts = BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0)
    row["compile"], (built, ms) = _timed(lambda: (lambda b: (b, load_built(b)))(build_scene(scene, opts)))

    def render():
        img = mi.render(ms, spp=1, seed=0)
        dr.eval(img)
        dr.sync_thread()
        return img
    row["first_render"], _ = _timed(render)
    # a render takes milliseconds: at least RENDER_REPEATS of them, so that the median is not one
    # render that a busy machine happened to pause
    row["render"] = statistics.median(_timed(render)[0] for _ in range(max(repeats, RENDER_REPEATS)))
    grid = ms.integrator().last_grid
    if grid is not None:
        counts = [np.diff(off.astype(np.int64)) for off, _ in grid.lists.values()]
        row["lights_per_cell_mean"] = float(sum(c.mean() for c in counts))
    # The classic validation's shading check: Mitsuba's aov hits (timed apart), the float64 model there.
    aov = mi.load_dict({"type": "aov", "aovs": "pp:position,nn:sh_normal,si:shape_index"})
    img = np.array(mi.render(ms, integrator=aov, spp=1, seed=0), dtype=np.float64)
    ids = model_shape_index(ms, img[..., 6], built.shape_index)
    row["reference_aov"], _ = _timed(lambda: shade_points(scene, img[..., 0:3], img[..., 3:6], ids, mode="classic"))
    row["reference_analytic"], _ = _timed(lambda: reference_image(scene, spp=1, mode="classic"))
    row["validate_classic"], res = _median_timed(lambda: validate_scene(path, ValidateOptions(mode="classic", variant=variant)),
                                                 repeats)
    row["classic_passed"] = bool(res.passed)
    row["classic_max_scaled_error"] = float(res.metrics[res.primary]["max_scaled_error"])
    if physical:
        row["validate_physical"], pres = _median_timed(
            lambda: validate_scene(path, ValidateOptions(mode="physical", variant=variant)), repeats)
        row["physical_passed"] = bool(pres.passed)
    return row


def _median_timed(fn, repeats: int):
    """(median wall time of ``repeats`` calls, the last call's result): a single validation's time moves
    by a third from run to run on a shared 2-core machine, and a ratio of two such times by more."""
    times, out = [], None
    for _ in range(max(1, repeats)):
        t, out = _timed(fn)
        times.append(t)
    return statistics.median(times), out


def raycast_ratio(path: str, repeats: int = 9) -> dict:
    """``phong_local`` on ``path`` against a bare primary-ray cast (Mitsuba's ``aov`` integrator, depth
    AOV) of the same scene, in this process: medians of interleaved renders after a warm-up each.
    Also ``phong_local`` through Mitsuba's own render pass (``phong_plugin.film_pass`` off: a cleared
    block, scatter-adds and a develop kernel instead of the film written by the render kernel)."""
    import drjit as dr
    import mitsuba as mi
    from phong_plugin import film_pass

    from ..mitsuba.build import BuildOptions
    from ..mitsuba.loading import build_and_load
    scene = read_stage(path)
    ms = build_and_load(scene, BuildOptions(mode="classic", integrator="phong_local", spp=1, seed=0))
    aov = mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})

    def run(integ, own_pass: bool = True):
        film_pass.ENABLED = own_pass
        try:
            t = time.perf_counter()
            dr.eval(mi.render(ms, integrator=integ, spp=1, seed=0))
            dr.sync_thread()
            return time.perf_counter() - t
        finally:
            film_pass.ENABLED = True
    for integ in (aov, None, aov, None):
        run(integ)
        run(integ, False)
    ta, tp, tm = [], [], []
    for _ in range(repeats):
        ta.append(run(aov))
        tp.append(run(None))
        tm.append(run(None, False))
    a, p, m = statistics.median(ta), statistics.median(tp), statistics.median(tm)
    return {"width": scene.camera.width, "height": scene.camera.height, "lights": len(scene.lights),
            "phong_local_mitsuba_pass_s": m, "ratio_mitsuba_pass": m / a,
            "shadows": bool(scene.light_model.shadows), "raycast_s": a, "phong_local_s": p, "ratio": p / a}


def run_lights_bench(counts: Sequence[int], *, width: int = 256, height: int = 160, repeats: int = 3,
                     physical_max: int = 512, progress: bool = True, keep_dir: Optional[str] = None,
                     raycast_width: int = 1024, variant: str = "auto") -> dict:
    """Bench every light count in ``counts`` (module docstring); returns a JSON-ready dict.

    ``raycast_width`` > 0 also measures :func:`raycast_ratio` on the 8-light scene at
    ``raycast_width`` squared (1 megapixel by default) with shadows off (one ray per pixel against
    one); 0 skips it.  ``variant``: the Mitsuba variant of every render and validation ("auto": the
    project's choice, cuda_ad_rgb where a GPU works, else llvm_ad_rgb).
    """
    from ..mitsuba.variants import set_variant
    variant = set_variant(variant)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        where = keep_dir or tmp
        for n in counts:
            path = os.path.join(where, f"lights_{n}.usda")
            with open(path, "w") as f:
                f.write(lights_scene_usda(n, width, height))
            row = {"lights": int(n), **_bench_one(path, repeats, n <= physical_max, variant)}
            rows.append(row)
            if progress:
                print(f"  {n} lights: " + ", ".join(f"{k} {row[k]:.3g} s" for k in COLUMNS if k in row), flush=True)
        raycast = None
        if raycast_width > 0:
            path = os.path.join(where, "lights_8_raycast.usda")
            with open(path, "w") as f:
                f.write(lights_scene_usda(8, raycast_width, raycast_width, shadows=False))
            raycast = raycast_ratio(path, repeats=max(9, repeats))
            if progress:
                print(f"  8 lights at {raycast_width}^2: phong_local {raycast['phong_local_s']:.4f} s, ray cast "
                      f"{raycast['raycast_s']:.4f} s: {raycast['ratio']:.2f}x (through Mitsuba's render pass "
                      f"{raycast['ratio_mitsuba_pass']:.2f}x)", flush=True)
    base = next((r for r in rows if r["lights"] == 8), rows[0])
    for r in rows:
        r["ratios"] = {}
        for k in COLUMNS:
            # against the 8-light row, or the first row that has the column (physical stops at physical_max)
            b = base if k in base else next((x for x in rows if k in x), None)
            if k in r and b is not None and b[k] > 0:
                r["ratios"][k] = r[k] / b[k]
    return {"variant": variant, "width": width, "height": height, "repeats": repeats, "baseline_lights": base["lights"],
            "machine": machine_info(), "rows": rows, "raycast": raycast}


def format_lights_table(res: dict) -> str:
    """A Markdown table: seconds per column, and the ratio to the baseline row in brackets."""
    cols = [c for c in COLUMNS if any(c in r for r in res["rows"])]
    head = "| lights | " + " | ".join(cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    for r in res["rows"]:
        cells = [(f"{r[c]:.3g} ({r['ratios'][c]:.2g}x)" if c in r["ratios"] else f"{r[c]:.3g}") if c in r else "-"
                 for c in cols]
        lines.append(f"| {r['lights']} | " + " | ".join(cells) + " |")
    m = res["machine"]
    rc = res.get("raycast")
    if rc:
        lines.append(f"\nphong_local with {rc['lights']} lights at {rc['width']}x{rc['height']} (shadows off): "
                     f"{rc['phong_local_s']:.4f} s against a bare ray cast (aov depth) {rc['raycast_s']:.4f} s: "
                     f"{rc['ratio']:.2f}x (through Mitsuba's own render pass {rc['phong_local_mitsuba_pass_s']:.4f} s: "
                     f"{rc['ratio_mitsuba_pass']:.2f}x)")
    lines.append(f"\n{res['variant']}, {res['width']}x{res['height']}, seconds (ratio to {res['baseline_lights']} lights); "
                 f"{m.get('cpu', '?')}, {m.get('cpu_count')} threads{', GPU ' + m['gpu'] if m.get('gpu') else ''}; Mitsuba {m.get('mitsuba')}, Dr.Jit {m.get('drjit')}")
    return "\n".join(lines)


def write_lights_report(res: dict, directory: str) -> tuple[str, str]:
    """``lights.json`` and ``lights.png`` (log-log: seconds against the number of lights) in ``directory``."""
    os.makedirs(directory, exist_ok=True)
    n = [r["lights"] for r in res["rows"]]
    series = {c: (n, [r.get(c, float("nan")) for r in res["rows"]]) for c in COLUMNS
              if any(c in r for r in res["rows"])}
    png = loglog_png(series, "lights", "seconds", f"cost against light count ({res['variant']})")
    jpath, ppath = os.path.join(directory, "lights.json"), os.path.join(directory, "lights.png")
    write_text_atomically(jpath, json.dumps(res, indent=1))
    write_bytes_atomically(ppath, png)
    return jpath, ppath
