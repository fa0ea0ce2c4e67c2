"""Fuzzing the whole surface with hypothesis: random valid scenes and random mutations of them.

``python scripts/fuzz.py [--seed S] --cases N [--kind valid|many|mutate] [--width W --height H] [--log FILE]``
runs N cases from seed S (a fresh random seed when none is given, so that no campaign can be tuned to)
deterministically and prints one summary line naming the seed, e.g.::

    fuzz valid seed=1 cases=500: 500 ok (0 visibility-boundary only), 0 FAIL, 0 refused, 0 crashes in 212.0 s

- **valid** (:func:`valid_scenes`): random scenes within the model (every light kind --
  SphereLight point and sized, DistantLight of any angle up to 360 degrees, DomeLight, Rect, Disk
  and Cylinder lights, each but the dome with or without ShapingAPI (cone up to 180, softness,
  focus, focusTint), normalize, lights just inside or outside a sphere -- every attenuation mode and radius, gl coefficients, light colours, exposure,
  blackbody; PhongSurface / UsdPreviewSurface / displayColor materials, spheres, cubes and meshes
  including degenerate triangles, n-gons and authored normals; translate, rotate, scale and mirror
  transforms; metersPerUnit, upAxis; classic and physical modes, two-sided, shadows, clamp, the
  infinite viewer, automatic or authored camera) are validated in-process
  (:func:`scenecompiler.validation.scene.validate_scene`).  A case is ok when the result is not FAIL under the
  pass rule; a FAIL is a disagreement between render and reference (to investigate); a SceneError on a
  valid scene is "refused" (also a finding); any other exception a crash.
- **many** (:func:`many_light_scenes`): 100 to 400 lights, mostly points and spots, with shadows over
  a floor and up to 9 spheres, some lights inside or beside a sphere, in both modes; judged as valid.
- **mutate** (:func:`mutations`): a valid scene with one or more mutations (attribute type swaps,
  NaN, Inf, negative and huge values, a truncated file, dangling relationships and references,
  unknown names) is given to ``scenecompiler render|compile|validate`` (``cli.main`` in-process).
  A case is ok when the exit status is 0, 1 or 2, stderr has no traceback, and the output folder holds
  either nothing or the complete output file (never a temporary or partial file).

Each case writes its files into a fresh temporary folder.  ``--log`` appends every finding (the case's
text and what happened) as JSON lines.  tests/validation/test_fuzz.py runs the same strategies in CI.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from typing import Optional

from hypothesis import HealthCheck, Phase, assume, given, settings, seed as hyp_seed, strategies as st

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

ATTENUATIONS = ("none", "linear", "quadratic", "smooth", "gaussian", "gl", "inverse_square")


# -- text helpers ---------------------------------------------------------------------------------------

def num(x: float) -> str:
    return repr(float(x))


def vec(v) -> str:
    return "(" + ", ".join(num(c) for c in v) + ")"


def unit_floats(lo: float = 0.0, hi: float = 1.0) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda x: round(x, 4))


def colours(lo: float = 0.0, hi: float = 1.0) -> st.SearchStrategy[tuple]:
    return st.tuples(unit_floats(lo, hi), unit_floats(lo, hi), unit_floats(lo, hi))


def positions(r: float = 4.0) -> st.SearchStrategy[tuple]:
    return st.tuples(unit_floats(-r, r), unit_floats(-r, r), unit_floats(-r, r))


# -- valid scenes ---------------------------------------------------------------------------------------

@st.composite
def transforms(draw, translate: tuple, mirror: bool = True) -> str:
    """xformOps: translate, optional rotateXYZ and scale (negative: a mirror; with ``mirror`` False the
    same draws give the scale's absolute values, so the rest of the example is unchanged)."""
    ops = [f"double3 xformOp:translate = {vec(translate)}"]
    order = ['"xformOp:translate"']
    if draw(st.booleans()):
        ops.append(f"float3 xformOp:rotateXYZ = {vec(draw(positions(180.0)))}")
        order.append('"xformOp:rotateXYZ"')
    if draw(st.booleans()):
        s = draw(st.tuples(*[unit_floats(0.3, 2.0).flatmap(lambda m: st.sampled_from((m, -m)))] * 3))
        s = s if mirror else tuple(abs(x) for x in s)
        ops.append(f"float3 xformOp:scale = {vec(s)}")
        order.append('"xformOp:scale"')
    ops.append(f"uniform token[] xformOpOrder = [{', '.join(order)}]")
    return "\n        ".join(ops)


SHAPED_KINDS = ("spot", "sphere_area", "rect", "disk", "cylinder")


@st.composite
def shaping(draw) -> list[str]:
    """UsdLux ShapingAPI inputs (docs/model.md §2): a cone of any angle up to 180 (180: no cone, focus
    still applies), focus, softness alone or with focus, and sometimes a focusTint."""
    cone = draw(st.sampled_from((None, 180.0, 90.0)) | unit_floats(0.0, 180.0))
    body = []
    if cone is not None:
        body.append(f"float inputs:shaping:cone:angle = {num(cone)}")
    if draw(st.integers(0, 2)) > 0:
        body.append(f"float inputs:shaping:focus = {num(draw(unit_floats(0.0, 20.0)))}")
    if draw(st.booleans()):
        body.append(f"float inputs:shaping:cone:softness = {num(draw(unit_floats(0.0, 1.0)))}")
    if draw(st.integers(0, 3)) == 0:
        body.append(f"color3f inputs:shaping:focusTint = {vec(draw(colours(0.0, 1.0)))}")
    return body


def _aim(draw) -> tuple:
    """A rotation for a light: one that points -Z roughly at the scene, or any."""
    return draw(st.sampled_from(((0, 0, 0), (-90, 0, 0), (-45, 30, 0), (-60, -20, 10), (90, 0, 0)))
                | positions(180.0))


@st.composite
def lights(draw, i: int, extended: bool = True, near: tuple = (), intensity_scale: float = 1.0) -> str:
    """A UsdLux light; with ``extended`` False the extended kinds (dome, rect, disk, sphere, cylinder)
    become points and a DistantLight authors angle = 0 (an ideal directional light).

    ``near``: (centre, radius) of unscaled spheres of the scene: a light may be placed just inside or
    just outside one of them (a light inside an occluder, or grazing it).  Every light kind but the
    dome may carry ShapingAPI (:func:`shaping`); DistantLight angles go up to 360 degrees.
    ``intensity_scale`` scales the drawn intensity (scenes of hundreds of lights).
    """
    kind = draw(st.sampled_from(("point", "point", "spot", "spot", "directional", "dome", "rect", "disk",
                                 "sphere_area", "cylinder")))
    if not extended and kind in ("dome", "rect", "disk", "sphere_area", "cylinder"):
        kind = "point"
    body = [f"color3f inputs:color = {vec(draw(colours(0.05, 1.0)))}",
            f"float inputs:intensity = {num(round(draw(unit_floats(0.1, 3.0)) * intensity_scale, 6))}"]
    if draw(st.booleans()):
        body.append(f"float inputs:exposure = {num(draw(unit_floats(-1.0, 1.0)))}")
    if draw(st.integers(0, 5)) == 0:
        body += ["bool inputs:enableColorTemperature = 1",
                 f"float inputs:colorTemperature = {num(draw(unit_floats(1500.0, 12000.0)))}"]
    if extended and kind != "dome" and draw(st.integers(0, 3)) == 0:
        body.append(f"bool inputs:normalize = {int(draw(st.booleans()))}")
    api = ""
    pos = draw(positions(4.0))
    if near and kind != "directional" and draw(st.integers(0, 2)) == 0:
        (c, r) = draw(st.sampled_from(near))
        d = draw(st.tuples(unit_floats(-1, 1), unit_floats(-1, 1), unit_floats(-1, 1)))
        n = max(sum(x * x for x in d) ** 0.5, 1e-3)
        k = draw(st.sampled_from((0.0, 0.5, 0.98, 1.02, 1.1, 1.5)))
        pos = tuple(round(ci + r * k * x / n, 4) for ci, x in zip(c, d))
    if kind == "dome":
        return f'def DomeLight "L{i}" {{\n        ' + "\n        ".join(body[:2]) + "\n    }"
    if kind in ("point", "spot", "sphere_area"):
        typ = "SphereLight"
        body.append("bool treatAsPoint = 1" if kind != "sphere_area" else
                    f"float inputs:radius = {num(draw(unit_floats(0.05, 0.5)))}")
    elif kind == "directional":
        typ = "DistantLight"
        if not extended:  # UsdLux's fallback angle 0.53 degrees is a cone: an extended source
            body.append("float inputs:angle = 0")
        elif draw(st.booleans()):
            angle = draw(st.sampled_from((0.0, 0.53, 90.0, 180.0, 360.0)) | unit_floats(0.0, 360.0))
            body.append(f"float inputs:angle = {num(angle)}")
    elif kind == "rect":
        typ = "RectLight"
        body += [f"float inputs:width = {num(draw(unit_floats(0.1, 2.0)))}",
                 f"float inputs:height = {num(draw(unit_floats(0.1, 2.0)))}"]
    elif kind == "disk":
        typ = "DiskLight"
        body.append(f"float inputs:radius = {num(draw(unit_floats(0.05, 1.0)))}")
    else:
        typ = "CylinderLight"
        body += [f"float inputs:length = {num(draw(unit_floats(0.1, 2.0)))}",
                 f"float inputs:radius = {num(draw(unit_floats(0.02, 0.4)))}"]
    if kind == "spot" or (kind in SHAPED_KINDS and draw(st.integers(0, 2)) == 0):
        api = ' (\n        prepend apiSchemas = ["ShapingAPI"]\n    )'
        body += draw(shaping())
    if kind != "directional":
        att = draw(st.sampled_from(ATTENUATIONS))
        if att != "none" or draw(st.booleans()):
            body.append(f'token phong:attenuation = "{att}"')
        if att in ("linear", "quadratic", "smooth", "gaussian") or draw(st.booleans()):
            body.append(f"float phong:attenuationRadius = {num(draw(unit_floats(0.5, 12.0)))}")
        if att == "gl":
            k = draw(st.tuples(unit_floats(0.0, 1.0), unit_floats(0.0, 0.5), unit_floats(0.0, 0.2)))
            if not any(k):
                k = (1.0, 0.0, 0.0)
            body.append(f"float3 phong:glAttenuation = {vec(k)}")
    for name in ("ambientColor", "diffuseColor", "specularColor"):
        if draw(st.integers(0, 3)) == 0:
            body.append(f"color3f phong:{name} = {vec(draw(colours(0.0, 1.0)))}")
    body.append(f"double3 xformOp:translate = {vec(pos)}")
    body.append(f"float3 xformOp:rotateXYZ = {vec(_aim(draw))}")
    body.append('uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]')
    return f'def {typ} "L{i}"{api} {{\n        ' + "\n        ".join(body) + "\n    }"


@st.composite
def materials(draw, i: int, emissive: bool = True) -> tuple[str, Optional[str]]:
    """(material prim text or '', displayColor or None); kd + ks may exceed 1 in a channel (the energy
    rule of docs/model.md §3, in the BSDF and the reference alike), and a Phong material may emit
    (unless ``emissive`` is False)."""
    kd_hi, ks_hi = 1.0, 0.6
    kind = draw(st.sampled_from(("phong", "phong", "preview", "display")))
    if kind == "display":
        return "", vec(draw(colours()))
    if kind == "phong":
        inputs = [f"color3f inputs:diffuseColor = {vec(draw(colours(0.0, kd_hi)))}",
                  f"color3f inputs:specularColor = {vec(draw(colours(0.0, ks_hi)))}",
                  f"float inputs:shininess = {num(draw(unit_floats(0.0, 200.0)))}",
                  f'token inputs:lobe = "{draw(st.sampled_from(("phong", "blinn")))}"']
        if draw(st.booleans()):
            inputs.append(f"color3f inputs:ambientColor = {vec(draw(colours()))}")
        if draw(st.integers(0, 4)) == 0 and emissive:
            inputs.append(f"color3f inputs:emissiveColor = {vec(draw(colours(0.0, 0.5)))}")
        sid = "PhongSurface"
    else:
        inputs = [f"color3f inputs:diffuseColor = {vec(draw(colours(0.0, kd_hi)))}",
                  f"float inputs:roughness = {num(draw(unit_floats(0.05, 1.0)))}"]
        if draw(st.booleans()):
            inputs += ["int inputs:useSpecularWorkflow = 1",
                       f"color3f inputs:specularColor = {vec(draw(colours(0.0, min(ks_hi, 0.5))))}"]
        else:
            inputs += [f"float inputs:metallic = {num(draw(unit_floats()))}",
                       f"float inputs:ior = {num(draw(unit_floats(1.0, 2.5)))}"]
        sid = "UsdPreviewSurface"
    text = (f'def Material "M{i}" {{\n        token outputs:surface.connect = </Looks/M{i}/S.outputs:surface>\n'
            f'        def Shader "S" {{\n            uniform token info:id = "{sid}"\n            '
            + "\n            ".join(inputs) + "\n            token outputs:surface\n        }\n    }")
    return text, None


def _coplanar_overlap(tris: list, faces: Optional[list] = None) -> bool:
    """Whether two of the triangles (3 x 3 point tuples) are coplanar and overlap in more than an
    edge or a vertex: z-fighting, where the model has no answer (which face a ray meets is
    float32's choice), so the fuzzer does not draw it (docs/fuzzing.md).  ``faces``: the face each
    triangle belongs to; two triangles of one face are not compared (a quad's two splits overlap)."""
    import numpy as np
    T = [np.asarray(t, np.float64) for t in tris]
    for i in range(len(T)):
        for j in range(i + 1, len(T)):
            if faces is not None and faces[i] == faces[j]:
                continue
            a, b = T[i], T[j]
            n = np.cross(a[1] - a[0], a[2] - a[0])
            nn = float(np.linalg.norm(n))
            m = np.cross(b[1] - b[0], b[2] - b[0])
            if nn < 1e-12 or float(np.linalg.norm(m)) < 1e-12:
                continue   # a degenerate triangle covers no area
            n = n / nn
            if np.max(np.abs((b - a[0]) @ n)) > 1e-6 * (1.0 + float(np.abs(a).max())):
                continue   # not in one plane
            k = int(np.argmax(np.abs(n)))
            a2, b2 = np.delete(a, k, axis=1), np.delete(b, k, axis=1)
            # separating axis test in the plane: an edge normal with the two projections apart
            # (touching along an edge or at a vertex counts as apart)
            apart = False
            for t in (a2, b2):
                for e in range(3):
                    d = t[(e + 1) % 3] - t[e]
                    ax = np.array([-d[1], d[0]])
                    pa, pb = a2 @ ax, b2 @ ax
                    eps = 1e-9 * (1.0 + float(np.abs(ax).max()))
                    if pa.max() <= pb.min() + eps or pb.max() <= pa.min() + eps:
                        apart = True
                        break
                if apart:
                    break
            if not apart:
                return True
    return False


@st.composite
def meshes(draw) -> str:
    """A random mesh: a fan of triangles/quads/n-gons over random points, sometimes with degenerate faces
    (a repeated vertex, collinear points) and authored normals; never two coplanar faces that
    overlap (z-fighting has no defined answer: :func:`_coplanar_overlap`)."""
    n = draw(st.integers(3, 8))
    pts = [draw(positions(1.5)) for _ in range(n)]
    counts, idx = [], []
    k = 1
    while k + 1 < n:
        size = draw(st.sampled_from((3, 3, 4))) if k + 2 < n else 3
        face = [0] + list(range(k, min(k + size - 1, n)))
        if len(face) < 3:
            break
        counts.append(len(face))
        idx += face
        k += len(face) - 2
    if draw(st.integers(0, 3)) == 0:  # degenerate: a repeated vertex and a collinear triple
        counts += [3, 3]
        idx += [0, 0, 1]
        pts.append(tuple((a + b) / 2 for a, b in zip(pts[0], pts[1])))
        idx += [0, 1, len(pts) - 1]
    # every triangle the compiler may cut a face into: a quad folded at vertex 1 or 3 is split along
    # 1-3, not 0-2 (scenecompiler/usd/topology.py), and either split may meet another face
    tris, of_face, k = [], [], 0
    for f, c in enumerate(counts):
        face = idx[k:k + c]
        cuts = [(0, j, j + 1) for j in range(1, c - 1)] + ([(0, 1, 3), (1, 2, 3)] if c == 4 else [])
        tris += [tuple(pts[face[v]] for v in cut) for cut in cuts]
        of_face += [f] * len(cuts)
        k += c
    assume(not _coplanar_overlap(tris, of_face))
    lines = [f"int[] faceVertexCounts = [{', '.join(map(str, counts))}]",
             f"int[] faceVertexIndices = [{', '.join(map(str, idx))}]",
             f"point3f[] points = [{', '.join(vec(p) for p in pts)}]"]
    if draw(st.booleans()):
        lines.append('uniform token subdivisionScheme = "none"')
    if draw(st.integers(0, 3)) == 0:
        lines.append(f"normal3f[] normals = [{vec(draw(positions(1.0)))}] (interpolation = \"constant\")")
    return "\n        ".join(lines)


MODES = ("classic", "physical")


@st.composite
def valid_scenes(draw, modes: tuple = MODES) -> str:
    """A random valid .usda scene (see the module docstring).

    No kind of valid scene is left out for a known, open disagreement (the ``--known`` flag that
    added such kinds is gone with the last of them).  Drawn since they were fixed: extended
    sources on meshes with authored normals far from the faces' own (the reference's shadow rays of
    extended sources follow the delta lights' two-ray rule, reference/area.py), metersPerUnit = 100
    (the sensor's float32 look_at tilted Mitsuba's camera rays, docs/model.md §6 "Camera"),
    extended sources and kd + ks > 1 in physical scenes (the Monte Carlo passes trace pixel centres,
    as the reference samples them), mirrored meshes and emissive materials in two-sided physical
    scenes (docs/model.md §6 on two-sided emission; flat-shaded creases are left out of the
    statistical check as edges, scenecompiler/reference/pixels.py).
    """
    mode = draw(st.sampled_from(modes))
    two_sided = draw(st.booleans())
    up = draw(st.sampled_from(("Y", "Z")))
    mpu = draw(st.sampled_from((1.0, 1.0, 0.01, 0.1, 100.0)))
    n_shapes = draw(st.integers(1, 3))
    mats, shapes, spheres, coincident = [], [], [], []
    for i in range(n_shapes):
        kind = draw(st.sampled_from(("sphere", "cube", "mesh", "mesh", "floor")))
        mtext, display = draw(materials(i))
        if mtext:
            mats.append(mtext)
        if kind == "floor" and any('"G' in sh and "(-4, -1.5, 4)" in sh for sh in shapes):
            # two floors are coplanar whenever their transforms leave y alone (hypothesis draws 0 often):
            # overlapping coplanar faces z-fight, which no reference decides
            kind = "cube"
        bind = f"\n        rel material:binding = </Looks/M{i}>" if mtext else ""
        disp = f"\n        color3f[] primvars:displayColor = [{display}]" if display else ""
        api = ' (\n        prepend apiSchemas = ["MaterialBindingAPI"]\n    )' if mtext else ""
        centre = draw(positions(1.5))
        xf = draw(transforms(centre))
        if kind == "sphere":
            radius = draw(unit_floats(0.2, 1.5))
            geo = f'def Sphere "G{i}"{api} {{\n        double radius = {num(radius)}'
            # two spheres with one centre, radius and scale coincide (a rotation leaves a sphere alone):
            # which one a ray meets is rounding's choice (z-fighting), so no answer is defined
            scale = [ln for ln in xf.split("\n") if "xformOp:scale" in ln]
            assume((centre, radius, scale) not in coincident)
            coincident.append((centre, radius, scale))
            if not scale:
                spheres.append((centre, radius))
        elif kind == "cube":
            geo = f'def Cube "G{i}"{api} {{\n        double size = {num(draw(unit_floats(0.2, 2.0)))}'
        elif kind == "floor":
            geo = (f'def Mesh "G{i}"{api} {{\n        int[] faceVertexCounts = [4]\n        int[] faceVertexIndices = '
                   f'[0, 1, 2, 3]\n        point3f[] points = [(-4, -1.5, 4), (4, -1.5, 4), (4, -1.5, -4), (-4, -1.5, -4)]')
        else:
            geo = f'def Mesh "G{i}"{api} {{\n        ' + draw(meshes())
        shapes.append(f"{geo}{bind}{disp}\n        {xf}\n    }}")
    n_lights = draw(st.integers(0, 3))
    lts = [draw(lights(i, extended=True, near=tuple(spheres))) for i in range(n_lights)]
    # Two lights with the same placement coincide: sized ones are each other's occluder at their own
    # distance, decided by rounding (z-fighting), so no answer is defined; hypothesis draws such repeats
    # often (differing in colour or a classic-only attribute).  A sized SphereLight is the same sphere
    # whatever its rotation: two of them coincide when their centres do (seed 276708737, case 21).
    def placement(t: str) -> tuple:
        return tuple(ln.strip() for ln in t.split("\n") if "xformOp:translate" in ln or "xformOp:rotateXYZ" in ln)

    def sphere_centre(t: str) -> Optional[tuple]:
        return placement(t)[:1] if "SphereLight" in t and "treatAsPoint" not in t else None

    def coincides(t: str, u: str) -> bool:
        return placement(t) == placement(u) or (sphere_centre(t) is not None and sphere_centre(t) == sphere_centre(u))
    lts = [t for k, t in enumerate(lts) if "DomeLight" in t or not any(coincides(t, u) for u in lts[:k])]
    settings_lines = [f'token phong:mode = "{mode}"',
                      f"bool phong:twoSided = {int(two_sided)}",
                      f"bool phong:localViewer = {int(draw(st.integers(0, 3)) > 0)}",
                      f"bool phong:shadows = {int(draw(st.integers(0, 3)) == 0)}",
                      f"bool phong:clamp = {int(draw(st.integers(0, 3)) > 0)}"]
    camera = draw(st.integers(0, 3)) > 0
    return _stage(up, mpu, shapes + lts, mats, settings_lines,
                  draw(unit_floats(5.0, 9.0)) if camera else None)


#: where a light near a sphere sits, in radii from its centre (0.999 and 1.001: within a millimetre of
#: the surface of a sphere of half a metre)
NEAR_RADII = (0.0, 0.5, 0.98, 0.999, 1.001, 1.004, 1.02, 1.1)


def _delta_light(rng: random.Random, i: int, spheres: list, scale: float,
                 near_radii: tuple = NEAR_RADII) -> str:
    """A point, spot (ShapingAPI: any cone, focus, softness, focusTint) or ideal directional light from
    ``rng``, placed anywhere or just inside / outside one of ``spheres`` ((centre, radius))."""
    r = lambda lo, hi: round(rng.uniform(lo, hi), 4)  # noqa: E731
    kind = rng.choice(("point", "point", "spot", "spot", "spot", "directional"))
    body = [f"color3f inputs:color = {vec((r(0.05, 1), r(0.05, 1), r(0.05, 1)))}",
            f"float inputs:intensity = {num(round(r(0.1, 3.0) * scale, 6))}"]
    api = ""
    if kind == "directional":
        typ = "DistantLight"
        body.append("float inputs:angle = 0")
    else:
        typ = "SphereLight"
        body.append("bool treatAsPoint = 1")
    if kind == "spot":
        api = ' (\n        prepend apiSchemas = ["ShapingAPI"]\n    )'
        body.append(f"float inputs:shaping:cone:angle = {num(rng.choice((r(0, 180), 90.0, 180.0)))}")
        if rng.random() < 0.7:
            body.append(f"float inputs:shaping:focus = {num(r(0, 20))}")
        if rng.random() < 0.5:
            body.append(f"float inputs:shaping:cone:softness = {num(r(0, 1))}")
        if rng.random() < 0.2:
            body.append(f"color3f inputs:shaping:focusTint = {vec((r(0, 1), r(0, 1), r(0, 1)))}")
    pos = (r(-4.5, 4.5), r(-1.4, 4.0), r(-4.5, 4.5))
    if spheres and kind != "directional" and rng.random() < 0.3:
        (c, rad) = rng.choice(spheres)
        d = [rng.gauss(0, 1) for _ in range(3)]
        nd = max(sum(x * x for x in d) ** 0.5, 1e-3)
        k = rng.choice(near_radii)
        pos = tuple(round(ci + rad * k * x / nd, 5) for ci, x in zip(c, d))
    rot = (r(-180, 180), r(-180, 180), r(-180, 180)) if rng.random() < 0.5 else (-90, 0, 0)
    body += [f"double3 xformOp:translate = {vec(pos)}", f"float3 xformOp:rotateXYZ = {vec(rot)}",
             'uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]']
    return f'def {typ} "L{i}"{api} {{\n        ' + "\n        ".join(body) + "\n    }"


def _stage(up: str, mpu: float, world: list[str], mats: list[str], settings_lines: list[str],
           camera_distance: Optional[float]) -> str:
    """The .usda text of a scene: /World holding ``world`` (and a camera on +Z at ``camera_distance``
    looking at the origin, if given), /Looks the materials, /Render/Settings the light model."""
    cam_rel = ""
    if camera_distance is not None:
        world = world + [(f'def Camera "Cam" {{\n        float2 clippingRange = (0.01, 1000)\n'
                          f'        double3 xformOp:translate = (0, 0, {num(camera_distance)})\n'
                          f'        uniform token[] xformOpOrder = ["xformOp:translate"]\n    }}')]
        cam_rel = "\n        rel camera = </World/Cam>"
    body = "\n    ".join(world)
    looks = "\n    ".join(mats)
    return (f'#usda 1.0\n(\n    defaultPrim = "World"\n    upAxis = "{up}"\n    metersPerUnit = {num(mpu)}\n)\n\n'
            f'def Xform "World" {{\n    {body}\n}}\n\ndef Scope "Looks" {{\n    {looks}\n}}\n\n'
            f'def Scope "Render" {{\n    def RenderSettings "Settings" {{{cam_rel}\n        '
            + "\n        ".join(settings_lines) + "\n    }\n}\n")


@st.composite
def many_light_scenes(draw, min_lights: int = 100, max_lights: int = 400, modes: tuple = MODES,
                      near_radii: tuple = NEAR_RADII) -> str:
    """Hundreds of delta lights (points, spots, ideal directional lights) with shadows over a floor and up
    to 9 spheres, some lights inside or just outside a sphere, in either mode: the many-lights paths
    (culling, batching, the shadow rays of each light) against the reference."""
    mode = draw(st.sampled_from(modes))
    n_spheres = draw(st.integers(1, 9))
    mats, shapes, spheres = [], [], []
    for i in range(n_spheres + 1):
        mtext, display = draw(materials(i))
        if mtext:
            mats.append(mtext)
        bind = f"\n        rel material:binding = </Looks/M{i}>" if mtext else ""
        disp = f"\n        color3f[] primvars:displayColor = [{display}]" if display else ""
        api = ' (\n        prepend apiSchemas = ["MaterialBindingAPI"]\n    )' if mtext else ""
        if i == 0:
            shapes.append(f'def Mesh "G0"{api} {{\n        int[] faceVertexCounts = [4]\n        int[] faceVertexIndices = '
                          f'[0, 1, 2, 3]\n        point3f[] points = [(-5, -1.5, 5), (5, -1.5, 5), (5, -1.5, -5), '
                          f'(-5, -1.5, -5)]{bind}{disp}\n    }}')
            continue
        centre = (draw(unit_floats(-3.0, 3.0)), draw(unit_floats(-1.2, 1.5)), draw(unit_floats(-3.0, 2.0)))
        radius = draw(unit_floats(0.15, 0.8))
        spheres.append((centre, radius))
        shapes.append(f'def Sphere "G{i}"{api} {{\n        double radius = {num(radius)}{bind}{disp}\n        '
                      f'double3 xformOp:translate = {vec(centre)}\n        '
                      f'uniform token[] xformOpOrder = ["xformOp:translate"]\n    }}')
    # hundreds of lights exceed hypothesis's buffer when each value is a draw: one drawn seed makes them
    rng = random.Random(draw(st.integers(0, 2 ** 32 - 1)))
    n = draw(st.integers(min_lights, max_lights))
    lts = [_delta_light(rng, i, spheres, 4.0 / n, near_radii) for i in range(n)]
    settings_lines = [f'token phong:mode = "{mode}"', "bool phong:shadows = 1",
                      f"bool phong:twoSided = {int(draw(st.booleans()))}",
                      f"bool phong:clamp = {int(draw(st.booleans()))}"]
    return _stage("Y", 1.0, shapes + lts, mats, settings_lines, draw(unit_floats(7.0, 10.0)))


# -- mutations -----------------------------------------------------------------------------------------

_BAD_VALUES = ("nan", "inf", "-inf", "-1", "-1e30", "1e30", "1e39", "0", '"text"', "(1, 2)", "[1, 2, 3]",
               "@missing.png@", "</Nowhere>", "()")
_TYPE_SWAPS = (("float ", "string "), ("color3f ", "float "), ("float ", "color3f "), ("double ", "token "),
               ("bool ", "float3 "), ("token ", "float "), ("float3 ", "int "), ("int[] ", "float[] "),
               ("point3f[] ", "int[] "), ("point3f[] ", "float3 "), ("double3 ", "string "))


@st.composite
def mutations(draw) -> tuple[str, list[str]]:
    """(mutated text, a list saying what was done)."""
    text = draw(valid_scenes())
    lines = text.split("\n")
    done = []
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(("value", "value", "swap", "truncate", "dangling", "unknown", "delete",
                                   "reference", "bytes")))
        attr_lines = [k for k, ln in enumerate(lines) if " = " in ln and not ln.strip().startswith(("def ", "#"))]
        if op == "value" and attr_lines:
            k = draw(st.sampled_from(attr_lines))
            head = lines[k].split(" = ")[0]
            v = draw(st.sampled_from(_BAD_VALUES))
            lines[k] = f"{head} = {v}"
            done.append(f"value line {k + 1}: {head.strip()} = {v}")
        elif op == "swap" and attr_lines:
            k = draw(st.sampled_from(attr_lines))
            a, b = draw(st.sampled_from(_TYPE_SWAPS))
            if a in lines[k]:
                lines[k] = lines[k].replace(a, b, 1)
                done.append(f"swap line {k + 1}: {a.strip()} -> {b.strip()}")
        elif op == "truncate":
            cut = draw(st.integers(0, max(0, len("\n".join(lines)) - 1)))
            lines = "\n".join(lines)[:cut].split("\n")
            done.append(f"truncate at {cut}")
        elif op == "dangling":
            rels = [k for k, ln in enumerate(lines) if "rel " in ln or ".connect" in ln]
            if rels:
                k = draw(st.sampled_from(rels))
                lines[k] = lines[k].split(" = ")[0] + " = </Does/Not/Exist>"
                done.append(f"dangling line {k + 1}")
        elif op == "unknown" and attr_lines:
            k = draw(st.sampled_from(attr_lines))
            lines.insert(k, draw(st.sampled_from(("    float inputs:intesity = 3", "    bool treatAsPoit = 1",
                                                  "    color3f inputs:difuseColor = (1, 0, 0)",
                                                  "    float inputs:roughness = 0.5",
                                                  "    float inputs:shaping:cone:angle = 400"))))
            done.append(f"unknown at line {k + 1}")
        elif op == "delete" and attr_lines:
            k = draw(st.sampled_from(attr_lines))
            done.append(f"delete line {k + 1}: {lines[k].strip()}")
            del lines[k]
        elif op == "reference":
            defs = [k for k, ln in enumerate(lines) if ln.strip().startswith("def ") and "{" in ln
                    and "(" not in ln]
            if defs:
                k = draw(st.sampled_from(defs))
                target = draw(st.sampled_from(("@./missing.usda@", "</Nope>", "@./missing.usda@</X>")))
                arc = draw(st.sampled_from(("references", "payload")))
                lines[k] = lines[k].replace(" {", f" (prepend {arc} = {target}) {{", 1)
                done.append(f"{arc} {target} at line {k + 1}")
        elif op == "bytes":
            k = draw(st.integers(0, max(0, len(lines) - 1)))
            junk = draw(st.sampled_from(("\x00", "\x01\x02", "\u2028", "é", '"', "@", "{", "}", "\\")))
            pos = draw(st.integers(0, len(lines[k])))
            lines[k] = lines[k][:pos] + junk + lines[k][pos:]
            done.append(f"bytes {junk!r} line {k + 1}")
    return "\n".join(lines), done


