"""The reading context of one stage: :class:`ReadContext`, shared by every reader of ``usd/``.

- **Attributes by name.**  :meth:`ReadContext.get` with a name resolves as USD does (the
  authored value, else a legacy name's, else the schema fallback) from one fetch of the prim's
  authored attributes, shared by the checks and the light reader, with fallbacks held per prim
  definition: the same values as asking USD attribute by attribute, with a fraction of the Python
  calls for thousands of lights (tests/usd/test_usd_lights.py compares the two).
- **Values.**  NaN and Inf are refused with one line naming file, prim and attribute; float32
  scalars and colours are widened to the decimal the author typed (:func:`widen`).
- **Transforms.**  :meth:`ReadContext.world` in metres (``metersPerUnit``, :mod:`.stage`).
- **Notes.**  Unsupported features and approximations, warned once per cause (:mod:`.notices`).

Matrices handed to the other modules are numpy float64 4x4 in the
column-vector convention (``p_world = M @ [x, y, z, 1]``), i.e. the transpose
of USD's row-vector ``Gf.Matrix4d``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Optional

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom

from ..util.errors import SceneError
from ..model import Ignored
from .messages import usd_message
from .notices import warning_lines


def gf_to_np(m: Gf.Matrix4d) -> np.ndarray:
    """USD row-vector matrix -> numpy column-vector 4x4 (the transpose)."""
    return np.array(m, dtype=np.float64).reshape(4, 4).T


@dataclass
class ReadContext:
    """State shared while walking one stage (one per :func:`read_stage` call)."""

    stage: Usd.Stage
    file: str
    time: Usd.TimeCode
    mpu: float
    up: str
    xf_cache: UsdGeom.XformCache = field(init=False)
    ignored: list[Ignored] = field(default_factory=list)
    approximations: list[Ignored] = field(default_factory=list)
    cache: dict[Any, Any] = field(default_factory=dict)
    pending: list[tuple[Ignored, Optional[Hashable]]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.xf_cache = UsdGeom.XformCache(self.time)
        self._seen: set[Ignored] = set()
        self._names_prim: Any = None
        self._names: frozenset[str] = frozenset()
        self._records: dict[Any, _Authored] = {}
        self._rec_prim: Any = None
        self._rec: Optional[_Authored] = None
        self._fallbacks: dict[tuple, Any] = {}
        self._float_types: dict[tuple, Any] = {}
        self._unit = np.diag([self.mpu, self.mpu, self.mpu, 1.0])

    # -- errors and notes -------------------------------------------------
    def error(self, message: str, prim: Any = None, attribute: Optional[str] = None) -> SceneError:
        return SceneError(message, file=self.file, prim=_path_str(prim), attribute=attribute)

    def ignore(self, prim: Any, feature: str, reason: str, *, warn: bool = True, emits: bool = False,
               cause: Optional[Hashable] = None) -> None:
        """Record an unsupported feature in Scene.ignored and, with ``warn``, hold it for the warning of
        its cause (``cause``: notes sharing one are one warning line, :mod:`.notices`; default: the
        same feature and reason); ``emits``: it is a light source that emits
        (:class:`scenecompiler.model.Ignored`)."""
        p = _path_str(prim) or "/"
        entry = Ignored(p, feature, reason, emits)
        if entry in self._seen:  # a prototype's note is made once, not once per instance
            return
        self._seen.add(entry)
        self.ignored.append(entry)
        if warn:
            self.pending.append((entry, cause))

    def warn_pending(self) -> None:
        """Warn once per cause of the notes held by :meth:`ignore` (:func:`.notices.warning_lines`)."""
        for line in warning_lines(self.file, self.pending):
            warnings.warn(line, stacklevel=3)
        self.pending.clear()

    def approximate(self, prim: Any, feature: str, reason: str) -> None:
        entry = Ignored(_path_str(prim) or "/", feature, reason)
        if entry not in self._seen:
            self._seen.add(entry)
            self.approximations.append(entry)

    # -- transforms -------------------------------------------------------
    def world(self, prim: Usd.Prim) -> np.ndarray:
        """The prim's local-to-world matrix in metres (column-vector convention)."""
        try:
            m = gf_to_np(self.xf_cache.GetLocalToWorldTransform(prim))
        except Tf.ErrorException as e:  # an xformOp whose value does not fit its op (a path, a string)
            raise self.error(f"invalid transform: {usd_message(e).replace(' Returning identity matrix.', '')}", prim,
                             _bad_op(prim)) from None
        self.check_matrix(m, prim)
        return self._unit @ m

    def relative(self, prim: Usd.Prim, ancestor: Usd.Prim) -> np.ndarray:
        """prim-to-ancestor matrix (scene units; the ancestor's own xform excluded)."""
        try:
            m, _ = self.xf_cache.ComputeRelativeTransform(prim, ancestor)
        except Tf.ErrorException as e:
            raise self.error(f"invalid transform: {usd_message(e).replace(' Returning identity matrix.', '')}", prim,
                             _bad_op(prim)) from None
        m = gf_to_np(m)
        self.check_matrix(m, prim)
        return m

    @property
    def unit(self) -> np.ndarray:
        return self._unit

    def check_matrix(self, m: np.ndarray, prim: Usd.Prim) -> None:
        if not np.isfinite(m).all():
            raise self.error("transform contains NaN or Inf", prim, _xform_attr(prim))

    # -- attributes -------------------------------------------------------
    def get(self, prim: Usd.Prim, attr: Any, *, legacy: Optional[str] = None, time: Optional[Usd.TimeCode] = None):
        """Value of ``attr`` (a Usd.Attribute or a name) at the context time, NaN/Inf checked.

        ``legacy``: an older un-prefixed name (UsdLux before 21 wrote ``intensity``
        instead of ``inputs:intensity``), used when the new attribute is not authored.
        Returns None when neither is present and the schema gives no fallback.
        """
        if isinstance(attr, str) and time is None:
            return self._get_named(prim, attr, legacy)
        t = self.time if time is None else time
        if isinstance(attr, str):
            attr = prim.GetAttribute(attr)
        use = attr
        if legacy is not None and (not attr or not attr.HasAuthoredValue()) and self.has_opinion(prim, legacy):
            old = prim.GetAttribute(legacy)
            if old and old.HasAuthoredValue():
                use = old
        if not use:
            return None
        return self._convert(prim, use, self._read(prim, use, t))

    def _get_named(self, prim: Usd.Prim, name: str, legacy: Optional[str]):
        """:meth:`get` by name at the context time, from the prim's :class:`_Authored` record: a
        light's reader asks about a dozen names, and each USD call from Python costs microseconds
        (``GetAttribute``, ``HasAuthoredValue``, ``Get``: most of a light's read time with thousands
        of lights).  The same resolution as :meth:`get` with attribute objects: the attribute's
        authored value; else the legacy name's authored value; else the schema's fallback (held per
        prim definition, which the prim type and its applied schemas decide) or None."""
        rec = self._authored(prim)
        a = rec.attrs.get(name)
        # the legacy name only where it is authored and the new one has no authored value (absent,
        # blocked, or only metadata or a connection authored); HasAuthoredValue asked only then
        if legacy is not None and legacy in rec.attrs and (a is None or not a.HasAuthoredValue()):
            b = rec.attrs[legacy]
            if b.HasAuthoredValue():
                a, name = b, legacy
        if a is not None:  # its value, or what USD resolves for it (the fallback, or None where blocked)
            v = rec.value(self, prim, name, a)
            return self._convert(prim, a, v, self._float32(rec, prim, name, a, v))
        key = (rec.definition(prim), name)
        hit = self._fallbacks.get(key, _MISSING)
        if hit is _MISSING:
            fa = prim.GetAttribute(name)
            hit = self._convert(prim, fa, self._read(prim, fa, self.time)) if fa else None
            if hit is None or isinstance(hit, (bool, int, float, str, tuple)):
                self._fallbacks[key] = hit
        return hit

    def _float32(self, rec: "_Authored", prim: Usd.Prim, name: str, a: Usd.Attribute, v: Any) -> Optional[bool]:
        """Whether the scalar ``v`` read from ``a`` is a float32 value (to widen), None for other values.
        A schema attribute's type is its definition's, whatever a layer authored, so it is held per
        prim definition; another attribute's is asked of USD."""
        if type(v) is not float:
            return None
        key = (rec.definition(prim), name)
        hit = self._float_types.get(key)
        if hit is None:  # first asked: held when the definition decides (True, False), else _ASK
            hit = self._float_types[key] = (a.GetTypeName().type == _FLOAT_T) if \
                prim.GetPrimDefinition().GetAttributeDefinition(name) else _ASK
        return (a.GetTypeName().type == _FLOAT_T) if hit is _ASK else hit

    def _read(self, prim: Usd.Prim, use: Usd.Attribute, t: Usd.TimeCode):
        try:
            return use.Get(t)
        except Tf.ErrorException as e:  # pragma: no cover - malformed value types
            raise self.error(f"cannot read value: {' '.join(str(e).split())[:200]}", prim, use.GetName()) from None

    def _convert(self, prim: Usd.Prim, use: Usd.Attribute, value: Any, float32: Optional[bool] = None):
        """A value USD returned for ``use``: NaN/Inf checked, float32 scalars and vectors widened to the
        decimal the author typed (:func:`widen`).  ``float32``: whether a scalar is a float32 value, when
        the caller knows (else ``use``'s type decides)."""
        if type(value) is float:  # the common scalar: check_finite and widen, inlined
            if not math.isfinite(value):
                raise self.error(f"value must be finite (no NaN or Inf), got {value}", prim, use.GetName())
            if float32 is None:
                float32 = use.GetTypeName().type == _FLOAT_T
            return _shortest32(value) if float32 else value
        if type(value) is bool or value is None:
            return value
        if isinstance(value, _VEC_F):
            # float32/half vectors (colours): read through numpy, not element by element (indexing a
            # Gf vector from Python costs ~8 us per element: most of a light's read time)
            out = tuple(_shortest32(x) for x in np.asarray(value, dtype=np.float32).tolist())
            if not all(map(math.isfinite, out)):
                raise self.error("value contains NaN or Inf", prim, use.GetName())
            return out
        if isinstance(value, (str, Sdf.Path, Sdf.AssetPath)) and str(use.GetTypeName()) not in _TEXT_TYPES:
            # a schema attribute authored with a text or path value (checks.py replaces it where it can edit
            # the stage; instance proxies and non-light prims it does not): one line, not a crash in the reader
            shown = str(value.path if isinstance(value, Sdf.AssetPath) else value)[:40]
            raise self.error(f"expected {use.GetTypeName()}, got {type(value).__name__} {shown!r}", prim,
                             use.GetName())
        self.check_finite(value, prim, use.GetName())
        return widen(value, use)

    def has_opinion_prefix(self, prim: Usd.Prim, prefix: str) -> bool:
        """Whether some layer authors a property of ``prim`` whose name starts with ``prefix``."""
        return any(n.startswith(prefix) for n in self._authored_names(prim))

    def has_opinion(self, prim: Usd.Prim, name: str) -> bool:
        """Whether some layer authors an opinion on property ``name`` of ``prim`` (a value, a block, a
        connection): a cheap pre-filter before ``GetAttribute(name).HasAuthoredValue()``, which still
        decides.  The prim's authored names are fetched once for consecutive questions about one prim
        (the readers ask a light about a dozen names, most of them absent: legacy names, optional
        phong:* colours), not once per name."""
        return name in self._authored_names(prim)

    def _authored_names(self, prim: Usd.Prim) -> frozenset[str]:
        """The names of ``prim``'s authored properties, fetched once for consecutive questions about it."""
        if prim is not self._names_prim:
            self._names_prim = prim  # held, so the identity test cannot match a new object at a reused id
            self._names = frozenset(prim.GetAuthoredPropertyNames())
        return self._names

    def _authored(self, prim: Usd.Prim) -> "_Authored":
        if prim is self._rec_prim:  # the reader's consecutive questions about one prim
            return self._rec
        key = prim.GetPath()
        rec = self._records.get(key)
        if rec is None:
            rec = self._records[key] = _Authored({a.GetName(): a for a in prim.GetAuthoredAttributes()})
        self._rec_prim, self._rec = prim, rec  # held, so the identity test cannot match a reused id
        return rec

    def attributes(self, prim: Usd.Prim) -> dict[str, Usd.Attribute]:
        """The prim's authored attributes by name (``GetAuthoredAttributes``: a value, a block, a
        connection or metadata authored in some layer), fetched once per prim and context: the checks
        (:mod:`.checks`) and the light reader both ask for a light's attributes.  :meth:`forget` drops
        a prim's record after an edit."""
        return self._authored(prim).attrs

    def value(self, prim: Usd.Prim, name: str):
        """The raw value USD returns for the authored attribute ``name`` at the context time (held for
        the reader after the checks asked), or None when ``name`` is not authored on ``prim``."""
        rec = self._authored(prim)
        a = rec.attrs.get(name)
        return None if a is None else rec.value(self, prim, name, a)

    def forget(self, prim: Usd.Prim) -> None:
        """Drop what is held for ``prim`` (after the session layer was edited there)."""
        self._records.pop(prim.GetPath(), None)
        self._rec_prim = self._rec = None

    def authored_attribute(self, prim: Usd.Prim, name: str) -> Optional[Usd.Attribute]:
        """The attribute ``name`` when it has an authored value (a default or time samples, not a block),
        else None."""
        a = self._authored(prim).attrs.get(name)
        return a if a is not None and a.HasAuthoredValue() else None

    def authored_value(self, prim: Usd.Prim, name: str):
        """The raw value of the attribute ``name`` where it has an authored value (:meth:`value`, held),
        else None (absent, blocked, or only metadata authored)."""
        return None if self.authored_attribute(prim, name) is None else self.value(prim, name)

    def authored(self, prim: Usd.Prim, attr: Any, *, legacy: Optional[str] = None) -> bool:
        if isinstance(attr, str):
            return self.authored_attribute(prim, attr) is not None or (
                legacy is not None and self.authored_attribute(prim, legacy) is not None)
        if attr and attr.HasAuthoredValue():
            return True
        if legacy is not None and self.has_opinion(prim, legacy):
            old = prim.GetAttribute(legacy)
            return bool(old) and old.HasAuthoredValue()
        return False

    def check_finite(self, value: Any, prim: Any, attribute: Optional[str]) -> None:
        if value is None or isinstance(value, (str, bool, Sdf.AssetPath)) or isinstance(value, type(Tf.Type)):
            return
        if isinstance(value, (int, float)):
            if not math.isfinite(value):
                raise self.error(f"value must be finite (no NaN or Inf), got {value}", prim, attribute)
            return
        try:
            a = np.asarray(value)
        except Exception:
            return
        if a.dtype.kind in "fc" and a.size and not np.all(np.isfinite(a)):
            raise self.error("value contains NaN or Inf", prim, attribute)


