"""(Re)write ``scenes_usd/hard/*.usda`` with :mod:`scenecompiler.hardcases.generate` from the cases of
:mod:`scenecompiler.hardcases.cases`."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from scenecompiler.hardcases.generate import SCENES_DIR, write_all  # noqa: E402

if __name__ == "__main__":
    print(f"wrote {len(write_all())} scenes to {SCENES_DIR}")
