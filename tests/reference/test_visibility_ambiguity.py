"""The float32-versus-float64 visibility ambiguity of docs/model.md §5, identified pixel by pixel.

A float32 shadow ray ends at p + delta(p) n (delta = (1 + max|p_i|) * 1500 * 2^-24, Mitsuba's
offset_p; a point light's ray runs from the light, docs/model.md §7); the reference decides on the
exact segment from p.  Points whose shadow ray passes a
silhouette between the two are lit in one and dark in the other
(:mod:`scenecompiler.reference.visibility`); the pass rule excuses exactly those pixels.
"""
from __future__ import annotations

import numpy as np
import pytest
from helpers.usd_text import write

from scenecompiler.validation.passrule import judge
from scenecompiler.reference import shade_points
from scenecompiler.reference.float32 import RAY_EPSILON, float32_offset
from scenecompiler.reference.visibility import float32_origin_reference

C, R, LIGHT = np.array([0.0, 1.0, 0.0]), 1.0, np.array([-4.0, 2.5, 0.0])


def _scene(tmp_path, extra: str = ""):
    from scenecompiler.load import load_scene
    h = 20.0
    p = write(tmp_path, f"""
def Xform "World" {{
    def Mesh "Floor" {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({-h}, 0, {h}), ({h}, 0, {h}), ({h}, 0, {-h}), ({-h}, 0, {-h})]
        normal3f[] normals = [(0, 1, 0)] (interpolation = "constant")
        uniform token subdivisionScheme = "none"
        color3f[] primvars:displayColor = [(0.6, 0.6, 0.6)] }}
    def Sphere "Ball" {{
        double radius = {R}
        double3 xformOp:translate = (0, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"] }}
    def SphereLight "Light" {{
        bool treatAsPoint = true
        float inputs:intensity = 10
        double3 xformOp:translate = ({LIGHT[0]}, {LIGHT[1]}, {LIGHT[2]})
        uniform token[] xformOpOrder = ["xformOp:translate"] }}
{extra}
    def Camera "Camera" {{
        double3 xformOp:translate = (0, 10, 30)
        uniform token[] xformOpOrder = ["xformOp:translate"] }}
}}
def RenderSettings "Settings" {{
    rel camera = </World/Camera>
    uniform int2 resolution = (16, 8)
    token phong:mode = "physical" }}
""")
    return load_scene(str(p), mode="physical")


def _blocked(o: np.ndarray) -> np.ndarray:
    """Closed form: the segment o -> LIGHT meets the sphere (its distance to C is below R)."""
    d = LIGHT - o
    t = np.clip(np.einsum("ij,ij->i", C - o, d) / np.einsum("ij,ij->i", d, d), 0, 1)
    return np.linalg.norm(o + t[:, None] * d - C, axis=1) < R


def _boundary(offset: float) -> float:
    """x of the far shadow edge on the floor (z = 0) for shadow rays started ``offset`` above it."""
    lo, hi = 1.0, 19.0   # lo in the shadow, hi lit
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _blocked(np.array([[mid, offset, 0.0]]))[0] else (lo, mid)
    return 0.5 * (lo + hi)


def test_float32_origin_decides_visibility_as_its_closed_form(tmp_path):
    scene = _scene(tmp_path)
    floor = next(i for i, s in enumerate(scene.shapes) if type(s).__name__ == "TriangleMesh")
    x_exact = _boundary(0.0)
    delta = float32_offset(np.array([[x_exact, 0.0, 0.0]]))[0]
    assert delta == pytest.approx((1 + x_exact) * RAY_EPSILON)
    x32 = _boundary(delta)
    # the float32 start (above the exact one) moves the far shadow edge nearer by centimetres here
    assert 1e-3 < x_exact - x32 < 0.05
    xs = np.linspace(x32 - 0.5 * (x_exact - x32), x_exact + 0.5 * (x_exact - x32), 41)
    xs = xs[(np.abs(xs - x_exact) > 1e-6) & (np.abs(xs - x32) > 1e-6)]
    P = np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=1)
    N = np.tile([0.0, 1.0, 0.0], (len(xs), 1))
    ids = np.full(len(xs), floor)
    ref = shade_points(scene, P, N, ids, mode="physical")
    alt = float32_origin_reference(scene, P, N, ids, mode="physical")
    exact_lit = ~_blocked(P)
    f32_lit = ~_blocked(P + float32_offset(P)[:, None] * N)
    assert np.array_equal(ref[:, 0] > 0, exact_lit)     # the reference: the exact segment
    assert np.array_equal(alt[:, 0] > 0, f32_lit)       # the float32 start, as the closed form says
    ambiguous = exact_lit != f32_lit
    assert 0 < ambiguous.sum() < len(xs)                # the band between the two edges, and only it
    assert np.allclose(alt[~ambiguous], ref[~ambiguous], rtol=0, atol=1e-15)
    assert np.all(ref[ambiguous] == 0) and np.all(alt[ambiguous] > 0)   # dark in float64, lit in float32