_FLOAT_T = Sdf.ValueTypeNames.Float.type
_TEXT_TYPES = ("string", "token", "asset", "")
_VEC_F = (Gf.Vec2f, Gf.Vec3f, Gf.Vec4f, Gf.Vec2h, Gf.Vec3h, Gf.Vec4h)
#: sentinels: a value not read yet (or no fallback held); a type USD is asked for per attribute
_MISSING, _ASK = object(), object()


class _Authored:
    """One prim's authored attributes by name, the raw values read so far (at the context time) and its
    prim definition's key (type name, applied schemas), for :meth:`ReadContext.get` by name."""

    __slots__ = ("attrs", "raw", "key")

    def __init__(self, attrs: dict) -> None:
        self.attrs, self.raw, self.key = attrs, {}, None

    def value(self, ctx: "ReadContext", prim: Usd.Prim, name: str, a: Usd.Attribute):
        v = self.raw.get(name, _MISSING)
        if v is _MISSING:
            v = self.raw[name] = ctx._read(prim, a, ctx.time)
        return v

    def definition(self, prim: Usd.Prim) -> tuple:
        if self.key is None:
            self.key = (str(prim.GetTypeName()), tuple(prim.GetAppliedSchemas()))
        return self.key


_SHORTEST: dict[float, float] = {}


