"""``peer cycles``: Blender's USD importer + Cycles on a scene whose answer is known in closed form.

A Lambertian floor (albedo 0.5) under a DistantLight of angle 0 straight down: the floor's radiance is
albedo * E / pi for the illuminance E on it.  Cycles renders a sun of strength S (W/m^2, Blender's
documented unit for a sun) as albedo * S / pi, noise-free; Blender's importer chooses S from the
UsdLux intensity.  So: Cycles' images must show albedo * S / pi on the floor; the judgement against
the reference (E = intensity) must find the ratio S / E, FAIL unless S = E; rescaled by E / S (the
import's factor, read from Blender's own light) they must PASS, and 10% brighter FAIL.

Skipped with the reason when no Python here imports bpy (``pip install '.[peers]'``, or
``$SCENECOMPILER_BPY_PYTHON``).  A second case (a RectLight: Cycles' noise) checks that noise alone
passes the image-mean rule and that 10% brighter fails.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from helpers.paths import ROOT

from scenecompiler.peers.cycles import BPY_ENV, bpy_available, peer_scene
from scenecompiler.peers.images import read_linear
from scenecompiler.peers.judge import judge_images
from scenecompiler.peers.suite import ALBEDO, CASES, write_case

pytestmark = pytest.mark.skipif(not bpy_available(), reason=f"bpy (Blender as a Python module) is not installed: "
                                f"pip install '.[peers]', or set ${BPY_ENV} to a Python that has it")


def _scaled(paths, factor, d):
    from scenecompiler.mitsuba.render import write_image
    out = []
    for k, p in enumerate(paths):
        q = os.path.join(d, f"scaled_{k}.exr")
        write_image(q, read_linear(p) * factor)
        out.append(q)
    return out


@pytest.mark.slow
def test_distant_light_known_illuminance(tmp_path):
    path = write_case("distant", str(tmp_path))
    res, r, disagree = peer_scene(path, str(tmp_path / "cycles"), seeds=2, spp=4)
    assert disagree == [] and res is not None
    (sun,) = [li for li in r.info["lights"] if li["type"] == "SUN"]
    strength = sun["energy"]
    e = CASES["distant"].inputs["intensity"]
    img = read_linear(r.images[0])
    # the floor fills the image: every pixel is albedo * S / pi (Cycles renders its own light exactly)
    np.testing.assert_allclose(img, ALBEDO * strength / math.pi, rtol=1e-3)
    st = res.record.metrics["statistical"]
    ratio = np.array(st["image_mean"]) / np.array(st["reference_mean"])
    np.testing.assert_allclose(ratio, strength / e, rtol=1e-3)
    assert res.record.status == ("PASS" if abs(strength / e - 1) < 1e-3 else "FAIL")
    fixed = judge_images(path, _scaled(r.images, e / strength, tmp_path), renderer="cycles / import factor")
    assert fixed.record.status == "PASS", fixed.record.notes
    bright = judge_images(path, _scaled(r.images, 1.1 * e / strength, tmp_path), renderer="cycles x 1.1")
    assert bright.record.status == "FAIL"


def test_noise_alone_passes_the_image_mean_rule(tmp_path):
    """A RectLight: Cycles' images are noisy; their image mean agrees with the reference to well within
    10% (the table's rect row: -0.01%), and 10% more fails.  Measured with 4 seeds of 16 spp."""
    path = write_case("rect", str(tmp_path))
    res, r, _ = peer_scene(path, str(tmp_path / "cycles"), seeds=4, spp=16)
    st = res.record.metrics["statistical"]
    assert st["stochastic_pixels"][1] > 0.5 * res.record.width * res.record.height
    ratio = np.array(st["image_mean"]) / np.array(st["reference_mean"])
    assert np.all(np.abs(ratio - 1) < 0.01)
    assert res.record.metrics["statistical"]["exceed_share"][1] <= st["allowed_share"][1] * 2
    bright = judge_images(path, _scaled(r.images, 1.1, tmp_path), renderer="cycles x 1.1")
    assert bright.record.status == "FAIL"
    ratio = np.array(bright.record.metrics["statistical"]["image_mean"]) / np.array(st["reference_mean"])
    np.testing.assert_allclose(ratio, 1.1, rtol=0.01)


def test_specular_scene_is_refused(tmp_path, capsys):
    """Blender's Principled BSDF is not our Phong lobe: default.usda (a specular PhongSurface ball) is not
    compared, and ``peer cycles`` says so and exits 1 (nothing was judged)."""
    from scenecompiler import cli
    path = os.path.join(ROOT, "scenes_usd", "default.usda")
    res, r, disagree = peer_scene(path, str(tmp_path))
    assert res is None and r is None
    assert any("specular lobe" in d for d in disagree) and any("is PhongSurface" in d for d in disagree)
    assert cli.main(["peer", "cycles", path, "--out", str(tmp_path)]) == 1
    assert capsys.readouterr().out.startswith(f"SKIPPED {path}: Blender's materials cannot express")


def test_off_centre_point_light_lands_on_the_same_pixels(tmp_path):
    """Every suite case is symmetric about the image centre; a point light moved off-centre (0.6, 1, 0.3)
    shows that Cycles' image and the reference share their orientation: the same brightest pixel, away from
    the centre, and a PASS (Blender imports a point light's intensity as UsdLux defines it: ratio 0.9999 in
    docs/peers.md's table; 4 seeds detect a 0.13% bias)."""
    from pxr import Gf, Usd, UsdGeom
    path = write_case("sphere (point)", str(tmp_path))
    stage = Usd.Stage.Open(path)
    UsdGeom.XformCommonAPI(stage.GetPrimAtPath("/World/Light")).SetTranslate(Gf.Vec3d(0.6, 1.0, 0.3))
    stage.GetRootLayer().Save()
    res, _, _ = peer_scene(path, str(tmp_path / "cycles"), seeds=4, spp=16)
    peak = np.unravel_index(np.argmax(res.render[..., 1]), res.render.shape[:2])
    assert peak == np.unravel_index(np.argmax(res.reference[..., 1]), res.reference.shape[:2])
    assert abs(peak[1] - res.record.width / 2) > 5 and abs(peak[0] - res.record.height / 2) > 2
    assert res.record.status == "PASS", res.record.notes
