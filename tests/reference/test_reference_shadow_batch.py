"""Shadow rays in bulk: the caster's segment-box cull, the two-ray rule traced in its cheap order, and the
physical model's shadow rays of many lights in one caster call -- each the same answer, to the bit, as
the plain computation (docs/model.md §2, §3: only what lies between p and the light blocks it)."""
from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from scenecompiler.bench.lights import lights_scene_usda
from scenecompiler.model import Disk, Light, Rectangle, Sphere, TriangleMesh
from scenecompiler.reference import (
    caster,
    intersect,
    occluded,
    shade,
    shade_points,
)
from scenecompiler.reference import classic, physical, shadow_rays
from scenecompiler.usd import read_stage

SHAPES = (
    Sphere("/S", center=(0.3, -0.2, 0.1), radius=0.7),
    Sphere("/Far", center=(1e4, 2e4, -3e4), radius=2.5),          # far from the origin: large |c|
    Disk("/D", center=(-1.0, 0.5, 0.0), normal=(0.2, 1.0, -0.3), radius=0.6),
    Rectangle("/R", center=(0.5, 1.0, -0.8), u=(0.8, 0.0, 0.1), v=(0.1, 0.2, 0.7)),
    TriangleMesh("/M", np.array([(-2.0, -1.0, -2.0), (2.0, -1.0, -2.0), (2.0, -1.0, 2.0), (-2.0, -1.0, 2.0)]),
                 np.array([(0, 1, 2), (0, 2, 3)])),
)


