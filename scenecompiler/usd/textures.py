"""UsdUVTexture -> model.Texture (docs/model.md §4, "Materials").

A material input (PhongSurface / UsdPreviewSurface ``inputs:diffuseColor``, PhongSurface
``inputs:ambientColor``) connected to a ``UsdUVTexture`` output becomes a :class:`Texture` when:

- the output is ``rgb`` or one channel ``r``, ``g``, ``b``, ``a`` (one channel: broadcast to RGB);
- ``inputs:st`` is connected to a ``UsdPrimvarReader_float2`` (its ``inputs:varname``, string or
  token, interface connections followed, names the texture-coordinate primvar);
- ``inputs:file`` resolves (USD's asset resolver; a texture packaged in a ``.usdz`` is copied out
  of the package into a per-user cache directory) to an image Pillow reads with 8 bits per
  channel (L, LA, RGB, RGBA, palette) or 16-bit greyscale.

Otherwise the input keeps its constant fallback (the texture's authored ``inputs:fallback``, else
the input's own value) with a note.  A file that does not resolve at all is an error naming the
texture prim and ``inputs:file`` (a typo there would otherwise render silently untextured).

Parameters (UsdUVTexture spec): ``wrapS`` / ``wrapT`` repeat | clamp | mirror | black |
useMetadata (the default; no wrap metadata is read from PNG/JPEG, so it is 'black', what Hydra
Storm shows: OpenGL's clamp-to-border), ``scale`` / ``bias`` (float4, value = texel * scale + bias),
``sourceColorSpace`` auto | raw | sRGB ('auto': sRGB for 8-bit images, raw for 16-bit ones).
Mitsuba's bitmap has one wrap mode for both axes ('black' is clamp plus a border texel): when wrapS
and wrapT need different Mitsuba modes, wrapT takes wrapS's mode, noted as an approximation.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from typing import Any, Optional

import numpy as np
from pxr import Ar, UsdShade

from ..util.fsutil import write_bytes_atomically
from ..model import Texture
from .context import ReadContext

_OUTPUT_CHANNELS = {"rgb": "rgb", "r": "r", "g": "g", "b": "b", "a": "a"}
_WRAPS = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror", "black": "black", "useMetadata": "black"}
_MITSUBA_WRAP = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror", "black": "clamp"}
#: Pillow modes the reader accepts (8 bits per channel, or 16-bit greyscale)
#: What the notes of a texture that is not used say replaces it (materials._input: the same order).
_FALLBACK_USED = "the texture's inputs:fallback, else the input's own value or default, is used"
IMAGE_MODES = ("L", "LA", "RGB", "RGBA", "P", "PA", "I;16", "I;16B", "I;16L", "1")


def _value(ctx: ReadContext, shader: UsdShade.Shader, name: str, default: Any) -> Any:
    """``inputs:name`` of ``shader`` with interface connections followed (a shader connection: default)."""
    inp = shader.GetInput(name)
    if not inp:
        return default
    if inp.HasConnectedSource():
        for attr in inp.GetValueProducingAttributes():
            if UsdShade.Input.IsInput(attr):
                v = attr.Get(ctx.time)
                return default if v is None else v
            ctx.ignore(shader.GetPrim(), f"inputs:{name} connection",
                       f"connected to {attr.GetPath()} (not modelled); its own value or the default is used")
            break
    attr = inp.GetAttr()
    if attr.HasAuthoredValue():
        v = attr.Get(ctx.time)
        if v is not None:
            return v
    return default


def _primvar_name(ctx: ReadContext, tex: UsdShade.Shader) -> Optional[str]:
    """The varname of the UsdPrimvarReader_float2 feeding ``inputs:st`` (None: not connected so)."""
    inp = tex.GetInput("st")
    if not inp or not inp.HasConnectedSource():
        return None
    for attr in inp.GetValueProducingAttributes():
        if UsdShade.Input.IsInput(attr):
            return None
        reader = UsdShade.Shader(attr.GetPrim())
        if reader and str(reader.GetShaderId() or "") == "UsdPrimvarReader_float2":
            v = _value(ctx, reader, "varname", None)
            return str(v) if v else None
    return None


def _cache_dir() -> str:
    d = os.path.join(tempfile.gettempdir(), f"scenecompiler-usdz-{os.getuid() if hasattr(os, 'getuid') else 0}")
    os.makedirs(d, exist_ok=True)
    return d


def _extract_packaged(resolved: str) -> Optional[str]:
    """Copy a package-relative asset (``/a/b.usdz[tex.png]``) to the cache; its path (None: unreadable)."""
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        return None
    data = bytes(asset.GetBuffer())
    inner = resolved.rsplit("[", 1)[-1].rstrip("]")
    digest = hashlib.sha1(resolved.encode() + data).hexdigest()[:16]
    target = os.path.join(_cache_dir(), f"{digest}-{os.path.basename(inner)}")
    if not os.path.exists(target):
        write_bytes_atomically(target, data)
    return target


def image_info(path: str) -> tuple[Optional[str], Optional[str]]:
    """(Pillow mode, None) for a readable image, else (None, why)."""
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow is a dependency
        return None, "Pillow is not installed"
    try:
        with Image.open(path) as im:
            mode = im.mode
    except Exception as e:  # Pillow raises several types for unknown formats
        return None, f"not an image Pillow reads ({type(e).__name__})"
    if mode not in IMAGE_MODES:
        return None, f"image mode {mode!r} is not supported (8-bit L/LA/RGB/RGBA/P or 16-bit greyscale)"
    return mode, None


def texture_input(ctx: ReadContext, shader: UsdShade.Shader, name: str) -> Optional[Texture]:
    """The Texture feeding ``inputs:name`` of ``shader``, or None (then the caller's fallback is used)."""
    inp = shader.GetInput(name)
    if not inp or not inp.HasConnectedSource():
        return None
    src = None
    for attr in inp.GetValueProducingAttributes():
        if not UsdShade.Input.IsInput(attr):
            src = attr
        break
    if src is None:
        return None
    tex = UsdShade.Shader(src.GetPrim())
    if not tex or str(tex.GetShaderId() or "") != "UsdUVTexture":
        return None
    tprim = tex.GetPrim()
    out = src.GetBaseName()
    sprim = shader.GetPrim()
    where = f"inputs:{name} <- {src.GetPath()}"
    if out not in _OUTPUT_CHANNELS:
        ctx.ignore(sprim, where, f"UsdUVTexture output {out!r} is not modelled; " + _FALLBACK_USED)
        return None
    key = ("texture", str(tprim.GetPath()), out)
    if key in ctx.cache:
        return ctx.cache[key]
    result = _read_texture(ctx, tex, out, sprim, where)
    ctx.cache[key] = result
    return result


def _read_texture(ctx: ReadContext, tex: UsdShade.Shader, out: str, sprim, where: str) -> Optional[Texture]:
    tprim = tex.GetPrim()
    var = _primvar_name(ctx, tex)
    if var is None:  # without texture coordinates the image cannot be placed (checked before the file)
        ctx.ignore(sprim, where, "the texture's inputs:st is not connected to a UsdPrimvarReader_float2; "
                   + _FALLBACK_USED)
        return None
    fv = _value(ctx, tex, "file", None)
    if fv is None or not getattr(fv, "path", ""):
        ctx.ignore(sprim, where, "the UsdUVTexture has no inputs:file; " + _FALLBACK_USED)
        return None
    # A missing texture does not stop a render (as in any renderer): warned about, listed by --explain,
    # and the input's fallback is used.
    resolved = str(fv.resolvedPath or "")
    if not resolved:
        ctx.ignore(tprim, "inputs:file", f"texture file @{fv.path}@ not found (the asset resolver cannot "
                   "resolve it); " + _FALLBACK_USED)
        return None
    if "[" in resolved and resolved.endswith("]"):  # inside a usdz package
        path = _extract_packaged(resolved)
        if path is None:
            ctx.ignore(tprim, "inputs:file", f"texture @{fv.path}@ cannot be read from its package {resolved}; "
                       + _FALLBACK_USED)
            return None
    else:
        path = os.path.abspath(resolved)
    if not os.path.isfile(path):
        ctx.ignore(tprim, "inputs:file", f"texture file @{fv.path}@ not found ({path}); " + _FALLBACK_USED)
        return None
    mode, why = image_info(path)
    if mode is None:
        ctx.ignore(tprim, "inputs:file", f"{os.path.basename(path)}: {why}; " + _FALLBACK_USED)
        return None
    wraps = []
    for wn in ("wrapS", "wrapT"):
        w = str(_value(ctx, tex, wn, "useMetadata"))
        if w not in _WRAPS:
            raise ctx.error(f"{wn} must be repeat, clamp, mirror, black or useMetadata, got {w!r}", tprim,
                            f"inputs:{wn}")
        wraps.append(_WRAPS[w])
    if _MITSUBA_WRAP[wraps[0]] != _MITSUBA_WRAP[wraps[1]]:
        ctx.approximate(tprim, "inputs:wrapT", f"wrapT {wraps[1]!r} read as wrapS {wraps[0]!r} (Mitsuba's bitmap "
                        "has one wrap mode for both axes)")
        wraps[1] = wraps[0]
    vec4 = {}
    for pn, dflt in (("scale", (1.0, 1.0, 1.0, 1.0)), ("bias", (0.0, 0.0, 0.0, 0.0))):
        v = _value(ctx, tex, pn, dflt)
        ctx.check_finite(v, tprim, f"inputs:{pn}")
        try:
            t = tuple(float(str(np.float32(x))) for x in v)  # the authored decimal, not its float32 widening
        except TypeError:
            raise ctx.error(f"expected a float4, got {v!r}", tprim, f"inputs:{pn}") from None
        if len(t) != 4:
            raise ctx.error(f"expected a float4, got {len(t)} values", tprim, f"inputs:{pn}")
        vec4[pn] = t
    cs = str(_value(ctx, tex, "sourceColorSpace", "auto"))
    if cs not in ("auto", "raw", "sRGB"):
        raise ctx.error(f"sourceColorSpace must be auto, raw or sRGB, got {cs!r}", tprim, "inputs:sourceColorSpace")
    if cs == "auto":
        cs = "raw" if mode.startswith("I;16") else "sRGB"
    return Texture(file=path, wrap_s=wraps[0], wrap_t=wraps[1], scale=vec4["scale"], bias=vec4["bias"],
                   color_space=cs, channel=_OUTPUT_CHANNELS[out], primvar=var)  # type: ignore[arg-type]
