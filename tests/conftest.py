"""Shared fixtures: one Mitsuba variant per test session (llvm_ad_rgb when it works, else scalar_rgb)."""
from __future__ import annotations

import os
import warnings

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes_usd")


@pytest.fixture(scope="session")
def variant() -> str:
    """Set the auto-selected variant once and register phong_plugin."""
    from scenecompiler.mitsuba.variants import set_variant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return set_variant("auto")
