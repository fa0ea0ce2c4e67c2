"""Renderer selection: the libLLVM probe never aborts this process, and falls back or errors cleanly."""
from __future__ import annotations

import os
import subprocess
import sys
import warnings

import pytest

from scenecompiler.util.errors import VariantError
from scenecompiler.mitsuba import variants as V


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


def test_version_parsing():
    assert V._llvm_version("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1") == 15
    assert V._llvm_version("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1") == 19
    assert V._llvm_version("/usr/lib/llvm-17/lib/libLLVM.so") == 17


def test_missing_library_is_a_clean_error(monkeypatch, tmp_path):
    monkeypatch.setenv(V.LLVM_ENV, str(tmp_path / "libLLVM-99.so"))
    with pytest.raises(VariantError) as e:
        V.select_variant("llvm_ad_rgb")
    assert "libLLVM-99.so" in str(e.value)


def test_garbage_library_is_a_clean_error(monkeypatch, tmp_path):
    bogus = tmp_path / "libLLVM-42.so"
    bogus.write_bytes(b"\x7fELF not really a library")
    monkeypatch.setenv(V.LLVM_ENV, str(bogus))
    with pytest.raises(VariantError) as e:
        V.select_variant("llvm_ad_rgb")
    assert str(bogus) in str(e.value)


def test_auto_falls_back_to_scalar_with_a_warning(monkeypatch, tmp_path):
    monkeypatch.setenv(V.LLVM_ENV, str(tmp_path / "nothing.so"))
    real = V.probe_variant
    monkeypatch.setattr(V, "probe_variant",
                        lambda v, lib=None, **k: V.ProbeResult(v, False, "no GPU") if v.startswith("cuda") else real(v, lib, **k))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        variant, lib = V.select_variant("auto")
    assert variant == "scalar_rgb" and lib is None
    assert any("scalar_rgb" in str(x.message) for x in w)


def test_unknown_variant():
    with pytest.raises(VariantError, match="unknown variant"):
        V.select_variant("llvm_ad_rgb_typo")


def test_probe_result_is_cached(monkeypatch):
    calls = []
    real_run = subprocess.run

    def counting_run(*a, **k):
        calls.append(a)
        return real_run(*a, **k)
    monkeypatch.setattr(subprocess, "run", counting_run)
    r1 = V.probe_variant("scalar_rgb")
    r2 = V.probe_variant("scalar_rgb")
    assert r1.ok and r2.ok
    assert len(calls) == 1


LLVM15 = [l.path for l in V.find_libllvm() if l.version == 15]


@pytest.mark.skipif(not LLVM15, reason="no libLLVM 15 on this machine")
def test_llvm15_exits_nonzero_naming_the_library(tmp_path):
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=LLVM15[0], XDG_CACHE_HOME=str(tmp_path / "c"))
    p = subprocess.run([sys.executable, "-m", "scenecompiler", "--variant", "llvm_ad_rgb", "doctor"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2
    assert LLVM15[0] in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.skipif(V.find_working_llvm() is None, reason="no usable libLLVM >= 16 here")
@pytest.mark.slow
def test_doctor_reports_llvm_usable(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != V.LLVM_ENV}
    p = subprocess.run([sys.executable, "-m", "scenecompiler", "doctor"], env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    line = next(l for l in p.stdout.splitlines() if "llvm_ad_rgb" in l and l.startswith("variant"))
    assert "yes" in line and "BSDF only" not in line
    # a non-RGB variant that works runs the BSDF only: the doctor says so (it said a bare "yes")
    for l in p.stdout.splitlines():
        if l.startswith("variant") and l.split()[2:3] == ["yes"] and not l.split()[1].endswith("_rgb"):
            assert "the phong BSDF only" in l, l
    assert "mitsuba" in p.stdout and "usd-core" in p.stdout and "colour-science" in p.stdout
