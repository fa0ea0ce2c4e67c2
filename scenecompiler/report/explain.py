"""``--explain``: what a compiled scene holds and what it leaves out, line by line.

- :func:`compile_summary` -- features used, approximations, USD features ignored (with prim paths),
  what the reference leaves out (docs/model.md §5: named, never silently dropped), classic-only
  inputs a physical render ignores.
- :func:`camera_summary` -- the camera's window, film and lens (docs/model.md §6 "Camera").
"""
from __future__ import annotations

import math
from typing import Optional

from ..mitsuba.values import is_zero
from ..model import Camera, Scene, TriangleMesh
from ..reference.coverage import left_out


def compile_summary(scene: Scene, mode: Optional[str] = None) -> list[str]:
    """Lines for ``--explain``: features used, approximations and ignored USD features with prim paths."""
    mode = mode or scene.light_model.mode
    lines = [f"scene    {scene.source or '(in memory)'}", f"mode     {mode}",
             f"features {', '.join(sorted(scene.features)) or '(none)'}",
             f"shapes   {len(scene.shapes)} ({sum(isinstance(s, TriangleMesh) for s in scene.shapes)} meshes, "
             f"{sum(s.triangle_count for s in scene.shapes if isinstance(s, TriangleMesh))} triangles)",
             f"lights   {len(scene.lights)}", f"materials {len(scene.materials)}"]
    lines += camera_summary(scene.camera, mode)
    lines += [f"note     {n}" for n in scene.notes]
    for a in scene.approximations:
        lines.append(f"approximated {a.prim_path}: {a.feature}: {a.reason}")
    for ig in scene.ignored:
        lines.append(f"ignored  {ig.prim_path}: {ig.feature}: {ig.reason}")
    for item in left_out(scene, mode):  # docs/model.md §5: named, never silently dropped
        lines.append(f"not in the reference: {item}")
    if mode == "physical":
        for l in scene.lights:
            if l.attenuation not in ("none", "inverse_square") and l.kind != "directional":
                lines.append(f"ignored  {l.prim_path}: phong:attenuation={l.attenuation}: classic-only "
                             "(physical mode uses inverse-square falloff)")
            if any(not is_zero(c) for c in (l.ambient,)) or l.diffuse is not None or l.specular is not None:
                lines.append(f"ignored  {l.prim_path}: phong:ambientColor/diffuseColor/specularColor: classic-only")
        env = scene.light_model.environment
        if env is not None:
            lines.append(f"environment {env.prim_path}: latlong map {env.file} (Mitsuba envmap"
                         f"{', with the constant DomeLights added' if not is_zero(scene.light_model.ambient) else ''})")
        elif not is_zero(scene.light_model.ambient):
            lines.append("approximated DomeLight ambient: a constant environment emitter (docs/model.md §3)")
    return lines


def camera_summary(camera: Camera, mode: str) -> list[str]:
    """``--explain`` lines for the camera (docs/model.md §6 "Camera"): the chosen screen window (and, for a
    perspective camera, the angles it spans: atan(xmax) - atan(xmin)), the film and data window, the lens."""
    x0, y0, x1, y1 = camera.screen_window
    fw, fh = camera.film
    who = camera.prim_path or "automatic camera (the stage has none)"
    how = f"{camera.conform_policy}, " if camera.conform_policy else ""
    if camera.projection == "perspective":
        fov = [math.degrees(math.atan(b) - math.atan(a)) for a, b in ((x0, x1), (y0, y1))]
        win = (f"window x [{x0:.6g}, {x1:.6g}] y [{y0:.6g}, {y1:.6g}] on the image plane at distance 1 "
               f"({fov[0]:.4g} x {fov[1]:.4g} degrees)")
    else:
        win = f"window x [{x0:.6g}, {x1:.6g}] y [{y0:.6g}, {y1:.6g}] m ({x1 - x0:.6g} x {y1 - y0:.6g} m)"
    lines = [f"camera   {who}: {camera.projection}, {how}pixel aspect {camera.pixel_aspect:.6g}, {win}, "
             f"film {fw}x{fh}"]
    if (fw, fh) != (camera.width, camera.height):
        cx, cy = camera.crop_offset
        lines.append(f"camera   data window: columns {cx}..{cx + camera.width - 1}, rows "
                     f"{cy}..{cy + camera.height - 1} (from the top) of the {fw}x{fh} film: "
                     f"a {camera.width}x{camera.height} image")
    if camera.aperture_radius > 0 and mode == "physical":
        lines.append(f"camera   thin lens: aperture radius {camera.aperture_radius:.6g} m, focus distance "
                     f"{camera.focus_distance:.6g} m (validation renders the pinhole at the lens centre)")
    else:
        lines.append("camera   pinhole")
    return lines
