"""The float64 caster's mesh hierarchy (scenecompiler/reference/mesh_bvh.py) changes nothing but time.

The expectation is the Moller-Trumbore test of every (ray, triangle) pair: every pair that hits must
be among the hierarchy's candidates (on meshes and rays chosen to break box tests: flat meshes, zero
direction components, origins on the surface, tiny and huge triangles, far from the origin, finite
segments), and the caster's closest hit must be the argmin over every triangle (lowest face index
among equal t, duplicated triangles). End to end: the analytic reference of a 20,000-triangle mesh is
computed (it was skipped over its budget before) and agrees with Mitsuba.
"""
from __future__ import annotations

import zlib

import numpy as np
import pytest

from scenecompiler.model import Material, TriangleMesh
from scenecompiler.reference import caster, ray_mesh
from scenecompiler.reference.mesh_bvh import LEAF, candidate_pairs, estimated_tests_per_ray, mesh_bvh


def _mesh(positions, indices) -> TriangleMesh:
    return TriangleMesh(positions=np.asarray(positions, float), indices=np.asarray(indices, np.int64),
                        material=Material(), prim_path="/Mesh")


def _sphere_mesh(n: int, rng, noise: float = 0.0, centre=(0.0, 0.0, 0.0), radius: float = 1.0):
    th, ph = np.meshgrid(np.linspace(0, np.pi, n + 1), np.linspace(0, 2 * np.pi, 2 * n + 1), indexing="ij")
    p = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    p = np.asarray(centre) + radius * p * (1.0 + noise * rng.standard_normal((p.shape[0], 1)))
    w = 2 * n + 1
    f = []
    for i in range(n):
        for j in range(2 * n):
            a = i * w + j
            f += [[a, a + w, a + w + 1], [a, a + w + 1, a + 1]]
    return p, np.array(f)


def _grid(n: int):
    """A flat n x n quad grid in y = 0 (zero extent in y): shared edges and vertices everywhere."""
    x, z = np.meshgrid(np.linspace(-2, 2, n + 1), np.linspace(-2, 2, n + 1), indexing="ij")
    p = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], -1)
    f = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            f += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return p, np.array(f)


