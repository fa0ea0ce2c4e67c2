"""The repository's folders, for tests that read shipped files."""
from __future__ import annotations

import os

#: the repository root (the folder holding pyproject.toml)
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES = os.path.join(ROOT, "scenes_usd")
DATA = os.path.join(ROOT, "tests", "data")
