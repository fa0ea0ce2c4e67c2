"""The bench summary: series, times to the target RMSE, ratios against the built-in baselines, headlines, the text table."""
from __future__ import annotations

import math
from typing import Any


from .area import format_lines
from .configs import BASELINE, RMSE_TARGET
from .measure import time_to_rmse

def _series(rows: list[dict]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault((r["scene"], r["variant"], r["width"], r["sampler"], r["config"]), []).append(r)
    for v in out.values():
        v.sort(key=lambda r: r["spp"])
    return out


def times_to_target(rows: list[dict]) -> list[dict]:
    out = []
    for (scene, variant, width, sampler, config), rs in _series(rows).items():
        t, how = time_to_rmse([(r["render_s"], r["rmse"]) for r in rs])
        out.append({"scene": scene, "variant": variant, "width": width, "sampler": sampler, "config": config,
                    "seconds": t, "how": how})
    return out


def ratios(rows: list[dict]) -> list[dict]:
    """Each configuration against its built-in baseline at the same scene, variant, size, sampler and spp."""
    idx = {(r["scene"], r["variant"], r["width"], r["sampler"], r["spp"], r["config"]): r for r in rows}
    tt = {(d["scene"], d["variant"], d["width"], d["sampler"], d["config"]): d for d in times_to_target(rows)}
    out = []
    for (scene, variant, width, sampler, spp, config), r in idx.items():
        base = BASELINE.get(config)
        b = idx.get((scene, variant, width, sampler, spp, base)) if base else None
        if b is None:
            continue
        ta = tt.get((scene, variant, width, sampler, config), {}).get("seconds")
        tb = tt.get((scene, variant, width, sampler, base), {}).get("seconds")
        out.append({"kind": "builtin", "scene": scene, "variant": variant, "width": width, "sampler": sampler,
                    "spp": spp, "config": config, "baseline": base, "time_ratio": r["render_s"] / b["render_s"],
                    # None where the baseline is exact (inf efficiency: e.g. one light, no noise to compare)
                    "efficiency_ratio": (None if not math.isfinite(b["efficiency"]) else
                                         r["efficiency"] / b["efficiency"] if b["efficiency"] > 0 else math.inf),
                    "time_to_target_ratio": (ta / tb) if ta and tb else None})
    # scalar against each JIT variant, same configuration, size, sampler and spp
    for (scene, variant, width, sampler, spp, config), r in idx.items():
        if variant != "scalar_rgb":
            continue
        for (s2, v2, w2, sa2, spp2, c2), r2 in idx.items():
            if v2 != "scalar_rgb" and (s2, w2, sa2, spp2, c2) == (scene, width, sampler, spp, config):
                out.append({"kind": "variant", "scene": scene, "variant": "scalar_rgb", "width": width, "sampler": sampler, "spp": spp,
                            "config": config, "baseline": f"{config} @ {v2}",
                            "time_ratio": r["render_s"] / r2["render_s"], "efficiency_ratio": None,
                            "time_to_target_ratio": None})
    return out


def headlines(res: dict) -> dict:
    """The figures docs/performance.md quotes (see module docstring); None where a piece was not run."""
    rows = res["rows"]
    tt = res["time_to_target"]
    jit = [v for v in res["variants"] if v != "scalar_rgb"]
    h: dict[str, Any] = {}
    if not jit:
        return h
    v = jit[0]
    h["variant"] = v
    for s in res["scenes"]:
        name = s["scene"]
        e: dict[str, Any] = {}
        width = max((r["width"] for r in rows if r["scene"] == name and r["variant"] == v), default=None)
        t = {(d["sampler"], d["config"]): d for d in tt if d["scene"] == name and d["variant"] == v
             and d["width"] == width}
        for sampler in res["samplers"]:
            pl = t.get(("stratified", "phong_local")) or t.get((sampler, "phong_local"))
            for other in ("direct_builtin", "direct"):
                o = t.get((sampler, other))
                if pl and o and pl["seconds"] and o["seconds"]:
                    e[f"phong_local_vs_{other}_{sampler}_time_to_1e-3"] = {
                        "phong_local_s": pl["seconds"], f"{other}_s": o["seconds"], f"{other}_how": o["how"],
                        "ratio": pl["seconds"] / o["seconds"]}
        top = max((x["spp"] for x in rows if x["scene"] == name and x["variant"] == v and x["width"] == width),
                  default=None)
        for sampler in res["samplers"]:
            big = {r["config"]: r for r in rows if r["scene"] == name and r["variant"] == v and r["width"] == width
                   and r["sampler"] == sampler and r["spp"] == top}
            for ours, theirs in (("path", "path_builtin"), ("direct", "direct_builtin")):
                if ours in big and theirs in big:
                    e[f"{ours}_phong_vs_builtin_{sampler}_time_ratio"] = {
                        "spp": top, "width": width, "ratio": big[ours]["render_s"] / big[theirs]["render_s"],
                        "builtin_bsdfs": "diffuse" if s["builtin_exact"] else "diffuse + roughplastic"}
        sc = [r for r in res["ratios"] if r["scene"] == name and r["kind"] == "variant"]
        if sc:
            top = max(r["spp"] for r in sc)
            e["scalar_vs_jit_time_ratio"] = {f"{r['config']} ({r['baseline'].split(' @ ')[1]}, {r['width']}px, {top} spp)":
                                             r["time_ratio"] for r in sc if r["spp"] == top}
        if name in res["reference_cost"]:
            rc = res["reference_cost"][name]
            # Time to RMSE 1e-3 for a big image: the spp each configuration needs (from this sweep: the
            # per-pixel noise does not depend on the image size) times its measured per-spp cost there.
            big = {}
            for sampler in res["samplers"]:
                for cfg in ("direct_builtin", "direct"):
                    pts = [(r["spp"], r["rmse"]) for r in rows if r["scene"] == name and r["variant"] == v
                           and r["width"] == width and r["sampler"] == sampler and r["config"] == cfg]
                    need, how = time_to_rmse(pts)
                    per = rc.get(f"{cfg}_{sampler}_per_spp_s")
                    if need and per:
                        big[f"{cfg}_{sampler}"] = {"spp_needed": need, "spp_how": how, "seconds": need * per}
            pl = rc["phong_local_render_s"]
            e[f"time_to_1e-3_at_{rc['width']}x{rc['height']}_estimate"] = {
                "phong_local_s": pl, **{k: dict(d, phong_local_ratio=pl / d["seconds"]) for k, d in big.items()}}
            e["reference_cost"] = {k: rc[k] for k in ("width", "ratio_classic_vs_phong_local", "ratio_physical_vs_direct",
                                                      "ratio_physical_vs_direct_builtin", "reference_classic_s",
                                                      "reference_physical_s", "phong_local_render_s",
                                                      "direct_render_s", "direct_builtin_render_s", "timing")}
        h[name] = e
    return h


# ---------------------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------------------

def fmt(v, spec: str = ".3g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return format(v, spec)


TABLE_COLUMNS = ("scene", "config", "variant", "sampler", "size", "spp", "compile ms", "first ms", "render ms",
                 "RMSE", "max err", "efficiency", "reference")


def table_rows(res: dict) -> list[list[str]]:
    out = []
    for r in res["rows"]:
        out.append([r["scene"], r["config"], r["variant"], r["sampler"], f"{r['width']}x{r['height']}", str(r["spp"]),
                    fmt(r["compile_s"] * 1e3, ".1f"), fmt(r["first_render_s"] * 1e3, ".0f"),
                    fmt(r["render_s"] * 1e3, ".2f"), fmt(r["rmse"], ".2e"), fmt(r["max_abs"], ".2e"),
                    fmt(r["efficiency"], ".3g"), r["reference_kind"]])
    return out


def format_table(res: dict) -> str:
    """The plain-text table printed by the CLI (one row per render, then times to 1e-3 and ratios)."""
    rows = table_rows(res)
    widths = [max(len(c), *(len(r[i]) for r in rows)) if rows else len(c) for i, c in enumerate(TABLE_COLUMNS)]
    line = lambda cells: "  ".join(c.rjust(w) if i >= 5 else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
    out = [line(TABLE_COLUMNS), line(["-" * w for w in widths])] + [line(r) for r in rows]
    out.append("")
    out.append(f"time to RMSE {RMSE_TARGET:g}:")
    for d in res["time_to_target"]:
        out.append(f"  {d['scene']} {d['variant']} {d['width']}px {d['sampler']:11s} {d['config']:15s} "
                   f"{fmt(d['seconds'] and d['seconds'] * 1e3, '.3g')} ms ({d['how']})")
    out.append("")
    out.append("against the built-in baseline (same scene, variant, size, sampler, spp): time ratio, efficiency ratio")
    for r in res["ratios"]:
        if r["kind"] != "builtin":
            continue
        out.append(f"  {r['scene']} {r['variant']} {r['width']}px {r['sampler']:11s} {r['spp']:5d} spp "
                   f"{r['config']:12s}/{r['baseline']:15s} time x{fmt(r['time_ratio'])}  "
                   f"efficiency x{fmt(r['efficiency_ratio'])}")
    sc = [r for r in res["ratios"] if r["kind"] == "variant"]
    if sc:
        out.append("")
        out.append("scalar_rgb against the JIT variant (same configuration, size, sampler, spp): time ratio")
        for r in sc:
            out.append(f"  {r['scene']} {r['width']}px {r['spp']:4d} spp {r['config']:15s} vs {r['baseline']:30s} "
                       f"x{fmt(r['time_ratio'])}")
    for name, a in res.get("area_reference", {}).items():
        out.append("")
        out.extend(format_lines(name, a))
    for name, rc in res["reference_cost"].items():
        out.append("")
        out.append(f"reference cost ({name}, {rc['width']}x{rc['height']}, {rc['lights']} lights, "
                   f"{rc['reference_threads']} threads): classic {rc['reference_classic_s']:.2f} s = "
                   f"x{rc['ratio_classic_vs_phong_local']:.1f} the {rc['variant']} phong_local 1 spp render "
                   f"({rc['phong_local_render_s'] * 1e3:.0f} ms); physical {rc['reference_physical_s']:.2f} s = "
                   f"x{rc['ratio_physical_vs_direct']:.1f} direct ({rc['direct_render_s'] * 1e3:.0f} ms), "
                   f"x{rc['ratio_physical_vs_direct_builtin']:.1f} direct_builtin "
                   f"({rc['direct_builtin_render_s'] * 1e3:.0f} ms)")
    out.append(f"\ntotal {res['total_s']:.1f} s on {res['machine'].get('cpu_count')} CPU threads")
    return "\n".join(out)