# -- running cases -------------------------------------------------------------------------------------

@dataclass
class Tally:
    kind: str
    ok: int = 0
    boundary: int = 0
    fail: int = 0
    refused: int = 0
    crash: int = 0
    timeout: int = 0
    findings: list = field(default_factory=list)
    outcomes: dict = field(default_factory=dict)  # valid: record status; mutate: exit status -> count

    @property
    def cases(self) -> int:
        return self.ok + self.boundary + self.fail + self.refused + self.crash + self.timeout


class CaseTimeout(BaseException):
    """A case ran past ``--case-seconds`` (a BaseException: no ``except Exception`` on the way swallows it)."""


def _time_limit(seconds: Optional[float]):
    """A context manager raising :class:`CaseTimeout` in the main thread after ``seconds`` (None: none)."""
    import contextlib
    import signal

    @contextlib.contextmanager
    def limit():
        if not seconds:
            yield
            return

        def alarm(signum, frame):
            raise CaseTimeout()
        old = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, float(seconds))
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, old)
    return limit()


#: a FAIL is re-validated at this many times the linear resolution (see :func:`run_valid`)
REFINE = 6


def run_valid(text: str, width: int = 16, height: int = 12, case_seconds: Optional[float] = None) -> tuple[str, str]:
    """('ok' | 'boundary' | 'FAIL' | 'refused' | 'crash' | 'timeout', detail) for one valid scene;
    'timeout': no verdict within ``case_seconds`` (None: no limit).

    A FAIL where visibility is traced (shadows, physical mode) is validated again at REFINE times the
    resolution: a point on a shadow terminator or a grazing shadow ray can be lit in float32 and not
    in float64, and such pixels lie on curves, so their share falls as 1/resolution, while a shading
    disagreement covers an area and keeps its share.  At 16x12 the pass rule's 0.1% allows no pixel
    at all.  If the refined render is within the rule and its share of pixels over tol fell by at
    least 3x, the case is 'boundary' (counted apart, not a disagreement); otherwise it stays FAIL.
    """
    from scenecompiler.util.errors import SceneError
    with tempfile.TemporaryDirectory(prefix="fuzz-") as d:
        path = os.path.join(d, "scene.usda")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        try:
            with _time_limit(case_seconds):
                r = _validate(path, width, height)
                if r.status == "FAIL" and "visibility traced" in r.criterion:
                    fine = _validate(path, width * REFINE, height * REFINE)
                    share = r.metrics[r.primary].get("fraction_scaled_over_tol", 1.0)
                    fine_share = fine.metrics[fine.primary].get("fraction_scaled_over_tol", 1.0)
                    if fine.status != "FAIL" and fine_share * 3 <= share:
                        return "boundary", (f"{r.mode}: {share:.2%} of pixels over tol at {width}x{height}, "
                                            f"{fine_share:.3%} at {width * REFINE}x{height * REFINE}")
        except CaseTimeout:
            mode = "physical" if 'phong:mode = "physical"' in text else "classic"
            return "timeout", f"{mode}: no verdict within {case_seconds:g} s"
        except SceneError as e:
            return "refused", str(e)
        except Exception as e:  # noqa: BLE001 - a crash is what the fuzzer looks for
            import traceback
            return "crash", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"
        if r.status != "FAIL":  # PASS, or INCOMPLETE (something the reference does not model, said)
            return "ok", f"{r.mode} {r.status}"
        m = r.metrics[r.primary]
        arb = getattr(r.record, "arbiter", None) or {}
        said = f"; arbiter: {arb.get('verdict')} ({arb.get('words')})" if arb else ""
        return "FAIL", (f"{r.mode} {r.primary}: max abs {m.get('max_abs')}, scaled {m.get('max_scaled_error')}, "
                        f"over tol {m.get('fraction_over_tol')}, worst {m.get('worst_pixel')}; {r.criterion}{said}")