def _shortest(x: float) -> float:
    """The float64 nearest to the shortest decimal that round-trips the float32 ``x`` (0.2f -> 0.2)."""
    return float(str(np.float32(x)))


def _shortest32(x: float) -> float:
    """:func:`_shortest` of a value that is already a float32 (a Python float holding one), memoised:
    thousands of lights repeat the same few values (intensity 1, a radius, a cone angle)."""
    if x == 0.0 or math.isnan(x):
        return _shortest(x)  # -0.0 and 0.0 are one dict key, NaN none: not memoised
    y = _SHORTEST.get(x)
    if y is None:
        if len(_SHORTEST) > 1 << 16:
            _SHORTEST.clear()
        y = _SHORTEST[x] = _shortest(x)
    return y


def widen(value: Any, attr: Optional[Usd.Attribute] = None) -> Any:
    """Scalar float32 values (colours, intensities) as the decimal the author typed, not 0.2000000029.

    Arrays (points, normals) are left alone: they go through numpy as they are.
    """
    if isinstance(value, _VEC_F):
        return tuple(_shortest32(v) for v in np.asarray(value, dtype=np.float32).tolist())
    if isinstance(value, float) and attr is not None and attr.GetTypeName().type == _FLOAT_T:
        return _shortest32(value)
    return value


