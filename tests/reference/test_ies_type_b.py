"""IES photometric type B (docs/ies.md "Type B"): a type B file becomes the type C grid hdEmbree's
``IESFile::process_type_b`` makes of it, and the reference's factor is then the file's intensity at the
direction hdEmbree gives each (H, V) of the file.

hdEmbree's mapping, in the light's frame (theta from -Z, phi from +X towards +Y): theta = H + 90,
phi = V + 90, so a direction (x, y, z) has z = sin H, y = cos H cos V, x = -cos H sin V; the beam
axis (H = V = 0) is +Y, and the half-space y < 0 (phi outside [0, 180]) is dark.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from helpers.paths import ROOT  # noqa: E402
from scenecompiler.ies import TYPE_B, IESShaping, parse_ies
from scenecompiler.ies_type_b import EDGE, type_b_to_c
from scenecompiler.reference.ies import ies_factor, profile_mean
from scenecompiler.util.errors import SceneError

A, B = 0.3, 0.3   # the asymmetries in H and V of the test profile


def _profile(H, V, asym_h=True, asym_v=True):
    """I(H, V) (degrees in, cd out): 1000 cos H cos V (1 + A sin H) (1 - B sin V), the asymmetric
    factors dropped where the file's half range asks for a symmetric one."""
    h, v = np.radians(H), np.radians(V)
    return 1000.0 * np.cos(h) * np.cos(v) * (1.0 + (A if asym_h else 0.0) * np.sin(h)) \
        * (1.0 - (B if asym_v else 0.0) * np.sin(v))


def _type_b_text(vertical, horizontal, asym_h=True, asym_v=True) -> str:
    V, H = np.asarray(vertical, float), np.asarray(horizontal, float)
    rows = [" ".join(f"{c:.9g}" for c in _profile(h, V, asym_h, asym_v)) for h in H]
    return "\n".join(["IESNA:LM-63-2002", "[TEST] type B", "TILT=NONE",
                      f"1 -1 1 {V.size} {H.size} 2 2 0 0 0", "1 1 50",
                      " ".join(f"{x:g}" for x in V), " ".join(f"{x:g}" for x in H)] + rows) + "\n"


def _expected(w, asym_h=True, asym_v=True):
    """The closed form at the local directions w (K, 3): the profile at hdEmbree's (H, V), 0 for y < 0."""
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    c = np.sqrt(np.maximum(1.0 - z * z, 1e-300))     # cos H
    sin_v = -x / c
    val = 1000.0 * y * (1.0 + (A if asym_h else 0.0) * z) * (1.0 - (B if asym_v else 0.0) * sin_v)
    return np.where(y > 0.0, val, 0.0)


def _bound(step_deg, asym_h=True, asym_v=True):
    """Bilinear interpolation error of I = 1000 g(H) k(V) on a grid of step d (radians):
    |I - bilinear I| <= d^2 / 8 (max|g''| max|k| + max|g| max|k''|).  With g = cos H (1 + a sin H) =
    cos H + (a / 2) sin 2H: |g''| <= 1 + 2a, |g| <= 1 + a / 2 (and k alike with b).  The zero rows
    EDGE degrees outside [0, 180] add nothing: there the profile is within 1000 sin(EDGE) of 0."""
    a, b = (A if asym_h else 0.0), (B if asym_v else 0.0)
    d = math.radians(step_deg)
    curv = (1 + 2 * a) * (1 + b / 2) + (1 + a / 2) * (1 + 2 * b)
    return 1000.0 * (d * d / 8.0 * curv + math.sin(math.radians(EDGE)) * 1.3 * 1.3) + 1e-9


def _directions(n=20000, seed=5):
    w = np.random.default_rng(seed).normal(size=(n, 3))
    return w / np.linalg.norm(w, axis=1, keepdims=True)


def test_full_type_b_file_is_the_closed_form_at_hdembree_directions():
    """-90..90 on both axes (shifted by 90, not mirrored): the factor is the closed form within the
    bilinear bound, and exactly 0 behind the luminaire."""
    step = 5.0
    ang = np.arange(-90.0, 90.0 + step / 2, step)
    p = parse_ies(_type_b_text(ang, ang), file="full_b.ies")
    assert p.photometric_type == TYPE_B
    w = _directions()
    got = ies_factor(IESShaping(p), w)
    exp = _expected(w)
    assert np.max(np.abs(got - exp)) < _bound(step), np.max(np.abs(got - exp))
    assert np.all(got[w[:, 1] < -1e-6] == 0.0)
    # the asymmetries are resolved, not averaged away: +Z (H = +90 side) brighter than -Z
    up, down = ies_factor(IESShaping(p), np.array([[0, 0.6, 0.8], [0, 0.6, -0.8]]))
    assert up / down == pytest.approx((1 + A * 0.8) / (1 - A * 0.8), rel=2e-2)


