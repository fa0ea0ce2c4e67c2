"""Checking the attributes the readers read: unknown, mistyped or out of range (docs/model.md §4).

The readers (:mod:`.lights`, :mod:`.materials`) read a fixed set of attributes per prim type; a
misspelt name (``inputs:intesity``, ``treatAsPoit``), a value of the wrong type (a colour authored as
a float, a string intensity) or a value outside the schema's range would otherwise be silently
ignored or used.  :func:`check_stage` walks the stage before the readers and reports each finding
with the prim and attribute, with "did you mean X" when :func:`difflib.get_close_matches` finds a
known name:

- **Known names** are derived, not listed by hand: for a light, the UsdLux schema's properties
  (``Usd.SchemaRegistry`` prim definitions of the concrete type, ``LightAPI``, ``ShapingAPI`` and
  ``ShadowAPI``, with the un-prefixed pre-UsdLux-21 names the reader also reads) plus our
  :data:`PHONG_LIGHT_ATTRIBUTES`; for a ``PhongSurface`` shader the inputs the material reader
  reads (``materials.PHONG_DEFAULTS`` plus ``ambientColor``); for ``UsdPreviewSurface`` the inputs
  of its Sdr shader definition.
- **Unknown**: an authored attribute that is not known and either is close to a known name or
  lives in a namespace the reader owns (none, ``inputs:``, ``phong:``, ``shaping:``); other
  namespaces (renderer-specific ``karma:``, ``ri:``, user data) are not ours to judge.  Ignored.
- **Mistyped**: the authored type is not in the family of the expected one (number, vector of
  three, text, bool, asset; half/float/double and the colour/vector/point roles are one family;
  bool and int are one).  The value is not used: a schema attribute takes its schema fallback,
  ours is blocked (the reader's default), both in the stage's session layer (the file is never
  written).
- **Out of range**: a negative intensity or colour, a cone angle outside [0, 180] degrees (the
  reader uses 180: no cone), a softness above 1 (the reader uses 1), UsdPreviewSurface roughness,
  metallic or opacity outside [0, 1] (the reader clamps).  The value is kept as the reader treats it.

Each finding is a warning and an entry in ``Scene.ignored`` (listed by ``--explain`` and in the
report notes); with ``strict`` the first one is a :class:`~scenecompiler.util.errors.SceneError`.
"""
from __future__ import annotations

import difflib
import functools
from typing import Hashable, Optional

import numpy as np
from pxr import Sdf, Sdr, Usd, UsdShade

from .context import ReadContext
from .lights import LIGHT_TYPES
from .materials import PHONG_DEFAULTS
from .notices import UNKNOWN

#: our own light attributes (docs/model.md §4, :mod:`.lights`) and their types
PHONG_LIGHT_ATTRIBUTES = {
    "phong:attenuation": "token", "phong:attenuationRadius": "float", "phong:glAttenuation": "float3",
    "phong:ambientColor": "color3f", "phong:diffuseColor": "color3f", "phong:specularColor": "color3f",
}
#: shader ids the material reader maps, and where their input names come from
PREVIEW_IDS = ("UsdPreviewSurface", "ND_UsdPreviewSurface_surfaceshader")
_OWN_NAMESPACES = ("", "inputs", "phong", "shaping")
_SKIP_PREFIXES = ("xformOp:", "primvars:", "userProperties:", "collection:", "outputs:", "info:")
_NUMBERS = {"float", "double", "pxr_half::half", "int", "unsigned int", "long", "unsigned long", "unsigned char",
            "bool"}


@functools.lru_cache(maxsize=None)
def _family(type_name: str) -> str:
    """The value family of an Sdf type name: its C++ value type with the precision dropped
    (float/double/half/ints and bool: 'number'; GfVec3f/d/h in every role: 'GfVec3'; token and
    string: 'text'), '[]' appended for arrays."""
    vt = Sdf.ValueTypeNames.Find(type_name)
    if not vt:
        return type_name
    cpp = vt.scalarType.type.typeName
    array = "[]" if vt.isArray else ""
    if cpp in _NUMBERS:
        return "number" + array  # USD readers (and ours) take an int for a bool and a bool for an int
    if cpp in ("TfToken", "string"):
        return "text" + array
    if cpp.startswith(("GfVec", "GfMatrix", "GfQuat")):
        return cpp.rstrip("fdhi") + array
    return cpp + array