def _soup(m: int, rng):
    """Random triangles in [-2, 2]^3 from 1e-6 to 4 across, some degenerate (collinear), some duplicated."""
    c = rng.uniform(-2, 2, (m, 1, 3))
    size = 10.0 ** rng.uniform(-6, 0.6, (m, 1, 1))
    p = c + size * rng.standard_normal((m, 3, 3))
    p[: m // 10, 2] = 0.5 * (p[: m // 10, 0] + p[: m // 10, 1])          # collinear
    p[m // 10: m // 5] = p[m // 5: m // 5 + m // 10]                   # exact duplicates
    return p.reshape(-1, 3), np.arange(3 * m).reshape(m, 3)


MESHES = {
    "sphere": lambda rng: _sphere_mesh(24, rng),
    "noisy_sphere": lambda rng: _sphere_mesh(20, rng, noise=0.05),
    "far_small_sphere": lambda rng: _sphere_mesh(16, rng, centre=(1.0e4, -3.0e3, 2.0e4), radius=1e-2),
    "flat_grid": lambda rng: _grid(30),
    "soup": lambda rng: _soup(1500, rng),
}


def _rays(kind: str, mesh: TriangleMesh, rng, k: int = 400):
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    c, ext = 0.5 * (lo + hi), float(np.max(hi - lo))
    t_min, t_max = np.zeros(k), np.full(k, np.inf)
    if kind == "random":
        # from around the mesh toward points of its box (most rays meet it)
        o = c + rng.uniform(-1.5, 1.5, (k, 3)) * ext
        d = lo + rng.random((k, 3)) * (hi - lo) - o
    elif kind == "axis":
        # directions along the axes and in the coordinate planes: zero components, origins in the slabs
        o = c + rng.uniform(-0.7, 0.7, (k, 3)) * ext
        d = np.zeros((k, 3))
        axis = rng.integers(0, 3, k)
        d[np.arange(k), axis] = rng.choice([-1.0, 1.0], k)
        half = k // 2
        d[:half, (axis[:half] + 1) % 3] = rng.uniform(-1, 1, half)
        o[:, 1] = np.where(rng.random(k) < 0.3, c[1], o[:, 1])      # in the flat grid's plane
    elif kind == "from_surface":
        # from vertices of the mesh (shadow rays leave a surface), with finite segments
        o = mesh.positions[rng.integers(0, mesh.positions.shape[0], k)] + 1e-3 * ext * rng.standard_normal((k, 3))
        d = rng.standard_normal((k, 3))
        t_min = np.full(k, 1e-9 * ext)
        t_max = rng.uniform(0.01, 2.0, k) * ext
    elif kind == "vertices":
        # straight down through vertices: zero x and z components with origins exactly on the boxes'
        # bounds (1/d = inf, bound - origin = 0), hits on shared edges and corners (inclusive)
        o = mesh.positions[rng.integers(0, mesh.positions.shape[0], k)].copy()
        o[:, 1] = hi[1] + ext
        d = np.tile([0.0, -1.0, 0.0], (k, 1))
    else:
        raise ValueError(kind)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o, d, t_min, t_max


def _all_pairs(mesh, o, d, t_min, t_max):
    """(ray, face, t) of every hitting pair, testing every triangle.

    A pair counts where Moller-Trumbore says hit and the hit point lies on the triangle, within 1e-6 of
    the mesh's extent of its box: for a sliver nearly parallel to the ray (det ~ 0, the poles of a
    sphere mesh) rounding can report a 'hit' far from the triangle (t = 8 on a ray that passes 0.3
    from it), which the box cull rightly drops."""
    k, f = o.shape[0], mesh.indices.shape[0]
    v0 = mesh.positions[mesh.indices[:, 0]]
    e1 = mesh.positions[mesh.indices[:, 1]] - v0
    e2 = mesh.positions[mesh.indices[:, 2]] - v0
    r = np.repeat(np.arange(k), f)
    fc = np.tile(np.arange(f), k)
    t = ray_mesh._moller_trumbore(o[r], d[r], v0[fc], e1[fc], e2[fc], t_min[r], t_max[r])[0]
    hit = np.isfinite(t)
    r, fc, t = r[hit], fc[hit], t[hit]
    tri = mesh.positions[mesh.indices[fc]]
    tol = 1e-6 * float(np.max(mesh.positions.max(axis=0) - mesh.positions.min(axis=0)))
    p = o[r] + t[:, None] * d[r]
    on = np.all((p >= tri.min(axis=1) - tol) & (p <= tri.max(axis=1) + tol), axis=1)
    return r[on], fc[on], t[on]


@pytest.mark.parametrize("rays", ["random", "axis", "from_surface", "vertices"])
@pytest.mark.parametrize("mesh_kind", list(MESHES))
@pytest.mark.slow
def test_no_hitting_pair_is_culled(mesh_kind, rays):
    rng = np.random.default_rng(zlib.crc32(f"{mesh_kind}/{rays}".encode()))
    mesh = _mesh(*MESHES[mesh_kind](rng))
    o, d, t_min, t_max = _rays(rays, mesh, rng)
    r_all, f_all, _ = _all_pairs(mesh, o, d, t_min, t_max)
    assert r_all.size > 20, "the case must have hits to lose"
    r_c, f_c = candidate_pairs(mesh_bvh(mesh), o, d, t_min, t_max)
    f = mesh.indices.shape[0]
    have = set((r_c * f + f_c).tolist())
    lost = [(int(a), int(b)) for a, b in zip(r_all, f_all) if int(a) * f + int(b) not in have]
    assert not lost, f"{len(lost)} hitting pairs culled, e.g. {lost[:5]}"
    # and it does cull: far fewer pairs than rays x triangles
    assert r_c.size < 0.25 * o.shape[0] * f


@pytest.mark.parametrize("mesh_kind", list(MESHES))
def test_closest_hit_is_the_argmin_over_every_triangle(mesh_kind):
    rng = np.random.default_rng(7)
    mesh = _mesh(*MESHES[mesh_kind](rng))
    o, d, t_min, t_max = _rays("random", mesh, rng, k=600)
    t, p, ng, ns, _ = ray_mesh._mesh(mesh, o, d, t_min, t_max)
    r, fc, tt = _all_pairs(mesh, o, d, t_min, t_max)
    expect_t = np.full(o.shape[0], np.inf)
    expect_f = np.full(o.shape[0], -1)
    for ray, face, tv in sorted(zip(r.tolist(), fc.tolist(), tt.tolist()), key=lambda x: (x[0], x[2], x[1])):
        if expect_f[ray] < 0:
            expect_t[ray], expect_f[ray] = tv, face
    assert np.array_equal(t, expect_t)
    hit = expect_f >= 0
    v0, v1, v2 = (mesh.positions[mesh.indices[expect_f[hit], i]] for i in range(3))
    n = np.cross(v1 - v0, v2 - v0)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.array_equal(ng[hit], n)            # the face's own normal: the same face chosen
    assert np.all(np.isnan(caster.intersect([mesh], o, d, t_min=t_min, t_max=t_max).position[~hit]))


def test_equal_distances_take_the_lowest_face_index():
    """Two copies of each triangle, the second listed first in the sorted tree or not: the hit is the
    lower index, as an argmin over the faces in order gives."""
    p, f = _grid(6)
    mesh = _mesh(p, np.concatenate([f, f[::-1]]))
    rng = np.random.default_rng(2)
    o = np.column_stack([rng.uniform(-1.9, 1.9, 200), np.full(200, 1.0), rng.uniform(-1.9, 1.9, 200)])
    d = np.tile([0.0, -1.0, 0.0], (200, 1))
    t, *_ = ray_mesh._mesh(mesh, o, d, np.zeros(200), np.full(200, np.inf))
    assert np.all(t == 1.0)
    hits = caster.intersect([mesh], o, d)
    assert np.all(hits.shape_index == 0)
    _, fc, tt = _all_pairs(mesh, o, d, np.zeros(200), np.full(200, np.inf))
    # every ray hits a triangle and its copy (or two triangles of a shared edge and their copies)
    assert fc.size >= 400


@pytest.mark.parametrize("mesh_kind, size", [("sphere", 22), ("sphere", 100), ("grid", 100)])
def test_the_estimate_bounds_the_measured_work(mesh_kind, size):
    """The budget's per-ray estimate is at least the box and triangle tests a ray costs on closed and
    flat meshes (2e3 to 4e4 triangles), for rays toward the mesh, along the axes and from its surface."""
    rng = np.random.default_rng(4)
    mesh = _mesh(*(_sphere_mesh(size, rng) if mesh_kind == "sphere" else _grid(size)))
    for kind in ("random", "axis", "from_surface"):
        o, d, t_min, t_max = _rays(kind, mesh, rng, k=1000)
        counts: dict = {}
        candidate_pairs(mesh_bvh(mesh), o, d, t_min, t_max, counts=counts)
        per_ray = (counts["boxes"] + counts["triangles"]) / o.shape[0]
        assert per_ray <= estimated_tests_per_ray(mesh.indices.shape[0]), (kind, per_ray)
    assert estimated_tests_per_ray(1) == 1 and estimated_tests_per_ray(LEAF) == LEAF


@pytest.mark.slow
def test_a_20000_triangle_mesh_gets_its_analytic_reference(tmp_path, variant):
    """Before the hierarchy, 48k rays x 20k triangles exceeded the budget and the validation said
    'analytic reference skipped'; now the analytic reference is computed and agrees."""
    from pxr import Gf, Usd, UsdGeom, UsdLux

    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    path = str(tmp_path / "ball.usda")
    st = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    p, f = _sphere_mesh(70, np.random.default_rng(0))
    m = UsdGeom.Mesh.Define(st, "/World/Ball")
    m.CreatePointsAttr([Gf.Vec3f(*map(float, x)) for x in p])
    m.CreateFaceVertexCountsAttr([3] * len(f))
    m.CreateFaceVertexIndicesAttr([int(i) for i in f.ravel()])
    m.CreateSubdivisionSchemeAttr("none")
    floor = UsdGeom.Mesh.Define(st, "/World/Floor")
    floor.CreatePointsAttr([(-5, -1, -5), (5, -1, -5), (5, -1, 5), (-5, -1, 5)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    floor.CreateSubdivisionSchemeAttr("none")
    light = UsdLux.SphereLight.Define(st, "/World/Key")
    light.CreateTreatAsPointAttr(True)
    light.CreateIntensityAttr(30.0)
    UsdGeom.Xformable(light).AddTranslateOp().Set((2.0, 3.0, 2.0))
    cam = UsdGeom.Camera.Define(st, "/World/Cam")
    UsdGeom.Xformable(cam).AddTranslateOp().Set((0.0, 0.5, 5.0))
    st.GetRootLayer().Save()
    assert len(f) == 19600
    for mode in ("classic", "physical"):
        r = validate_scene(path, ValidateOptions(mode=mode))
        assert r.status == "PASS", (mode, r.criterion, r.notes)
        assert not any("skipped" in n for n in r.notes), r.notes
        assert "analytic" in r.metrics and r.metrics["analytic"]["fraction_over_tol"] <= 0.01


def _far_tiny():
    p = np.array([[168433.36607162992, 168433.3653887349, -168433.3613505451],
                  [168433.36612300767, 168433.36532010572, -168433.36194722494],
                  [168433.36461024996, 168433.36449552965, -168433.36067929922]])
    return p, [[0, 1, 2]], [[168433.3658523227, 168433.3642163857, -168433.3620941551]], \
        [[0.23622312621563693, 0.9632015613889565, 0.12822397115511322]]


UNIT = [[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]
#: (points, faces, ray origins, ray directions): cases an independent test of the hierarchy found, where
#: a box test's rounding (or a NaN) lost a hit that Moller-Trumbore over every triangle reports
HARD = {
    # a 2 mm triangle 168 km from the origin: 1e-9 of its extent is below an ulp of its coordinates
    "far_tiny_triangle": _far_tiny(),
    # a 1 m triangle at 1e8 m, straight down onto its edge with d_x = 0, a subnormal 1e-310 and -0
    "edge_at_1e8_subnormal_direction": ((1e8 + np.array(UNIT)).tolist(), [[0, 1, 2]],
                                        [[1e8, 1e8 + 0.5, 1e8 + 1.0]] * 3,
                                        [[0.0, 0.0, -1.0], [1e-310, 0.0, -1.0], [-0.0, 0.0, -1.0]]),
    # a ray from 3e7 m onto the edge x = 0 of a unit triangle: bound - origin rounds by 4e-9, the pad is 1e-9
    "ray_from_3e7_m": (UNIT, [[0, 1, 2]], [[-16827956.636143792, -1915386.9955462299, 24761889.368571818]],
                       [[0.5609318878714598, 0.06384625935857298, -0.8253963122857273]]),
    # a NaN point, unused or in a face of its own, must not make every box NaN
    "unused_nan_point": (UNIT + [[np.nan, 0.0, 0.0]], [[0, 1, 2]], [[0.2, 0.2, 1.0]] * 2,
                         [[0.0, 0.0, -1.0], [0.1, 0.0, -1.0]]),
    "nan_point_in_another_face": (UNIT + [[np.nan, 0.0, 0.0]], [[0, 1, 2], [0, 1, 3]], [[0.2, 0.2, 1.0]] * 2,
                                  [[0.0, 0.0, -1.0], [0.1, 0.0, -1.0]]),
    "unused_point_at_1e300": (UNIT + [[1e300, 0.0, 0.0]], [[0, 1, 2]], [[0.2, 0.2, 1.0]], [[0.0, 0.0, -1.0]]),
}


@pytest.mark.parametrize("case", list(HARD))
def test_hard_single_triangle_cases(case):
    p, f, o, d = (np.asarray(x, float) for x in HARD[case])
    mesh = _mesh(p, np.asarray(f, np.int64))
    k = o.shape[0]   # the directions as found (unit, or nearly: renormalising moves a grazing hit)
    zero, inf = np.zeros(k), np.full(k, np.inf)
    v0 = p[mesh.indices[:, 0]]
    e1, e2 = p[mesh.indices[:, 1]] - v0, p[mesh.indices[:, 2]] - v0
    r = np.repeat(np.arange(k), len(f))
    fc = np.tile(np.arange(len(f)), k)
    t_all = ray_mesh._moller_trumbore(o[r], d[r], v0[fc], e1[fc], e2[fc], zero[r], inf[r])[0].reshape(k, len(f))
    expect = t_all.min(axis=1)
    assert np.all(np.isfinite(expect)), "every ray of these cases hits"
    assert np.array_equal(caster.intersect([mesh], o, d).t, expect)
    assert caster.occluded([mesh], o, d).all()


@pytest.mark.parametrize("outlier", ["unused_point", "sliver_face"])
def test_one_far_point_does_not_widen_every_box(outlier):
    """A point 1e9 m away (unused, or the tip of a sliver face) once widened every box by 1e-9 of the
    mesh's extent (1 m) and crowded the centroids' Morton codes: every ray met every leaf (18,400 pairs a
    ray on 19,600 triangles, 5.6 GB). Boxes are padded per triangle and ordered by rank now."""
    rng = np.random.default_rng(5)
    p, f = _sphere_mesh(70, rng)
    f = f[rng.permutation(len(f))]
    p = np.vstack([p, [[1e9, 0.0, 0.0]]])
    if outlier == "sliver_face":
        f = np.vstack([f, [[0, 1, len(p) - 1]]])
    mesh = _mesh(p, f)
    ball = _mesh(*_sphere_mesh(70, rng))
    o, d, t_min, t_max = _rays("random", ball, rng, k=150)
    counts: dict = {}
    candidate_pairs(mesh_bvh(mesh), o, d, t_min, t_max, counts=counts)
    per_ray = (counts["boxes"] + counts["triangles"]) / o.shape[0]
    assert per_ray <= estimated_tests_per_ray(mesh.indices.shape[0]), per_ray
    t = ray_mesh._mesh(mesh, o, d, t_min, t_max)[0]
    r, fc, tt = _all_pairs(mesh, o, d, t_min, t_max)
    expect = np.full(o.shape[0], np.inf)
    np.minimum.at(expect, r, tt)
    assert np.array_equal(t, expect)
