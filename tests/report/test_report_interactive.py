"""The interactive viewer's data (no browser): embedded values, downsampling, worst pixels, the glance table."""
from __future__ import annotations

import numpy as np
import pytest

from scenecompiler.validation.compare import compare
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
    d = np.float64(ren[5, 17, 1]) - ref[5, 17, 1]
    assert a["worst"][0].tolist() == [17, 5, d, d / max(1.0, abs(np.float64(ref[5, 17, 1])))]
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


def test_an_unclamped_bright_image_is_judged_on_the_tolerances_scale():
    """The tolerance is on e = |d| / max(1, |reference|) (docs/model.md §5).  An unclamped image of values
    ~2e3 that agrees to ~1e-6 relative (|d| up to a few 1e-3, over tol = 1e-3 in absolute terms) once
    read "within tol: no" with a share of pixels "over tol" beside its PASS; the glance table, the
    worst-pixel ranking and the viewer's error panel now use e: a dim pixel off by 5e-3 is the worst."""
    from scenecompiler.validation.passrule import scaled_metrics
    rng = np.random.default_rng(2)
    ref = 2e3 * (0.5 + rng.random((20, 30, 3)))
    ren = ref * (1.0 + 1e-6 * rng.standard_normal(ref.shape))
    ref[3, 4] = ren[3, 4] = 0.2

    def row(ren):
        m = compare(ren, ref, tol=1e-3).to_dict()
        m.update(scaled_metrics(ren, ref, 1e-3))
        return m, glance_table([("aov", m)], 1e-3).split("<tr>")[2]
    m, r = row(ren)
    assert m["fraction_over_tol"] > 0.05 and m["max_abs"] > 1e-3     # over tol in absolute terms ...
    assert m["passed"] and m["fraction_scaled_over_tol"] == 0.0      # ... within it on its own scale
    assert '<span class="pass">yes</span>' in r
    assert r.split("</td>")[-2] == "<td>0"                            # the share over tol, on e
    ren[3, 4, 2] += 5e-3                         # a dim pixel (e = |d|), 5x over tol
    m, r = row(ren)
    assert not m["passed"] and m["max_scaled_error"] == pytest.approx(5e-3)
    assert '<span class="fail">no</span>' in r and "<td>5</td>" in r and "x = 4, y = 3" in r
    # the worst pixels by e: the dim one first, though bright ones have a larger |d|
    a = probe_arrays(ren.astype(np.float32), ref)
    assert a["worst"][0][:2].tolist() == [4, 3] and a["worst"][0][3] == pytest.approx(5e-3, rel=1e-4)
    assert a["worst"][1][2] < a["worst"][0][2] or a["worst"][1][3] < a["worst"][0][3]


def test_the_summary_table_shows_the_monte_carlo_part_and_no_raw_none(tmp_path):
    """A physical scene lit only by an area light has an empty deterministic comparison (max abs 0, PSNR
    None = identical): the summary table shows PSNR as infinity and the statistical check in its own
    column, and the render's caption says the image includes the Monte Carlo render; an ERROR record
    shows dashes, not Python's None."""
    from scenecompiler.validation.record import ValidationRecord
    from scenecompiler.report.html import render_html
    st = {"status": "pass", "integrator": "direct", "passes": 16, "spp": 16, "bias_rel": [0.001, -0.002, 0.0005],
          "exceed_share": [0.01, 0.02, 0.015], "allowed_share": [0.047] * 3}
    mc = ValidationRecord(name="area", scene="/a.usda", status="PASS", mode="physical", primary="aov", tol=1e-4,
                          integrator="phong_direct (all 0 delta lights)", spp=1, width=8, height=8,
                          metrics={"aov": {"max_abs": 0.0, "rmse": 0.0, "psnr": None}, "statistical": st},
                          images={"render_png": "images/a_render.png"})
    bad = ValidationRecord(name="broken", scene="/b.usda", status="ERROR", error="/b.usda: no such file")
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "a_render.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    page = render_html([mc, bad], str(tmp_path))
    top = page.split("<table>", 1)[1].split("</table>", 1)[0]
    assert "None" not in top and "&infin;" in top
    assert "bias -0.200%, 2.00% beyond noise (allowed 4.70%)" in top
    import html
    assert html.escape("the extended sources' Monte Carlo render (direct, 16 passes of 16 spp)") in page


# ------------------------------------------------------------------ the Monte Carlo part: z (docs/model.md §5)

def _mc_case(h=30, w=40, seed=3):
    """A synthetic K = 16 pass render: reference r, errors e, standard errors s, mean = r + s * t-ish noise,
    with one defect at x = 7, y = 4 (G) and a deterministic (s = e = 0) corner that is off by 2 tau."""
    rng = np.random.default_rng(seed)
    r = 0.2 + rng.random((h, w, 3))
    s = 0.01 * (0.5 + rng.random((h, w, 3)))
    e = 0.004 * rng.random((h, w, 3))
    m = r + np.sqrt(s * s + e * e) * rng.standard_normal((h, w, 3))
    m[4, 7, 1] = r[4, 7, 1] + 9.0 * np.hypot(s[4, 7, 1], e[4, 7, 1])
    s[:2, :2], e[:2, :2] = 0.0, 0.0
    m[:2, :2] = r[:2, :2] + 2e-4 * np.maximum(1.0, r[:2, :2])   # 2 tau (atol 1e-4)
    m[1, 1] = r[1, 1]                                             # exact: z = 0, not 0/0
    return m, s, r, e


