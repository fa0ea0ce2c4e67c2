"""Third-party imports that need care: imported on first use, their notices kept from the user.

colour-science announces at import that "SciPy related API features are not available" when SciPy
is missing; nothing this project calls needs SciPy, so the notice is silenced where colour is
imported (here, once), not in each command: Dask worker processes import it too.

colour's package ``__init__`` also imports ``colour.plotting``, and with it ``matplotlib.pyplot``:
1.4 s of a 4 s ``validate`` of ``scenes_usd/default.usda``.  Nothing here plots through colour, so
``colour.plotting`` stands in ``sys.modules`` as a placeholder first, which imports the real
module on its first attribute access, if any (the standard library's ``LazyLoader`` cannot serve:
the import machinery asks its module for ``__spec__``, which loads it).
"""
from __future__ import annotations

import functools
import importlib
import sys
import warnings
from types import ModuleType


class _DeferredPlotting(ModuleType):
    """Stands for ``colour.plotting`` in ``sys.modules`` while colour's ``__init__`` imports it; the
    first attribute asked of it imports the real module in its place (and only then matplotlib)."""

    def __getattr__(self, name: str):
        # the import machinery's questions (__spec__ is set, None) stay unanswered, but __path__ is
        # asked only by an import of one of its submodules: the real module answers that
        if name.startswith("__") and name.endswith("__") and name != "__path__":
            raise AttributeError(name)
        if sys.modules.get(self.__name__) is self:
            del sys.modules[self.__name__]
        real = importlib.import_module(self.__name__)
        parent = sys.modules.get("colour")
        if parent is not None:
            parent.plotting = real
        return getattr(real, name)


def _defer_plotting() -> None:
    """Put :class:`_DeferredPlotting` in ``sys.modules``, before colour is imported."""
    if "colour" not in sys.modules and "colour.plotting" not in sys.modules:
        sys.modules["colour.plotting"] = _DeferredPlotting("colour.plotting")


@functools.lru_cache(maxsize=None)
def colour() -> ModuleType:
    """The colour-science module (a slow import: on first use only), without its SciPy notice and
    without importing matplotlib (module docstring)."""
    _defer_plotting()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r'.*"SciPy" related API features')
        import colour as module
    return module
