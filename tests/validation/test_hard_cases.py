"""The hard-case suite: float32 rendering at the edges of the model.

Every case in ``scenes_usd/hard/`` (``scenecompiler/hardcases/cases.py``, which holds each case's
property, tolerance and guard; written by ``scenecompiler/hardcases/generate.py``) is read through the USD reader, rendered with
``phong_local`` in llvm_ad_rgb and in scalar_rgb (tiny images: 1x1 to 9x9), and compared pixel by
pixel with the independent float64 reference evaluated at the render's own hit points and normals
(``scenecompiler/hardcases/harness.py``).  Asserted for each case and variant:

- no NaN or Inf in the render or in the reference;
- |render - reference| <= the case's per-pixel tolerance (atol + rtol*|ref| + the model's own spread
  under float32-sized input errors, see scenecompiler/hardcases/spec.py);
- the case's closed-form values (``Case.extra``, computed by hand from docs/model.md and the addendum)
  for both the render and the reference.

Also here: the float32 cosines really round above 1 where a case says so (so the clip guard is
exercised, not assumed); NaN/Inf in USD attributes is a one-line SceneError naming the prim and
the attribute (exit 2 from the CLI); the physical BSDF's eval/pdf/sample stay finite for huge
exponents and grazing angles.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

from scenecompiler.util.errors import SceneError  # noqa: E402
from scenecompiler.hardcases import bad_values, generate, spec  # noqa: E402
from scenecompiler.hardcases import cases as hs  # noqa: E402
from scenecompiler.hardcases import harness  # noqa: E402
from scenecompiler.usd import read_stage  # noqa: E402
from helpers.paths import ROOT  # noqa: E402

HARD = generate.SCENES_DIR

NAMES = [c.name for c in hs.CASES]
VARIANTS = [v for v in ("llvm_ad_rgb", "scalar_rgb") if v in mi.variants()]


def path(name: str) -> str:
    return os.path.join(HARD, name + ".usda")


# ---------------------------------------------------------------------------------------------
# The suite itself
# ---------------------------------------------------------------------------------------------

def test_committed_scenes_are_what_the_generator_writes(tmp_path):
    written = generate.write_all(str(tmp_path))
    assert len(written) == len(hs.CASES) >= 40
    for p in written:
        name = os.path.basename(p)
        with open(p) as a, open(os.path.join(HARD, name)) as b:
            assert a.read() == b.read(), f"{name}: run python scenes_usd/hard/make_hard_scenes.py"
    committed = {f for f in os.listdir(HARD) if f.endswith(".usda")}
    assert committed == {os.path.basename(p) for p in written}


def test_each_scene_states_its_property_tolerance_and_guard():
    from pxr import Usd
    for c in hs.CASES:
        stage = Usd.Stage.Open(path(c.name))
        layer = stage.GetRootLayer()
        assert c.prop in layer.documentation and c.tol.text() in layer.documentation
        data = layer.customLayerData
        assert data["hard:property"] == c.prop and data["hard:tolerance"] == c.tol.text()
        assert data["hard:guard"] == c.guard


def _check(variant: str, name: str) -> harness.CaseResult:
    c = harness.case_by_name(name)
    res = harness.run_case(path(name), variant, c)
    assert res.hit.any(), f"{name}: the camera sees nothing"
    assert res.render_finite, f"{name} [{variant}]: NaN/Inf in the render"
    assert res.reference_finite, f"{name} [{variant}]: NaN/Inf in the reference"
    bad = ~(res.err <= res.tol)
    if bad.any():
        y, x, ch = np.argwhere(bad)[0]
        pytest.fail(f"{name} [{variant}]: {int(bad.sum())} channel(s) over tolerance; pixel ({x}, {y}) channel {ch}: "
                    f"render {res.render[y, x, ch]!r} reference {res.reference[y, x, ch]!r} "
                    f"tol {res.tol[y, x, ch]:.3g}")
    fails = harness.closed_form_failures(res, c)
    assert not fails, "; ".join(fails)
    return res


@pytest.mark.parametrize("name", NAMES)
def test_case_llvm(name):
    if "llvm_ad_rgb" not in VARIANTS:
        pytest.skip("llvm_ad_rgb not available")
    _check("llvm_ad_rgb", name)


@pytest.mark.parametrize("name", NAMES)
def test_case_scalar(name):
    # every case: the images are tiny (<= 81 pixels), so per-ray Python calls stay cheap
    _check("scalar_rgb", name)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name,key", [("RE_rounds_above_1_n1e9_phong", "R.E"), ("NH_rounds_above_1_n1e9_blinn", "N.H"),
                                      ("spot_cos_rounds_above_1_e1e9", "-L.A_s")])
def test_the_rounding_cases_really_round_above_1(variant, name, key):
    """Without the clip, x^1e9 would overflow: the float32 cosine is above 1 in this very render."""
    x = harness.probe_cosines(path(name), variant)[key]
    assert x > 1.0, f"{name} [{variant}]: {key} = {x!r} does not exercise the guard any more"
    assert x ** 1e9 == math.inf or x ** 1e9 > 1e13   # what the unguarded power would give


def test_exponent_tolerances_follow_n_times_the_cosine_error():
    """The stated tolerance for x^n grows as n * 2^-21 * ks (clipped at ks): n = 1e4 tighter than 1e6."""
    widths = {}
    for n in ("10000", "1e6", "1e9"):
        res = harness.run_case(path(f"exponent_{n}"), "llvm_ad_rgb")
        widths[n] = float((res.tol - spec.Tol().atol - spec.Tol().rtol * np.abs(res.reference)).max())
    ks = 0.6
    assert widths["10000"] < 2 * ks * 1e4 * 2.0 ** -21 * 1.01      # cosine term + input-perturbation term
    assert widths["10000"] < widths["1e6"] <= widths["1e9"] <= 2 * ks
    assert widths["1e9"] >= ks * 0.99   # n * 2^-24 = 60: the whole lobe is within float32 noise


# ---------------------------------------------------------------------------------------------
# NaN / Inf in USD attributes: a clear error, never a black image
# ---------------------------------------------------------------------------------------------

def test_the_base_of_the_bad_value_cases_is_valid(tmp_path):
    p = tmp_path / "base.usda"
    p.write_text(bad_values.bad_base())
    s = read_stage(str(p))
    assert s.lights and s.shapes


@pytest.mark.parametrize("name,prim,attr,find,repl", bad_values.BAD_VALUES, ids=[b[0] for b in bad_values.BAD_VALUES])
def test_nan_or_inf_in_usd_is_a_scene_error(tmp_path, name, prim, attr, find, repl):
    base = bad_values.bad_base()
    assert find in base, f"{name}: the edit does not apply"
    p = tmp_path / f"{name}.usda"
    p.write_text(base.replace(find, repl, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SceneError) as info:
            read_stage(str(p))
    e = info.value
    assert e.prim == prim, str(e)
    assert e.attribute is not None and attr in e.attribute, str(e)
    assert "\n" not in str(e) and ("NaN" in str(e) or "Inf" in str(e) or "finite" in str(e)), str(e)


@pytest.mark.slow
def test_cli_exits_2_with_one_line_for_nan(tmp_path):
    p = tmp_path / "nan.usda"
    p.write_text(bad_values.bad_base().replace("float inputs:intensity = 1", "float inputs:intensity = nan", 1))
    r = subprocess.run([sys.executable, "-m", "scenecompiler", "validate", str(p)], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    err = [ln for ln in r.stderr.splitlines() if ln.strip() and "WARN" not in ln]
    assert len(err) == 1 and "/World/Light" in err[0] and "inputs:intensity" in err[0], r.stderr
    assert "Traceback" not in r.stderr


# ---------------------------------------------------------------------------------------------
# The physical BSDF at the edges (phong_plugin/bsdf.py, read only): finite eval / pdf / sample
# ---------------------------------------------------------------------------------------------

EXPONENTS = [0.0, 1e-3, 0.5, 1.0, 500.0, 1e4, 1e6, 1e9]
COS = [0.0, 1e-7, -1e-7, 1e-30, 0.5, 1.0 - 2.0 ** -24, 1.0]


def _dirs(cosines):
    out = []
    for c in cosines:
        s = math.sqrt(max(0.0, 1.0 - c * c))
        for phi in (0.0, 2.0, 3.14159):
            out.append((s * math.cos(phi), s * math.sin(phi), c))
    return np.array(out)


def _bsdf_params():
    out = []
    for v in VARIANTS:
        for lobe in ("phong", "blinn"):
            for two in (False, True):
                # These cases found two bugs in bsdf.py (scalar ZeroDivisionError on eager selects;
                # Blinn |wi + wo|^2 underflow at grazing incidence), both guarded there now.
                out.append(pytest.param(v, lobe, two, id=f"{v}-{lobe}-{'two' if two else 'one'}"))
    return out


@pytest.mark.parametrize("variant,lobe,two_sided", _bsdf_params())
@pytest.mark.slow
def test_physical_bsdf_is_finite_at_the_edges(variant, lobe, two_sided):
    harness._use(variant)
    jit = dr.is_jit_v(mi.Float)
    d = _dirs(COS)
    wi_l, wo_l = np.repeat(d, len(d), axis=0), np.tile(d, (len(d), 1))
    # the mirror of each wi too: R.E = 1 (to float32 rounding) for the huge exponents
    wi_l = np.vstack([wi_l, d])
    wo_l = np.vstack([wo_l, d * [-1, -1, 1]])
    if not jit:  # scalar: per-call Python; a subset keeps it quick
        sel = np.arange(0, len(wi_l), 7)
        wi_l, wo_l = wi_l[sel], wo_l[sel]
    u = np.array([0.0, 2.0 ** -24, 0.5, 1.0 - 2.0 ** -24])
    for n in EXPONENTS:
        bsdf = mi.load_dict({"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.3, 0.3, 0.3]},
                             "specular_reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}, "exponent": n,
                             "lobe": lobe, "two_sided": two_sided})
        ctx = mi.BSDFContext()
        if jit:
            batches = [(wi_l, wo_l)]
        else:
            batches = [(wi_l[i:i + 1], wo_l[i:i + 1]) for i in range(len(wi_l))]
        for wi, wo in batches:
            k = len(wi)
            si = dr.zeros(mi.SurfaceInteraction3f, k) if jit else mi.SurfaceInteraction3f()
            V = mi.Vector3f if jit else (lambda a: mi.Vector3f(*[float(x[0]) for x in a]))
            si.wi = V([wi[:, 0], wi[:, 1], wi[:, 2]])
            si.n = mi.Normal3f(0.0, 0.0, 1.0)
            si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
            wo_v = V([wo[:, 0], wo[:, 1], wo[:, 2]])
            f = np.array(bsdf.eval(ctx, si, wo_v), dtype=np.float64).reshape(-1)
            p = np.array(bsdf.pdf(ctx, si, wo_v), dtype=np.float64).reshape(-1)
            assert np.all(np.isfinite(f)) and np.all(f >= 0), f"eval n={n} {lobe}: {f[~np.isfinite(f)][:3]}"
            assert np.all(np.isfinite(p)) and np.all(p >= 0), f"pdf n={n} {lobe}: {p[~np.isfinite(p)][:3]}"
            for u1 in u:
                for u2 in (u if jit else u[::3]):
                    s1 = dr.full(mi.Float, float(u1), k) if jit else float(u1)
                    s2 = mi.Point2f(float(u2), float(u[::-1][0] if u2 == 0 else u2))
                    bs, w = bsdf.sample(ctx, si, s1, s2)
                    w = np.array(w, dtype=np.float64).reshape(-1)
                    pdf = np.array(bs.pdf, dtype=np.float64).reshape(-1)
                    dvec = np.array(bs.wo, dtype=np.float64).reshape(-1)
                    assert np.all(np.isfinite(w)) and np.all(w >= 0), f"sample weight n={n} u=({u1},{u2})"
                    assert np.all(np.isfinite(pdf)) and np.all(pdf >= 0), f"sample pdf n={n} u=({u1},{u2})"
                    assert np.all(np.isfinite(dvec)), f"sampled direction n={n} u=({u1},{u2})"
