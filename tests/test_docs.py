"""The documentation as a user meets it: the README's example runs, every link
resolves, the README stays a guide, and every doctest in the packages runs."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = [os.path.join(ROOT, "README.md"), os.path.join(ROOT, "CHANGELOG.md")] + sorted(
    os.path.join(ROOT, "docs", f) for f in os.listdir(os.path.join(ROOT, "docs")) if f.endswith(".md"))


def _read(path: str) -> str:
    with open(path, encoding="utf-8") as f:
        return f.read()


def test_readme_is_a_guide_of_at_most_250_lines():
    text = _read(os.path.join(ROOT, "README.md"))
    assert len(text.splitlines()) <= 250
    for heading in ("## Set-up", "## Quick start", "## Commands", "## Exit codes",
                    "## What PASS, FAIL and INCOMPLETE mean", "## The plugins in your own Mitsuba pipeline",
                    "## Limitations"):
        assert heading in text, heading


@pytest.mark.parametrize("path", DOCS, ids=lambda p: os.path.relpath(p, ROOT))
def test_relative_links_resolve(path):
    """A link to a file of the repository (not a URL, not a pure #anchor) names a file that exists."""
    base = os.path.dirname(path)
    missing = []
    for target in re.findall(r"\]\(([^)\s]+)\)", _read(path)):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        file_part = target.split("#", 1)[0]
        if not os.path.exists(os.path.normpath(os.path.join(base, file_part))):
            missing.append(target)
    assert not missing, f"{os.path.relpath(path, ROOT)}: {missing}"


@pytest.mark.parametrize("path", DOCS, ids=lambda p: os.path.relpath(p, ROOT))
def test_docs_speak_of_the_project_not_of_the_work(path):
    text = _read(path).lower()
    for phrase in ("this session", "earlier session", "previous session", "fourth session"):
        assert phrase not in text, f"{os.path.relpath(path, ROOT)}: {phrase!r}"


def _run(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)


def test_readme_python_example_renders_a_lit_ball(variant):
    """The README's plugin example, run as a user pastes it, in its own process."""
    blocks = re.findall(r"```python\n(.*?)```", _read(os.path.join(ROOT, "README.md")), re.S)
    assert blocks
    code = blocks[0].replace('mi.set_variant("llvm_ad_rgb")', f'mi.set_variant("{variant}")')
    code += ("\nimport numpy as np\na = np.array(image)\n"
             "assert a.shape == (256, 256, 3) and np.isfinite(a).all()\n"
             "centre = a[120:136, 120:136].mean(axis=(0, 1))\n"
             "assert centre[0] > 0.01 and centre[0] > centre[2], centre\n"
             "assert a[0:8, 0:8].max() == 0.0\n")
    if variant == "scalar_rgb":
        code = code.replace('"width": 256, "height": 256', '"width": 32, "height": 32').replace(
            "(256, 256, 3)", "(32, 32, 3)").replace("a[120:136, 120:136]", "a[14:18, 14:18]").replace(
            "spp=64", "spp=4")
    r = _run(code)
    assert r.returncode == 0, r.stderr[-2000:]


def _modules_with_doctests() -> list[str]:
    found = []
    for pkg in ("scenecompiler", "phong_plugin"):
        for dirpath, _dirs, files in os.walk(os.path.join(ROOT, pkg)):
            for f in files:
                if f.endswith(".py") and ">>> " in _read(os.path.join(dirpath, f)):
                    rel = os.path.relpath(os.path.join(dirpath, f), ROOT)[:-3].replace(os.sep, ".")
                    found.append(rel[:-len(".__init__")] if rel.endswith(".__init__") else rel)
    return sorted(found)


def test_every_doctest_runs():
    """Each module that carries an example runs it (in a fresh process: an example may set a variant)."""
    modules = _modules_with_doctests()
    assert len(modules) >= 4
    code = ("import doctest, importlib, sys\nfailed = tried = 0\n"
            f"for name in {modules!r}:\n"
            "    r = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)\n"
            "    failed += r.failed; tried += r.attempted\n"
            "print(tried)\nsys.exit(1 if failed or not tried else 0)\n")
    r = _run(code)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert int(r.stdout.strip().splitlines()[-1]) >= 8