@pytest.mark.parametrize("half_v, half_h", [(True, False), (False, True), (True, True)])
def test_half_ranges_are_mirrored_as_the_full_file(half_v, half_h):
    """A file giving vertical (or horizontal) angles 0..90 only is mirrored to -90..90: the factor is
    the closed form of the symmetric profile, and equals the full file's (same profile) within two
    bilinear bounds; the grid is 0..180 plus the closing rows of 0."""
    step = 10.0
    full = np.arange(-90.0, 90.0 + step / 2, step)
    half = np.arange(0.0, 90.0 + step / 2, step)
    asym_h, asym_v = not half_h, not half_v
    p = parse_ies(_type_b_text(half if half_v else full, half if half_h else full, asym_h, asym_v), file="h.ies")
    q = parse_ies(_type_b_text(full, full, asym_h, asym_v), file="f.ies")
    assert p.vertical[0] == 0.0 and p.vertical[-1] == 180.0
    assert p.horizontal[0] == 0.0 and p.horizontal[-1] == 360.0
    assert np.all(p.candela[p.horizontal > 180.0] == 0.0)
    w = _directions(8000, seed=11)
    got = ies_factor(IESShaping(p), w)
    bound = _bound(step, asym_h, asym_v)
    assert np.max(np.abs(got - _expected(w, asym_h, asym_v))) < bound
    # the mirror puts each half's row where the shift puts the full file's: the grids are equal
    assert np.allclose(p.horizontal, q.horizontal) and np.allclose(p.vertical, q.vertical)
    assert np.allclose(p.candela, q.candela, rtol=1e-9, atol=1e-9)


def test_partial_range_is_shifted_and_dark_outside_it():
    """A vertical range -40..40 (not starting at 0: shifted, as hdEmbree does) lights phi in 50..130
    only; inside it the closed form, outside 0."""
    step = 5.0
    p = parse_ies(_type_b_text(np.arange(-40.0, 40.1, step), np.arange(-90.0, 90.1, step)), file="p.ies")
    w = _directions(8000, seed=2)
    phi = np.degrees(np.arctan2(w[:, 1], w[:, 0])) % 360.0
    got = ies_factor(IESShaping(p), w)
    inside = (phi > 50.0 + 2 * EDGE) & (phi < 130.0 - 2 * EDGE)
    outside = (phi < 50.0 - 2 * EDGE) | (phi > 130.0 + 2 * EDGE)
    assert np.max(np.abs(got[inside] - _expected(w[inside]))) < _bound(step)
    assert np.all(got[outside] == 0.0) and np.count_nonzero(outside) > 1000


def test_mean_is_the_closed_form():
    """normalize's mean: (1 / 4 pi) of the integral of 1000 y (1 + a z)(1 - b sin V) over y > 0 is 250
    (the odd terms vanish); the bilinear table is within its pointwise bound of it (the error lies on
    half the sphere, so within half the bound on the mean)."""
    step = 5.0
    ang = np.arange(-90.0, 90.0 + step / 2, step)
    p = parse_ies(_type_b_text(ang, ang), file="m.ies")
    assert abs(profile_mean(p) - 250.0) < _bound(step) / 2


def test_conversion_is_process_type_b():
    """The steps of hdEmbree's process_type_b on a small table: transposed, vertical 0..60 mirrored to
    30..150, horizontal -90..90 shifted to 0..180, then closed with rows of 0."""
    V = np.array([0.0, 30.0, 60.0])
    H = np.array([-90.0, 0.0, 90.0])
    cd = np.arange(9.0).reshape(3, 3)   # row h, column v: cd[h, v] = 3 h + v
    v_c, h_c, t = type_b_to_c(V, H, cd)
    assert v_c.tolist() == [0.0, 90.0, 180.0]
    assert h_c.tolist() == [0.0, 30.0 - EDGE, 30.0, 60.0, 90.0, 120.0, 150.0, 150.0 + EDGE, 360.0]
    mirrored_v = [2, 1, 0, 1, 2]   # the file's vertical index of each type C horizontal angle
    for i, vi in enumerate(mirrored_v):
        assert t[i + 2].tolist() == [cd[hi, vi] for hi in range(3)]
    assert not np.any(t[[0, 1, 7, 8]])


def _usda(tmp_path, ies_text, name="b"):
    (tmp_path / f"{name}.ies").write_text(ies_text)
    src = open(os.path.join(ROOT, "scenes_usd", "ies_type_b.usda")).read()
    path = tmp_path / f"{name}.usda"
    path.write_text(src.replace("@ies/floodlight_type_b.ies@", f"@{name}.ies@"))
    return str(path)


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace("\n-90 -80", "\n-100 -80", 1), "angles must lie in [-90, 90]"),
    (lambda t: t.replace("1 -1 1 19 19 2", "1 -1 1 1 19 2").replace(
        "\n-90 -80 -70 -60 -50 -40 -30 -20 -10 0 10 20 30 40 50 60 70 80 90\n-90", "\n0\n-90", 1),
     "at least 2 vertical angles"),
])
def test_malformed_type_b_file_is_one_line_naming_file_prim_attribute(tmp_path, edit, words):
    from scenecompiler.usd import read_stage
    text = open(os.path.join(ROOT, "scenes_usd", "ies", "floodlight_type_b.ies")).read()
    bad = edit(text)
    assert bad != text
    with pytest.raises(SceneError) as e:
        read_stage(_usda(tmp_path, bad))
    msg = str(e.value)
    assert "\n" not in msg and words in msg, msg
    assert "b.usda" in msg and "/Floodlight" in msg and "inputs:shaping:ies:file" in msg and "b.ies" in msg


@pytest.mark.parametrize("mode", ["classic", "physical"])
def test_type_b_scene_passes(variant, mode):
    """The shipped type B floodlight: render against the reference, nothing left out."""
    from scenecompiler.validation.scene import ValidateOptions, validate_scene
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "ies_type_b.usda"), ValidateOptions(mode=mode, width=64))
    assert r.status == "PASS" and not r.left_out, (r.criterion, r.left_out)
    assert float(np.max(r.render)) > 0.05
