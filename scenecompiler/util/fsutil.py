"""Writing output files atomically: a temporary file beside the target, renamed into place.

An error (or an interrupt) never leaves a half-written file under the final name
(never a half-written output file).

- :func:`write_atomically` -- ``write(tmp_path)`` then rename (mode 0644).
- :func:`write_text_atomically`, :func:`write_bytes_atomically` -- the common cases.
"""
from __future__ import annotations

import os
import tempfile
from typing import Callable


def write_atomically(target: str | os.PathLike, write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` on a temporary path in ``target``'s folder, then rename it to ``target``."""
    target = os.fspath(target)
    folder = os.path.dirname(os.path.abspath(target))
    fd, tmp = tempfile.mkstemp(suffix=os.path.splitext(target)[1].lower(), dir=folder, prefix=".tmp-")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomically(target: str | os.PathLike, text: str) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    write_atomically(target, write)


def write_bytes_atomically(target: str | os.PathLike, data: bytes) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)
    write_atomically(target, write)
