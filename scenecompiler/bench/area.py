"""The physical reference's cost against the render's at equal error, for extended sources.

For a scene with area lights, DistantLight cones or a DomeLight (``reference.area``), both sides
are approximations that converge: the float64 reference by quadrature order n (Gauss-Legendre,
:mod:`scenecompiler.reference.quadrature`), the render (Mitsuba ``direct`` with our plugins and
``render``'s independent sampler, :func:`scenecompiler.mitsuba.sensor.sampler_dict`) by samples per
pixel.  Both are measured against a much finer reference (order :data:`TRUTH_ORDER`) at the pixel centres,
and the render is the one validation judges: every camera ray through its pixel's centre
(:func:`scenecompiler.mitsuba.passes.centre_pass`), so outlines inside the view cost it nothing
that the reference does not pay too.

Reported (``area_reference`` in bench.json, lines in the table): per order n, the reference's
seconds, its RMSE and the mean of its own error estimate; per spp, the render's median seconds
(after a warm-up, ``dr.sync_thread()``) and RMSE; then, at the RMSE of the default order
(``reference.area.DEFAULT_ORDER``), the render's time to that RMSE (interpolated in the sweep, or
extrapolated as 1/sqrt(time)) and the ratio reference seconds / render seconds.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Sequence

import numpy as np

from ..model import Scene
from ..reference import reference_image
from ..reference.area import DEFAULT_ORDER
from ..reference.area_sources import sources
from .configs import resized
from .measure import time_to_rmse

TRUTH_ORDER = 32
ORDERS = (2, 4, 8, 16)
SPPS = (16, 64, 256, 1024, 4096)


def has_extended_sources(scene: Scene) -> bool:
    """True when the physical reference integrates something (docs/model.md §4.2) in ``scene``."""
    return bool(sources(dataclasses.replace(scene, light_model=dataclasses.replace(scene.light_model,
                                                                                  mode="physical"))))


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64)[..., :3] - np.asarray(b, np.float64)[..., :3]) ** 2)))


def _centre_render(sc: Scene, spp: int, seed: int, repeats: int) -> tuple[float, np.ndarray]:
    """(median seconds, image) of the validation's render (Mitsuba ``direct``, independent sampler, every
    camera ray through its pixel centre: :func:`scenecompiler.mitsuba.passes.centre_pass`) at ``spp``,
    timed after a warm-up render, each run followed by ``dr.sync_thread()``."""
    import drjit as dr
    from ..mitsuba.build import BuildOptions, build_scene
    from ..mitsuba.loading import load_built
    from ..mitsuba.passes import centre_pass, monte_carlo_build
    built = build_scene(sc, BuildOptions(mode="physical", integrator="direct", spp=spp, seed=seed, monte_carlo=True))
    ms = load_built(monte_carlo_build(built, spp, seed))
    img = centre_pass(ms, spp, seed)   # the warm-up: tracing and compiling the kernel
    dr.sync_thread()
    ts = []
    for k in range(max(1, repeats)):
        t = time.perf_counter()
        img = centre_pass(ms, spp, seed + 1 + k)
        dr.sync_thread()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), img


def area_cost(scene: Scene, *, width: int = 64, seed: int = 0, repeats: int = 3,
              orders: Sequence[int] = ORDERS, spps: Sequence[int] = SPPS) -> dict[str, Any]:
    """Reference cost against render cost at equal error (module docstring).  Needs a variant set."""
    sc = resized(dataclasses.replace(scene, light_model=dataclasses.replace(scene.light_model, mode="physical")),
                 width)
    t = time.perf_counter()
    truth = reference_image(sc, order=TRUTH_ORDER)
    out: dict[str, Any] = {"width": sc.camera.width, "height": sc.camera.height, "truth_order": TRUTH_ORDER,
                           "truth_s": time.perf_counter() - t, "reference": [], "render": []}
    for n in orders:
        ts = []
        for _ in range(max(1, repeats)):
            t = time.perf_counter()
            img, err = reference_image(sc, order=n, with_error=True)
            ts.append(time.perf_counter() - t)
        out["reference"].append({"order": int(n), "seconds": min(ts), "rmse": _rmse(img, truth),
                                 "mean_error_estimate": float(np.mean(err))})
    points = []
    for spp in spps:
        secs, img = _centre_render(sc, spp, seed, repeats)
        r = _rmse(img, truth)
        out["render"].append({"spp": int(spp), "seconds": secs, "rmse": r})
        points.append((secs, r))
    ref_default = min(out["reference"], key=lambda e: abs(e["order"] - DEFAULT_ORDER))
    target = ref_default["rmse"]
    secs, how = time_to_rmse(points, target) if target > 0 else (None, "none")
    out["equal_error"] = {"order": ref_default["order"], "rmse": target, "reference_s": ref_default["seconds"],
                          "render_s": secs, "render_how": how,
                          "ratio_reference_vs_render": (ref_default["seconds"] / secs) if secs else math.nan}
    return out


def format_lines(name: str, res: dict) -> list[str]:
    """Text lines for the bench table."""
    lines = [f"physical reference against the render at equal error ({name}, {res['width']}x{res['height']}, "
             f"truth = order {res['truth_order']}):"]
    for e in res["reference"]:
        lines.append(f"  reference order {e['order']:3d}: {e['seconds'] * 1e3:9.1f} ms  RMSE {e['rmse']:.3g}  "
                     f"(own estimate, mean {e['mean_error_estimate']:.3g})")
    for e in res["render"]:
        lines.append(f"  direct {e['spp']:6d} spp:   {e['seconds'] * 1e3:9.1f} ms  RMSE {e['rmse']:.3g}")
    q = res["equal_error"]
    rs = "-" if not q["render_s"] else f"{q['render_s'] * 1e3:.1f} ms ({q['render_how']})"
    lines.append(f"  at RMSE {q['rmse']:.3g}: reference (order {q['order']}) {q['reference_s'] * 1e3:.1f} ms, "
                 f"render {rs}: ratio x{q['ratio_reference_vs_render']:.3g}")
    return lines

