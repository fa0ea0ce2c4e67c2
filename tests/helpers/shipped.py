"""The shipped scenes that every mode renders and validates (tests/validation/test_scenes.py)."""
from __future__ import annotations

import glob
import os

from helpers.paths import ROOT

SCENES = sorted(glob.glob(os.path.join(ROOT, "scenes_usd", "lecture", "*.usda"))) + sorted(
    glob.glob(os.path.join(ROOT, "scenes_usd", "*.usda"))) + sorted(
    glob.glob(os.path.join(ROOT, "scenes_usd", "bench", "*.usda"))) + sorted(glob.glob(os.path.join(ROOT, "scenes_usd", "anim", "*.usda")))
