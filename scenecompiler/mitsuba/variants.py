"""Renderer selection: which Mitsuba variants work on this machine.

Functions
---------
- :func:`find_libllvm` -- candidate shared libLLVM files with their versions.
- :func:`probe_variant` -- run a tiny kernel of a variant in a *subprocess*
  (libLLVM 15 aborts the whole process on AVX-512 CPUs, which no ``except``
  can catch), cached per machine.
- :func:`select_variant` -- ``auto``: ``cuda_ad_rgb`` when CUDA works, else
  ``llvm_ad_rgb`` when a libLLVM >= 16 works, else ``scalar_rgb`` with a
  warning; an explicit variant that cannot work raises :class:`VariantError`.
- :func:`set_variant` -- select, set ``DRJIT_LIBLLVM_PATH``, ``mi.set_variant``
  and register phong_plugin.

The environment variable must be set before Dr.Jit is first imported, so
this module imports neither drjit nor mitsuba at import time.
"""
from __future__ import annotations

import glob
import hashlib
import importlib.metadata as md
import json
import os
import re
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..util.errors import VariantError

MIN_LLVM = 16
LLVM_ENV = "DRJIT_LIBLLVM_PATH"
_LLVM_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
    "/usr/local/opt/llvm/lib/libLLVM.dylib",
)

# A kernel that exercises min/max (the ops LLVM 15 fails to select) and a
# Mitsuba scene intersection, so "works" means "renders".
_PROBE = r"""
import sys
import mitsuba as mi, drjit as dr
mi.set_variant(sys.argv[1])
x = mi.Float(2.5) if dr.size_v(mi.Float) == 1 and not dr.is_jit_v(mi.Float) else dr.arange(mi.Float, 1024)
y = dr.minimum(dr.maximum(x * 0.5, 3.0), 100.0) + dr.sqrt(x) + dr.power(x, 1.5)
s = mi.load_dict({"type": "scene", "sph": {"type": "sphere"}})
r = s.ray_intersect(mi.Ray3f(mi.Point3f(0, 0, -5), mi.Vector3f(0, 0, 1)))
dr.eval(y, r.t)
assert dr.all(r.t > 3.9) and dr.all(r.t < 4.1), r.t
print("OK", mi.__version__)
"""


@dataclass(frozen=True)
class LibLLVM:
    path: str
    version: Optional[int]


def _llvm_version(path: str) -> Optional[int]:
    name = os.path.basename(path)
    m = re.search(r"LLVM[-.]?(\d+)", name) or re.search(r"\.so\.(\d+)", name)
    if m:
        return int(m.group(1))
    m = re.search(r"llvm-(\d+)", path)
    return int(m.group(1)) if m else None


def find_libllvm() -> list[LibLLVM]:
    """Shared libLLVM files on this machine, newest version first (symlinks resolved, deduplicated)."""
    seen: dict[str, LibLLVM] = {}
    for pattern in _LLVM_GLOBS:
        for p in glob.glob(pattern):
            real = os.path.realpath(p)
            if real in seen or not os.path.isfile(real):
                continue
            seen[real] = LibLLVM(real, _llvm_version(real) or _llvm_version(p))
    return sorted(seen.values(), key=lambda l: -(l.version or 0))


def _cache_path() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "scenecompiler" / "variants.json"


def _cache_key(variant: str, libllvm: Optional[str]) -> str:
    try:
        ver = md.version("mitsuba") + "/" + md.version("drjit")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        ver = "?"
    stamp = ""
    if libllvm and os.path.exists(libllvm):
        st = os.stat(libllvm)
        stamp = f"{st.st_size}:{int(st.st_mtime)}"
    raw = f"{variant}|{libllvm}|{stamp}|{ver}|{sys.executable}|{os.uname().nodename}|{_PROBE}"
    return hashlib.sha1(raw.encode()).hexdigest()


def _load_cache() -> dict:
    try:
        return json.loads(_cache_path().read_text())
    except Exception:
        return {}


def _store_cache(key: str, value: dict) -> None:
    path = _cache_path()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = _load_cache()
        data[key] = value
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1))
        tmp.replace(path)
    except OSError:
        pass  # a read-only home only costs a re-probe


@dataclass(frozen=True)
class ProbeResult:
    variant: str
    ok: bool
    detail: str
    libllvm: Optional[str] = None