def _rays(rng: np.random.Generator, k: int):
    """Random segments, and the hard ones for a cull: grazing the first sphere (the line at r (1 +- 1e-12)
    from its centre), ending just before or after its surface, aimed at the far sphere, along an axis
    (zero direction components), unbounded, and starting on the flat mesh's plane."""
    o = rng.normal(size=(k, 3)) * 2.0
    d = rng.normal(size=(k, 3))
    tmax = rng.random(k) * 4.0
    s = SHAPES[0]
    c, r = np.asarray(s.center), s.radius
    q = k // 6
    # grazing: a unit direction perpendicular to (c - o), and o placed so the line passes at r(1 +- 1e-12)
    u = rng.normal(size=(q, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(u, rng.normal(size=(q, 3)))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    off = r * (1.0 + rng.choice([-1e-12, 0.0, 1e-12], q))
    o[:q] = c + off[:, None] * w - 3.0 * u
    d[:q] = u
    tmax[:q] = 6.0
    # ending just short of / just past the sphere (the exact t of its near hit, +- a few ulps)
    a, b = q, 2 * q
    d[a:b] = (c - o[a:b]) / np.linalg.norm(c - o[a:b], axis=1, keepdims=True)
    dist = np.linalg.norm(c - o[a:b], axis=1) - r
    tmax[a:b] = np.where(dist > 0, dist * (1.0 + rng.choice([-4e-16, 0.0, 4e-16], q)), 1.0)
    # toward the far sphere (centre offset by 1e-3 r), unbounded
    a, b = 2 * q, 3 * q
    fc = np.asarray(SHAPES[1].center)
    d[a:b] = fc + rng.normal(size=(q, 3)) * 2.0 - o[a:b]
    tmax[a:b] = np.inf
    # axis-aligned directions (inf * 0 in the segment box), a third of them unbounded
    a, b = 3 * q, 4 * q
    d[a:b] = 0.0
    d[np.arange(a, b), rng.integers(0, 3, q)] = rng.choice([-1.0, 1.0], q)
    tmax[a:b] = np.where(rng.random(q) < 0.33, np.inf, tmax[a:b])
    # on (or 1e-12 off) the mesh's plane y = -1, nearly parallel to it
    a, b = 4 * q, 5 * q
    o[a:b, 1] = -1.0 + rng.choice([0.0, 1e-12, -1e-12], q)
    d[a:b, 1] = rng.choice([0.0, 1e-9, -1e-9, 0.5], q)
    tmax[4 * q:] = np.where(rng.random(k - 4 * q) < 0.2, np.inf, tmax[4 * q:])
    # in (or 1e-12 off) the disk's and the rectangle's planes, nearly parallel to them, through their rims
    for s, (a, b) in ((SHAPES[2], (5 * q, 5 * q + q // 2)), (SHAPES[3], (5 * q + q // 2, k))):
        c = np.asarray(s.center)
        n = np.asarray(s.normal) if isinstance(s, Disk) else np.cross(s.u, s.v)
        n = n / np.linalg.norm(n)
        m = b - a
        t1 = np.cross(n, rng.normal(size=(m, 3)))
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        t2 = np.cross(n, t1)
        o[a:b] = c - 2.0 * t1 + rng.choice([0.0, 1e-12, -1e-12], m)[:, None] * n + rng.normal(size=(m, 1)) * 0.4 * t2
        d[a:b] = t1 + rng.choice([0.0, 1e-9, -1e-9, 1e-3], m)[:, None] * n
        tmax[a:b] = rng.choice([np.inf, 2.0, 4.0], m)
    return o, d, tmax


def test_occluded_cull_gives_the_exact_answer_on_every_shape():
    """occluded() (segment-box cull, then the exact tests) agrees with intersect() (every ray against
    every shape, no cull) on every shape kind, grazing and barely-reaching segments included."""
    rng = np.random.default_rng(11)
    o, d, tmax = _rays(rng, 12000)
    for t_min in (0.0, 1e-7):
        for s in SHAPES:
            exact = np.isfinite(intersect([s], o, d, t_min=t_min, t_max=tmax).t)
            np.testing.assert_array_equal(occluded([s], o, d, t_min=t_min, t_max=tmax), exact, err_msg=s.prim_path)
            assert 0 < exact.sum() < exact.size, s.prim_path
        every = np.isfinite(intersect(SHAPES, o, d, t_min=t_min, t_max=tmax).t)
        np.testing.assert_array_equal(occluded(SHAPES, o, d, t_min=t_min, t_max=tmax), every)


def test_segment_box_cull_leaves_out_far_rays():
    """The cull does work: short segments far from a sphere never reach its exact test."""
    rng = np.random.default_rng(3)
    o = rng.normal(size=(500, 3)) + np.array([10.0, 0.0, 0.0])
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    boxes = caster._SegmentBoxes(o, d, np.zeros(500), np.full(500, 1.0))
    lo, hi, rel = caster._shape_box(SHAPES[0])
    assert boxes.candidates(lo, hi, rel, np.zeros(500, bool)).size == 0
    near = caster._SegmentBoxes(o - np.array([10.0, 0.0, 0.0]), d, np.zeros(500), np.full(500, 1.0))
    assert near.candidates(lo, hi, rel, np.zeros(500, bool)).size > 0


def test_shadow_blocked_is_the_two_ray_rule():
    """_shadow_blocked (second ray over the wide range first, then the first ray and the narrow range
    only where needed) equals the rule traced in full: first ray everywhere, then the second ray with
    t_min2 = eps where the first is blocked, else SELF_HIT_EPS * eps (the module docstring)."""
    rng = np.random.default_rng(5)
    k, eps = 6000, 1e-5
    s = SHAPES[0]
    c, r = np.asarray(s.center), s.radius
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    P = c + r * n * (1.0 + rng.choice([-2e-6, 0.0, 2e-6], k)[:, None])   # on, inside, outside the surface
    N = n + rng.normal(size=(k, 3)) * 0.3   # shading normals off the true one (smooth-normal folds)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    L = rng.normal(size=(k, 3))
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    dist = rng.uniform(0.0, 3.0, k)
    tmax1, tmax2 = np.maximum(dist - eps, eps), np.maximum(dist - 2 * eps, eps)
    o1, o2 = P + eps * N, P + eps * L
    first = occluded(SHAPES, o1, L, t_min=eps, t_max=tmax1)
    t_min2 = np.where(first, eps, caster.SELF_HIT_EPS * eps)
    expected = occluded(SHAPES, o2, L, t_min=t_min2, t_max=np.maximum(tmax2, t_min2))
    got = shadow_rays._shadow_blocked(SHAPES, o1, o2, L, tmax1, tmax2, eps, caster.DEFAULT_MAX_TESTS)
    np.testing.assert_array_equal(got, expected)
    wide = occluded(SHAPES, o2, L, t_min=eps, t_max=tmax2)
    # every branch of the rule is exercised: first blocked / clear, narrow range blocked / clear
    assert (first & expected).any() and (~first & expected).any() and (~first & wide & ~expected).any()
    assert (~wide).any()


@pytest.fixture(scope="module")
def physical_scene(tmp_path_factory):
    """The bench scene in physical mode (floor mesh, nine spheres, point and spot lights) with a
    directional light, a point light on a sphere's surface (d -> 0 rule's neighbourhood) and a disk."""
    path = tmp_path_factory.mktemp("shadow") / "lights_12.usda"
    path.write_text(lights_scene_usda(12, width=40, height=25, mode="physical"))
    sc = read_stage(str(path))
    ball = next(s for s in sc.shapes if isinstance(s, Sphere))
    extra_lights = (Light("/Sun", "directional", color=(0.5, 0.4, 0.3), direction=(0.3, -1.0, 0.2)),
                    Light("/OnBall", "point", color=(0.2, 0.2, 0.2),
                          position=tuple(np.asarray(ball.center) + np.array([0.0, ball.radius, 0.0]))))
    disk = Disk("/Disk", center=(0.0, 2.0, 0.0), normal=(0.0, 1.0, 0.0), radius=1.5, material=ball.material)
    return replace(sc, lights=sc.lights + extra_lights, shapes=sc.shapes + (disk,))


def _points(scene, k: int = 4000):
    """Points on the floor and on the spheres, their normals and material ids."""
    rng = np.random.default_rng(9)
    balls = [s for s in scene.shapes if isinstance(s, Sphere)]
    side = float(np.ptp(scene.shapes[0].positions[:, 0]))
    P = np.column_stack([rng.uniform(-side / 2, side / 2, k), np.zeros(k), rng.uniform(-side / 2, side / 2, k)])
    N = np.tile([0.0, 1.0, 0.0], (k, 1))
    pick = rng.integers(0, len(balls), k // 2)
    n = rng.normal(size=(k // 2, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    P[: k // 2] = np.array([balls[i].center for i in pick]) + np.array([balls[i].radius for i in pick])[:, None] * n
    N[: k // 2] = n
    mats = np.array([scene.materials.index(balls[0].material)] * (k // 2)
                    + [scene.materials.index(scene.shapes[0].material)] * (k - k // 2), np.int64)
    return P, N, mats


def test_physical_shadow_rays_of_many_lights_in_one_call_are_bitwise_exact(physical_scene, monkeypatch):
    """The physical model with every light's shadow rays in one caster call, and with a call per light
    (the batch limits at 1): identical arrays, total and terms; and some light is blocked somewhere."""
    P, N, mats = _points(physical_scene)
    monkeypatch.setattr(physical, "_SHADOW_BATCH", 1 << 30)
    monkeypatch.setattr(physical, "_PENDING_POINTS", 1 << 40)
    together = shade(physical_scene, P, N, mats, mode="physical", terms=True)
    monkeypatch.setattr(physical, "_SHADOW_BATCH", 1)
    monkeypatch.setattr(physical, "_PENDING_POINTS", 1)
    alone = shade(physical_scene, P, N, mats, mode="physical", terms=True)
    for key in together:
        assert np.array_equal(together[key].view(np.uint64), alone[key].view(np.uint64)), key
    unshadowed = shade(replace(physical_scene, shapes=()), P, N, mats, mode="physical",
                       materials=physical_scene.materials)
    assert (together["total"] < unshadowed - 1e-9).any() and together["total"].max() > 0


def test_physical_shade_points_blocks_change_no_value(physical_scene):
    """shade_points in one block and point by point in small groups: the same values (per-point work)."""
    P, N, mats = _points(physical_scene, 600)
    a = shade_points(physical_scene, P, N, material_ids=mats, mode="physical")
    b = np.concatenate([shade_points(physical_scene, P[k:k + 37], N[k:k + 37], material_ids=mats[k:k + 37],
                                     mode="physical") for k in range(0, 600, 37)])
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_spot_cone_points_leave_out_only_dark_points_and_change_no_value(physical_scene, monkeypatch):
    """A spot light is evaluated only at the points its cone may reach (_spot_cone_points): every point
    left out has spot factor 0 (factors.spot_factor over all points), and the model with and without the
    cull is bitwise the same -- with a narrow spot whose cone holds one point, and a spot at a shading
    point (the d = 0 rule: L := N, always kept)."""
    from scenecompiler.reference.factors import spot_factor
    from scenecompiler.reference.light_geometry import _light_geometry, _spot_cone_points
    P, N, mats = _points(physical_scene)
    # the target: the floor point (the second half) farthest from every sphere
    centres = np.array([s.center for s in physical_scene.shapes if isinstance(s, Sphere)])
    gap = np.min(np.linalg.norm(P[:, None, [0, 2]] - centres[None, :, [0, 2]], axis=-1), axis=1)
    ti = P.shape[0] // 2 + int(np.argmax(gap[P.shape[0] // 2:]))
    target = P[ti]
    narrow = Light("/Narrow", "spot", color=(3.0, 3.0, 3.0), position=tuple(target + np.array([0.0, 1.0, 0.0])),
                   direction=(0.0, -1.0, 0.0), cutoff_angle=0.5, softness=0.3)
    at_point = Light("/AtPoint", "spot", color=(1.0, 1.0, 1.0), position=tuple(P[-3]), direction=(0.0, -1.0, 0.0),
                     cutoff_angle=30.0)
    scene = replace(physical_scene, lights=physical_scene.lights + (narrow, at_point))
    spots = [l for l in scene.lights if l.kind == "spot"]
    for light in spots:
        keep = _spot_cone_points(light, P)
        if keep is None:
            continue
        out = np.setdiff1d(np.arange(P.shape[0]), keep)
        wi, _ = _light_geometry(light, P, N)
        assert np.all(spot_factor(light, wi)[out] == 0), light.prim_path
    assert _spot_cone_points(narrow, P).size <= 3
    assert P.shape[0] - 3 in _spot_cone_points(at_point, P)
    culled = shade(scene, P, N, mats, mode="physical", terms=True)
    monkeypatch.setattr(physical, "_spot_cone_points", lambda light, pts: None)
    every = shade(scene, P, N, mats, mode="physical", terms=True)
    for key in culled:
        assert np.array_equal(culled[key].view(np.uint64), every[key].view(np.uint64)), key
    without = shade(replace(scene, lights=scene.lights[:-2] + (at_point,)), P, N, mats, mode="physical")
    assert np.all(culled["total"][ti] > without[ti] + 0.5)   # the narrow spot lights its point: 3 / 1 m^2 x 0.6/pi


def test_sphere_cone_masks_keep_every_ray_a_sphere_blocks():
    """_sphere_cone_masks (the second shadow rays' cull against spheres by their cone from the light)
    keeps every ray that the exact test finds blocked by a sphere, over both of its ranges: rays
    grazing a sphere (the line at r (1 +- 1e-12) from its centre), lights inside a sphere, on its
    surface and just outside it, far from the origin, and points within a few eps of the light."""
    rng = np.random.default_rng(5)
    eps = 1e-4
    e = caster.SELF_HIT_EPS * eps
    spheres = (Sphere("/A", center=(0.0, 1.0, 0.0), radius=1.0), Sphere("/B", center=(3.0, 0.5, -1.0), radius=0.5),
               Sphere("/Far", center=(1e4, 2e4, -3e4), radius=2.5))
    lights = [np.array([0.5, 3.5, 0.2]), np.array([0.0, 1.2, 0.1]), np.array([0.0, 2.0, 0.0]),
              np.array([0.0, 2.0 + 1e-9, 0.0]), np.array([3.0, 1.0 + 1e-12, -1.0]),
              np.array([1e4 + 4.0, 2e4, -3e4 + 1.0])]
    kept_hits = 0
    for q in lights:
        k = 3000
        P = q + rng.normal(size=(k, 3)) * np.where(np.abs(q).max() > 100, 8.0, 3.0)
        # grazing: p on a line through q tangent to a sphere, at r (1 +- 1e-12) from its centre
        for j, s in enumerate(spheres):
            c, r = np.asarray(s.center), s.radius
            if np.linalg.norm(c - q) <= r * 1.01:
                continue
            m = k // 6
            sl = slice(j * m, (j + 1) * m)
            w = rng.normal(size=(m, 3))
            w -= np.outer(w @ (c - q), c - q) / np.dot(c - q, c - q)
            w /= np.linalg.norm(w, axis=1, keepdims=True)
            foot = c + r * (1.0 + rng.choice([-1e-12, 0.0, 1e-12], m))[:, None] * w
            P[sl] = q + (foot - q) * rng.uniform(1.2, 3.0, m)[:, None]
        P[-20:] = q + rng.normal(size=(20, 3)) * 3 * eps   # within a few eps of the light
        v = q - P
        d = np.sqrt(np.einsum("ij,ij->i", v, v))
        L = v / d[:, None]
        o2 = P + eps * L
        tmax2 = np.maximum(d - 2.0 * eps, eps)
        light = Light("/Q", "point", color=(1.0, 1.0, 1.0), position=tuple(q))
        scene = SimpleNamespace(shapes=spheres, lights=(light,))
        setup = shadow_rays._sphere_cone_setup(scene, P)
        masks = shadow_rays._sphere_cone_masks(setup, q, L, d, eps)
        for j, s in enumerate(spheres):
            narrow = occluded([s], o2, L, t_min=e, t_max=np.maximum(tmax2, e))
            near = occluded([s], o2, L, t_min=eps, t_max=np.minimum(np.maximum(tmax2, eps), e))
            hit = narrow | near
            assert not np.any(hit & ~masks[j]), (s.prim_path, q)
            kept_hits += int(hit.sum())
        assert masks.mean() < 0.9
    assert kept_hits > 1000


@pytest.mark.parametrize("disk", [True, False])
def test_physical_sphere_cones_change_no_value(physical_scene, disk):
    """The physical model with and without the spheres' cone and the flat meshes' slab cull of the
    shadow rays (shade's ``sphere_cones``): bitwise the same total and terms (the light on a sphere
    included); with a disk (the caster's boxes for it) and without (every shape culled by its mask)."""
    scene = physical_scene if disk else replace(physical_scene, shapes=tuple(
        s for s in physical_scene.shapes if not isinstance(s, Disk)))
    assert any(isinstance(s, Disk) for s in scene.shapes) == disk
    P, N, mats = _points(scene)
    on = shade(scene, P, N, mats, mode="physical", terms=True)
    off = shade(scene, P, N, mats, mode="physical", terms=True, sphere_cones=False)
    for key in on:
        assert np.array_equal(on[key].view(np.uint64), off[key].view(np.uint64)), key


def test_plane_slab_masks_keep_every_ray_a_flat_mesh_blocks():
    """_plane_slab_masks (the second shadow rays' cull against flat meshes by their plane's slab) keeps
    every ray that the exact test finds blocked by the mesh over both of its ranges: a tilted quad far
    from the origin and an axis-aligned one, points on their planes (their own surface, float32-rounded),
    just off them, rays grazing the plane, lights on and near the plane."""
    rng = np.random.default_rng(8)
    eps = 1e-4
    e = caster.SELF_HIT_EPS * eps
    u, v = np.array([1.0, 0.3, -0.2]), np.array([-0.1, 0.5, 1.0])
    n = np.cross(u, v) / np.linalg.norm(np.cross(u, v))
    hits = 0
    for origin, scale in ((np.zeros(3), 1.0), (np.array([300.0, -40.0, 120.0]), 3.0)):
        quad = origin + scale * np.array([-u - v, u - v, u + v, -u + v]) * 2.0
        tilted = TriangleMesh("/Tilted", quad, np.array([(0, 1, 2), (0, 2, 3)]))
        flat = TriangleMesh("/Flat", np.array([(-2.0, 0.0, -2.0), (2.0, 0.0, -2.0), (2.0, 0.0, 2.0), (-2.0, 0.0, 2.0)])
                            + origin, np.array([(0, 1, 2), (0, 2, 3)]))
        for mesh, nrm in ((tilted, n), (flat, np.array([0.0, 1.0, 0.0]))):
            c = mesh.positions.mean(axis=0)
            k = 4000
            a, b = rng.uniform(-0.9, 0.9, (2, k))
            t1 = mesh.positions[1] - mesh.positions[0]
            t2 = mesh.positions[3] - mesh.positions[0]
            P = mesh.positions[0] + ((a + 1) / 2)[:, None] * t1 + ((b + 1) / 2)[:, None] * t2
            P[k // 4: k // 2] += rng.choice([1e-12, -1e-12, 3e-5, -3e-5], k // 4)[:, None] * nrm
            P[: k // 2] = P[: k // 2].astype(np.float32).astype(np.float64)   # float32 hit points
            P[k // 2:] = c + rng.normal(size=(k - k // 2, 3)) * 2.0 * scale
            q_in_plane = c + 0.5 * scale * t1
            for q in (c + 1.5 * scale * nrm + 0.3 * scale * t1, c - 1.5 * scale * nrm, c + 1e-9 * nrm + 0.5 * t2,
                      mesh.positions[2] + 1e-5 * nrm, q_in_plane):
                # rays grazing the plane: points in it, with the light just off it
                v_ = q - P
                d = np.sqrt(np.einsum("ij,ij->i", v_, v_))
                keep = d > 0
                Pk, dk = P[keep], d[keep]
                L = v_[keep] / dk[:, None]
                o2 = Pk + eps * L
                tmax2 = np.maximum(dk - 2.0 * eps, eps)
                light = Light("/Q", "point", color=(1.0, 1.0, 1.0), position=tuple(q))
                setup = shadow_rays._plane_slab_setup(SimpleNamespace(shapes=(mesh,), lights=(light,)), Pk)
                mask = shadow_rays._plane_slab_masks(setup, np.arange(Pk.shape[0]), L, dk, eps)[0]
                narrow = occluded([mesh], o2, L, t_min=e, t_max=np.maximum(tmax2, e))
                near = occluded([mesh], o2, L, t_min=eps, t_max=np.minimum(np.maximum(tmax2, eps), e))
                hit = narrow | near
                assert not np.any(hit & ~mask), (mesh.prim_path, q)
                assert mask.mean() < 0.95 or q is q_in_plane, (mesh.prim_path, q)
                hits += int(hit.sum())
    assert hits > 1000


def test_lobe_power_gives_the_plain_products_bits():
    """_lobe_power stands in for _powered only where ks * (norm * power) cannot tell: the products are
    the plain form's to the bit (sign of zero included) for bases below 0, 0, in (0, 1], above 1 and NaN,
    exponents 0, tiny, ordinary and 1e9, and points with ks = 0 in every channel, in some, in none."""
    rng = np.random.default_rng(3)
    k = 4000
    base = rng.choice([-0.5, 0.0, 1e-300, 0.3, 0.999999, 1.0, 1.5, np.nan], k)
    base = np.where(rng.random(k) < 0.5, rng.uniform(-1.0, 1.2, k), base)
    n = rng.choice([0.0, 1e-300, 0.5, 20.0, 1e9], k)
    ks = rng.choice([0.0, 0.2, 1.0], (3, k))
    ks[:, : k // 4] = 0.0
    norm = (n + 2.0) / (2.0 * np.pi)
    plain = ks * (norm * classic._powered(base, n))
    ours = ks * (norm * physical._lobe_power(base, n, np.any(ks != 0, axis=0)))
    assert np.array_equal(plain.view(np.uint64), ours.view(np.uint64))   # NaN payloads too
    assert np.isnan(plain).any() and (plain == 0).mean() > 0.3
    # the power was skipped somewhere (the ks = 0 points and the zero bases), else the test shows nothing
    need = np.any(ks != 0, axis=0) & ((np.clip(base, 0, 1) > 0) | (n == 0)) | np.isnan(base)
    assert 0.2 < need.mean() < 0.8