@pytest.mark.parametrize("extra", ["", """
    def DistantLight "Sun" {
        float inputs:intensity = 2
        float inputs:angle = 0
        float3 xformOp:rotateXYZ = (-60, 20, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"] }
    def SphereLight "Spot" (
        prepend apiSchemas = ["ShapingAPI"] ) {
        bool treatAsPoint = true
        float inputs:intensity = 30
        float inputs:shaping:cone:angle = 40
        float inputs:shaping:cone:softness = 0.2
        double3 xformOp:translate = (3, 4, 1)
        float3 xformOp:rotateXYZ = (-80, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"] }
    def SphereLight "AtPoint" {
        bool treatAsPoint = true
        float inputs:intensity = 1
        double3 xformOp:translate = (0.5, 0, 0) }"""])
def test_all_lights_at_once_is_the_per_light_loop_to_the_bit(tmp_path, extra):
    """The batched re-evaluation (``batched``) against the per-light loop, to the bit: points
    in the float32 band of the point light's shadow edge, lit and dark ones, on the sphere, one at a
    point light (the d = 0 rule), with a spot (its cone's points) and an ideal sun."""
    scene = _scene(tmp_path, extra)
    floor = next(i for i, s in enumerate(scene.shapes) if type(s).__name__ == "TriangleMesh")
    ball = next(i for i, s in enumerate(scene.shapes) if type(s).__name__ == "Sphere")
    x_exact, x32 = _boundary(0.0), None
    x32 = _boundary(float32_offset(np.array([[x_exact, 0.0, 0.0]]))[0])
    xs = np.concatenate([np.linspace(x32 - 0.01, x_exact + 0.01, 31), [-6.0, 0.5, 3.0, 2.9]])
    P = np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=1)
    N = np.tile([0.0, 1.0, 0.0], (len(xs), 1))
    ids = np.full(len(xs), floor)
    a = np.linspace(0.1, 3.0, 12)
    Ns = np.stack([np.cos(a), np.sin(a), 0.3 * np.sin(3 * a)], axis=1)
    Ns /= np.linalg.norm(Ns, axis=1, keepdims=True)
    P, N = np.concatenate([P, C + R * Ns]), np.concatenate([N, Ns])
    ids = np.concatenate([ids, np.full(len(a), ball)])
    P = P.astype(np.float32).astype(np.float64)    # float32 hit points, as the render's
    runs = {}
    for batched in (False, True):
        runs[batched] = float32_origin_reference(scene, P, N, ids, mode="physical", batched=batched)
    assert runs[True].tobytes() == runs[False].tobytes()
    ref = shade_points(scene, P, N, ids, mode="physical")
    assert np.count_nonzero(np.abs(runs[True] - ref).max(axis=1) > 1e-6) > 0   # the band is in there
    # validate's reuse of the aov reference (shade_points at the same points) as I: the same, to the bit
    for batched in (False, True):
        again = float32_origin_reference(scene, P, N, ids, mode="physical", reference=ref, batched=batched)
        assert again.tobytes() == runs[True].tobytes()
    # and it is the given I that the float32 visibility corrects (not a shade of its own)
    shifted = float32_origin_reference(scene, P, N, ids, mode="physical", reference=ref + 0.5)
    assert np.allclose(shifted, runs[True] + 0.5, rtol=1e-12, atol=1e-12)
    with pytest.raises(Exception, match="reference colours"):
        float32_origin_reference(scene, P, N, ids, mode="physical", reference=ref[:-1])


