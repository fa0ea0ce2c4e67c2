"""The interactive report opened in a real browser: Debian's headless Chromium (installed by
``bash scripts/setup.sh test`` as root), no network.  The page's script must run without console
messages, and the probe must show the known values at a known pixel (``report.html#probe=x,y``)."""
from __future__ import annotations

import html
import os
import re
import shutil
import struct
import subprocess
import tempfile

import pytest

from conftest import SCENES

LECTURE = os.path.join(SCENES, "lecture")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-logging=stderr", "--v=0"]


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed: `bash scripts/setup.sh test` installs it as root with apt "
                    "(apt-get install -y chromium); without root or apt it cannot be installed here")
    return exe


def open_page(exe: str, url: str, *extra: str) -> tuple[str, list[str]]:
    """(stdout, console lines) of Chromium on ``url`` with a fresh profile."""
    with tempfile.TemporaryDirectory() as prof:
        p = subprocess.run([exe, *FLAGS, f"--user-data-dir={prof}", *extra, url], capture_output=True, text=True,
                           timeout=180)
    console = [l for l in p.stderr.splitlines() if ":CONSOLE" in l]
    return p.stdout, console


def dump_dom(exe: str, path: str, fragment: str = "") -> tuple[str, list[str]]:
    return open_page(exe, "file://" + os.path.abspath(path) + fragment, "--dump-dom")


def probe_rows(dom: str) -> dict[str, list[float]]:
    return {k: [float(x) for x in v.split(",")]
            for k, v in re.findall(r'<tr data-key="([^"]+)" data-values="([-+0-9.e,naNIfity]+)"', dom)}


def over_counts(dom: str) -> dict[str, int]:
    """error canvas key -> its count of pixels over the tolerance (the canvases' data-over)."""
    out = {}
    for tag in re.findall(r"<canvas[^>]*data-over[^>]*>", dom):
        key = re.search(r'data-key="([^"]+)"', tag).group(1)
        out[key] = int(re.search(r'data-over="(\d+)"', tag).group(1))
    return out


def test_a_script_error_is_seen(chromium, tmp_path):
    """The console check can fail: a page whose script throws is reported."""
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><script>no_such_function();</script></body></html>")
    _, console = dump_dom(chromium, str(bad))
    assert any("no_such_function" in l for l in console)


@pytest.fixture(scope="module")
def ambient_report(variant, tmp_path_factory):
    from scenecompiler.api import validate_paths
    d = tmp_path_factory.mktemp("ambient")
    recs = validate_paths([os.path.join(LECTURE, "01_ambient_only.usda")], report=str(d), terms=True)
    assert recs[0].status == "PASS"
    return recs[0], str(d)


@pytest.mark.slow
def test_probe_shows_the_known_value(chromium, ambient_report):
    rec, d = ambient_report
    x, y = rec.width // 2, rec.height // 2      # the image centre sees the red ball
    dom, console = dump_dom(chromium, os.path.join(d, "report.html"), f"#probe={x},{y}")
    assert console == [], console
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert 'data-viewers-ready="1"' in body and "data-js-errors" not in body, body
    assert re.search(rf'class="probe" data-x="{x}" data-y="{y}"', dom)
    rows = probe_rows(dom)
    ka_A = [0.8 * 0.6, 0.1 * 0.6, 0.1 * 0.6]    # I = ka*A: ka (0.8, 0.1, 0.1), DomeLight 0.6 (docs/model.md §2)
    for key in ("render", "reference", "ambient.render", "ambient.reference"):
        assert rows[key] == pytest.approx(ka_A, abs=1e-6), key
    for key in ("diffuse.render", "diffuse.reference", "specular.render", "emission.reference"):
        assert rows[key] == [0.0, 0.0, 0.0], key
    # the page's render value is the EXR's float32 pixel, exactly
    import mitsuba as mi
    exr = mi.Bitmap(os.path.join(d, rec.images["render"]))
    import numpy as np
    assert rows["render"] == [float(v) for v in np.array(exr)[y, x, :3]]
    # fixed error scale: a PASS shows no pixel over the tolerance in any error panel
    over = over_counts(dom)
    assert set(over) == {"render-reference"} | {f"{t}.render-{t}.reference" for t in
                                                 ("emission", "ambient", "diffuse", "specular")}
    assert all(v == 0 for v in over.values()), over
    # self-contained: nothing is fetched (no http(s) source, link or import in the page)
    with open(os.path.join(d, "report.html"), encoding="utf-8") as f:
        page = f.read()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//|@import|fetch\(|XMLHttpRequest""", page)
    # worst pixels listed with x and y, metric table with channels as columns, EXR links
    assert "<th>x</th><th>y</th>" in dom
    assert "<th>R</th><th>G</th><th>B</th>" in dom and "worst pixel" in dom
    assert html.escape(rec.images["term_ambient_reference"]) in dom


