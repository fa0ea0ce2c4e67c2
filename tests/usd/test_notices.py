"""Quiet output (scenecompiler/usd/notices.py, docs/cli.md "Warnings"): one warning line per cause,
the full list in --explain; -q silences warnings, -v gives one line per prim; colour-science's SciPy
notice never reaches the user."""
from __future__ import annotations

import pytest

import os
import subprocess
import sys
import warnings

from scenecompiler import cli

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)
from helpers.paths import ROOT  # noqa: E402


LIGHT = '''def SphereLight "Key" { float inputs:intensity = 30
    double3 xformOp:translate = (0, 3, 3)
    uniform token[] xformOpOrder = ["xformOp:translate"] }
'''


def _many_missing(n: int) -> str:
    """n spheres, each referencing the same missing file (a composition error per prim)."""
    return LIGHT + "".join(f'def Sphere "S{i}" (prepend references = @./missing_asset.usda@) {{ double radius = 0.1\n'
                           f'    double3 xformOp:translate = ({i * 0.01}, 0, 0)\n'
                           f'    uniform token[] xformOpOrder = ["xformOp:translate"] }}\n' for i in range(n))


def _run(argv, capsys):
    """(exit status, the warning lines the user would see, captured output)."""
    with warnings.catch_warnings(record=True) as seen:
        rc = cli.main(argv)
    out = capsys.readouterr()
    return rc, [str(w.message) for w in seen], out


def test_one_missing_asset_from_many_prims_is_one_line(tmp_path, capsys):
    scene = write(tmp_path, _many_missing(40))
    rc, warns, _ = _run(["compile", str(scene), "-o", str(tmp_path / "s.xml")], capsys)
    assert rc == 0
    missing = [w for w in warns if "missing_asset.usda" in w]
    assert len(missing) == 1, warns
    assert "(40 prims, e.g. /S0)" in missing[0]
    # -v: one line per prim; --explain lists every prim whatever the verbosity
    rc, warns, _ = _run(["-v", "compile", str(scene), "-o", str(tmp_path / "s.xml")], capsys)
    assert len([w for w in warns if "missing_asset.usda" in w]) == 40
    rc, warns, out = _run(["compile", str(scene), "-o", str(tmp_path / "s.xml"), "--explain"], capsys)
    assert sum("missing_asset.usda" in ln for ln in out.out.splitlines()) == 40


def test_unknown_attributes_are_grouped_per_prim_and_a_typo_keeps_its_line(tmp_path, capsys):
    names = ["barndoorbottom", "barndoorbottomedge", "barndoorleft", "barndoorleftedge", "barndoorright",
             "barndoorrightedge", "barndoortop", "barndoortopedge"]
    attrs = "".join(f"    float inputs:{n} = 0\n" for n in names)
    lights = "".join(f'def RectLight "R{k}" {{ float inputs:intensity = 3\n{attrs}'
                     f'    double3 xformOp:translate = ({k}, 2, 0)\n'
                     f'    uniform token[] xformOpOrder = ["xformOp:translate"] }}\n' for k in range(3))
    typo = 'def SphereLight "T" { float inputs:intesity = 3 }\n'
    scene = write(tmp_path, lights + typo + 'def Sphere "S" { double radius = 1 }\n')
    rc, warns, _ = _run(["compile", str(scene), "-o", str(tmp_path / "s.xml")], capsys)
    assert rc == 0
    barn = [w for w in warns if "barndoor" in w]
    assert len(barn) == 1, warns
    assert "8 unknown attributes" in barn[0] and "(3 prims, e.g. /R0)" in barn[0]
    assert all(f"inputs:{n}" in barn[0] for n in names)
    typos = [w for w in warns if "intesity" in w]
    assert len(typos) == 1 and "did you mean inputs:intensity?" in typos[0] and "/T" in typos[0]
    rc, warns, _ = _run(["-q", "compile", str(scene), "-o", str(tmp_path / "s.xml")], capsys)
    assert rc == 0 and warns == []
    rc, warns, _ = _run(["compile", "-v", str(scene), "-o", str(tmp_path / "s.xml")], capsys)
    assert len([w for w in warns if "barndoor" in w]) == 24


@pytest.mark.slow
def test_colour_science_says_nothing_about_scipy():
    """Without SciPy (the import made to fail), colour warns at import; our import of it does not."""
    code = ("import sys, warnings; sys.modules['scipy'] = None; warnings.simplefilter('error');\n"
            "from scenecompiler.util.thirdparty import colour; colour().sd_blackbody(5000)\n"
            "import colour as c2\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": ROOT})
    assert r.returncode == 0, r.stderr[-800:]
    assert "SciPy" not in r.stderr
    # the same import without the wrapper does warn: the check above can fail
    bare = subprocess.run([sys.executable, "-c", "import sys, warnings; sys.modules['scipy'] = None; "
                           "warnings.simplefilter('error'); import colour"], capture_output=True, text=True,
                          timeout=120)
    assert bare.returncode != 0 and "SciPy" in bare.stderr