def test_a_wrong_value_is_not_explained(tmp_path):
    from scenecompiler.validation.visibility_check import aov_reevaluation, explain_visibility
    scene = _scene(tmp_path)

    def _explain_visibility(scene, mode, render, ref, hits, tol):
        reevaluate, cand = aov_reevaluation(scene, mode, ref, hits)
        return explain_visibility(render, ref, tol, reevaluate, cand)

    floor = next(i for i, s in enumerate(scene.shapes) if type(s).__name__ == "TriangleMesh")
    x_exact = _boundary(0.0)
    xs = np.array([x_exact - 1e-4, x_exact - 1e-3, 0.5, -6.0])   # two in the band, one dark, one lit
    P = np.stack([xs, np.zeros(4), np.zeros(4)], axis=1)
    N = np.tile([0.0, 1.0, 0.0], (4, 1))
    ids = np.full(4, floor)
    ref = shade_points(scene, P, N, ids, mode="physical")
    alt = float32_origin_reference(scene, P, N, ids, mode="physical")
    render = alt.copy()
    assert np.all(ref[:3] == 0) and np.all(alt[:2] > 1e-4) and alt[2, 0] == 0 and ref[3, 0] > 0.05
    render[3] *= 1.01                      # a real 1% error at a lit point
    render[2] += 1e-3                      # light where the model has none
    # 96 more pixels that agree
    k = 100
    P, N, ids = (np.concatenate([a, np.repeat(a[3:4], k - 4, axis=0)]) for a in (P, N, ids))
    ref, render = (np.concatenate([a, np.repeat(ref[3:4], k - 4, axis=0)]) for a in (ref, render))
    hits = {"positions": P, "normals": N, "shape_ids": ids, "uvs": None}
    m = _explain_visibility(scene, "physical", render.reshape(1, k, 3), ref.reshape(1, k, 3), hits, 1e-4)
    assert m["visibility_explained_pixels"] == 2
    assert m["fraction_unexplained_over_tol"] == pytest.approx(2 / k)
    # every pixel of a small image over tol: still re-evaluated (a light within float32 reach of a
    # surface flips areas, tests/validation/test_light_in_reach.py), and the wrong values still fail
    m = _explain_visibility(scene, "physical", render[:4].reshape(1, 4, 3), ref[:4].reshape(1, 4, 3),
                            {kk: (v[:4] if v is not None else None) for kk, v in hits.items()}, 1e-4)
    assert m["visibility_explained_pixels"] == 2 and m["fraction_unexplained_over_tol"] == 0.5


