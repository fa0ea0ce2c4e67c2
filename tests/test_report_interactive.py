"""The interactive viewer's data (no browser): embedded values, downsampling, worst pixels, the glance table."""
from __future__ import annotations

import numpy as np

from scenecompiler.compare import compare
from scenecompiler.report.html import glance_table
from scenecompiler.report.interactive import MAX_PROBE_PIXELS, probe_arrays, read_values, values_npz, viewer_html


def _pair(h, w):
    rng = np.random.default_rng(1)
    ref = rng.random((h, w, 3))
    ren = ref.astype(np.float32).copy()
    ren[5, 17, 1] += 0.25          # the worst pixel: x = 17, y = 5
    ren[9, 3, 0] -= 0.125          # the second: x = 3, y = 9
    return ren, ref


def test_small_images_are_embedded_exactly_with_the_worst_pixels_as_x_y(tmp_path):
    ren, ref = _pair(40, 60)
    a = probe_arrays(ren, ref, {"diffuse": (ren * 0.5, ref * 0.5)})
    assert a["stride"].tolist() == [1, 60, 40]
    assert np.array_equal(a["render"], ren) and a["reference"].dtype == np.float32
    assert a["worst"][0].tolist() == [17, 5, np.float64(ren[5, 17, 1]) - ref[5, 17, 1]]
    assert a["worst"][1][:2].tolist() == [3, 9]
    p = tmp_path / "v.npz"
    p.write_bytes(values_npz(a))
    back = read_values(str(p))
    assert set(back) == set(a) and np.array_equal(back["term:diffuse:reference"], a["term:diffuse:reference"])
    page = viewer_html(back, 1e-3, "v0")
    assert "values embedded for every pixel (60x40)" in page and '"rows":[["total"' in page


def test_large_images_are_downsampled_and_say_so():
    ren, ref = _pair(300, 500)
    a = probe_arrays(ren, ref)
    s = int(a["stride"][0])
    assert s == 2 and a["render"].shape == (150, 250, 3) and a["render"].size // 3 <= MAX_PROBE_PIXELS
    assert np.array_equal(a["render"], ren[::2, ::2])
    assert a["worst"][0][:2].tolist() == [17, 5]        # found at full resolution
    assert "embedded one pixel in 2 along x and y (250x150)" in viewer_html(a, 1e-3, "v0")


def test_glance_table_has_channels_as_columns_and_x_y():
    ren, ref = _pair(40, 60)
    m = compare(ren, ref, tol=1e-3).to_dict()
    t = glance_table([("aov", m)], 1e-3)
    assert "<th>R</th><th>G</th><th>B</th>" in t and "x = 17, y = 5" in t
    assert "<b>0.25" in t   # the max over channels, in G's column too
