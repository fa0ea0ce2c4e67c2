"""Light textures (docs/model.md §4.2): EXR and HDR DomeLights in the reference, textured RectLights."""
from __future__ import annotations

import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_exr_dome_scene_passes(variant):
    """The shipped EXR dome (docs/model.md §4.2): PASS by the statistical rule, nothing left out."""
    from scenecompiler.validate import ValidateOptions, validate_scene
    r = validate_scene(os.path.join(ROOT, "scenes_usd", "dome_exr.usda"), ValidateOptions(width=32))
    st = r.metrics.get("statistical", {})
    assert r.status == "PASS" and not r.left_out, (r.criterion, st.get("reasons"), r.left_out)
    assert float(np.max(r.reference)) > 0.05