@pytest.mark.slow
def test_screenshot(chromium, ambient_report, tmp_path):
    _, d = ambient_report
    shot = tmp_path / "shot.png"
    open_page(chromium, "file://" + os.path.join(d, "report.html"), f"--screenshot={shot}", "--window-size=1400,1000")
    with open(shot, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", head[16:24]) == (1400, 1000)


@pytest.mark.slow
def test_wrong_exponent_is_red_in_the_specular_panel_only(chromium, variant, tmp_path, monkeypatch):
    from scenecompiler.api import validate_paths
    from scenecompiler.mitsuba import build
    real = build.material_dict

    def wrong_exponent(m, **kw):
        out = real(m, **kw)
        if "exponent" in out:
            out["exponent"] += 1.0
        return out

    monkeypatch.setattr(build, "material_dict", wrong_exponent)
    recs = validate_paths([os.path.join(LECTURE, "04_specular_n5.usda")], report=str(tmp_path), terms=True,
                          workers=1)
    assert recs[0].status == "FAIL"
    dom, console = dump_dom(chromium, str(tmp_path / "report.html"))
    assert console == [], console
    over = over_counts(dom)
    assert over["specular.render-specular.reference"] > 0 and over["render-reference"] > 0
    assert over["diffuse.render-diffuse.reference"] == 0 and over["ambient.render-ambient.reference"] == 0


@pytest.mark.slow
def test_fragment_sets_zoom_exposure_and_flip(chromium, ambient_report):
    rec, d = ambient_report
    x, y = rec.width // 2, rec.height // 2
    dom, console = dump_dom(chromium, os.path.join(d, "report.html"), f"#probe={x},{y}&zoom=4&ev=2&flip")
    assert console == [], console
    assert "A/B flip: showing B = reference" in dom
    z, vx, vy, ev = (float(v) for v in re.search(r'data-view="([^"]+)"', dom).group(1).split(","))
    assert (z, ev) == (4.0, 2.0)
    assert vx == pytest.approx(x - rec.width / 8) and vy == pytest.approx(y - rec.height / 8)
    assert '<span class="evv">2</span>' in dom
    # the probe reads linear values: exposure changes the display only
    assert probe_rows(dom)["render"] == pytest.approx([0.48, 0.06, 0.06], abs=1e-6)


# ------------------------------------------------------------------ the Monte Carlo part of a physical scene

@pytest.fixture(scope="module")
def area_report(variant, tmp_path_factory):
    """scenes_usd/area_light.usda at 32 x 24 with the ball moved into view (its outline: silhouettes the
    statistical check leaves out), validated with a report."""
    from scenecompiler.api import validate_paths
    d = tmp_path_factory.mktemp("area")
    with open(os.path.join(SCENES, "area_light.usda"), encoding="utf-8") as f:
        text = f.read()
    for old, new in (("(0.3, 2.6, 0.6)", "(0.3, 0.9, 0.6)"), ("(64, 64)", "(32, 24)"),
                     ("float verticalAperture = 40", "float verticalAperture = 30")):
        assert old in text
        text = text.replace(old, new)
    # a point light too: a deterministic part, judged by tol, beside the Monte Carlo part
    text += ('def SphereLight "Bulb"\n{\n    bool treatAsPoint = true\n    float inputs:intensity = 4\n'
             '    double3 xformOp:translate = (-1, -0.5, 2)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    (d / "ball.usda").write_text(text)
    recs = validate_paths([str(d / "ball.usda")], report=str(d / "report"))
    assert recs[0].status == "PASS", recs[0].notes
    return recs[0], str(d / "report")


@pytest.mark.slow
def test_the_monte_carlo_part_is_shown_as_z(chromium, area_report):
    import mitsuba as mi
    import numpy as np
    rec, d = area_report
    st = rec.metrics["statistical"]
    t_crit = st["pixel_t_crit"]
    # independently, from the EXRs the report links: z = |m - r| / sqrt(se^2 + err^2); the rule's
    # exceedance |d| > max(t_crit * sigma, tau), tau = atol * max(1, |r|) (docs/model.md §5)
    arr = {k: np.array(mi.Bitmap(os.path.join(d, rec.images[f"mc_{k}"])), np.float64)[..., :3]
           for k in ("render", "reference", "stderr", "reference_error", "mask")}
    mask = arr["mask"][..., 0] > 0.5
    dev = np.abs(arr["render"] - arr["reference"])
    sig = np.sqrt(arr["stderr"] ** 2 + arr["reference_error"] ** 2)
    exceeds = dev > np.maximum(t_crit * sig, st["atol"] * np.maximum(1.0, np.abs(arr["reference"])))
    assert int((~mask).sum()) == st["silhouette_pixels_left_out"] > 0
    assert tuple((exceeds & mask[..., None]).reshape(-1, 3).sum(axis=0)) == \
        tuple(a + b for a, b in zip(st["exceed_count"], st["deterministic_mismatches"]))
    z = np.where(sig > 0, dev / np.where(sig > 0, sig, 1.0), 0.0)
    zc = np.where(mask, z.max(axis=-1), -1.0)       # the compared pixel of largest z: the top of the z list
    top = np.unravel_index(np.argmax(zc), zc.shape)
    # the probed pixel: the largest z where both parts of sigma count (err > se / 10) and noise, not tau, rules
    both = mask & np.all(arr["reference_error"] > 0.1 * arr["stderr"], axis=-1) & np.all(t_crit * sig > 2e-4, axis=-1)
    y, x = np.unravel_index(np.argmax(np.where(both, zc, -1.0)), zc.shape)
    assert both[y, x] and zc[y, x] > 0.5
    dom, console = dump_dom(chromium, os.path.join(d, "report.html"), f"#probe={x},{y}")
    assert console == [], console
    assert 'data-viewers-ready="1"' in dom and "data-js-errors" not in re.search(r"<body[^>]*>", dom).group(0)
    assert re.search(rf'class="probe" data-x="{x}" data-y="{y}" data-mc-excluded="0"', dom)
    rows = probe_rows(dom)
    assert rows["mc.z"] == pytest.approx(z[y, x].tolist(), rel=1e-3)
    for key in ("render", "reference", "stderr", "reference_error"):
        assert rows[f"mc.{key}"] == pytest.approx(arr[key][y, x].tolist(), rel=1e-6), key
    # the z canvas: compared pixels over t_crit (max over channels) and the silhouettes, counted by the page
    zcanvas = re.search(r'<canvas[^>]*data-key="mc.z"[^>]*>', dom).group(0)
    assert f'data-excluded="{st["silhouette_pixels_left_out"]}"' in zcanvas
    assert f'data-over="{int((exceeds.any(axis=-1) & mask).sum())}"' in zcanvas
    # worst pixels of the Monte Carlo part, by z: compared pixels only, the first is (x, y)
    listed = re.findall(r'<tr data-x="(\d+)" data-y="(\d+)" data-z="([^"]+)">', dom)
    assert listed and listed[0][:2] == (str(top[1]), str(top[0]))
    assert float(listed[0][2]) == pytest.approx(zc[top], rel=1e-3)
    assert all(mask[int(b), int(a)] for a, b, _ in listed)
    assert "Student t, 15 dof" in dom and "silhouette, left out of the check" in dom
    # on the tolerance's scale the total shows the noise as over tol, its deterministic part (a PASS) does not
    over = over_counts(dom)
    assert over["deterministic.render-deterministic.reference"] == 0 and over["render-reference"] > 0
    assert rows["deterministic.render"] == pytest.approx(
        (np.array(rows["render"]) - np.array(rows["mc.render"])).tolist(), abs=1e-6)
    assert rows["deterministic.render"][0] > 1e-3          # the point light lights the probed pixel
    # a silhouette pixel's probe says it is left out
    sy, sx = np.argwhere(~mask)[0]
    dom, console = dump_dom(chromium, os.path.join(d, "report.html"), f"#probe={sx},{sy}")
    assert console == [] and re.search(rf'data-x="{sx}" data-y="{sy}" data-mc-excluded="1"', dom)
    assert "silhouette: left out of the statistical check" in dom
