"""Fuzzing in CI (scripts/fuzz.py's strategies, derandomized): random valid scenes agree with the
float64 reference under the pass rule; random mutations of them never crash (exit 0, 1 or 2, no
traceback, no partial output).  A few hundred small (16x12) cases: 120 valid scenes, 6 of hundreds of lights, 240 mutations."""
from __future__ import annotations

import importlib.util
import os
import sys

import pytest
from hypothesis import HealthCheck, Phase, given, settings, strategies as st
from helpers.paths import ROOT  # noqa: E402

_spec = importlib.util.spec_from_file_location("fuzz_script", os.path.join(ROOT, "scripts", "fuzz.py"))
fuzz = importlib.util.module_from_spec(_spec)
sys.modules["fuzz_script"] = fuzz  # its dataclasses look their module up there
_spec.loader.exec_module(fuzz)

# no shrinking: a failing case is printed whole (shrinking a render case takes minutes)
CI = settings(deadline=None, database=None, derandomize=True, suppress_health_check=list(HealthCheck),
              phases=(Phase.explicit, Phase.generate))


@pytest.fixture(scope="module", autouse=True)
def _variant(variant):
    return variant


@settings(CI, max_examples=120)
@given(fuzz.valid_scenes())
@pytest.mark.slow
def test_random_valid_scenes_agree_with_the_reference(text):
    status, detail = fuzz.run_valid(text)
    assert status in ("ok", "boundary"), f"{status}: {detail}\n{text}"


@settings(CI, max_examples=6)
@given(fuzz.many_light_scenes(min_lights=100, max_lights=250))
@pytest.mark.slow
def test_hundreds_of_lights_with_shadows_agree_with_the_reference(text):
    status, detail = fuzz.run_valid(text)
    assert status in ("ok", "boundary"), f"{status}: {detail}\n{text[:2000]}"


@settings(CI, max_examples=240)
@given(fuzz.mutations(), st.sampled_from(fuzz.COMMANDS))
@pytest.mark.slow
def test_random_mutations_never_crash(case, command):
    (text, what), cmd = case, command
    status, detail = fuzz.run_mutated(text, cmd)
    assert status == "ok", f"{detail}\nmutations: {what}\n{text}"


def test_the_script_is_deterministic_and_prints_a_summary(capsys):
    assert fuzz.main(["--seed", "7", "--cases", "12", "--kind", "mutate"]) == 0
    first = capsys.readouterr()
    assert fuzz.main(["--seed", "7", "--cases", "12", "--kind", "mutate"]) == 0
    second = capsys.readouterr()
    line = first.out.strip().splitlines()[-1]
    assert line.startswith("fuzz mutate seed=7 cases=12: 12 ok") and "0 crashes" in line
    # the same seed gives the same cases: the same exit statuses per command
    assert first.err.strip().splitlines()[-1] == second.err.strip().splitlines()[-1]


def test_a_crash_is_detected():
    """The checker itself: exit 3, a traceback or a left-over temporary file are each reported."""
    import scenecompiler.cli as cli
    orig = cli.main
    try:
        cli.main = lambda argv: 3
        assert fuzz.run_mutated("#usda 1.0\n", "render")[0] == "crash"
    finally:
        cli.main = orig
