"""scenecompiler/util/thirdparty.py: colour-science on first use, without matplotlib until asked for.

Each check runs in a fresh interpreter: the test process has imported colour and matplotlib already."""
from __future__ import annotations

import subprocess
import sys

import pytest


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_colour_serves_the_metrics_without_importing_matplotlib():
    """CIEDE2000 of sRGB (0.2, 0.3, 0.4) against Lab (50, 0, 0) is 14.938 (colour's own value), and
    neither matplotlib nor colour's real plotting module is loaded for it."""
    got = _run(
        "import sys, numpy as np\n"
        "from scenecompiler.util import thirdparty\n"
        "c = thirdparty.colour()\n"
        "cs = c.RGB_COLOURSPACES['sRGB']\n"
        "lab = c.XYZ_to_Lab(c.RGB_to_XYZ(np.array([0.2, 0.3, 0.4]), cs, apply_cctf_decoding=False), cs.whitepoint)\n"
        "print(float(c.delta_E(lab, np.array([50.0, 0.0, 0.0]), method='CIE 2000')), 'matplotlib' in sys.modules)\n")
    de, mpl = got.split()
    assert float(de) == pytest.approx(14.9379815044, abs=1e-9)
    assert mpl == "False"


def test_colour_plotting_is_the_real_module_when_asked_for():
    got = _run(
        "import sys\n"
        "from scenecompiler.util import thirdparty\n"
        "c = thirdparty.colour()\n"
        "f = c.plotting.plot_single_colour_swatch\n"
        "import colour.plotting as p\n"
        "print(callable(f), p is c.plotting, type(p).__name__, 'matplotlib.pyplot' in sys.modules)\n")
    assert got == "True True module True"


def test_a_submodule_of_colour_plotting_still_imports():
    got = _run(
        "import sys\n"
        "from scenecompiler.util import thirdparty\n"
        "c = thirdparty.colour()\n"
        "before = 'matplotlib' in sys.modules\n"
        "import colour.plotting.common as common\n"
        "print(before, callable(common.artist), type(c.plotting).__name__)\n")
    assert got == "False True module"