def probe_variant(variant: str, libllvm: Optional[str] = None, *, use_cache: bool = True,
                  timeout: float = 180.0) -> ProbeResult:
    """Run a tiny kernel of ``variant`` in a subprocess; never aborts this process.

    For LLVM variants ``libllvm`` is passed as ``DRJIT_LIBLLVM_PATH``.
    """
    key = _cache_key(variant, libllvm)
    if use_cache:
        hit = _load_cache().get(key)
        if hit is not None:
            return ProbeResult(variant, hit["ok"], hit["detail"], libllvm)
    env = dict(os.environ)
    if libllvm:
        env[LLVM_ENV] = libllvm
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE, variant], env=env, capture_output=True,
                              text=True, timeout=timeout)
        ok = proc.returncode == 0 and "OK" in proc.stdout
        if ok:
            detail = "works"
        else:
            lines = [l for l in (proc.stderr or proc.stdout).strip().splitlines() if l.strip()]
            why = next((l for l in lines if "LLVM ERROR" in l), lines[-1] if lines else "")
            if proc.returncode < 0 or proc.returncode == 134:
                why = f"process aborted (signal {-proc.returncode if proc.returncode < 0 else 6}): {why}"
            detail = " ".join(why.split())[:300] or f"exit {proc.returncode}"
    except subprocess.TimeoutExpired:
        ok, detail = False, f"probe timed out after {timeout:.0f} s"
    result = ProbeResult(variant, ok, detail, libllvm)
    if use_cache:
        _store_cache(key, {"ok": ok, "detail": detail})
    return result


def llvm_candidates() -> list[Optional[str]]:
    """The libLLVM paths to try, in order: the user's DRJIT_LIBLLVM_PATH alone if set, else found ones >= 16."""
    if os.environ.get(LLVM_ENV):
        return [os.environ[LLVM_ENV]]
    return [l.path for l in find_libllvm() if (l.version or 0) >= MIN_LLVM]


def find_working_llvm(use_cache: bool = True) -> Optional[ProbeResult]:
    """First libLLVM for which ``llvm_ad_rgb`` works, or None."""
    for path in llvm_candidates():
        r = probe_variant("llvm_ad_rgb", path, use_cache=use_cache)
        if r.ok:
            return r
    return None


def _explicit_llvm_failure(variant: str) -> VariantError:
    cands = llvm_candidates()
    if not cands:
        return VariantError(f"variant {variant} needs a shared libLLVM {MIN_LLVM} or newer and none was found "
                            f"(install Debian's libllvm19 or set {LLVM_ENV})")
    details = []
    for path in cands:
        r = probe_variant(variant, path)
        ver = _llvm_version(path)
        note = f" (libLLVM {ver} is older than {MIN_LLVM})" if ver is not None and ver < MIN_LLVM else ""
        details.append(f"{path}{note}: {r.detail}")
    return VariantError(f"variant {variant} does not work with " + "; ".join(details))


def select_variant(requested: str = "auto", *, use_cache: bool = True) -> tuple[str, Optional[str]]:
    """Choose a variant; returns (variant, libllvm path or None).

    Raises :class:`VariantError` when an explicit ``requested`` variant cannot work.
    """
    if requested in (None, "", "auto"):
        if probe_variant("cuda_ad_rgb", use_cache=use_cache).ok:
            return "cuda_ad_rgb", None
        llvm = find_working_llvm(use_cache)
        if llvm is not None:
            return "llvm_ad_rgb", llvm.libllvm
        warnings.warn("no CUDA and no usable libLLVM (>= 16): using scalar_rgb, where Python plugins are "
                      "called per ray and rendering is 20x or more slower", RuntimeWarning, stacklevel=2)
        return "scalar_rgb", None
    try:
        import mitsuba as mi
        known = mi.variants()
    except Exception as e:  # pragma: no cover
        raise VariantError(f"mitsuba cannot be imported: {e}")
    if requested not in known:
        raise VariantError(f"unknown variant {requested!r}; this Mitsuba build has: {', '.join(known)}")
    if requested.startswith("llvm_"):
        for path in llvm_candidates():
            if probe_variant(requested, path, use_cache=use_cache).ok:
                return requested, path
        raise _explicit_llvm_failure(requested)
    if requested.startswith("cuda_"):
        r = probe_variant(requested, use_cache=use_cache)
        if not r.ok:
            raise VariantError(f"variant {requested} does not work here: {r.detail}")
    return requested, None


_ACTIVE: Optional[str] = None


def set_variant(requested: str = "auto") -> str:
    """Select a variant, point Dr.Jit at the working libLLVM, set it, register phong_plugin.

    Returns the variant's name.
    """
    global _ACTIVE
    variant, libllvm = select_variant(requested)
    if libllvm:
        if "drjit" in sys.modules and os.environ.get(LLVM_ENV) != libllvm:
            # Dr.Jit reads the variable when it is imported; too late to change now.
            pass
        os.environ.setdefault(LLVM_ENV, libllvm)
    import mitsuba as mi
    if mi.variant() != variant:
        mi.set_variant(variant)
    import phong_plugin
    phong_plugin.register()
    _ACTIVE = variant
    return variant


def main(argv: Optional[list[str]] = None) -> int:  # pragma: no cover - used by scripts/setup.sh
    """``python -m scenecompiler.mitsuba.variants``: print the auto choice; exit 3 if LLVM is unusable."""
    llvm = find_working_llvm(use_cache=False)
    print("llvm_ad_rgb:", f"works with {llvm.libllvm}" if llvm else "not usable")
    return 0 if llvm else 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
