"""The project's error type: one line naming file, prim path and attribute.

Every stage raises :class:`SceneError` for bad input; the CLI prints
``str(err)`` on one line and exits 2 (never a traceback).
"""
from __future__ import annotations

from typing import Optional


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
