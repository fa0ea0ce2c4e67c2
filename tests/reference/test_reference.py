"""The float64 reference (scenecompiler.reference) against hand-computed pixels and Mitsuba.

Most scenes here are a plane z = 0 (normal +Z) seen by an orthographic camera
from (0, 0, 5) looking down -Z with a 4 m x 4 m view on a 4 x 4 film, so
pixel (x, y)'s centre ray hits p = (x - 1.5, 1.5 - y, 0) -- a fact the first
test checks -- and every expected value is computed by hand below.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.model import (Camera, Disk, Light, LightModel, Material, Rectangle, Scene, Sphere,
                                 TriangleMesh)
from scenecompiler.reference import (attenuation, camera_rays, cast, reference_image, shade_points,
                                     spot_factor, stratum_offsets)

FLOOR_UP = Rectangle("/World/Floor", center=(0.0, 0.0, 0.0), u=(10.0, 0.0, 0.0), v=(0.0, 10.0, 0.0))
FLOOR_DOWN = Rectangle("/World/Floor", center=(0.0, 0.0, 0.0), u=(0.0, 10.0, 0.0), v=(10.0, 0.0, 0.0))
ORTHO = Camera(position=(0.0, 0.0, 5.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), projection="orthographic",
               ortho_width=4.0, ortho_height=4.0, width=4, height=4)


def with_material(shape, m: Material):
    return type(shape)(**{**shape.__dict__, "material": m})


def scene(lights, material=Material(), shape=FLOOR_UP, extra=(), **lm) -> Scene:
    return Scene(camera=ORTHO, shapes=(with_material(shape, material),) + tuple(extra), lights=tuple(lights),
                 light_model=LightModel(**lm))


def pixel(img, x, y):
    return img[y, x]


# ---------------------------------------------------------------- camera and caster

def test_ortho_pixel_centres_hit_known_points():
    r = camera_rays(ORTHO, 1)
    h = cast(scene([]), r.origins.reshape(-1, 3), r.directions.reshape(-1, 3), t_max=r.t_max.reshape(-1))
    p = h.position.reshape(4, 4, 3)
    for y in range(4):
        for x in range(4):
            np.testing.assert_allclose(p[y, x], [x - 1.5, 1.5 - y, 0.0], atol=1e-12)
    # ray origins on the near plane: t = 5 - near
    np.testing.assert_allclose(h.t, 5.0 - ORTHO.near, rtol=1e-12)


def test_stratum_offsets_and_non_square_spp():
    np.testing.assert_allclose(stratum_offsets(1), [[0.5, 0.5]])
    np.testing.assert_allclose(sorted(map(tuple, stratum_offsets(4))),
                               [(0.25, 0.25), (0.25, 0.75), (0.75, 0.25), (0.75, 0.75)])
    with pytest.raises(SceneError, match="perfect square"):
        stratum_offsets(2)


def test_perspective_centre_ray_and_corner_direction():
    cam = Camera(position=(1.0, 2.0, 3.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_x=90.0,
                 width=2, height=1, near=0.5)
    r = camera_rays(cam, 1)
    # pixel (1, 0) centre: s = (0.75, 0.5) -> (2s_x - 1) tan(45) = 0.5 to the right, level
    d = r.directions[0, 1, 0]
    np.testing.assert_allclose(d, np.array([0.5, 0.0, -1.0]) / math.sqrt(1.25), atol=1e-15)
    np.testing.assert_allclose(r.origins[0, 1, 0], np.array([1.0, 2.0, 3.0]) + d * 0.5 / (1.0 / math.sqrt(1.25)))


def test_analytic_shapes_disk_rectangle_and_mesh_hits():
    disk = Disk("/D", center=(0.0, 0.0, 1.0), normal=(0.0, 0.0, 2.0), radius=1.0)
    rect = Rectangle("/R", center=(0.0, 0.0, 2.0), u=(0.5, 0.5, 0.0), v=(0.0, 0.5, 0.0))  # a parallelogram
    tri = TriangleMesh("/T", positions=[[-1, -1, 3], [1, -1, 3], [0, 1, 3]], indices=[[0, 1, 2]],
                       normals=[[0, 0, 1], [0, 0, 1], [1, 0, 1]])
    o = np.array([[0.0, 0.0, 10.0], [0.9, 0.0, 10.0], [0.45, 0.9, 10.0], [0.0, 0.0, 10.0]])
    d = np.tile([0.0, 0.0, -1.0], (4, 1))
    h = cast(Scene(camera=ORTHO, shapes=(disk, rect, tri)), o, d)
    # (0,0): the triangle at z=3 is first; barycentrics (1/4, 1/4, 1/2) -> normal (1/2, 0, 1) normalised
    assert h.shape_index[0] == 2 and h.t[0] == pytest.approx(7.0)
    np.testing.assert_allclose(h.shading_normal[0], np.array([0.5, 0.0, 1.0]) / math.sqrt(1.25), atol=1e-12)
    np.testing.assert_allclose(h.geometric_normal[0], [0, 0, 1], atol=1e-15)
    # (0.9, 0): outside the triangle (its half-width at y = 0 is 0.5) and the parallelogram
    # (s = 1.8 > 1), inside the disk at z = 1
    assert h.shape_index[1] == 0 and h.t[1] == pytest.approx(9.0)
    # (0.45, 0.9): parallelogram q = s u + t v -> s = 0.9, t = 0.9: inside -> z = 2
    assert h.shape_index[2] == 1 and h.t[2] == pytest.approx(8.0)
    np.testing.assert_allclose(h.position[2], [0.45, 0.9, 2.0], atol=1e-12)


def test_caster_refuses_more_tests_than_its_budget():
    tri = TriangleMesh("/World/Big", positions=np.zeros((3, 3)), indices=np.zeros((1000, 3), np.int64))
    with pytest.raises(SceneError, match="/World/Big.*budget"):
        reference_image(Scene(camera=ORTHO, shapes=(tri,)), max_tests=1000)


def uv_sphere(center, radius, n_theta, n_phi) -> TriangleMesh:
    th = np.linspace(0.0, math.pi, n_theta + 1)
    ph = np.linspace(0.0, 2.0 * math.pi, n_phi + 1)[:-1]
    T, P = np.meshgrid(th, ph, indexing="ij")
    n = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    faces = []
    for i in range(n_theta):
        for j in range(n_phi):
            a, b = i * n_phi + j, i * n_phi + (j + 1) % n_phi
            c, d = a + n_phi, b + n_phi
            faces += [[a, c, d], [a, d, b]]   # counter-clockwise seen from outside
    return TriangleMesh("/World/Mesh", positions=np.asarray(center) + radius * n, indices=faces, normals=n)


def test_analytic_sphere_matches_its_tessellation_within_the_tessellation_error():
    cam = Camera(position=(0.0, 0.0, 4.0), forward=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0), fov_x=35.0,
                 width=24, height=24)
    sph = Sphere("/World/Ball", center=(0.0, 0.0, 0.0), radius=1.0)
    r = camera_rays(cam, 1)
    o, d = r.origins.reshape(-1, 3), r.directions.reshape(-1, 3)
    ha = cast(Scene(camera=cam, shapes=(sph,)), o, d)
    errs = []
    for n_theta in (16, 32):
        mesh = uv_sphere((0.0, 0.0, 0.0), 1.0, n_theta, 2 * n_theta)
        hm = cast(Scene(camera=cam, shapes=(mesh,)), o, d)
        both = ha.hit & hm.hit
        # facing rays only (|d.n| > 0.5) so the along-ray gap is at most twice the radial gap
        facing = both & (np.abs(np.einsum("ij,ij->i", d, ha.shading_normal)) > 0.5)
        gap = np.linalg.norm(hm.position - ha.position, axis=1)[facing]
        # chord-to-arc gap of a cell of angular size pi/n_theta: r (1 - cos(delta)), delta its half-diagonal
        bound = 2.0 * (1.0 - math.cos(math.pi / n_theta * math.sqrt(2.0) / 2.0 * 1.5))
        assert facing.sum() > 200
        assert gap.max() <= bound, (n_theta, gap.max(), bound)
        nerr = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", hm.shading_normal, ha.shading_normal), -1, 1)))
        assert nerr[facing].max() < 180.0 / n_theta
        errs.append(gap.max())
        # silhouette: only pixels near the rim may disagree about hit/miss
        assert (ha.hit != hm.hit).sum() <= 0.1 * ha.hit.sum()
    # halving the cell size cuts the gap about 4x (second order)
    assert errs[1] < errs[0] / 3.0


# ---------------------------------------------------------------- classic mode, hand-computed

def test_classic_point_light_ambient_diffuse_specular_local_viewer():
    m = Material(ka=(0.2, 0.1, 0.3), kd=(0.5, 0.4, 0.3), ks=(0.3, 0.2, 0.1), exponent=10.0)
    light = Light("/L", "point", color=(1.0, 0.8, 0.6), position=(1.5, 0.5, 2.0), ambient=(0.05, 0.1, 0.0))
    img = reference_image(scene([light], m, ambient=(0.1, 0.1, 0.2), clamp=False))
    # pixel (2, 1) hits p = (0.5, 0.5, 0); L = (1, 0, 2)/sqrt5, N = (0, 0, 1)
    ln = 2 / math.sqrt(5)
    # R = 2 (L.N) N - L = (-1, 0, 2)/sqrt5; E = (eye - p)/|..| = (-0.5, -0.5, 5)/sqrt(25.5)
    re = (0.5 + 0.0 + 10.0) / (math.sqrt(5) * math.sqrt(25.5))
    s = re ** 10
    expected = [0.2 * 0.1 + 0.2 * 0.05 + 1.0 * 0.5 * ln + 1.0 * 0.3 * s,
                0.1 * 0.1 + 0.1 * 0.1 + 0.8 * 0.4 * ln + 0.8 * 0.2 * s,
                0.3 * 0.2 + 0.3 * 0.0 + 0.6 * 0.3 * ln + 0.6 * 0.1 * s]
    np.testing.assert_allclose(pixel(img, 2, 1), expected, rtol=1e-12)
    # separate diffuse / specular light colours (OpenGL light_diffuse / light_specular)
    light2 = Light("/L", "point", color=(9.0, 9.0, 9.0), position=(1.5, 0.5, 2.0), diffuse=(0.5, 0.5, 0.5),
                   specular=(2.0, 0.0, 1.0))
    img2 = reference_image(scene([light2], m, clamp=False))
    np.testing.assert_allclose(pixel(img2, 2, 1), [0.5 * 0.5 * ln + 2.0 * 0.3 * s, 0.5 * 0.4 * ln,
                                                   0.5 * 0.3 * ln + 1.0 * 0.1 * s], rtol=1e-12)


ATT_CASES = [  # light 1.5 above p, r = 2, (kc, kl, kq) = (0.5, 0.2, 0.1)
    ("none", 1.0),
    ("linear", 1.0 - 1.5 / 2.0),
    ("quadratic", 1.0 - 2.25 / 4.0),
    ("smooth", (1.0 - 2.25 / 4.0) ** 2),
    ("gaussian", math.exp(-2.25 / 4.0)),
    ("gl", 1.0 / (0.5 + 0.2 * 1.5 + 0.1 * 2.25)),
    ("inverse_square", 1.0 / 2.25),
]


@pytest.mark.parametrize("mode,att", ATT_CASES)
def test_each_attenuation_mode(mode, att):
    m = Material(ka=(0.0, 0.0, 0.0), kd=(0.5, 0.5, 0.5), ks=(0.25, 0.25, 0.25), exponent=7.0)
    light = Light("/L", "point", position=(0.5, 0.5, 1.5), attenuation=mode, radius=2.0,
                  gl_attenuation=(0.5, 0.2, 0.1), ambient=(0.2, 0.2, 0.2))
    img = reference_image(scene([light], m, local_viewer=False))
    # L = N = E: L.N = 1, R.E = 1 -> S = 1; Ca is multiplied by ka = 0
    np.testing.assert_allclose(pixel(img, 2, 1), [att * (0.5 + 0.25)] * 3, rtol=1e-12)


def test_attenuation_beyond_the_radius_and_at_zero_distance():
    lin = Light("/L", "point", attenuation="linear", radius=2.0)
    np.testing.assert_allclose(attenuation(lin, np.array([0.0, 1.0, 2.0, 3.0])), [1.0, 0.5, 0.0, 0.0])
    smooth = Light("/L", "point", attenuation="smooth", radius=1.0)
    np.testing.assert_allclose(attenuation(smooth, np.array([0.5, 2.0])), [0.75 ** 2, 0.0])  # clamped before squaring
    inv = Light("/L", "point", attenuation="inverse_square")
    gl0 = Light("/L", "point", attenuation="gl", gl_attenuation=(0.0, 1.0, 0.0))
    # d = 0 rule (docs/model.md §7): d_eff = max(d, 1e-12); d < 1e-12 counts as 0
    np.testing.assert_allclose(attenuation(inv, np.array([0.0, 1e-13, 1e-12, 2.0])), [1e24, 1e24, 1e24, 0.25],
                               rtol=1e-12)
    np.testing.assert_allclose(attenuation(gl0, np.array([0.0, 1e-13, 0.5])), [1e12, 1e12, 2.0], rtol=1e-12)


def test_light_exactly_at_the_shaded_point_follows_the_d0_rule():
    # pixel (2, 1) hits p = (0.5, 0.5, 0), where the light sits: L := N, att = 1/d_eff^2 = 1e24
    m = Material(ka=(0.0, 0.0, 0.0), kd=(0.5, 0.0, 0.5), ks=(0.0, 0.0, 0.0))
    light = Light("/L", "point", position=(0.5, 0.5, 0.0), attenuation="inverse_square")
    clamped = reference_image(scene([light], m))
    np.testing.assert_array_equal(pixel(clamped, 2, 1), [1.0, 0.0, 1.0])
    raw = reference_image(scene([light], m, clamp=False))
    np.testing.assert_allclose(pixel(raw, 2, 1), [0.5e24, 0.0, 0.5e24], rtol=1e-12)   # finite, never NaN
    # intensity 1e30 overflows float32 there: the unclamped value stops at float32 max, not inf
    bright = Light("/L", "point", position=(0.5, 0.5, 0.0), attenuation="inverse_square", color=(1e30,) * 3)
    np.testing.assert_array_equal(pixel(reference_image(scene([bright], m, clamp=False)), 2, 1),
                                  [3.4028234663852886e38, 0.0, 3.4028234663852886e38])
    # with attenuation 'none' the d = 0 point is lit head-on: kd * C * 1
    light_none = Light("/L", "point", position=(0.5, 0.5, 0.0))
    np.testing.assert_allclose(pixel(reference_image(scene([light_none], m)), 2, 1), [0.5, 0.0, 0.5])


def test_spot_cutoff_exponent_and_softness():
    m = Material(ka=(0.0, 0.0, 0.0), kd=(0.5, 0.5, 0.5))
    spot = Light("/S", "spot", position=(0.5, 0.5, 2.0), direction=(0.0, 0.0, -1.0), cutoff_angle=30.0,
                 spot_exponent=2.0)
    img = reference_image(scene([spot], m))
    # on the axis: spot = 1, L.N = 1
    np.testing.assert_allclose(pixel(img, 2, 1), [0.5] * 3, rtol=1e-12)
    # p = (1.5, 0.5, 0): -L.A = 2/sqrt5 (26.57 deg < 30) -> spot = (2/sqrt5)^2 = 0.8; L.N = 2/sqrt5
    np.testing.assert_allclose(pixel(img, 3, 1), [0.5 * (2 / math.sqrt(5)) * 0.8] * 3, rtol=1e-12)
    # p = (-1.5, 0.5, 0): 45 deg > 30 -> dark
    np.testing.assert_array_equal(pixel(img, 0, 1), [0.0, 0.0, 0.0])
    # UsdLux softness 0.5: smooth from 15 to 30 degrees in angle
    soft = Light("/S", "spot", position=(0.5, 0.5, 2.0), direction=(0.0, 0.0, -1.0), cutoff_angle=30.0,
                 spot_exponent=2.0, softness=0.5)
    img_s = reference_image(scene([soft], m))
    t = (math.degrees(math.atan(0.5)) - 15.0) / 15.0
    smooth = 1.0 - (3 * t * t - 2 * t ** 3)
    np.testing.assert_allclose(pixel(img_s, 3, 1), [0.5 * (2 / math.sqrt(5)) * 0.8 * smooth] * 3, rtol=1e-12)
    np.testing.assert_allclose(pixel(img_s, 2, 1), [0.5] * 3, rtol=1e-12)  # inside 15 deg: untouched
    # cutoff 180: no cone, but the focus applies as |c|^alpha, behind the light too (UsdLux, docs/model.md §2)
    wide = Light("/S", "spot", position=(0.5, 0.5, 2.0), direction=(1.0, 0.0, 0.0), cutoff_angle=180.0,
                 spot_exponent=5.0)
    L = np.array([[-0.6, 0.0, 0.8], [0.6, 0.0, 0.8]])
    np.testing.assert_allclose(spot_factor(wide, L), [0.6 ** 5, 0.6 ** 5], rtol=1e-12)


def test_one_sided_and_two_sided_back_face():
    m = Material(ka=(0.2, 0.2, 0.2), kd=(0.5, 0.5, 0.5))
    light = Light("/L", "point", position=(1.5, 0.5, 3.0), ambient=(0.1, 0.1, 0.1))
    # the camera sees the back of FLOOR_DOWN (normal -Z); the light is on the camera's side,
    # L = (1, 0, 3)/sqrt10: L.N = -3/sqrt10 one-sided, +3/sqrt10 once two-sided flips N
    one = reference_image(scene([light], m, shape=FLOOR_DOWN, ambient=(0.5, 0.5, 0.5)))
    np.testing.assert_allclose(pixel(one, 2, 1), [0.2 * 0.5 + 0.2 * 0.1] * 3, rtol=1e-12)  # ambient parts only
    two = reference_image(scene([light], m, shape=FLOOR_DOWN, ambient=(0.5, 0.5, 0.5), two_sided=True))
    np.testing.assert_allclose(pixel(two, 2, 1), [0.2 * 0.5 + 0.2 * 0.1 + 0.5 * 3 / math.sqrt(10)] * 3, rtol=1e-12)


def test_infinite_viewer_and_blinn_lobe():
    light = Light("/L", "point", position=(1.5, 0.5, 2.0))
    ln = 2 / math.sqrt(5)
    phong = Material(ka=(0, 0, 0), kd=(0, 0, 0), ks=(1.0, 1.0, 1.0), exponent=5.0)
    img = reference_image(scene([light], phong, local_viewer=False))
    # E = (0, 0, 1); R = (-1, 0, 2)/sqrt5 -> R.E = 2/sqrt5
    np.testing.assert_allclose(pixel(img, 2, 1), [(2 / math.sqrt(5)) ** 5] * 3, rtol=1e-12)
    blinn = Material(ka=(0, 0, 0), kd=(0, 0, 0), ks=(1.0, 1.0, 1.0), exponent=5.0, lobe="blinn")
    img_b = reference_image(scene([light], blinn, local_viewer=False))
    # H = normalize(L + E) = normalize(1/sqrt5, 0, 2/sqrt5 + 1)
    hx, hz = 1 / math.sqrt(5), 2 / math.sqrt(5) + 1
    ndoth = hz / math.sqrt(hx * hx + hz * hz)
    np.testing.assert_allclose(pixel(img_b, 2, 1), [ndoth ** 5] * 3, rtol=1e-12)
    # exponent 0: 0^0 = 1 even where R.E <= 0; here S = 1 exactly
    flat = Material(ka=(0, 0, 0), kd=(0, 0, 0), ks=(0.5, 0.5, 0.5), exponent=0.0)
    np.testing.assert_allclose(pixel(reference_image(scene([light], flat)), 2, 1), [0.5] * 3)
    assert ln > 0


def test_directional_light_and_clamp():
    m = Material(ka=(0, 0, 0), kd=(0.5, 0.5, 0.5))
    sun = Light("/Sun", "directional", color=(4.0, 1.0, 0.5), direction=(-1.0, 0.0, -1.0))
    # L = (1, 0, 1)/sqrt2 -> L.N = 1/sqrt2; every pixel equal (no attenuation)
    raw = reference_image(scene([sun], m, clamp=False))
    expected = np.array([4.0, 1.0, 0.5]) * 0.5 / math.sqrt(2)
    np.testing.assert_allclose(raw, np.broadcast_to(expected, raw.shape), rtol=1e-12)
    clamped = reference_image(scene([sun], m))
    np.testing.assert_allclose(pixel(clamped, 0, 0), [1.0, expected[1], expected[2]], rtol=1e-12)


def test_shadows_from_a_sphere_onto_the_plane():
    m = Material(ka=(0.2, 0.2, 0.2), kd=(0.5, 0.5, 0.5))
    light = Light("/L", "point", position=(4.5, 0.5, 4.0))
    # blocker half-way between p = (0.5, 0.5, 0) and the light, outside the 4 m view
    ball = Sphere("/World/Ball", center=(2.5, 0.5, 2.0), radius=0.5)
    on = reference_image(scene([light], m, extra=(ball,), ambient=(0.5, 0.5, 0.5), shadows=True))
    off = reference_image(scene([light], m, extra=(ball,), ambient=(0.5, 0.5, 0.5)))
    np.testing.assert_allclose(pixel(on, 2, 1), [0.2 * 0.5] * 3, rtol=1e-12)                   # shadowed
    np.testing.assert_allclose(pixel(off, 2, 1), [0.1 + 0.5 * 4 / math.sqrt(32)] * 3, rtol=1e-12)
    # p = (0.5, -1.5, 0): L = (4, 2, 4)/6 passes 0.943 m from the centre: lit in both
    np.testing.assert_allclose(pixel(on, 2, 3), [0.1 + 0.5 * 4 / 6] * 3, rtol=1e-12)
    np.testing.assert_allclose(pixel(off, 2, 3), pixel(on, 2, 3))


def test_misses_get_the_background_and_spp_averages_samples():
    small = Rectangle("/World/Card", center=(-1.0, 1.0, 0.0), u=(1.0, 0.0, 0.0), v=(0.0, 1.0, 0.0),
                      material=Material(ka=(0, 0, 0), kd=(1.0, 1.0, 1.0), emission=(0.25, 0.0, 0.0)))
    sc = Scene(camera=ORTHO, shapes=(small,), light_model=LightModel(background=(0.0, 0.0, 1.0)))
    img = reference_image(sc)
    np.testing.assert_allclose(pixel(img, 0, 0), [0.25, 0.0, 0.0])   # emission only
    np.testing.assert_allclose(pixel(img, 3, 3), [0.0, 0.0, 1.0])    # background
    # a card covering x in [-1, 0.5): the pixel spanning [0, 1) sees it with 2 of 4 samples
    half = Rectangle("/World/Card", center=(-0.75, 0.0, 0.0), u=(1.25, 0.0, 0.0), v=(0.0, 3.0, 0.0),
                     material=Material(emission=(1.0, 1.0, 1.0), kd=(0, 0, 0), ka=(0, 0, 0)))
    img4 = reference_image(Scene(camera=ORTHO, shapes=(half,)), spp=4)
    np.testing.assert_allclose(pixel(img4, 2, 1), [0.5] * 3)


def test_shade_points_by_shape_or_material_index():
    m1 = Material("a", ka=(0, 0, 0), kd=(1.0, 0.0, 0.0))
    m2 = Material("b", ka=(0, 0, 0), kd=(0.0, 1.0, 0.0))
    shapes = (Sphere("/A", (0.0, 0.0, -5.0), 1.0, m1), Sphere("/B", (0.0, 0.0, -9.0), 1.0, m2))
    sun = Light("/Sun", "directional", direction=(0.0, 0.0, -1.0))
    sc = Scene(camera=ORTHO, shapes=shapes, lights=(sun,), light_model=LightModel(background=(0.1, 0.2, 0.3)))
    P = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    N = np.array([[0.0, 0.0, 1.0], [0.0, 0.6, 0.8], [np.nan, np.nan, np.nan]])
    a = shade_points(sc, P, N, shape_ids=np.array([0, 1, -1]))
    np.testing.assert_allclose(a, [[1.0, 0.0, 0.0], [0.0, 0.8, 0.0], [0.1, 0.2, 0.3]])
    np.testing.assert_allclose(shade_points(sc, P, N, np.array([0, 1, -1])), a)   # shape_ids positionally
    b = shade_points(sc, P, N, material_ids=np.array([0, 1, -1]))
    np.testing.assert_allclose(a, b)
    with pytest.raises(SceneError, match="exactly one"):
        shade_points(sc, P, N)


# ---------------------------------------------------------------- physical mode, hand-computed

def test_physical_direct_lighting_point_directional_and_back_face():
    kd, ks, n = 0.5, 0.3, 8.0
    m = Material(ka=(0.7, 0.7, 0.7), kd=(kd,) * 3, ks=(ks,) * 3, exponent=n, emission=(0.01, 0.0, 0.0))
    point = Light("/L", "point", color=(2.0, 2.0, 2.0), position=(1.5, 0.5, 2.0), attenuation="linear", radius=0.1)
    img = reference_image(scene([point], m, ambient=(1.0, 1.0, 1.0)), mode="physical")
    # p = (0.5, 0.5, 0): wi = (1, 0, 2)/sqrt5, d^2 = 5, wo = -forward = (0, 0, 1); R(wi).wo = 2/sqrt5
    cos = 2 / math.sqrt(5)
    f = kd / math.pi + ks * (n + 2) / (2 * math.pi) * (2 / math.sqrt(5)) ** n
    lo = f * cos * 2.0 / 5.0          # attenuation 'linear' and the ambient term are classic-only: ignored
    # The DomeLight (A = 1) is a constant environment of radiance 1 in physical mode (docs/model.md §3; the
    # reference once dropped it): on the unoccluded plane seen head-on (R(wo) = N) it adds kd * 1 and
    # ks * (n+2)/(2 pi) * integral cos^n cos dw = ks * 1 exactly.
    dome = kd + ks
    np.testing.assert_allclose(pixel(img, 2, 1), [lo + 0.01 + dome, lo + dome, lo + dome], rtol=1e-12)
    sun = Light("/Sun", "directional", color=(3.0, 3.0, 3.0), direction=(-1.0, 0.0, -2.0))
    img_d = reference_image(scene([sun], m), mode="physical")
    np.testing.assert_allclose(pixel(img_d, 0, 0), [f * cos * 3.0 + 0.01, f * cos * 3.0, f * cos * 3.0],
                               rtol=1e-12)
    # a spot with the same position, aimed straight down at (0.5, 0.5, 0): spot = (2/sqrt5)^2 = 0.8 at p' =
    # (1.5, 0.5, 0), where wi = (-1, 0, 2)/sqrt5 and R(wi).wo = 2/sqrt5 as well
    spot = Light("/S", "spot", color=(2.0, 2.0, 2.0), position=(0.5, 0.5, 2.0), direction=(0.0, 0.0, -1.0),
                 cutoff_angle=40.0, spot_exponent=2.0)
    img_s = reference_image(scene([spot], m), mode="physical")
    np.testing.assert_allclose(pixel(img_s, 3, 1), [lo * 0.8 + 0.01, lo * 0.8, lo * 0.8], rtol=1e-12)
    # seen from behind: nothing (one-sided BSDF and emitter); two-sided: lit like the front
    back = reference_image(scene([point], m, shape=FLOOR_DOWN), mode="physical")
    np.testing.assert_array_equal(pixel(back, 2, 1), [0.0, 0.0, 0.0])
    back2 = reference_image(scene([point], m, shape=FLOOR_DOWN, two_sided=True), mode="physical")
    np.testing.assert_allclose(pixel(back2, 2, 1), [lo + 0.01, lo, lo], rtol=1e-12)


# ---------------------------------------------------------------- against Mitsuba

@pytest.fixture(scope="module")
def mi():
    mitsuba = pytest.importorskip("mitsuba")
    mitsuba.set_variant("llvm_ad_rgb" if "llvm_ad_rgb" in mitsuba.variants() else "scalar_rgb")
    return mitsuba


SPHERE_PLANE_CAMERAS = [
    ("perspective", 1), ("perspective", 4), ("orthographic", 1), ("orthographic", 4),
]


def mitsuba_sensor(mi, cam: Camera, spp: int) -> dict:
    T = mi.ScalarTransform4f
    tw = T().look_at(origin=list(cam.position), target=list(np.add(cam.position, cam.forward)), up=list(cam.up))
    sensor = {"type": cam.projection, "near_clip": cam.near, "far_clip": cam.far,
              "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height, "rfilter": {"type": "box"},
                       "pixel_format": "rgb"},
              "sampler": {"type": "stratified", "sample_count": spp, "jitter": False}}
    if cam.projection == "perspective":
        sensor.update(fov=cam.fov_x, fov_axis="x", to_world=tw)
    else:
        sensor.update(to_world=tw @ T().scale([cam.ortho_width / 2, cam.ortho_height * cam.aspect / 2, 1.0]))
    return sensor


def sphere_plane(cam: Camera, material=Material(), lights=(), **lm) -> Scene:
    return Scene(camera=cam, shapes=(Sphere("/World/Ball", (0.0, 0.5, 0.0), 0.5, material),
                                     Rectangle("/World/Floor", (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 0.0, -2.0),
                                               material)),
                 lights=tuple(lights), light_model=LightModel(**lm))


def mitsuba_sphere_plane(mi, cam, spp, integrator, bsdf=None, emitters=None):
    T = mi.ScalarTransform4f
    d = {"type": "scene", "integrator": integrator, "sensor": mitsuba_sensor(mi, cam, spp),
         "ball": {"type": "sphere", "center": [0.0, 0.5, 0.0], "radius": 0.5},
         "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale([2.0, 2.0, 1.0])}}
    if bsdf is not None:
        d["ball"]["bsdf"] = bsdf
        d["floor"]["bsdf"] = bsdf
    d.update(emitters or {})
    return mi.load_dict(d)


def aov_camera(projection: str, w=40, h=30) -> Camera:
    fwd = np.array([-0.3, -0.7, -4.0])
    fwd = fwd / np.linalg.norm(fwd)
    return Camera(position=(0.3, 1.2, 4.0), forward=tuple(fwd), up=(0.0, 1.0, 0.0), projection=projection,
                  fov_x=50.0, ortho_width=3.0, ortho_height=3.0 * h / w, width=w, height=h, near=0.1, far=100.0)


@pytest.mark.parametrize("projection,spp", SPHERE_PLANE_CAMERAS)
def test_camera_rays_match_mitsuba_aov_positions(mi, projection, spp):
    cam = aov_camera(projection)
    ms = mitsuba_sphere_plane(mi, cam, spp, {"type": "aov", "aovs": "pp:position,dd:depth"})
    mi.render(ms)
    ch = dict(ms.sensors()[0].film().bitmap().split())
    pos, depth = np.array(ch["pp"], np.float64), np.array(ch["dd"], np.float64)
    r = camera_rays(cam, spp)
    h = cast(sphere_plane(cam), r.origins.reshape(-1, 3), r.directions.reshape(-1, 3), t_max=r.t_max.reshape(-1))
    hit = h.hit.reshape(cam.height, cam.width, spp)
    full = hit.all(axis=-1)
    assert full.sum() > 300
    # the same pixels see something at all
    assert ((depth > 0) != hit.any(axis=-1)).sum() <= 2
    mine = h.position.reshape(cam.height, cam.width, spp, 3).mean(axis=2)
    rel = np.abs(pos[full] - mine[full]).max(axis=-1) / np.maximum(1.0, np.abs(mine[full]).max(axis=-1))
    assert rel.max() < 1e-5, rel.max()


def test_shade_points_on_mitsuba_aov_hits_match_the_analytic_reference(mi):
    cam = aov_camera("perspective", 48, 36)
    red = Material("red", ka=(0.2, 0.0, 0.0), kd=(0.8, 0.1, 0.1), ks=(0.5, 0.5, 0.5), exponent=20.0)
    sc = sphere_plane(cam, red, [Light("/L", "point", position=(2.0, 3.0, 1.0))], shadows=True,
                      ambient=(0.2, 0.2, 0.2))
    ms = mitsuba_sphere_plane(mi, cam, 1, {"type": "aov", "aovs": "pp:position,nn:sh_normal,si:shape_index"})
    mi.render(ms)
    ch = dict(ms.sensors()[0].film().bitmap().split())
    # Mitsuba's shape_index AOV is 1 + the index into scene.shapes(), 0 for a miss
    ids = np.rint(np.array(ch["si"])).astype(np.int64) - 1
    order = [s.id() for s in ms.shapes()]
    mine = {"ball": 0, "floor": 1}
    ids = np.where(ids >= 0, np.array([mine[k] for k in order])[np.maximum(ids, 0)], -1)
    got = shade_points(sc, np.array(ch["pp"]), np.array(ch["nn"]), shape_ids=ids)
    ref = reference_image(sc)
    assert np.abs(got - ref).max() < 1e-5
    assert (ref[..., 1] < 0.05).sum() > 50      # the scene has shadowed floor pixels


def test_physical_reference_matches_mitsuba_direct_with_a_diffuse_bsdf(mi):
    # Mitsuba's own diffuse BSDF + point light: f = kd/pi, radiance kd/pi cos I/d^2, with shadows
    cam = aov_camera("perspective", 32, 24)
    kd = (0.7, 0.5, 0.3)
    sc = sphere_plane(cam, Material(ka=(0, 0, 0), kd=kd), [Light("/L", "point", color=(5.0, 5.0, 5.0),
                                                                 position=(2.0, 3.0, 1.0))])
    ms = mitsuba_sphere_plane(mi, cam, 1, {"type": "direct"},
                              bsdf={"type": "diffuse", "reflectance": {"type": "rgb", "value": list(kd)}},
                              emitters={"lamp": {"type": "point", "position": [2.0, 3.0, 1.0],
                                                 "intensity": {"type": "rgb", "value": [5.0, 5.0, 5.0]}}})
    img = np.array(mi.render(ms), np.float64)[..., :3]
    ref = reference_image(sc, mode="physical")
    err = np.abs(img - ref).max(axis=-1)
    # silhouette / shadow-edge pixels may flip between float32 and float64; the rest agree
    assert np.mean(err < 1e-5) > 0.99       # measured: all pixels within 6e-8
    assert ref.max() > 0.1