@functools.lru_cache(maxsize=None)
def light_attribute_types(type_name: str) -> dict[str, str]:
    """Every attribute name the light reader may read on a ``type_name`` prim -> its Sdf type name."""
    reg = Usd.SchemaRegistry()
    out: dict[str, str] = {}
    defs = [reg.FindConcretePrimDefinition(type_name)] + [
        reg.FindAppliedAPIPrimDefinition(api) for api in ("LightAPI", "ShapingAPI", "ShadowAPI")]
    for d in defs:
        if d is None:
            continue
        for name in d.GetPropertyNames():
            ad = d.GetAttributeDefinition(name)
            if not ad:
                continue
            t = str(ad.GetTypeName())
            out[name] = t
            if name.startswith("inputs:"):
                out.setdefault(name[len("inputs:"):], t)  # the pre-UsdLux-21 name the reader also reads
    out.update(PHONG_LIGHT_ATTRIBUTES)
    return out


@functools.lru_cache(maxsize=None)
def shader_input_types(shader_id: str) -> Optional[dict[str, str]]:
    """``inputs:*`` names (with their Sdf type names) the material reader reads for ``shader_id``."""
    if shader_id == "PhongSurface":
        names = dict(PHONG_DEFAULTS, ambientColor=(0.0, 0.0, 0.0))
        return {f"inputs:{k}": ("token" if isinstance(v, str) else "color3f" if isinstance(v, tuple) else "float")
                for k, v in names.items()}
    if shader_id in PREVIEW_IDS:
        node = Sdr.Registry().GetShaderNodeByIdentifier("UsdPreviewSurface")
        if not node:  # pragma: no cover - usd-core ships usdShaders
            return None
        return {f"inputs:{n}": str(node.GetShaderInput(n).GetTypeAsSdfType().GetSdfType())
                for n in node.GetShaderInputNames()}
    return None


def _authored_type(attr: Usd.Attribute) -> Optional[str]:
    """The type name of the strongest spec that authors one (a schema attribute reports the schema's)."""
    for spec in attr.GetPropertyStack(Usd.TimeCode.Default()):
        t = getattr(spec, "typeName", None)
        if t:
            return str(t)
    return None


class Checker:
    """Collects findings for one stage; ``strict`` turns the first into a SceneError."""

    def __init__(self, ctx: ReadContext, strict: bool) -> None:
        self.ctx, self.strict, self.count = ctx, strict, 0

    def report(self, prim: Usd.Prim, attribute: str, message: str, cause: Optional[Hashable] = None) -> None:
        self.count += 1
        if self.strict:
            raise self.ctx.error(message + " (--strict)", prim, attribute)
        self.ctx.ignore(prim, attribute, message, cause=cause)

    def unknown(self, prim: Usd.Prim, attr: Usd.Attribute, known: dict[str, str], what: str,
                listing: str = "") -> None:
        """Report an unknown name: "did you mean" the closest known one, else ``listing`` (the known names)."""
        name = attr.GetName()
        close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.8)
        ns = name.split(":")[0] if ":" in name else ""
        if not close and ns not in _OWN_NAMESPACES:
            return
        hint = f" (did you mean {close[0]}?)" if close else listing
        # a likely typo keeps a line of its own; other unknown names are listed per prim (notices.py)
        self.report(prim, name, f"unknown attribute: not read by {what}{hint}; ignored",
                    cause=None if close else (UNKNOWN, what))

    def typed(self, prim: Usd.Prim, attr: Usd.Attribute, expected: str, fallback) -> bool:
        """False (and reported, value replaced in the session layer) when ``attr``'s type is wrong."""
        got = _authored_type(attr)
        if got is None or _family(got) == _family(expected):
            return True
        if attr.HasAuthoredConnections() if hasattr(attr, "HasAuthoredConnections") else False:
            return True
        fixed = "the schema's fallback is used" if fallback is not None else "the reader's default is used"
        self.report(prim, attr.GetName(), f"authored as {got}, expected {expected}; {fixed}")
        stage = self.ctx.stage
        if not prim.IsInstanceProxy() and not prim.IsInPrototype():
            with Usd.EditContext(stage, stage.GetSessionLayer()):
                if fallback is not None:
                    attr.Set(fallback)
                else:
                    attr.Block()
            self.ctx.forget(prim)
        return False


def check_stage(ctx: ReadContext, strict: bool = False) -> int:
    """Check every light and mapped surface shader of the stage; returns the number of findings."""
    chk = Checker(ctx, strict)
    for prim in ctx.stage.Traverse():
        t = prim.GetTypeName()
        if t in LIGHT_TYPES:
            _check_light(chk, prim, t)
        elif prim.IsA(UsdShade.Shader):
            sid = str(UsdShade.Shader(prim).GetShaderId() or "")
            known = shader_input_types(sid)
            if known is not None:
                _check_shader(chk, prim, sid, known)
    return chk.count


def _value(ctx: ReadContext, attr: Usd.Attribute):
    try:
        return attr.Get(ctx.time)
    except Exception:  # noqa: BLE001 - an unreadable value is the reader's to report
        return None


