"""The project's error type: one line naming file, prim path and attribute.

Every stage raises :class:`SceneError` for bad input; the CLI prints
``str(err)`` on one line and exits 2 (never a traceback).
"""
from __future__ import annotations

import errno
import os
from typing import Optional


#: exit statuses, the one home of the README's table "Exit codes": 0 every result PASS, 1 a FAIL or an
#: INCOMPLETE (docs/model.md §5), 2 bad input (a SceneError), 3 an internal error, 130 interrupted
EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

#: set to 1 by the CLI's ``--strict``: read_stage's default for ``strict`` (inherited by batch worker
#: processes); defined here so the CLI can set it without importing USD
STRICT_ENV = "SCENECOMPILER_STRICT"


class SceneError(Exception):
    """Bad input: a missing file, malformed USD, an invalid value, ...

    >>> str(SceneError("negative radius", file="a.usda", prim="/World/L", attribute="inputs:radius"))
    'a.usda: /World/L: inputs:radius: negative radius'
    """

    def __init__(self, message: str, *, file: Optional[str] = None, prim: Optional[str] = None,
                 attribute: Optional[str] = None) -> None:
        self.message = " ".join(str(message).split())  # always one line
        self.file = file
        self.prim = prim
        self.attribute = attribute
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.prim, self.attribute) if p]
        return ": ".join(parts + [self.message])


class VariantError(SceneError):
    """A requested Mitsuba variant cannot work on this machine."""


def output_error(path: str | os.PathLike, exc: BaseException) -> SceneError:
    """A failed write of ``path`` as a SceneError naming the user's path, not the temporary file
    :mod:`scenecompiler.util.fsutil` writes first (``exc``: the OSError, or Mitsuba's RuntimeError)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if isinstance(exc, OSError) and exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        what = "read-only file system" if exc.errno == errno.EROFS else "permission denied"
        return SceneError(f"cannot write here ({what} in {folder})", file=path)
    if isinstance(exc, OSError) and exc.errno == errno.EISDIR:
        return SceneError("is a directory: give a file name", file=path)
    if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
        return SceneError(f"no space left on the device of {folder}", file=path)
    if isinstance(exc, OSError):
        return SceneError(f"cannot write: {exc.strerror or exc}", file=path)
    return SceneError(f"cannot write: {' '.join(str(exc).split())[:200]}", file=path)
