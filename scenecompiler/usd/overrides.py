"""Attribute overrides in the stage's session layer (for sweeps and batch validation).

An override is a ``(prim path, attribute name, value)`` triple, e.g.
``("/World/Key", "inputs:intensity", 2.0)`` or
``("/World/Looks/Red/Phong", "inputs:diffuseColor", [0.8, 0.1, 0.1])``.
:func:`apply_overrides` authors each value as the attribute's *default* in
``stage.GetSessionLayer()``: the user's file is never rewritten, and the
session layer is the strongest layer of the stage, so its opinion wins over
every authored value.  A default in a stronger layer also wins over time
samples in a weaker one (USD value resolution goes layer by layer, strongest
first, and takes the first layer with any opinion), so an override holds at
every time code.

Values are plain JSON-able Python (float, int, bool, str, or a list of
numbers for vector types), so a job can carry them to a Dask worker;
:func:`to_usd_value` turns them into the attribute's own USD type
(``Gf.Vec3f`` for ``color3f``, ...), which USD requires exactly (a
``Gf.Vec2d`` for an ``int2`` attribute is an error).

:func:`parse_value` reads the command line's text form against a USD type
name: numbers, ``true``/``false``, tokens, and vectors written ``r;g;b`` or
``(r,g,b)`` (a single number is broadcast to every component).
"""
from __future__ import annotations

import math
import re
from typing import Any, Optional, Sequence

from pxr import Sdf, Tf, Usd, UsdShade

from ..util.errors import SceneError
from .checks import shader_input_types

_FLOAT_SCALARS = {"float", "double", "half", "timecode"}
_INT_SCALARS = {"int", "uint", "int64", "uint64", "uchar"}
_STR_SCALARS = {"token", "string"}
_VEC = re.compile(r"^(?:(float|double|half|int)([234])|(color|point|vector|normal|texCoord)([234])([fdh]))$")
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def value_kind(type_name: str) -> tuple[str, int]:
    """(kind, components) for a USD scalar type name: kind in 'float', 'int', 'bool', 'str'.

    Components is 1 for scalars, 2..4 for vector types (``color3f`` -> ('float', 3),
    ``int2`` -> ('int', 2)).  Raises ValueError for unsupported types (arrays, matrices, assets).
    """
    t = str(type_name)
    if t in _FLOAT_SCALARS:
        return "float", 1
    if t in _INT_SCALARS:
        return "int", 1
    if t == "bool":
        return "bool", 1
    if t in _STR_SCALARS:
        return "str", 1
    m = _VEC.match(t)
    if m:
        if m.group(1):
            return ("int" if m.group(1) == "int" else "float"), int(m.group(2))
        return "float", int(m.group(4))
    raise ValueError(f"attribute type {t} cannot be overridden (supported: float, double, half, int, bool, "
                     "token, string, and 2-4 component vectors such as color3f, float3, int2)")


def _split_components(text: str) -> list[str]:
    s = text.strip()
    if s.startswith("(") and s.endswith(")"):
        s = s[1:-1]
    return [p.strip() for p in re.split(r"[;,]", s)]


def _number(text: str, kind: str) -> float | int:
    if kind == "int":
        return int(text.strip())
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"{text!r} is not finite")
    return v


def parse_value(type_name: str, text: str) -> Any:
    """The command-line text ``text`` as a JSON-able value of USD type ``type_name``.

    Raises ValueError (with a short reason) when the text does not fit the type.
    """
    kind, n = value_kind(type_name)
    raw = text.strip()
    if not raw:
        raise ValueError("empty value")
    if n == 1:
        if kind == "bool":
            low = raw.lower()
            if low in _TRUE:
                return True
            if low in _FALSE:
                return False
            raise ValueError(f"{raw!r} is not a bool (true/false, 1/0, yes/no, on/off)")
        if kind == "str":
            return raw
        try:
            return _number(raw, kind)
        except ValueError:
            raise ValueError(f"{raw!r} is not {'an integer' if kind == 'int' else 'a finite number'}") from None
    parts = _split_components(raw)
    if len(parts) == 1:
        parts = parts * n  # a single number: every component
    if len(parts) != n:
        raise ValueError(f"{raw!r} has {len(parts)} components, {type_name} needs {n} (write 'a;b;c' or '(a,b,c)')")
    try:
        return [_number(p, kind) for p in parts]
    except ValueError:
        raise ValueError(f"{raw!r} is not {n} {'integers' if kind == 'int' else 'finite numbers'}") from None