def test_area_light_surfaces_block_the_float32_rays_too(tmp_path):
    """An area light's own surface blocks delta lights (docs/model.md §6) for the float32 start as well."""
    rect = """    def RectLight "Panel" {
        float inputs:width = 2
        float inputs:height = 2
        float inputs:intensity = 1
        double3 xformOp:translate = (-3, 1.25, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"] }"""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    scene, bare = _scene(tmp_path / "a", rect), _scene(tmp_path / "b")
    floor = next(i for i, s in enumerate(scene.shapes) if type(s).__name__ == "TriangleMesh")
    P, N, ids = np.array([[-2.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]), np.array([floor])
    ref = shade_points(scene, P, N, ids, mode="physical")
    alt = float32_origin_reference(scene, P, N, ids, mode="physical")
    lit = shade_points(bare, P, N, ids, mode="physical")
    assert lit[0, 0] > 0.05                              # the point light alone lights the point
    assert np.allclose(alt, ref, rtol=0, atol=1e-15)     # behind the panel in both


def _metrics(share, unexplained=None):
    m = {"fraction_scaled_over_tol": share, "fraction_over_tol": share, "max_scaled_error": 1e-2,
         "nan_pixels": 0, "inf_pixels": 0}
    if unexplained is not None:
        m.update(fraction_unexplained_over_tol=unexplained, visibility_explained_pixels=7)
    return {"aov": m}


def test_judge_holds_the_unexplained_share_to_the_allowance():
    assert judge(_metrics(0.005, 0.0), "aov", tol=1e-4, visibility=True)[0]
    assert "7 pixels" in judge(_metrics(0.005, 0.0), "aov", tol=1e-4, visibility=True)[1]
    assert not judge(_metrics(0.005, 0.002), "aov", tol=1e-4, visibility=True)[0]
    assert not judge(_metrics(0.005), "aov", tol=1e-4, visibility=True)[0]      # older records: every pixel
    assert judge(_metrics(0.0005), "aov", tol=1e-4, visibility=True)[0]
    assert not judge(_metrics(0.005, 0.0), "aov", tol=1e-4, visibility=False)[0]  # no shadows: no excuse


def test_bench_scene_64_lights_validates_physical(tmp_path, variant):
    """The 64-light bench scene (small): more than the 0.1% allowance of its pixels are over tol, every
    one explained by the float32 shadow-ray start; it failed physical validation before."""
    from scenecompiler.bench.lights import lights_scene_usda
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    p = tmp_path / "l64.usda"
    p.write_text(lights_scene_usda(64, width=160, height=100))
    r = validate_scene(str(p), ValidateOptions(mode="physical"))
    m = r.metrics["aov"]
    assert m["fraction_scaled_over_tol"] > 0.001
    assert m["visibility_explained_pixels"] == round(m["fraction_scaled_over_tol"] * 160 * 100)
    assert m["fraction_unexplained_over_tol"] == 0.0
    assert r.status == "PASS", r.criterion


def _fold_usda() -> str:
    """test_render_area's small-sphere floor with a 1 mm ridge across it, under a 3 mm SphereLight."""
    from helpers.area_scenes import SMALL_SPHERE
    ridge = """    def Mesh "Ridge" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 1, 2, 3, 3, 2, 4, 5]
        point3f[] points = [(-0.01, 0, -0.003), (0.01, 0, -0.003), (0.01, 0.001, -0.002), (-0.01, 0.001, -0.002), (0.01, 0, -0.001), (-0.01, 0, -0.001)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/Grey>
    }
"""
    out = SMALL_SPHERE.replace('    def SphereLight "Sun"', ridge + '    def SphereLight "Sun"')
    out = out.replace("float inputs:radius = 0.0005", "float inputs:radius = 0.003")
    return out.replace("float inputs:intensity = 300000", "float inputs:intensity = 300")


@pytest.mark.slow
def test_a_penumbra_moved_by_the_float32_ray_offset_fails_and_says_why(tmp_path, capsys):
    """A 1 mm ridge on a 2 cm floor, lit 6 degrees above the horizon by a 3 mm SphereLight 10 cm away:
    Mitsuba starts its shadow rays ~0.09 mm off the floor (docs/model.md §7), which shortens the
    ridge's shadow by ~0.85 mm, most of its penumbra.  The statistical check fails (Monte Carlo
    differences must be explained by noise, docs/model.md §5); against the reference with float32
    shadow-ray origins the render passes, and the record and the summary line say so and where."""
    from scenecompiler.cli import main
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = tmp_path / "fold.usda"
    path.write_text(_fold_usda())
    res = validate_scene(str(path), ValidateOptions(mode="physical"))
    st = res.record.metrics["statistical"]
    assert not res.passed and st["status"] == "fail"
    assert st["float32_origins_pass"] is True
    assert any("float32 renderer" in n and "still a FAIL" in n for n in res.record.notes)
    # the worst pixel beyond noise lies in the penumbra behind the ridge, in image coordinates
    assert 32 <= st["worst"]["y"] <= 44 and 0 <= st["worst"]["x"] < 64
    assert main(["validate", str(path), "--mode", "physical"]) == 1
    out = capsys.readouterr().out
    assert "worst pixel beyond noise (x, y) = (" in out and "worst pixel (x, y)" not in out
    assert "started where a float32 renderer starts them it passes" in out