def _held_value(ctx: ReadContext, prim: Usd.Prim, name: str):
    """:func:`_value`, held by the context for the light reader, which asks for the same value next."""
    try:
        return ctx.value(prim, name)
    except Exception:  # noqa: BLE001 - an unreadable value is the reader's to report
        return None


def _number(v) -> Optional[float]:
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


#: the light attributes :func:`_check_light_range` judges (the others' values are not read here)
_RANGED = ("intensity", "color", "shaping:cone:angle", "shaping:cone:softness", "phong:ambientColor",
           "phong:diffuseColor", "phong:specularColor")


def _schema_attribute(defn: Usd.PrimDefinition, key: tuple, name: str, cache: dict) -> tuple[bool, object]:
    """(the prim definition defines ``name``, its fallback value or None), memoised per ``key`` (type and
    applied schemas: the prim definition is the same for every prim with both)."""
    k = key + (name,)
    hit = cache.get(k)
    if hit is None:
        defined = bool(defn.GetAttributeDefinition(name))
        hit = cache[k] = (defined, defn.GetAttributeFallbackValue(name) if defined else None)
    return hit


def _check_light(chk: Checker, prim: Usd.Prim, type_name: str) -> None:
    known = light_attribute_types(type_name)
    defn = prim.GetPrimDefinition()
    key = ("light schema", type_name, tuple(prim.GetAppliedSchemas()))
    cache = chk.ctx.cache
    for name, attr in chk.ctx.attributes(prim).items():  # the reader asks the same prim again: fetched once
        if name.startswith(_SKIP_PREFIXES) or name in ("xformOpOrder",):
            continue
        defined, fb = _schema_attribute(defn, key, name, cache)
        if name not in known and not defined:
            chk.unknown(prim, attr, known, f"{type_name} (UsdLux or phong:*)")
            continue
        if name not in known:  # an applied API's own attribute (another renderer's schema): not ours
            continue
        if not chk.typed(prim, attr, known[name], fb):
            continue
        base = name[len("inputs:"):] if name.startswith("inputs:") else name
        if base in _RANGED:
            _check_light_range(chk, prim, name, _held_value(chk.ctx, prim, name))


def _components(v) -> Optional[tuple[float, ...]]:
    """The components of a vector value (a Gf vector, a tuple) as floats, else None; read through numpy
    (indexing a Gf vector from Python element by element is slow)."""
    if v is None or isinstance(v, (str, bytes)):
        return None
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return tuple(a.tolist()) if a.ndim == 1 and a.size else None


def _check_light_range(chk: Checker, prim: Usd.Prim, name: str, v) -> None:
    base = name[len("inputs:"):] if name.startswith("inputs:") else name
    if base == "intensity":
        x = _number(v)
        if x is not None and x < 0:
            chk.report(prim, name, f"negative intensity {x:g}: the light subtracts light (renders dark)")
    elif base == "color" or name in ("phong:ambientColor", "phong:diffuseColor", "phong:specularColor"):
        c = _components(v)
        if c is not None and min(c) < 0:
            chk.report(prim, name, f"negative colour component in {c}")
    elif base == "shaping:cone:angle":
        x = _number(v)
        if x is not None and x > 180.0:
            chk.report(prim, name, f"cone angle {x:g} degrees is outside [0, 180]: 180 is used (no cone)")
    elif base == "shaping:cone:softness":
        x = _number(v)
        if x is not None and x > 1.0:
            chk.report(prim, name, f"cone softness {x:g} is outside [0, 1]: 1 is used")


_UNIT_RANGE = ("inputs:roughness", "inputs:metallic", "inputs:opacity", "inputs:clearcoat")


def _check_shader(chk: Checker, prim: Usd.Prim, sid: str, known: dict[str, str]) -> None:
    shader = UsdShade.Shader(prim)
    for attr in prim.GetAuthoredAttributes():
        name = attr.GetName()
        if not name.startswith("inputs:"):
            continue
        if name not in known:
            chk.unknown(prim, attr, known, f"the {sid} shader",
                        f" (its inputs: {', '.join(k[len('inputs:'):] for k in sorted(known))})")
            continue
        inp = shader.GetInput(name[len("inputs:"):])
        if inp and inp.HasConnectedSource():
            continue
        if not chk.typed(prim, attr, known[name], None):
            continue
        v = _value(chk.ctx, attr)
        if known[name].startswith("color"):
            try:
                if v is not None and min(float(c) for c in v) < 0:
                    chk.report(prim, name, f"negative colour component in {tuple(float(c) for c in v)}")
            except (TypeError, ValueError):
                pass
        elif sid in PREVIEW_IDS and name in _UNIT_RANGE:
            x = _number(v)
            if x is not None and not 0.0 <= x <= 1.0:
                chk.report(prim, name, f"{x:g} is outside [0, 1]: clamped")
