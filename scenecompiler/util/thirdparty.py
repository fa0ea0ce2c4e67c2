"""Third-party imports that need care: imported on first use, their notices kept from the user.

colour-science announces at import that "SciPy related API features are not available" when SciPy
is missing; nothing this project calls needs SciPy, so the notice is silenced where colour is
imported (here, once), not in each command: Dask worker processes import it too.
"""
from __future__ import annotations

import functools
import warnings
from types import ModuleType


@functools.lru_cache(maxsize=None)
def colour() -> ModuleType:
    """The colour-science module (a slow import: on first use only), without its SciPy notice."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r'.*"SciPy" related API features')
        import colour as module
    return module
