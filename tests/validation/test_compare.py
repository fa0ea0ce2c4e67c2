"""scenecompiler.validation.compare on crafted arrays with known metrics."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from scenecompiler.validation.compare import REL_MSE_EPS, compare
from scenecompiler.util.errors import SceneError


def test_known_rmse_psnr_max_and_worst_pixel():
    ref = np.full((4, 5, 3), 0.5)
    img = ref.copy()
    img[..., 0] += 0.1                 # every R off by 0.1
    img[2, 3] = [0.5, 0.5 + 0.3, 0.5]  # pixel (x=3, y=2): only G off, by 0.3
    m = compare(img, ref, tol=0.2)
    n = 4 * 5 * 3
    sq = (19 * 0.1 ** 2 + 0.3 ** 2)    # 19 R errors of 0.1 and one G error of 0.3
    assert m.overall.max_abs == pytest.approx(0.3)
    assert m.overall.mean_abs == pytest.approx((19 * 0.1 + 0.3) / n)
    assert m.overall.rmse == pytest.approx(math.sqrt(sq / n))
    assert m.overall.psnr == pytest.approx(10 * math.log10(1.0 / (sq / n)))
    assert m.overall.rel_mse == pytest.approx(sq / (0.25 + REL_MSE_EPS) / n)
    r, g, b = m.per_channel
    assert r.rmse == pytest.approx(math.sqrt(19 * 0.01 / 20)) and r.max_abs == pytest.approx(0.1)
    assert g.max_abs == pytest.approx(0.3) and g.mean_abs == pytest.approx(0.3 / 20)
    assert b.max_abs == 0.0 and b.psnr == math.inf
    assert m.worst_pixel == (3, 2)
    assert m.worst_render == pytest.approx((0.5, 0.8, 0.5)) and m.worst_reference == (0.5, 0.5, 0.5)
    assert m.fraction_over_tol == pytest.approx(1 / 20)
    assert not m.passed() and m.passed(0.3 + 1e-12)
    assert m.nan_pixels == m.inf_pixels == 0


def test_nan_and_inf_pixels_are_counted_excluded_and_fail():
    ref = np.zeros((3, 3, 3))
    img = ref.copy()
    img[0, 0, 1] = np.nan
    img[1, 1] = [np.inf, np.nan, 0.0]   # NaN wins: counted as a NaN pixel
    img[2, 2, 2] = -np.inf
    img[0, 2, 0] = 0.01
    m = compare(img, ref, tol=0.1)
    assert (m.nan_pixels, m.inf_pixels, m.reference_nonfinite_pixels) == (2, 1, 0)
    assert m.overall.max_abs == pytest.approx(0.01)          # over the 6 finite pixels only
    assert m.overall.rmse == pytest.approx(math.sqrt(0.01 ** 2 / 18))
    assert m.worst_pixel == (2, 0)
    assert m.fraction_over_tol == pytest.approx(3 / 9)        # non-finite pixels count as over
    assert not m.passed(1.0)
    bad_ref = ref.copy()
    bad_ref[1, 0, 0] = np.inf
    assert compare(ref, bad_ref).reference_nonfinite_pixels == 1
    assert not compare(ref, bad_ref).passed(1.0)


def test_identical_images_pass_with_infinite_psnr_and_json_ready_dict():
    rng = np.random.default_rng(1)
    ref = rng.random((8, 6, 3))
    m = compare(ref, ref)
    assert m.passed(0.0) and m.psnr == math.inf and m.max_abs == 0.0
    assert m.delta_e2000_mean == pytest.approx(0.0, abs=1e-9)
    d = m.to_dict()
    text = json.dumps(d, allow_nan=False)            # strict JSON: inf became None
    back = json.loads(text)
    assert back["overall"]["psnr"] is None and back["passed"] is True
    assert set(back["per_channel"]) == {"R", "G", "B"}
    assert (back["width"], back["height"]) == (6, 8)
    assert back["max_abs"] == 0.0 and back["overall"]["max_abs"] == 0.0 and back["nan_pixels"] == 0


def test_ciede2000_against_colour_science_and_clipping():
    colour = pytest.importorskip("colour")
    ref = np.zeros((1, 2, 3))
    ref[0, 0] = [0.2, 0.4, 0.6]
    ref[0, 1] = [1.0, 1.0, 1.0]
    img = ref.copy()
    img[0, 0] = [0.25, 0.4, 0.6]
    img[0, 1] = [3.0, 3.0, 3.0]            # over-range: clipped to white for Lab, so dE = 0 there
    m = compare(img, ref)
    cs = colour.RGB_COLOURSPACES["sRGB"]
    lab = lambda x: colour.XYZ_to_Lab(colour.RGB_to_XYZ(np.array(x), cs, apply_cctf_decoding=False),  # noqa: E731
                                      cs.whitepoint)
    de0 = float(colour.delta_E(lab([0.25, 0.4, 0.6]), lab([0.2, 0.4, 0.6]), method="CIE 2000"))
    assert de0 > 0.5
    assert m.delta_e2000_mean == pytest.approx(de0 / 2, rel=1e-9)
    assert m.delta_e2000_p99 == pytest.approx(np.percentile([de0, 0.0], 99), rel=1e-9)
    assert m.max_abs == pytest.approx(2.0)  # ... while max_abs still sees the over-range pixel


def test_flip_is_optional_and_grows_with_the_error():
    ref = np.full((32, 32, 3), 0.5)
    small = compare(ref + 0.01, ref)
    large = compare(ref + 0.2, ref)
    if small.flip_mean is None:
        pytest.importorskip("flip_evaluator")       # not installed: None is the documented fallback
    assert 0.0 <= small.flip_mean < large.flip_mean <= 1.0
    assert compare(ref + 0.2, ref, flip=False).flip_mean is None


def test_single_channel_and_shape_mismatch():
    m = compare(np.ones((2, 2)), np.zeros((2, 2)))
    assert m.channel_names == ("c0",) and m.max_abs == 1.0 and m.delta_e2000_mean is None
    with pytest.raises(SceneError, match="differ"):
        compare(np.zeros((2, 2, 3)), np.zeros((2, 3, 3)))
