"""CLI exit codes: help, usage errors, bad input as one line."""
from __future__ import annotations

import pytest

import subprocess
import sys


def run(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "scenecompiler", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_help_lists_subcommands():
    p = run("--help")
    assert p.returncode == 0
    for name in ("render", "validate", "compile", "bench", "doctor"):
        assert name in p.stdout


def test_no_command_exits_2():
    assert run().returncode == 2


@pytest.mark.slow
def test_usage_error_is_one_line_exit_2():
    for args, said in ((("render",), "required"), (("render", "x.usda", "-o", "x.exr", "--width", "abc"), "--width")):
        p = run(*args)
        assert p.returncode == 2 and "Traceback" not in p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and said in lines[0] and "scenecompiler render --help" in lines[0], p.stderr


def test_missing_scene_file_exit_2(tmp_path):
    p = run("render", str(tmp_path / "nope.usda"), "-o", str(tmp_path / "x.png"))
    assert p.returncode == 2
    assert "nope.usda" in p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "x.png").exists()


def test_bad_output_extension_exit_2(tmp_path):
    p = run("render", "scenes_usd/default.usda", "-o", str(tmp_path / "x.jpg"))
    assert p.returncode == 2 and "x.jpg" in p.stderr
