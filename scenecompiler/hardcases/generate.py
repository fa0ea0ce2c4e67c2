"""Write ``scenes_usd/hard/*.usda`` from :data:`.cases.CASES`:
``python -m scenecompiler.hardcases.generate`` (or ``python scenes_usd/hard/make_hard_scenes.py``)."""
from __future__ import annotations

import os

from .cases import CASES
from .usda_text import usda

#: Where the cases live in the repository (the suite's test data).
SCENES_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                          "scenes_usd", "hard")


def write_all(directory: str = SCENES_DIR) -> list[str]:
    """Write every case as ``<name>.usda`` in ``directory``; return the paths."""
    os.makedirs(directory, exist_ok=True)
    paths = []
    names = [c.name for c in CASES]
    assert len(set(names)) == len(names), "duplicate case names"
    for c in CASES:
        p = os.path.join(directory, c.name + ".usda")
        with open(p, "w") as f:
            f.write(usda(c))
        paths.append(p)
    return paths


if __name__ == "__main__":
    out = write_all()
    print(f"wrote {len(out)} scenes to {SCENES_DIR}")
