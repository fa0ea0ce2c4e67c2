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


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--slow", action="store_true", default=False,
                     help="also run the tests marked slow (CI runs them all: .ci/run)")


def pytest_collection_modifyitems(config: pytest.Config, items: list) -> None:
    """Without --slow (or SCENECOMPILER_SLOW_TESTS=1) the tests marked slow are deselected: the default
    run stays under 4 minutes on a 2-core machine, and CI runs every test."""
    if config.getoption("--slow") or os.environ.get("SCENECOMPILER_SLOW_TESTS") == "1":
        return
    slow = [it for it in items if it.get_closest_marker("slow") is not None]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [it for it in items if it.get_closest_marker("slow") is None]