def to_usd_value(type_name: str, value: Any) -> Any:
    """A JSON-able ``value`` (as :func:`parse_value` returns) converted to the USD type ``type_name``."""
    kind, n = value_kind(type_name)
    if n == 1:
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{value!r} is not a bool")
            return value
        if kind == "str":
            if not isinstance(value, str):
                raise ValueError(f"{value!r} is not a string")
            return value
        if isinstance(value, str):
            return parse_value(type_name, value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{value!r} is not a number")
        if kind == "int":
            if int(value) != value:
                raise ValueError(f"{value!r} is not an integer")
            return int(value)
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{value!r} is not finite")
        return v
    if isinstance(value, str):
        value = parse_value(type_name, value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value] * n
    comps = list(value)
    if len(comps) != n:
        raise ValueError(f"{value!r} has {len(comps)} components, {type_name} needs {n}")
    cls = Sdf.ValueTypeNames.Find(str(type_name)).type.pythonClass
    nums = [int(c) if kind == "int" else float(c) for c in comps]
    if kind == "float" and not all(math.isfinite(c) for c in nums):
        raise ValueError(f"{value!r} is not finite")
    return cls(*nums)


def stage_file(stage: Usd.Stage) -> str:
    """The file name errors should name: the root layer's path (its identifier for in-memory stages)."""
    layer = stage.GetRootLayer()
    return layer.realPath or layer.identifier


def find_attribute(stage: Usd.Stage, prim_path: str, attribute: str, *,
                   file: Optional[str] = None) -> Usd.Attribute:
    """The attribute ``attribute`` of the prim at ``prim_path``; SceneError when either is missing or the
    prim is inside an instance.  A shader input the reader reads but the file leaves unauthored is created
    in the session layer (:func:`_known_shader_input`), so it can be overridden like an authored one."""
    fname = file or stage_file(stage)
    try:
        sp = Sdf.Path(prim_path)
    except Exception:
        sp = None
    if sp is None or sp.isEmpty or not sp.IsAbsolutePath() or not sp.IsPrimPath():
        raise SceneError("not an absolute prim path", file=fname, prim=str(prim_path), attribute=attribute)
    prim = stage.GetPrimAtPath(sp)
    if not prim or not prim.IsValid():
        raise SceneError("no such prim in the stage", file=fname, prim=str(prim_path), attribute=attribute)
    if prim.IsInstanceProxy():
        # USD edits an instance's prototype only through the prim it references (it refused with a
        # "pxrInternal_..._ValidateEditPrim" error at every sweep point)
        raise SceneError("is inside an instance (an instance proxy), which USD does not edit: override the prim "
                         "the instance references, or make the instance not instanceable", file=fname,
                         prim=str(prim_path), attribute=attribute)
    attr = prim.GetAttribute(attribute) if attribute and Sdf.Path.IsValidNamespacedIdentifier(attribute) else None
    if not attr and attribute:
        attr = _known_shader_input(prim, attribute)
    if not attr:
        raise SceneError(f"prim ({prim.GetTypeName() or 'untyped'}) has no such attribute", file=fname,
                         prim=str(prim_path), attribute=attribute)
    return attr


def _known_shader_input(prim: Usd.Prim, attribute: str) -> Optional[Usd.Attribute]:
    """An input the material reader reads (a PhongSurface or UsdPreviewSurface ``inputs:*``, e.g.
    ``inputs:shininess``) that the file does not author: created with its type in the session layer (the
    strongest layer; nothing in the file changes), so a sweep can set it.  None for anything else."""
    shader = UsdShade.Shader(prim)
    if not shader:
        return None
    types = shader_input_types(str(shader.GetShaderId() or ""))
    if not types or attribute not in types:
        return None
    stage = prim.GetStage()
    with Usd.EditContext(stage, Usd.EditTarget(stage.GetSessionLayer())):
        return prim.CreateAttribute(attribute, Sdf.ValueTypeNames.Find(types[attribute]))


def apply_overrides(stage: Usd.Stage, overrides: Sequence[tuple[str, str, object]]) -> None:
    """Author each (prim path, attribute, value) in the stage's session layer (see the module docstring).

    Every override is checked before any is applied; a missing prim or
    attribute, an unsupported type or a value that does not fit raises
    :class:`~scenecompiler.util.errors.SceneError` naming file, prim and attribute.
    """
    fname = stage_file(stage)
    resolved = []
    for item in overrides:
        try:
            prim_path, attribute, value = item
        except (TypeError, ValueError):
            raise SceneError(f"an override must be (prim path, attribute, value), got {item!r}", file=fname) from None
        attr = find_attribute(stage, str(prim_path), str(attribute), file=fname)
        tn = str(attr.GetTypeName())
        try:
            resolved.append((attr, to_usd_value(tn, value)))
        except ValueError as e:
            raise SceneError(f"bad override value for {tn}: {e}", file=fname, prim=str(prim_path),
                             attribute=str(attribute)) from None
    with Usd.EditContext(stage, Usd.EditTarget(stage.GetSessionLayer())):
        for attr, v in resolved:
            try:
                ok = attr.Set(v)
            except Tf.ErrorException as e:  # pragma: no cover - types are checked above
                raise SceneError(f"USD refused the override: {' '.join(str(e).split())[:200]}", file=fname,
                                 prim=str(attr.GetPrim().GetPath()), attribute=attr.GetName()) from None
            if not ok:  # pragma: no cover
                raise SceneError("USD refused the override", file=fname, prim=str(attr.GetPrim().GetPath()),
                                 attribute=attr.GetName())