def _path_str(prim: Any) -> Optional[str]:
    if prim is None:
        return None
    if isinstance(prim, str):
        return prim
    if isinstance(prim, Sdf.Path):
        return str(prim)
    try:
        return str(prim.GetPath())
    except Exception:
        return str(prim)


def _first_op(prim: Usd.Prim, bad: Callable[[UsdGeom.XformOp], bool]) -> str:
    """The first xformOp, walking up from ``prim``, for which ``bad(op)`` holds: its name (with the
    ancestor's path when it is not on ``prim``), else ``xformOpOrder``."""
    p = prim
    while p and not p.IsPseudoRoot():
        xf = UsdGeom.Xformable(p)
        if xf:
            for op in xf.GetOrderedXformOps():
                if bad(op):
                    return op.GetName() if p == prim else f"{p.GetPath()}.{op.GetName()}"
        p = p.GetParent()
    return "xformOpOrder"


def _bad_op(prim: Usd.Prim) -> str:
    """Name the first xformOp (walking up) whose value USD cannot turn into a matrix."""
    def bad(op: UsdGeom.XformOp) -> bool:
        try:
            op.GetOpTransform(Usd.TimeCode.EarliestTime())
        except Tf.ErrorException:
            return True
        return False
    return _first_op(prim, bad)


def _xform_attr(prim: Usd.Prim) -> str:
    """Name the first xformOp holding NaN/Inf (walking up), for the error line."""
    def bad(op: UsdGeom.XformOp) -> bool:
        try:
            v = np.asarray(op.Get(Usd.TimeCode.EarliestTime()), dtype=np.float64)
        except Exception:  # a value that is not numbers: not this check's case
            return False
        return bool(v.size) and not bool(np.all(np.isfinite(v)))
    return _first_op(prim, bad)
