"""Writing small .usda test scenes compactly (shared by the tests/test_usd_*.py files)."""
from __future__ import annotations

import re
from typing import Optional


def compact(body: str) -> str:
    """usda needs a newline between the last property and "}": lets tests write "{ a = 1 }" on one line."""
    while True:
        new = re.sub(r"([^\s{])[ \t]*\}[ \t]*$", r"\1\n}", body, flags=re.M)
        if new == body:
            return body
        body = new


def write(tmp_path, body: str, *, up: Optional[str] = "Y", mpu: Optional[float] = 1.0, extra: str = "",
          name: str = "s.usda"):
    """Write ``body`` as a usda file with the given stage metadata; returns its path."""
    meta = (f'upAxis = "{up}"\n' if up else "") + (f"metersPerUnit = {mpu}\n" if mpu is not None else "") + extra
    p = tmp_path / name
    p.write_text(f"#usda 1.0\n(\n{meta})\n{compact(body)}\n")
    return p
