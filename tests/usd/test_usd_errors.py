"""scenecompiler.usd bad input: each case gives one SceneError line naming file, prim and attribute."""
from __future__ import annotations


import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.usd import read_stage

from helpers.usd_text import write  # noqa: E402  (tests/helpers/usd_text.py)


def error_of(path, **kw) -> SceneError:
    with pytest.raises(SceneError) as ei:
        read_stage(path, **kw)
    e = ei.value
    assert "\n" not in str(e) and "Traceback" not in str(e)
    return e


def test_file_not_found(tmp_path):
    e = error_of(tmp_path / "nope.usda")
    assert e.file == str(tmp_path / "nope.usda") and "not found" in e.message
    assert str(e) == f"{tmp_path / 'nope.usda'}: file not found"


def test_syntax_error_names_line_prim_and_attribute(tmp_path):
    p = tmp_path / "bad.usda"
    p.write_text('#usda 1.0\ndef Xform "W" {\n    def Sphere "A" {\n        double radius = (\n    }\n}\n')
    e = error_of(p)
    assert e.file == str(p) and e.prim == "/W/A" and e.attribute == "radius"
    assert "syntax error" in e.message and "line 5" in e.message  # where the parser met the stray "}"


def test_syntax_error_unterminated(tmp_path):
    p = tmp_path / "bad.usda"
    p.write_text('#usda 1.0\ndef Sphere "A" {\n    double radius = 1\n')
    e = error_of(p)
    assert e.file == str(p) and "syntax error" in e.message


def test_garbage_binary(tmp_path):
    p = tmp_path / "bad.usdc"
    p.write_bytes(b"PXR-USDC" + bytes(range(256)) * 4)
    e = error_of(p)
    assert e.file == str(p)


def test_not_usd_at_all(tmp_path):
    p = tmp_path / "x.usda"
    p.write_text("hello world\n")
    assert error_of(p).file == str(p)


def test_missing_reference_is_a_composition_error(tmp_path):
    # Changed expectation: the stage is composed without the broken arc (as USD viewers do) with a warning
    # naming the prim and the missing target; --strict (strict=True) refuses it as before.
    p = write(tmp_path, 'def Xform "R" (prepend references = @./missing.usda@) {}\ndef Sphere "S" {}')
    with pytest.warns(UserWarning, match=r"/R: composition error: .*missing\.usda"):
        scene = read_stage(p)
    assert len(scene.shapes) == 1
    assert any(i.prim_path == "/R" and "missing.usda" in i.reason for i in scene.ignored)
    e = error_of(p, strict=True)
    assert e.prim == "/R" and "composition error" in e.message and "missing.usda" in e.message


@pytest.mark.parametrize("body,prim,attribute", [
    ('def Sphere "S" { double radius = -1 }', "/S", "radius"),
    ('def Sphere "S" { double radius = nan }', "/S", "radius"),
    ('def Cube "C" { double size = -2 }', "/C", "size"),
    ('def Cylinder "C" { double height = -2 }', "/C", "height"),
    ('def Plane "P" { double width = inf }', "/P", "width"),
    ('def Xform "X" { double3 xformOp:translate = (0, nan, 0)\n uniform token[] xformOpOrder = ["xformOp:translate"]\n'
     '  def Sphere "S" {} }', "/X/S", "/X.xformOp:translate"),
    ('def Mesh "M" { point3f[] points = [(0,0,0),(1,nan,0),(0,1,0)]\n int[] faceVertexCounts = [3]\n'
     ' int[] faceVertexIndices = [0,1,2] }', "/M", "points"),
    ('def Mesh "M" { point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n int[] faceVertexCounts = [3]\n'
     ' int[] faceVertexIndices = [0,1,7] }', "/M", "faceVertexIndices"),
    ('def Mesh "M" { point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n int[] faceVertexCounts = [4]\n'
     ' int[] faceVertexIndices = [0,1,2] }', "/M", "faceVertexCounts"),
    ('def Mesh "M" { point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n int[] faceVertexCounts = [3]\n'
     ' int[] faceVertexIndices = [0,1,2]\n normal3f[] normals = [(0,0,1),(0,0,inf),(0,0,1)] }', "/M", "normals"),
    ('def Mesh "M" { point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n int[] faceVertexCounts = [3]\n'
     ' int[] faceVertexIndices = [0,1,2]\n normal3f[] normals = [(0,0,1)] (interpolation = "vertex") }',
     "/M", "normals"),
    ('def Sphere "S" { color3f[] primvars:displayColor = [(nan, 0, 0)] }', "/S", "primvars:displayColor"),
    ('def PointInstancer "PI" { point3f[] positions = [(0,0,0)]\n int[] protoIndices = [3]\n'
     ' rel prototypes = [</PI/P>]\n def Sphere "P" {} }', "/PI", "protoIndices"),
    ('def PointInstancer "PI" { point3f[] positions = [(0,nan,0)]\n int[] protoIndices = [0]\n'
     ' rel prototypes = [</PI/P>]\n def Sphere "P" {} }', "/PI", "positions"),
    ('def SphereLight "L" { float inputs:intensity = nan }', "/L", "inputs:intensity"),
    ('def DistantLight "L" { token phong:attenuation = "bogus" }', "/L", "phong:attenuation"),
    ('def RectLight "L" { float inputs:width = -1 }', "/L", "inputs:width"),
    ('def DomeLight "L" { color3f inputs:color = (1, 1, inf) }', "/L", "inputs:color"),
])
def test_invalid_values(tmp_path, body, prim, attribute):
    p = write(tmp_path, body)
    e = error_of(p)
    assert (e.file, e.prim, e.attribute) == (str(p), prim, attribute), str(e)
    assert str(e).startswith(f"{p}: {prim}: {attribute}: ")