def test_pixel_z_is_the_statistic_rule_a_compares_with_t_crit():
    from scenecompiler.validation.statistics import pixel_z, statistical_check
    m, s, r, e = _mc_case()
    st = statistical_check(m, s, r, e, passes=16)
    z = pixel_z(m, s, r, e, t_crit=st.pixel_t_crit, atol=st.atol)
    # closed form where the noise speaks for the pixel: |d| / sqrt(s^2 + e^2)
    sig = np.sqrt(s * s + e * e)
    noisy = sig > 0
    assert np.allclose(z[noisy], np.abs(m - r)[noisy] / sig[noisy], rtol=1e-12, atol=0)
    # deterministic pixels: |d| in units of tau / t_crit (2 tau -> 2 t_crit), exact ones 0
    det = ~noisy & ~np.all(m == r, axis=-1, keepdims=True)
    assert np.allclose(z[det], 2.0 * st.pixel_t_crit, rtol=1e-9) and np.all(z[1, 1] == 0.0)
    # the rule's own counts: a pixel exceeds exactly when z > t_crit (an independent reading of the rule)
    tau = st.atol * np.maximum(1.0, np.abs(r))
    exceeds = np.abs(m - r) > np.maximum(st.pixel_t_crit * sig, tau)
    assert np.array_equal(z > st.pixel_t_crit, exceeds)
    assert tuple((exceeds & noisy).reshape(-1, 3).sum(axis=0)) == st.exceed_count
    assert tuple((exceeds & ~noisy).reshape(-1, 3).sum(axis=0)) == st.deterministic_mismatches == (3, 3, 3)
    # and the rule's worst pixel is the largest z, with the same z
    y, x, c = np.unravel_index(np.argmax(z), z.shape)
    assert (st.worst["x"], st.worst["y"], st.worst["channel"]) == (x, y, c) == (7, 4, 1)
    assert abs(st.worst["z"]) == pytest.approx(z[y, x, c], rel=1e-12) and z[y, x, c] == pytest.approx(9.0)


def test_pixel_z_of_a_nonfinite_render_is_infinite():
    from scenecompiler.validation.statistics import pixel_z
    m, s, r, e = _mc_case(8, 8)
    m[3, 3, 0] = np.nan
    z = pixel_z(m, s, r, e, t_crit=3.0)
    assert np.isinf(z[3, 3, 0]) and np.isfinite(np.delete(z.reshape(-1), 3 * 8 * 3 + 3 * 3)).all()


def _mc_arrays(m, s, r, e, mask):
    from scenecompiler.validation.statistics import pixel_z, t_quantile
    t_crit = t_quantile(1.0 - 0.01 / 2.0, 15)
    return {"render": m, "reference": r, "stderr": s, "reference_error": e, "mask": mask,
            "z": pixel_z(m, s, r, e, t_crit=t_crit), "t_crit": t_crit, "dof": 15, "pixel_alpha": 0.01}


def test_probe_arrays_embed_the_monte_carlo_part_and_rank_compared_pixels_by_z(tmp_path):
    m, s, r, e = _mc_case()
    mask = np.ones(m.shape[:2], bool)
    mask[10, 20] = False                      # a silhouette, made the largest z of all: never listed
    m[10, 20] = r[10, 20] + 50.0 * np.hypot(s[10, 20], e[10, 20])
    mc = _mc_arrays(m, s, r, e, mask)
    a = probe_arrays(m, r, mc=mc)
    assert np.array_equal(a["mc:z"], mc["z"].astype(np.float32)) and np.array_equal(a["mc:stderr"], s.astype(np.float32))
    assert a["mc:mask"].dtype == np.uint8 and a["mc:mask"][10, 20] == 0 and a["mc:mask"].sum() == mask.size - 1
    zmax = np.where(mask, mc["z"].max(axis=-1), -1.0)
    order = np.argsort(-zmax, axis=None)[:10]
    ys, xs = np.unravel_index(order, zmax.shape)
    assert a["mc:worst"][:, :2].tolist() == np.stack([xs, ys], -1).tolist()
    assert a["mc:worst"][0].tolist()[:3] == [7, 4, pytest.approx(9.0)]
    assert a["mc:worst"][0, 3] == pytest.approx(np.abs(m[4, 7] - r[4, 7]).max())
    p = tmp_path / "v.npz"
    p.write_bytes(values_npz(a))
    page = viewer_html(read_values(str(p)), 1e-4, "v0")
    assert f'"t_crit":{mc["t_crit"]!r}' in page and 'class="mcworst"' in page
    assert f"t<sub>crit</sub> = {mc['t_crit']:.3g} (Student t, 15 dof)" in page
    # a record without a Monte Carlo part shows no z row
    assert '"mc"' not in viewer_html(probe_arrays(m, r), 1e-4, "v1")


def test_large_monte_carlo_parts_are_downsampled_like_the_rest():
    m, s, r, e = _mc_case(300, 500)
    mask = np.ones(m.shape[:2], bool)
    mask[::7, ::3] = False
    a = probe_arrays(m, r, mc=_mc_arrays(m, s, r, e, mask))
    assert a["mc:z"].shape == a["render"].shape == (150, 250, 3)
    assert np.array_equal(a["mc:mask"], mask[::2, ::2].astype(np.uint8))
    assert a["mc:worst"][0][:2].tolist() == [7, 4]          # ranked at full resolution