def _validate(path: str, width: int, height: int):
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return validate_scene(path, ValidateOptions(width=width, height=height))


COMMANDS = ("render", "compile", "validate")


def run_mutated(text: str, command: str = "render", width: int = 16, height: int = 12) -> tuple[str, str]:
    """('ok' | 'crash', detail): exit 0/1/2, no traceback, no partial output."""
    from scenecompiler import cli
    with tempfile.TemporaryDirectory(prefix="fuzz-") as d:
        path = os.path.join(d, "scene.usda")
        with open(path, "w", encoding="utf-8", errors="surrogateescape") as f:
            f.write(text)
        out_dir = os.path.join(d, "out")
        os.mkdir(out_dir)
        out = os.path.join(out_dir, {"render": "image.exr", "compile": "scene.xml"}.get(command, ""))
        argv = [command, path, "--width", str(width), "--height", str(height)]
        argv += ["-o", out] if command != "validate" else []
        err = io.StringIO()
        with warnings.catch_warnings(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            try:
                rc = cli.main(argv)
            except SystemExit as e:  # argparse
                rc = int(e.code or 0)
        text_err = err.getvalue()
        left = sorted(os.listdir(out_dir))
        problems = []
        if rc not in (0, 1, 2):
            problems.append(f"exit {rc}")
        if "Traceback" in text_err:
            problems.append("traceback")
        partial = [n for n in left if n.startswith(".tmp-")]
        if partial:
            problems.append(f"partial files {partial}")
        if rc != 0 and command != "validate" and os.path.exists(out):
            problems.append(f"exit {rc} but {os.path.basename(out)} written")
        if rc == 0 and command != "validate" and not os.path.exists(out):
            problems.append("exit 0 without the output")
        detail = f"{command} rc={rc}: {' '.join(text_err.split())[-400:]}"
        return ("crash" if problems else "ok"), ("; ".join(problems) + " | " + detail if problems else detail)


def fuzz(kind: str, seed: int, cases: int, width: int = 16, height: int = 12, log: Optional[str] = None,
         progress: bool = False, seconds: Optional[float] = None, mode: Optional[str] = None,
         case_seconds: Optional[float] = None) -> Tally:
    """Run ``cases`` hypothesis examples of ``kind`` from ``seed`` (deterministic), tallying outcomes;
    ``seconds``: stop running cases after that long (the rest are generated but not run, not counted);
    ``mode``: draw only scenes of that mode (default: both); ``case_seconds``: a valid scene without a
    verdict by then is a 'timeout' finding and the run goes on (:func:`run_valid`)."""
    modes = (mode,) if mode else MODES
    from scenecompiler.mitsuba.variants import set_variant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        set_variant("auto")
    tally = Tally(kind)
    strategy = {"valid": valid_scenes(modes=modes), "many": many_light_scenes(modes=modes),
                "mutate": st.tuples(mutations(), st.sampled_from(COMMANDS))}[kind]
    t0 = time.perf_counter()

    @hyp_seed(seed)
    @settings(max_examples=cases, deadline=None, database=None, derandomize=False, phases=(Phase.generate,),
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def one(case) -> None:
        if seconds is not None and time.perf_counter() - t0 > seconds:
            return
        if kind in ("valid", "many"):
            text, what = case, []
            status, detail = run_valid(text, width, height, case_seconds)
        else:
            (text, what), command = case
            status, detail = run_mutated(text, command, width, height)
        key = detail.split(":")[0] if status == "ok" else status
        tally.outcomes[key] = tally.outcomes.get(key, 0) + 1
        attr = {"ok": "ok", "boundary": "boundary", "FAIL": "fail", "refused": "refused", "crash": "crash",
                "timeout": "timeout"}[status]
        setattr(tally, attr, getattr(tally, attr) + 1)
        if status != "ok":
            finding = {"kind": kind, "seed": seed, "case": tally.cases, "status": status, "detail": detail,
                       "mutations": what, "text": text}
            tally.findings.append(finding)
            if log:
                with open(log, "a", encoding="utf-8") as f:
                    f.write(json.dumps(finding) + "\n")
        if progress and tally.cases % 50 == 0:
            print(f"  {tally.cases} cases, {time.perf_counter() - t0:.0f} s: {summary(tally, seed, 0)}",
                  file=sys.stderr, flush=True)

    one()
    tally.seconds = time.perf_counter() - t0  # type: ignore[attr-defined]
    return tally


def summary(t: Tally, seed: int, seconds: float) -> str:
    modes = ", ".join(f"{k.split()[0]} {v}" for k, v in sorted(_by_mode(t).items()))
    return (f"fuzz {t.kind} seed={seed} cases={t.cases}{' (' + modes + ')' if modes else ''}: {t.ok + t.boundary} ok ({t.boundary} visibility-boundary "
            f"only), {t.fail} FAIL, {t.refused} refused, {t.crash} crashes"
            + (f", {t.timeout} without a verdict in the time limit" if t.timeout else "")
            + (f" in {seconds:.1f} s" if seconds else ""))


def _by_mode(t: Tally) -> dict:
    """Cases run per mode (from the valid cases' outcomes, "classic PASS" etc.; FAILs from their detail)."""
    out: dict = {}
    for k, v in t.outcomes.items():
        m = k.split()[0] if k.split() and k.split()[0] in MODES else None
        if m:
            out[m] = out.get(m, 0) + v
    for f in t.findings:
        m = f["detail"].split()[0].rstrip(":") if f["detail"].split() else ""
        if m in MODES:
            out[m] = out.get(m, 0) + 1
    return out


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--seed", type=int, default=None,
                    help="hypothesis seed (default: a fresh random one, printed in the summary)")
    ap.add_argument("--cases", type=int, default=100, help="number of cases")
    ap.add_argument("--kind", choices=("valid", "many", "mutate"), default="valid", help="what to generate")
    ap.add_argument("--mode", choices=MODES, default=None, help="only scenes of this mode (default: both)")
    ap.add_argument("--width", type=int, default=16, help="image width")
    ap.add_argument("--height", type=int, default=12, help="image height")
    ap.add_argument("--log", default=None, help="append findings as JSON lines to this file")
    ap.add_argument("--progress", action="store_true", help="a line every 50 cases on stderr")
    ap.add_argument("--seconds", type=float, default=None,
                    help="time budget: cases not started by then are not run (the summary counts those run)")
    ap.add_argument("--case-seconds", type=float, default=None,
                    help="valid scenes: a case without a verdict by then counts as a timeout and the run goes on "
                         "(default: no limit)")
    a = ap.parse_args(argv)
    if a.seed is None:
        a.seed = random.SystemRandom().randrange(2 ** 32)
    t = fuzz(a.kind, a.seed, a.cases, a.width, a.height, a.log, a.progress, a.seconds, a.mode, a.case_seconds)
    for f in [f for f in t.findings if f["status"] != "boundary"][:5]:
        print(f"{f['status']} case {f['case']}: {f['detail'][:300]} {f['mutations']}", file=sys.stderr)
    print(", ".join(f"{k}: {v}" for k, v in sorted(t.outcomes.items())), file=sys.stderr)
    print(summary(t, a.seed, t.seconds))  # type: ignore[attr-defined]
    return 0 if not (t.fail or t.crash or t.refused or t.timeout) else 1


if __name__ == "__main__":
    sys.exit(main())
