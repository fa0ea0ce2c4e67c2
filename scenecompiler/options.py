"""Checking a user's options before any work is done, for the API and the CLI alike (one line naming
the option, exit 2).

- :func:`check_spp` -- ``--spp``: an integer >= 1 (every command).

- :func:`check_output` -- ``-o``: the extension, not a directory, its folder exists and is writable.
- :func:`check_variant` -- ``--variant``: ``phong_local`` and the phong emitters are RGB plugins
  (docs/model.md §3: the model is stated per RGB channel), so a mono, spectral or polarized variant
  cannot render our scenes.
- :func:`check_integrator` -- ``--integrator``: one of the integrators this Mitsuba has (native
  plugins of type Integrator, the Python ones Mitsuba registers, ``phong_local``), checked after the
  variant is set and before the scene is loaded.
- :func:`check_validate_spp` -- ``validate --spp``: :func:`check_spp`, and in classic mode the
  reference samples the stratum centres of an N x N grid (docs/model.md §5), so a perfect square.
- :func:`physical_integrator_mode` -- what ``--integrator path`` without ``--mode`` means.
"""
from __future__ import annotations

import difflib
import functools
import math
import os
from typing import Optional, Sequence

from .util.errors import SceneError

#: integrators implemented in Python (Mitsuba's ``mi.ad.integrators`` and ours), not in the plugin folder
PYTHON_INTEGRATORS = ("prb", "prb_basic", "prbvolpath", "direct_projective", "prb_projective", "phong_local")


def check_output(path: str, extensions: Sequence[str], option: str = "-o") -> None:
    """``path`` must end in one of ``extensions``, not be a directory, and its folder must exist and be
    writable (the write itself also reports failures with this path: :func:`errors.output_error`)."""
    if os.path.isdir(path):
        raise SceneError(f"{option} names a directory: give a file name ending in {' or '.join(extensions)}",
                         file=path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise SceneError(f"{option}: the output must end in {' or '.join(extensions)}", file=path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        above = folder
        while not os.path.exists(above) and os.path.dirname(above) != above:
            above = os.path.dirname(above)
        if os.path.exists(above) and not os.path.isdir(above):
            raise SceneError(f"{option}: {above} is a file, not a directory", file=path)
        raise SceneError(f"{option}: the output directory {folder} does not exist", file=path)
    if not os.access(folder, os.W_OK):
        raise SceneError(f"{option}: the output directory {folder} is not writable", file=path)


def check_report(path: Optional[str], option: str = "--report") -> None:
    """The report directory: made here, before any work, so that a path that cannot hold a report (a
    file, a folder under a file, a read-only place) costs nothing and is one line, exit 2."""
    if not path:
        return
    if os.path.exists(path) and not os.path.isdir(path):
        raise SceneError(f"{option} names a file: give a directory for the report", file=path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise SceneError(f"{option}: cannot make the report directory ({e.strerror or e})", file=path) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise SceneError(f"{option}: the report directory is not writable", file=path)


def check_variant(variant: Optional[str]) -> None:
    """Refuse a variant that is not RGB (``*_rgb``): phong_local and the phong emitters need RGB."""
    if variant in (None, "", "auto"):
        return
    for v in str(variant).split(","):
        v = v.strip()
        if v and v != "auto" and not v.endswith("_rgb"):
            raise SceneError(f"--variant {v}: phong_local and the phong emitters need an RGB variant "
                             f"({v.rsplit('_', 1)[0] if '_' in v else 'llvm_ad'}_rgb, or auto): the model is "
                             "stated per RGB channel (docs/model.md §3)")


@functools.lru_cache(maxsize=None)
def known_integrators() -> tuple[str, ...]:
    """Integrators of the active variant: plugin files of type Integrator, plus PYTHON_INTEGRATORS."""
    import mitsuba as mi
    folder = os.path.join(os.path.dirname(mi.__file__), "plugins")
    pm = mi.PluginManager.instance()
    names = set(PYTHON_INTEGRATORS)
    try:
        files = os.listdir(folder)
    except OSError:
        files = []
    for f in files:
        name = f.split(".")[0]
        try:
            if pm.plugin_type(name) == mi.ObjectType.Integrator:
                names.add(name)
        except Exception:  # noqa: BLE001 - a plugin that cannot be queried is not offered
            continue
    return tuple(sorted(names))


def check_integrator(name: Optional[str]) -> None:
    """``--integrator NAME`` must be an integrator Mitsuba has (the variant must be set first)."""
    if name is None:
        return
    known = known_integrators()
    if name in known:
        return
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    raise SceneError(f"--integrator {name}: no such Mitsuba integrator{hint}; this Mitsuba has: {', '.join(known)}")


def check_spp(spp: Optional[int]) -> None:
    """``--spp N``: an integer N >= 1 (a float, a bool or a negative number is one line, exit 2)."""
    if spp is not None and (isinstance(spp, bool) or not isinstance(spp, int) or spp < 1):
        raise SceneError(f"--spp must be an integer >= 1, got {spp!r}")


def check_validate_spp(spp: Optional[int]) -> None:
    """``validate --spp N``: :func:`check_spp`, and a perfect square (the reference uses the stratum
    centres of the stratified sampler's sqrt(N) x sqrt(N) grid, docs/model.md §5)."""
    check_spp(spp)
    if spp is None:
        return
    r = math.isqrt(spp)
    if r * r != spp:
        lo, hi = r * r, (r + 1) ** 2
        raise SceneError(f"--spp {spp}: validation needs a perfect square (the stratified sampler's {r}x{r} or "
                         f"{r + 1}x{r + 1} grid of stratum centres is what the reference computes): try "
                         f"{max(lo, 1)} or {hi}")


def physical_integrator_mode(mode: Optional[str], integrator: Optional[str]) -> Optional[str]:
    """The mode for ``render --integrator NAME``: a physical integrator (anything but phong_local)
    without ``--mode`` renders the physical model (with render's physical defaults: independent
    sampler, 64 spp); ``--mode classic`` with one is an error (the classic model is phong_local's)."""
    if integrator is None or integrator == "phong_local":
        return mode
    if mode == "classic":
        raise SceneError(f"--integrator {integrator} renders the physical model; --mode classic is phong_local's "
                         "(drop --mode, or use --integrator phong_local)")
    return "physical"
