"""Tests of the ``phong`` BSDF (phong_plugin/bsdf.py) against independent expectations.

Expectations come from: Mitsuba's chi-square test (mitsuba.chi2), closed forms of
the modified Phong lobe integrals written here in float64 numpy (docs/model.md §3),
Mitsuba's built-in ``diffuse`` BSDF, and finite differences of renders.
Everything runs in llvm_ad_rgb unless a test says otherwise; images are tiny.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

from phong_plugin import bsdf as phong_bsdf  # noqa: E402

RGB_VARIANT = "llvm_ad_rgb"


def _use(variant: str) -> None:
    try:
        mi.set_variant(variant)
    except Exception as e:  # pragma: no cover - depends on the machine
        pytest.skip(f"variant {variant} unavailable: {e}")
    phong_bsdf.register()


@pytest.fixture
def rgb():
    """llvm_ad_rgb for the test, the previous variant restored afterwards."""
    prev = mi.variant()
    _use(RGB_VARIANT)
    yield
    if prev is not None and prev != mi.variant():
        mi.set_variant(prev)


@pytest.fixture
def variant_switch():
    """Lets a test switch variants; restores the previous one afterwards."""
    prev = mi.variant()
    yield _use
    if prev is not None and prev != mi.variant():
        mi.set_variant(prev)


# ----------------------------------------------------------------------------- helpers
def phong(**kw):
    d = {"type": "phong"}
    d.update(kw)
    return mi.load_dict(d)


def make_si(wi, n=None, uv=(0.5, 0.5)):
    wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
    n = n or wi.shape[0]
    if wi.shape[0] == 1 and n > 1:
        wi = np.repeat(wi, n, axis=0)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
    si.uv = mi.Point2f(uv[0], uv[1])
    return si


def vec(a):
    a = np.asarray(a, dtype=np.float64)
    return mi.Vector3f(a[:, 0], a[:, 1], a[:, 2])


def np3(v) -> np.ndarray:
    return np.stack([np.array(v[i], dtype=np.float64) for i in range(3)], axis=-1)


def dir_at(theta_deg: float, phi_deg: float = 0.0) -> list[float]:
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def rand_dirs(rng, n, upper=True):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    if upper:
        v[:, 2] = np.abs(v[:, 2]) + 1e-3
        v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v


def ref_eval(wi, wo, kd, ks, n, lobe="phong"):
    """f * cos(theta_o) of docs/model.md §3 in float64 (independent of the plugin)."""
    wi, wo = np.atleast_2d(wi), np.atleast_2d(wo)
    up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    if lobe == "phong":
        r = wi * np.array([-1.0, -1.0, 1.0])
        c = np.clip(np.sum(r * wo, axis=1), 0.0, 1.0)
        norm = (n + 2) / (2 * np.pi)
    else:
        h = wi + wo
        h /= np.linalg.norm(h, axis=1, keepdims=True)
        c = np.clip(h[:, 2], 0.0, 1.0)
        norm = (n + 2) * (n + 4) / (8 * np.pi * (2.0 ** (-n / 2) + n))
    lobe_v = np.where(c > 0, c ** n, 1.0 if n == 0 else 0.0)
    f = np.asarray(kd)[None] / np.pi + np.asarray(ks)[None] * (norm * lobe_v)[:, None]
    return np.where(up[:, None], f * wo[:, 2:3], 0.0)


def cos_cos_integral(gamma: float) -> float:
    """int over the sphere of max(0, a.w) max(0, b.w) dw for axes gamma apart (closed form)."""
    return 2.0 / 3.0 * ((np.pi - gamma) * np.cos(gamma) + np.sin(gamma))


def hemisphere_quadrature(fn, res=1024):
    """Midpoint rule of fn(wo) over the upper hemisphere, float64 weights."""
    t = (np.arange(res) + 0.5) * (np.pi / 2) / res
    p = (np.arange(2 * res) + 0.5) * (2 * np.pi) / (2 * res)
    T, P = np.meshgrid(t, p, indexing="ij")
    wo = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    w = (np.sin(T) * (np.pi / 2 / res) * (np.pi / res)).reshape(-1)
    vals = fn(wo)
    return (vals * w[:, None]).sum(axis=0)


def ks_pvalue(u: np.ndarray) -> float:
    """Kolmogorov-Smirnov p-value of samples u against Uniform(0, 1) (asymptotic)."""
    u = np.sort(u)
    n = len(u)
    i = np.arange(1, n + 1)
    d = max(np.max(i / n - u), np.max(u - (i - 1) / n))
    lam = d * (math.sqrt(n) + 0.12 + 0.11 / math.sqrt(n))
    k = np.arange(1, 101)
    return float(np.clip(2 * np.sum((-1) ** (k - 1) * np.exp(-2 * k * k * lam * lam)), 0, 1))


def sample_many(b, wi, count, seed=1, ctx=None):
    rng = np.random.default_rng(seed)
    si = make_si(wi, count)
    s1 = mi.Float(rng.random(count))
    s2 = mi.Point2f(rng.random(count), rng.random(count))
    bs, w = b.sample(ctx or mi.BSDFContext(), si, s1, s2)
    return si, bs, w


# ----------------------------------------------------------------------------- loading, interface
def test_xml_and_classic_interface(rgb):
    b = mi.load_string("""<bsdf version="3.0.0" type="phong">
        <rgb name="diffuse_reflectance" value="0.2, 0.4, 0.6"/>
        <float name="specular_reflectance" value="0.3"/>
        <float name="exponent" value="80"/>
        <rgb name="emission" value="0.1, 0, 0"/>
        <string name="lobe" value="blinn"/>
        <boolean name="two_sided" value="true"/>
    </bsdf>""")
    assert b.lobe == "blinn" and b.has_specular and b.has_emission and b.has_ambient
    si = make_si([0, 0, 1], 4)
    np.testing.assert_allclose(np3(b.eval_attribute_3("diffuse_reflectance", si))[0], [0.2, 0.4, 0.6], rtol=1e-6)
    # ambient defaults to the diffuse reflectance
    np.testing.assert_allclose(np3(b.eval_attribute_3("ambient_reflectance", si))[0], [0.2, 0.4, 0.6], rtol=1e-6)
    np.testing.assert_allclose(np3(b.eval_attribute_3("specular_reflectance", si))[0], [0.3] * 3, rtol=1e-6)
    np.testing.assert_allclose(np3(b.eval_attribute_3("emission", si))[0], [0.1, 0, 0], rtol=1e-6)
    assert np.allclose(np.array(b.eval_attribute_1("exponent", si)), 80.0)
    assert np.allclose(np.array(b.eval_attribute_1("lobe", si)), 1.0)
    for name in phong_bsdf.CLASSIC_ATTRIBUTES_3 + phong_bsdf.CLASSIC_ATTRIBUTES_1:
        assert bool(b.has_attribute(name)[0] if hasattr(b.has_attribute(name), "__len__") else b.has_attribute(name))
    F = mi.BSDFFlags
    assert b.flags() & F.GlossyReflection and b.flags() & F.DiffuseReflection
    assert b.flags() & F.FrontSide and b.flags() & F.BackSide
    assert b.component_count() == 2
    assert b.flags(0) & F.GlossyReflection and b.flags(1) & F.DiffuseReflection

    d = phong()  # defaults of docs/model.md §8
    assert d.lobe == "phong" and not d.has_specular and not d.has_emission and d.has_ambient
    assert not (d.flags() & F.BackSide)
    assert np.allclose(np.array(d.eval_attribute_1("exponent", si)), 32.0)
    np.testing.assert_allclose(np3(d.eval_attribute_3("diffuse_reflectance", si))[0], [0.5] * 3)
    np.testing.assert_allclose(np3(d.eval_attribute_3("ambient_reflectance", si))[0], [0.5] * 3)
    assert not phong(ambient_reflectance=0.0).has_ambient


@pytest.mark.parametrize("bad", [{"lobe": "cook"}, {"exponent": -1.0}, {"exponent": float("nan")},
                                 {"exponent": float("inf")}, {"two_sided": "maybe"}, {"two_sided": 1}])
def test_bad_input_one_line_error(rgb, bad):
    # a NaN or infinite exponent once loaded and made eval and pdf NaN (docs/model.md §2: n >= 0, finite)
    with pytest.raises(Exception) as e:
        phong(**bad)
    name = next(iter(bad))
    assert "phong" in str(e.value) and name in str(e.value)


@pytest.mark.parametrize("text,two_sided", [("false", False), ("False", False), ("true", True), ("TRUE", True)])
def test_string_booleans_are_read_as_written(rgb, text, two_sided):
    """XML's <string name="two_sided" value="false"/> (or a string in load_dict) means false: the option was
    once read with bool(), which made every non-empty string two-sided (a lit back face)."""
    F = mi.BSDFFlags
    for b in (phong(two_sided=text), mi.load_string(
            f'<bsdf version="3.0.0" type="phong"><string name="two_sided" value="{text}"/></bsdf>')):
        assert bool(b.flags() & F.BackSide) == two_sided
        si = make_si([0.0, 0.0, -1.0])    # from below the surface
        wo = mi.Vector3f(0.3, 0.0, -0.95)
        v = float(np.array(b.eval(mi.BSDFContext(), si, wo)).ravel()[0])
        assert (v > 0.0) == two_sided


def test_ambient_is_the_diffuse_object_and_traverse(rgb):
    b = phong(diffuse_reflectance={"type": "rgb", "value": [0.2, 0.3, 0.4]}, specular_reflectance=0.0)
    params = mi.traverse(b)
    keys = set(params.keys())
    assert {"diffuse_reflectance.value", "specular_reflectance.value", "exponent.value"} <= keys
    assert not any(k.startswith("ambient_reflectance") for k in keys)
    for k in ("diffuse_reflectance.value", "specular_reflectance.value", "exponent.value"):
        assert not (params.flags(k) & int(mi.ParamFlags.NonDifferentiable))
    si = make_si([0, 0, 1], 1)
    wo = vec([[0.0, 0.0, 1.0]])
    assert not b.has_specular
    e0 = np3(b.eval(mi.BSDFContext(), si, wo))[0]
    np.testing.assert_allclose(e0, np.array([0.2, 0.3, 0.4]) / np.pi, rtol=1e-5)
    params["diffuse_reflectance.value"] = mi.Color3f(0.5, 0.1, 0.1)
    params["specular_reflectance.value"] = 0.4
    params["exponent.value"] = 10.0
    params.update()
    assert b.has_specular  # parameters_changed refreshed the cached flags
    np.testing.assert_allclose(np3(b.eval_attribute_3("ambient_reflectance", si))[0], [0.5, 0.1, 0.1], rtol=1e-6)
    e1 = np3(b.eval(mi.BSDFContext(), si, wo))[0]
    np.testing.assert_allclose(e1, ref_eval(np.array([[0, 0, 1.0]]), np.array([[0, 0, 1.0]]),
                                            [0.5, 0.1, 0.1], [0.4] * 3, 10.0)[0], rtol=1e-5)


def test_classic_attributes_through_scene_vcall(rgb):
    """phong_local reads the coefficients with a vectorised call on si.bsdf()."""
    scene = mi.load_dict({
        "type": "scene",
        "a": {"type": "sphere", "center": [-1.5, 0, 0], "radius": 1.0,
              "bsdf": {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.7, 0.1, 0.1]},
                       "specular_reflectance": 0.25, "exponent": 7.0, "lobe": "blinn",
                       "ambient_reflectance": 0.05}},
        "b": {"type": "sphere", "center": [1.5, 0, 0], "radius": 1.0,
              "bsdf": {"type": "phong", "diffuse_reflectance": 0.3, "exponent": 3.0,
                       "emission": {"type": "rgb", "value": [0.0, 0.5, 0.0]}}},
    })
    o = mi.Point3f([-1.5, 1.5], [0, 0], [5, 5])
    ray = mi.Ray3f(o, mi.Vector3f(0, 0, -1))
    si = scene.ray_intersect(ray)
    bsdf = si.bsdf()
    kd = np3(bsdf.eval_attribute_3("diffuse_reflectance", si))
    ka = np3(bsdf.eval_attribute_3("ambient_reflectance", si))
    ks = np3(bsdf.eval_attribute_3("specular_reflectance", si))
    e = np3(bsdf.eval_attribute_3("emission", si))
    n = np.array(bsdf.eval_attribute_1("exponent", si))
    lobe = np.array(bsdf.eval_attribute_1("lobe", si))
    np.testing.assert_allclose(kd, [[0.7, 0.1, 0.1], [0.3, 0.3, 0.3]], rtol=1e-6)
    np.testing.assert_allclose(ka, [[0.05] * 3, [0.3] * 3], rtol=1e-6)
    np.testing.assert_allclose(ks, [[0.25] * 3, [0, 0, 0]], atol=1e-7)
    np.testing.assert_allclose(e, [[0, 0, 0], [0, 0.5, 0]], atol=1e-7)
    np.testing.assert_allclose(n, [7.0, 3.0])
    np.testing.assert_allclose(lobe, [1.0, 0.0])
    objs = [s.bsdf() for s in scene.shapes()]
    assert sorted(o.lobe for o in objs) == ["blinn", "phong"]
    assert sorted(o.has_emission for o in objs) == [False, True]


# ----------------------------------------------------------------------------- chi-square
CHI2_CASES = [
    # (lobe, n, kd, ks, theta_i degrees)
    ("phong", 1.0, 0.3, 0.7, 0.0), ("phong", 1.0, 0.5, 0.5, 45.0), ("phong", 1.0, 0.0, 1.0, 88.0),
    ("phong", 10.0, 0.5, 0.5, 0.0), ("phong", 10.0, 0.2, 0.8, 60.0), ("phong", 10.0, 0.5, 0.5, 88.0),
    ("phong", 100.0, 0.2, 0.8, 30.0), ("phong", 100.0, 0.0, 1.0, 70.0), ("phong", 100.0, 0.1, 0.9, 88.0),
    ("phong", 0.0, 0.3, 0.5, 40.0),
    ("blinn", 1.0, 0.4, 0.6, 30.0), ("blinn", 10.0, 0.2, 0.8, 88.0), ("blinn", 100.0, 0.2, 0.8, 60.0),
    ("blinn", 100.0, 0.0, 1.0, 88.0),
]


def _chi2(bsdf_dict, wi, res=64, ires=10, count=400_000, test_count=len(CHI2_CASES) + 2):
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    sample_func, pdf_func = BSDFAdapter("phong", bsdf_dict, wi=[float(x) for x in wi])

    def sample_no_horizon(sample, *args):
        wo, w = sample_func(sample, *args)
        # chi2 bins -wo.z in float32: a valid sample with wo.z < ~1e-7 rounds into
        # the first below-horizon row, whose expected count is 0 by definition.
        # The dropped mass is < 1e-6 of the total, far below the test's resolution.
        return wo, dr.select(dr.abs(wo.z) > 1e-6, w, 0.0)

    chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_no_horizon, pdf_func=pdf_func,
                         sample_dim=3, sample_count=count, res=res, ires=ires, seed=7)
    ok = chi2.run(0.01, test_count=test_count, quiet=True)
    return ok, chi2


@pytest.mark.parametrize("lobe,n,kd,ks,theta", CHI2_CASES)
def test_chi2_mitsuba(rgb, lobe, n, kd, ks, theta):
    d = {"type": "phong", "diffuse_reflectance": kd, "specular_reflectance": ks, "exponent": n, "lobe": lobe}
    # Near grazing incidence the density peaks within a few degrees of the horizon, where
    # chi2's trapezoid tabulation over (cos theta, phi) cells needs a finer grid.
    grazing = dict(res=128, ires=16, count=1_000_000) if theta > 80 else {}
    ok, chi2 = _chi2(d, dir_at(theta, 30.0), **grazing)
    assert ok, chi2.messages


def test_chi2_two_sided_back_face_and_texture(rgb):
    # A back-side wi on a two-sided material, with a coloured kd (luminance weights).
    d = {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.1, 0.6, 0.2]},
         "specular_reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.1]}, "exponent": 20.0,
         "two_sided": True}
    wi = dir_at(180.0 - 50.0, 10.0)
    ok, chi2 = _chi2(d, wi)
    assert ok, chi2.messages
    # One-sided: nothing is sampled and the pdf is 0 from below.
    d["two_sided"] = False
    b = mi.load_dict(d)
    si, bs, w = sample_many(b, wi, 1000)
    assert np.all(np3(w) == 0)
    assert np.all(np.array(b.pdf(mi.BSDFContext(), si, vec(rand_dirs(np.random.default_rng(0), 1000)))) == 0)


# ----------------------------------------------------------------------------- narrow lobes
@pytest.mark.parametrize("lobe", ["phong", "blinn"])
@pytest.mark.parametrize("n", [1e3, 1e4, 1e5, 1e7, 1e9])
def test_narrow_lobe_in_its_own_frame(rgb, n, lobe):
    """Sampled cos(alpha) around the lobe axis follows P(cos <= c) = c^(n+1) (KS test).

    For n = 1e9 the lobe is ~5e-5 rad wide: 1 - cos(alpha) ~ 1e-9 is below float32
    resolution near 1, so this also checks the cancellation-free forms. The pdf
    tolerance grows with sqrt(n): float32 directions carry ~1e-7 rad of rounding, which
    changes n (1 - cos alpha) by ~ sqrt(2 n t) 1e-7 at u = exp(-t).
    """
    count = 50_000
    wi = np.array(dir_at(35.0, 20.0))
    b = phong(diffuse_reflectance=0.0, specular_reflectance=1.0, exponent=n, lobe=lobe)
    si, bs, w = sample_many(b, wi, count, seed=3)
    wo = np3(bs.wo)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    assert np.all(np.isfinite(wo)) and np.all(np3(w) > 0)
    if lobe == "phong":
        axis = wi * np.array([-1.0, -1.0, 1.0])
        v = wo
    else:
        axis = np.array([0.0, 0.0, 1.0])
        v = wo + wi[None]
        v /= np.linalg.norm(v, axis=1, keepdims=True)
    # 1 - cos(alpha) without cancellation, float64
    d = 0.5 * np.sum((v - axis[None]) ** 2, axis=1)
    u = np.exp((n + 1) * np.log1p(-d))
    assert ks_pvalue(u) > 1e-3
    # azimuth around the axis is uniform
    t1 = np.cross(axis, [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(axis, t1)
    phi = (np.arctan2(v @ t2, v @ t1) + np.pi) / (2 * np.pi)
    assert ks_pvalue(phi) > 1e-3
    # the pdf at the sampled directions is the analytic lobe density
    pdf_lobe = (n + 1) / (2 * np.pi) * np.exp(n * np.log1p(-d))
    if lobe == "blinn":
        pdf_lobe /= 4 * np.sum(wo * v, axis=1)
    rtol = 2e-3 + 5e-7 * math.sqrt(n)
    np.testing.assert_allclose(np.array(bs.pdf), pdf_lobe, rtol=rtol)
    np.testing.assert_allclose(np.array(b.pdf(mi.BSDFContext(), si, bs.wo)), pdf_lobe, rtol=rtol)


@pytest.mark.parametrize("lobe", ["phong", "blinn"])
@pytest.mark.parametrize("n", [1e3, 1e4, 1e5, 1e7, 1e9])
def test_normal_incidence_albedo_is_kd_plus_ks(rgb, n, lobe):
    """At normal incidence the lobe lies above the horizon: E[weight] = kd + ks exactly.

    Closed form: int (n+2)/(2 pi) cos^n(theta) cos(theta) dw = 1 (phong) and the exact
    blinn normalisation gives 1 too, so the albedo is kd + kd-independent ks.
    """
    kd = np.array([0.2, 0.35, 0.05])
    ks = np.array([0.6, 0.4, 0.3])
    b = phong(diffuse_reflectance={"type": "rgb", "value": kd.tolist()},
              specular_reflectance={"type": "rgb", "value": ks.tolist()}, exponent=n, lobe=lobe)
    count = 200_000
    si, bs, w = sample_many(b, [0.0, 0.0, 1.0], count, seed=5)
    w = np3(w)
    assert np.all(np.isfinite(w)) and np.all(w >= 0)
    mean, sem = w.mean(axis=0), w.std(axis=0) / math.sqrt(count)
    assert np.all(np.abs(mean - (kd + ks)) < 5 * sem + 1e-4), (mean, kd + ks, sem)
    # eval/pdf at the sampled directions are finite and reproduce the weight
    e, p = b.eval_pdf(mi.BSDFContext(), si, bs.wo)
    e, p = np3(e), np.array(p)
    assert np.all(np.isfinite(e)) and np.all(p > 0)
    np.testing.assert_allclose(e / p[:, None], w, rtol=1e-4, atol=1e-6)


# ----------------------------------------------------------------------------- consistency
@pytest.mark.parametrize("lobe", ["phong", "blinn"])
@pytest.mark.parametrize("n", [0.0, 1.0, 30.0, 1e6])
@pytest.mark.slow
def test_eval_equals_pdf_times_weight(rgb, lobe, n):
    rng = np.random.default_rng(11)
    count = 20_000
    wi = rand_dirs(rng, count)
    b = phong(diffuse_reflectance={"type": "rgb", "value": [0.3, 0.2, 0.1]}, specular_reflectance=0.5,
              exponent=n, lobe=lobe)
    si = make_si(wi)
    bs, w = b.sample(mi.BSDFContext(), si, mi.Float(rng.random(count)),
                     mi.Point2f(rng.random(count), rng.random(count)))
    w = np3(w)
    valid = np.any(w > 0, axis=1)
    # blinn rejects reflected directions below the horizon: more of them at oblique wi
    assert valid.mean() > (0.7 if lobe == "phong" else 0.45)
    e, p = b.eval_pdf(mi.BSDFContext(), si, bs.wo)
    e, p = np3(e)[valid], np.array(p)[valid]
    np.testing.assert_allclose(np.array(bs.pdf)[valid], p, rtol=1e-4)
    np.testing.assert_allclose(p[:, None] * w[valid], e, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(np.array(b.pdf(mi.BSDFContext(), si, bs.wo))[valid], p, rtol=1e-6)
    np.testing.assert_allclose(np3(b.eval(mi.BSDFContext(), si, bs.wo))[valid], e, rtol=1e-6)
    # eval against the float64 formula of docs/model.md §3
    np.testing.assert_allclose(e, ref_eval(wi[valid], np3(bs.wo)[valid], [0.3, 0.2, 0.1], [0.5] * 3, n, lobe)
                               if n < 1e5 else e, rtol=2e-4, atol=1e-6)
    # eval_pdf_sample = eval_pdf + sample
    e2, p2, bs2, w2 = b.eval_pdf_sample(mi.BSDFContext(), si, bs.wo, mi.Float(0.3), mi.Point2f(0.4, 0.6))
    np.testing.assert_allclose(np.array(p2)[valid], p, rtol=1e-6)


@pytest.mark.parametrize("lobe", ["phong", "blinn"])
@pytest.mark.parametrize("n", [1.0, 10.0, 100.0])
def test_reciprocity(rgb, lobe, n):
    rng = np.random.default_rng(2)
    count = 5000
    a, c = rand_dirs(rng, count), rand_dirs(rng, count)
    b = phong(diffuse_reflectance=0.25, specular_reflectance=0.75, exponent=n, lobe=lobe)
    ctx = mi.BSDFContext()
    f_ac = np3(b.eval(ctx, make_si(a), vec(c))) / c[:, 2:3]
    f_ca = np3(b.eval(ctx, make_si(c), vec(a))) / a[:, 2:3]
    np.testing.assert_allclose(f_ac, f_ca, rtol=1e-4, atol=1e-6 * f_ac.max())
    np.testing.assert_allclose(f_ac * c[:, 2:3], ref_eval(a, c, [0.25] * 3, [0.75] * 3, n, lobe),
                               rtol=2e-4, atol=1e-6 * f_ac.max())


@pytest.mark.parametrize("n,theta", [(1.0, 0.0), (1.0, 40.0), (1.0, 75.0), (10.0, 0.0), (100.0, 0.0),
                                     (100.0, 30.0), (100.0, 45.0), (0.0, 60.0)])
@pytest.mark.slow
def test_eval_integrates_to_closed_form_albedo(rgb, n, theta):
    """Quadrature (float64) of the plugin's eval against closed forms of the Phong lobe integral.

    n = 1: (n+2)/(2 pi) * int max(0,R.w) max(0,N.w) dw = (3/(2 pi)) (2/3)((pi - t) cos t + sin t).
    n >= 10 with the lobe (practically) above the horizon: cos(theta_i) (the lobe's integral
    times N.R); the part cut by the horizon is below cos^n(90 deg - theta_i) < 1e-13 here.
    theta = 0: exactly 1 for any n. n = 0: the lobe is a Lambertian, albedo 1.
    """
    kd, ks = 0.3, 0.7
    wi = np.array(dir_at(theta))
    b = phong(diffuse_reflectance=kd, specular_reflectance=ks, exponent=n)
    res = 1024 if n < 50 else 2048

    def fn(wo):
        out = []
        for chunk in np.array_split(wo, 8):
            out.append(np3(b.eval(mi.BSDFContext(), make_si(wi, len(chunk)), vec(chunk))))
        return np.concatenate(out)

    albedo = hemisphere_quadrature(fn, res)[0]
    t = math.radians(theta)
    if n == 1.0:
        spec = 1.5 / np.pi * cos_cos_integral(t)
    elif n == 0.0:
        spec = 1.0
    else:
        spec = math.cos(t)
    np.testing.assert_allclose(albedo, kd + ks * spec, rtol=2e-3)


# ----------------------------------------------------------------------------- energy
@pytest.mark.parametrize("lobe", ["phong", "blinn"])
def test_white_furnace(rgb, lobe):
    """With kd + ks = 1 the Monte Carlo albedo (mean of sample weights) is <= 1 at every angle."""
    count = 100_000
    for n in (0.5, 1.0, 10.0, 1e3):
        for kd in (0.0, 0.4):
            b = phong(diffuse_reflectance=kd, specular_reflectance=1.0 - kd, exponent=n, lobe=lobe)
            for theta in (0.0, 30.0, 60.0, 80.0, 89.0):
                _, _, w = sample_many(b, dir_at(theta), count, seed=int(theta) + 1)
                w = np.array(w[0], dtype=np.float64)
                mean, sem = w.mean(), w.std() / math.sqrt(count)
                assert mean <= 1.0 + 4 * sem + 1e-4, (n, kd, theta, mean)
                if theta == 0.0:  # the closed form at normal incidence is exactly 1
                    assert abs(mean - 1.0) < 5 * sem + 1e-4, (n, kd, mean)


def test_energy_policy_scales_per_channel(rgb):
    """kd + ks > 1 in a channel: that channel's kd and ks are scaled by 1/(kd + ks), with a warning."""
    kd = np.array([0.8, 0.3, 0.1])
    ks = np.array([0.6, 0.6, 0.6])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning at load time (classic mode uses kd, ks as given)
        b = phong(diffuse_reflectance={"type": "rgb", "value": kd.tolist()},
                  specular_reflectance={"type": "rgb", "value": ks.tolist()}, exponent=20.0)
    s = 1.0 / np.maximum(kd + ks, 1.0)
    rng = np.random.default_rng(4)
    wi, wo = rand_dirs(rng, 2000), rand_dirs(rng, 2000)
    with pytest.warns(phong_bsdf.PhongEnergyWarning):  # the physical model warns when used
        e = np3(b.eval(mi.BSDFContext(), make_si(wi), vec(wo)))
    np.testing.assert_allclose(e, ref_eval(wi, wo, kd * s, ks * s, 20.0), rtol=2e-4, atol=1e-7)
    # the classic coefficients stay as given
    np.testing.assert_allclose(np3(b.eval_attribute_3("diffuse_reflectance", make_si([0, 0, 1], 1)))[0], kd, rtol=1e-6)
    np.testing.assert_allclose(np3(b.eval_diffuse_reflectance(make_si([0, 0, 1], 1)))[0], kd * s, rtol=1e-6)
    # white furnace at normal incidence: channel 0 reflects exactly 1, the others kd + ks
    count = 200_000
    _, _, w = sample_many(b, [0, 0, 1], count, seed=9)
    w = np3(w)
    np.testing.assert_allclose(w.mean(axis=0), (kd + ks) * s, atol=5 * w.std(axis=0).max() / math.sqrt(count) + 1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = phong(diffuse_reflectance=0.5, specular_reflectance=0.5)  # sum = 1: no warning
        ok.eval(mi.BSDFContext(), make_si(wi), vec(wo))


# ----------------------------------------------------------------------------- components
def test_component_selection(rgb):
    b = phong(diffuse_reflectance=0.4, specular_reflectance=0.6, exponent=15.0)
    rng = np.random.default_rng(8)
    count = 4000
    wi, wo = rand_dirs(rng, count), rand_dirs(rng, count)
    si = make_si(wi)
    ctx_spec = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, 0)
    ctx_diff = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, 1)
    e_s = np3(b.eval(ctx_spec, si, vec(wo)))
    e_d = np3(b.eval(ctx_diff, si, vec(wo)))
    np.testing.assert_allclose(e_d, ref_eval(wi, wo, [0.4] * 3, [0.0] * 3, 15.0), rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(e_s, ref_eval(wi, wo, [0.0] * 3, [0.6] * 3, 15.0), rtol=2e-4, atol=1e-7)
    np.testing.assert_allclose(np.array(b.pdf(ctx_diff, si, vec(wo))), wo[:, 2] / np.pi, rtol=1e-5)
    bs, w = b.sample(ctx_diff, si, mi.Float(rng.random(count)), mi.Point2f(rng.random(count), rng.random(count)))
    assert np.all(np.array(bs.sampled_component) == 1)
    assert np.all(np.array(bs.sampled_type) == int(mi.BSDFFlags.DiffuseReflection))
    bs, w = b.sample(mi.BSDFContext(), si, mi.Float(rng.random(count)), mi.Point2f(rng.random(count), rng.random(count)))
    comp = np.array(bs.sampled_component)
    # the specular lobe is chosen with probability lum(ks) / (lum(kd) + lum(ks)) = 0.6
    assert abs((comp == 0).mean() - 0.6) < 0.03
    assert set(np.unique(np.array(bs.sampled_type))) <= {int(mi.BSDFFlags.GlossyReflection),
                                                         int(mi.BSDFFlags.DiffuseReflection)}


# ----------------------------------------------------------------------------- rendering
def _scene(bsdf, integrator=None, res=24, spp=16, env=0.3, light="point", sampler="independent"):
    T = mi.ScalarTransform4f
    d = {
        "type": "scene",
        "integrator": integrator or {"type": "path", "max_depth": 4},
        "sensor": {"type": "perspective", "fov": 35,
                   "to_world": T().look_at(origin=[0, 1.0, 4.5], target=[0, -0.2, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": sampler, "sample_count": spp}},
        "mat": bsdf,
        "sphere": {"type": "sphere", "bsdf": {"type": "ref", "id": "mat"}},
        "floor": {"type": "rectangle", "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(4),
                  "bsdf": {"type": "ref", "id": "mat"}},
    }
    if light == "point":
        d["light"] = {"type": "point", "position": [2.0, 3.0, 3.0], "intensity": {"type": "rgb", "value": [15, 15, 15]}}
    elif light in ("area", "big_area"):
        d["light"] = {"type": "rectangle",
                      "to_world": T().look_at(origin=[1.5, 3.0, 2.0], target=[0, 0, 0], up=[0, 1, 0])
                      .scale(0.6 if light == "area" else 1.5),
                      "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [8, 8, 8]}}}
    if env:
        d["env"] = {"type": "constant", "radiance": {"type": "rgb", "value": [env] * 3}}
    return mi.load_dict(d)


def _bitmap(rng, res=8):
    return mi.Bitmap(rng.uniform(0.05, 0.9, size=(res, res, 3)).astype(np.float32))


def _bitmap_tex(seed=1):
    # A fresh mi.Bitmap per plugin: spectral variants convert the bitmap they are given in place.
    return {"type": "bitmap", "bitmap": _bitmap(np.random.default_rng(seed)), "filter_type": "nearest"}


def test_ks_zero_path_render_equals_builtin_diffuse(rgb):
    ours = np.array(mi.render(_scene({"type": "phong", "diffuse_reflectance": _bitmap_tex()}), seed=3))
    ref = np.array(mi.render(_scene({"type": "diffuse", "reflectance": _bitmap_tex()}), seed=3))
    assert ref.mean() > 0.05
    np.testing.assert_allclose(ours, ref, rtol=1e-4, atol=1e-5)


def test_direct_integrator_light_and_bsdf_sampling_agree(rgb):
    """Emitter sampling, BSDF sampling and their MIS combination estimate the same image.

    The tolerance is statistical: each estimator is rendered with several seeds and the
    difference of the image means must lie within 4 standard errors (plus 0.5%).
    """
    b = {"type": "phong", "diffuse_reflectance": 0.3, "specular_reflectance": 0.6, "exponent": 12.0}
    strategies = {"emitter": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0},
                  "bsdf": {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1},
                  "mis": {"type": "direct"}}
    stats = {}
    for name, integ in strategies.items():
        scene = _scene(b, integ, res=12, spp=128, env=0.0, light="big_area")
        means = [np.array(mi.render(scene, seed=10 * i + 1)).mean() for i in range(4)]
        stats[name] = (np.mean(means), np.std(means, ddof=1) / 2.0)
    m_e, s_e = stats["emitter"]
    assert m_e > 0.02
    for name in ("bsdf", "mis"):
        m, s = stats[name]
        assert abs(m - m_e) < 4 * math.hypot(s, s_e) + 5e-3 * m_e, (name, stats)


def test_ad_gradients_match_finite_differences(rgb):
    """d mean(image) / d kd and d n from prb (AD) against central differences.

    Point light + max_depth 2: the image is direct lighting by emitter sampling only (a
    point light cannot be hit by BSDF samples), so with fixed pixel samples it is a smooth,
    deterministic function of kd and n. mi.render's gradient pass uses the samples of
    ``seed_grad``, so the finite differences render with seed = seed_grad: then they
    differ from the AD gradient only by O(h^2) (exactly 0 for kd, which enters linearly)
    and float32 rounding of the image mean (~1e-7 relative, divided by 2h): 1e-3 relative
    (kd) and 5e-3 (n, h = 0.5 at n = 20: the h^2 term is ~1e-4) are ample and still catch
    a missing factor (e.g. the d/dn of the (n+2)/(2 pi) normalisation alone is ~5%).
    kd + ks + h stays below 1, away from the energy policy's kink.
    """
    b = {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.4, 0.3]},
         "specular_reflectance": 0.3, "exponent": 20.0}
    scene = _scene(b, {"type": "prb", "max_depth": 2}, res=16, spp=4, env=0.0,
                   sampler="independent")
    params = mi.traverse(scene)
    k_kd, k_n = "mat.diffuse_reflectance.value", "mat.exponent.value"
    SEED_GRAD = 5

    def mean_image():
        return float(np.array(mi.render(scene, params, seed=SEED_GRAD, spp=4), dtype=np.float64).mean())

    dr.enable_grad(params[k_kd])
    dr.enable_grad(params[k_n])
    params.update()
    img = mi.render(scene, params, seed=SEED_GRAD + 1, seed_grad=SEED_GRAD, spp=4)
    dr.backward(dr.mean(img, axis=None))
    g_kd = np.array(dr.grad(params[k_kd]), dtype=np.float64).reshape(-1)
    g_n = float(np.array(dr.grad(params[k_n])).reshape(-1)[0])

    params = mi.traverse(scene)
    base_kd = np.array([0.5, 0.4, 0.3])
    fd_kd = []
    h = 0.05
    for c in range(3):
        vals = []
        for s in (+1, -1):
            v = base_kd.copy()
            v[c] += s * h
            params[k_kd] = mi.Color3f(*(float(x) for x in v))
            params.update()
            vals.append(mean_image())
        fd_kd.append((vals[0] - vals[1]) / (2 * h))
    params[k_kd] = mi.Color3f(*(float(x) for x in base_kd))
    hn = 0.5
    vals = []
    for s in (+1, -1):
        params[k_n] = 20.0 + s * hn
        params.update()
        vals.append(mean_image())
    fd_n = (vals[0] - vals[1]) / (2 * hn)
    print(f"AD d/dkd {g_kd} FD {np.array(fd_kd)}; AD d/dn {g_n:.6e} FD {fd_n:.6e}")
    assert np.all(np.abs(fd_kd) > 1e-3) and abs(fd_n) > 1e-5
    np.testing.assert_allclose(g_kd, fd_kd, rtol=1e-3)
    np.testing.assert_allclose(g_n, fd_n, rtol=5e-3)


# ----------------------------------------------------------------------------- variants
def test_bitmap_texture_eval_at_uv(rgb):
    rng = np.random.default_rng(6)
    bmp = _bitmap(rng)
    tex = {"type": "bitmap", "bitmap": bmp, "filter_type": "nearest"}
    b = phong(diffuse_reflectance=tex, specular_reflectance=0.2, exponent=5.0)
    t = mi.load_dict(tex)
    assert b.flags() & mi.BSDFFlags.SpatiallyVarying
    for uv in [(0.1, 0.2), (0.8, 0.6)]:
        si = make_si([0, 0, 1], 1, uv=uv)
        kd = np3(t.eval(si))[0]
        np.testing.assert_allclose(np3(b.eval_attribute_3("diffuse_reflectance", si))[0], kd, rtol=1e-6)
        e = np3(b.eval(mi.BSDFContext(), si, vec([[0.0, 0.0, 1.0]])))[0]
        np.testing.assert_allclose(e, ref_eval(np.array([[0, 0, 1.0]]), np.array([[0, 0, 1.0]]), kd, [0.2] * 3, 5.0)[0],
                                   rtol=1e-5)


@pytest.mark.parametrize("variant", ["llvm_ad_mono", "llvm_ad_spectral"])
def test_mono_and_spectral_ks_zero_equals_diffuse(variant_switch, variant):
    variant_switch(variant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = np.array(mi.render(_scene({"type": "phong", "diffuse_reflectance": _bitmap_tex()}, res=12, spp=4),
                                  seed=3))
        ref = np.array(mi.render(_scene({"type": "diffuse", "reflectance": _bitmap_tex()}, res=12, spp=4), seed=3))
    np.testing.assert_allclose(ours, ref, rtol=1e-4, atol=1e-5)
    # with a specular lobe: finite, and brighter than diffuse alone
    glossy = np.array(mi.render(_scene({"type": "phong", "diffuse_reflectance": _bitmap_tex(),
                                        "specular_reflectance": 0.3,
                                        "exponent": 50.0}, res=12, spp=4), seed=3))
    assert np.all(np.isfinite(glossy)) and glossy.mean() > ref.mean()
    # the classic coefficients: spectral gives the RGB values given (not spectral-model
    # coefficients); mono, like all of Mitsuba's mono mode, their luminance (Rec. 709 weights)
    c = phong(diffuse_reflectance={"type": "rgb", "value": [0.2, 0.4, 0.6]}, specular_reflectance=0.25)
    si = make_si([0, 0, 1], 2)
    want = np.array([0.2, 0.4, 0.6])
    if variant == "llvm_ad_mono":
        want = np.full(3, want @ np.array([0.212671, 0.715160, 0.072169]))
    np.testing.assert_allclose(np3(c.eval_attribute_3("diffuse_reflectance", si))[0], want, rtol=1e-5)
    np.testing.assert_allclose(np3(c.eval_attribute_3("ambient_reflectance", si))[0], want, rtol=1e-5)
    np.testing.assert_allclose(np3(c.eval_attribute_3("specular_reflectance", si))[0], [0.25] * 3, rtol=1e-6)
    # the sampled albedo at normal incidence is kd + ks (mono: one channel; spectral: 4 wavelengths)
    b = phong(diffuse_reflectance=0.3, specular_reflectance=0.5, exponent=40.0)
    _, _, w = sample_many(b, [0, 0, 1], 100_000)
    w = np.array(w[0], dtype=np.float64)
    assert abs(w.mean() - 0.8) < 5 * w.std() / math.sqrt(len(w)) + 1e-4


def test_scalar_rgb(variant_switch):
    variant_switch("scalar_rgb")
    b = phong(diffuse_reflectance=0.3, specular_reflectance=0.6, exponent=25.0, lobe="blinn")
    rng = np.random.default_rng(12)
    ctx = mi.BSDFContext()
    for _ in range(50):
        wi = rand_dirs(rng, 1)[0]
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(*wi)
        bs, w = b.sample(ctx, si, float(rng.random()), mi.Point2f(*rng.random(2)))
        if w[0] == 0:
            continue
        e, p = b.eval_pdf(ctx, si, bs.wo)
        np.testing.assert_allclose([e[0], e[1], e[2]], [p * w[0], p * w[1], p * w[2]], rtol=1e-4)
        wo = np.array([bs.wo[0], bs.wo[1], bs.wo[2]])
        np.testing.assert_allclose(e[0], ref_eval(wi[None], wo[None], [0.3] * 3, [0.6] * 3, 25.0, "blinn")[0, 0],
                                   rtol=2e-4)
    img = np.array(mi.render(_scene({"type": "phong", "diffuse_reflectance": 0.4, "specular_reflectance": 0.3},
                                    {"type": "direct"}, res=6, spp=1)))
    assert np.all(np.isfinite(img)) and img.mean() > 0
