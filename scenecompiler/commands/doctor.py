"""``scenecompiler doctor``: versions, the libLLVM found, and the variants that work here."""
from __future__ import annotations

import importlib.metadata as md
import os
import sys
import warnings
from typing import Optional, TextIO

from ..util.errors import EXIT_BAD_INPUT, EXIT_OK, VariantError
from ..mitsuba import variants as V

_VARIANTS = ("scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb", "llvm_ad_mono", "llvm_ad_spectral", "scalar_spectral")


def doctor(requested: Optional[str] = None, out: TextIO = sys.stdout) -> int:
    """Print the report; exit 0, or 2 when an explicit ``requested`` variant cannot work."""
    print(f"python        {sys.version.split()[0]} ({sys.executable})", file=out)
    for pkg in ("mitsuba", "drjit", "usd-core", "colour-science", "numpy"):
        try:
            ver = md.version(pkg)
        except md.PackageNotFoundError:
            ver = "NOT INSTALLED"
        print(f"{pkg:<13} {ver}", file=out)
    env = os.environ.get(V.LLVM_ENV)
    print(f"{V.LLVM_ENV} = {env or '(unset)'}", file=out)
    libs = V.find_libllvm()
    for lib in libs:
        ok = (lib.version or 0) >= V.MIN_LLVM
        print(f"libLLVM found {lib.path} (version {lib.version or '?'}{'' if ok else ', too old'})", file=out)
    if not libs:
        print("libLLVM found none", file=out)
    if requested and requested != "auto":
        try:
            variant, lib = V.select_variant(requested)
        except VariantError as e:
            print(f"scenecompiler: error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(f"variant       {variant} works" + (f" (libLLVM {lib})" if lib else ""), file=out)
        return EXIT_OK
    llvm = V.find_working_llvm()
    for name in _VARIANTS:
        lib = llvm.libllvm if (name.startswith("llvm") and llvm) else None
        if name.startswith("llvm") and llvm is None:
            print(f"variant       {name:<18} no (no usable libLLVM >= {V.MIN_LLVM})", file=out)
            continue
        r = V.probe_variant(name, lib)
        # the BSDF runs in every variant; phong_local and the emitters need RGB (docs/model.md §8)
        scope = "" if not r.ok or name.endswith("_rgb") else " (the phong BSDF only: phong_local and the emitters need *_rgb)"
        print(f"variant       {name:<18} {'yes' if r.ok else 'no'}" + (scope if r.ok else f" ({r.detail})"), file=out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        auto, lib = V.select_variant("auto")
    print(f"auto          {auto}" + (f" (libLLVM {lib})" if lib else ""), file=out)
    return EXIT_OK
