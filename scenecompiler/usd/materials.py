"""UsdShade materials -> model.Material (docs/model.md §4, "Materials").

Binding: ``UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial("full")`` (direct
and collection bindings, inherited from ancestors, binding strength) for the
"full" purpose, a final render's: ``material:binding:full`` where authored, else
the all-purpose ``material:binding`` (UsdShade's own fallback).  The material's universal surface output
(``Material.ComputeSurfaceSource()``) picks the shader:

``PhongSurface`` (``info:id = "PhongSurface"``), used as given:
    ka = ambientColor (default: kd), kd = diffuseColor (0.5), ks =
    specularColor (0), n = shininess (32, must be >= 0), e = emissiveColor (0),
    lobe = lobe ("phong" | "blinn").

``UsdPreviewSurface`` (UsdPreviewSurface spec defaults: diffuseColor 0.18,
specularColor 0, useSpecularWorkflow 0, metallic 0, roughness 0.5, ior 1.5):
    specular workflow (useSpecularWorkflow = 1): kd = diffuseColor, ks = specularColor;
    metalness workflow: F0 = ((ior - 1) / (ior + 1))^2, ks = lerp(F0, diffuseColor, metallic),
    kd = diffuseColor * (1 - metallic);
    n = 2 / roughness^4 - 2 with roughness clamped to [1e-3, 1] and n to [0, 1e6];
    e = emissiveColor; ka = kd; lobe = "phong": docs/model.md §4 maps a
    UsdPreviewSurface "to Phong", and a Phong material's default lobe is the
    R.E one.  (2/alpha^2 - 2, alpha = roughness^2, is the Blinn-Phong
    exponent matching a microfacet lobe (Walter et al. 2007); we keep the
    contract's formula and lobe so every implementation of docs/model.md agrees.)  opacity, clearcoat, normal maps, displacement: ignored
    with a note when authored.

A ``UsdUVTexture`` feeding ``diffuseColor`` (and PhongSurface ``ambientColor``;
ka follows kd's texture when ambientColor is not authored) becomes
``Material.kd_texture`` / ``ka_texture`` (:mod:`.textures`); kd / ka keep the
constant below, used where the texture cannot be (no texcoords, not a mesh).
Any other input connected to another shader (a texture, a primvar reader) is noted
in :attr:`Scene.ignored` and replaced by the UsdUVTexture's authored
``inputs:fallback``, else the input's own authored value, else the default
above (emissiveColor from a texture: 0, since a constant stand-in for an
emission map would make the whole surface glow).  A diffuseColor read by a
``UsdPrimvarReader_*`` of ``displayColor`` takes each prim's displayColor.
``ND_UsdPreviewSurface_surfaceshader`` (MaterialX's node of the same
shader, same inputs) reads as UsdPreviewSurface, listed as an approximation;
other MaterialX / OpenPBR surfaces fall back to displayColor with a note.  Connections to the material's interface inputs are
followed (``GetValueProducingAttributes``).

No bound material, or a surface shader we do not know: the prim's
``primvars:displayColor`` as kd (and ka) -- a constant primvar directly,
other interpolations averaged with a note -- else the PhongSurface defaults.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Optional

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from ..model import DEFAULT_MATERIAL, Material, rgb
from .context import ReadContext, widen
from .textures import texture_input

PREVIEW_DEFAULTS = {
    "diffuseColor": (0.18, 0.18, 0.18), "specularColor": (0.0, 0.0, 0.0), "emissiveColor": (0.0, 0.0, 0.0),
    "useSpecularWorkflow": 0, "metallic": 0.0, "roughness": 0.5, "ior": 1.5,
}
PHONG_DEFAULTS = {
    "diffuseColor": (0.5, 0.5, 0.5), "specularColor": (0.0, 0.0, 0.0), "emissiveColor": (0.0, 0.0, 0.0),
    "shininess": 32.0, "lobe": "phong",
}
MAX_EXPONENT = 1e6
MIN_ROUGHNESS = 1e-3


def material_for(ctx: ReadContext, prim: Usd.Prim) -> Material:
    """The Material a gprim renders with (bound material, else displayColor, else defaults)."""
    mat_prim = bound_material(prim)
    if mat_prim is not None:
        m = material_from_prim(ctx, mat_prim)
        if m is not None:
            if ctx.cache.get(("kd_primvar", str(mat_prim.GetPath()))) == "displayColor":
                dc = display_color_material(ctx, prim)
                if dc is not DEFAULT_MATERIAL:  # the reader's primvar exists on this prim: it is kd (and ka)
                    return replace(m, name=f"{m.name}|displayColor", ka=dc.kd, kd=dc.kd)
            return m
    return display_color_material(ctx, prim)


def bound_material(prim: Usd.Prim) -> Optional[Usd.Prim]:
    # the "full" purpose (a final render): material:binding:full, else the all-purpose binding
    mat, _rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.full)
    if mat and mat.GetPrim().IsValid():
        return mat.GetPrim()
    return None


def subset_materials(ctx: ReadContext, prim: Usd.Prim) -> list[tuple[str, np.ndarray, Material]]:
    """GeomSubsets of the materialBind family with a bound material: (subset path, face indices, material)."""
    api = UsdShade.MaterialBindingAPI(prim)
    out = []
    for sub in api.GetMaterialBindSubsets():
        mat_prim = bound_material(sub.GetPrim())
        if mat_prim is None:
            continue
        m = material_from_prim(ctx, mat_prim)
        if m is None:
            continue
        faces = np.asarray(ctx.get(sub.GetPrim(), sub.GetIndicesAttr()) or [], dtype=np.int64)
        out.append((str(sub.GetPath()), faces, m))
    return out


def material_from_prim(ctx: ReadContext, mat_prim: Usd.Prim) -> Optional[Material]:
    """Material from a UsdShade.Material prim (cached by path); None when its shader is unknown."""
    key = ("material", str(mat_prim.GetPath()))
    if key in ctx.cache:
        return ctx.cache[key]
    material = UsdShade.Material(mat_prim)
    shader, _name, _type = material.ComputeSurfaceSource()
    result: Optional[Material] = None
    if not shader:
        ctx.ignore(mat_prim, "material", "no surface shader connected to outputs:surface; displayColor used")
    else:
        sid = shader.GetShaderId() or ""
        if sid == "PhongSurface":
            result = _phong(ctx, shader, str(mat_prim.GetPath()))
        elif sid in ("UsdPreviewSurface", "ND_UsdPreviewSurface_surfaceshader"):
            result = _preview(ctx, shader, str(mat_prim.GetPath()))
            if sid != "UsdPreviewSurface":
                ctx.approximate(shader.GetPrim(), "shader", f"{sid} read as UsdPreviewSurface (same inputs)")
            if primvar_reader(shader, "diffuseColor") == "displayColor":
                ctx.cache[("kd_primvar", str(mat_prim.GetPath()))] = "displayColor"
        elif sid in PBR_NODES:
            result = _pbr_surface(ctx, shader, str(mat_prim.GetPath()), PBR_NODES[sid])
            ctx.approximate(shader.GetPrim(), "shader", f"{sid} mapped to Phong by the UsdPreviewSurface metalness "
                            "rule (base colour, metalness, specular IOR/colour/roughness, emission); other lobes "
                            "ignored")
        else:
            ctx.ignore(shader.GetPrim(), "shader", f"unsupported surface shader {sid!r}; displayColor used")
    ctx.cache[key] = result
    return result


_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3, "x": 0, "y": 1, "z": 2, "w": 3}


def _texture_fallback(ctx: ReadContext, src: Usd.Attribute) -> Any:
    """The authored ``inputs:fallback`` of the UsdUVTexture whose output ``src`` is, in that output's shape.

    None when ``src`` is not a UsdUVTexture output or the texture authors no fallback (its schema
    default (0, 0, 0, 1) would turn every textured surface black: we keep the input's own value).
    """
    tex = UsdShade.Shader(src.GetPrim())
    if not tex or tex.GetShaderId() != "UsdUVTexture":
        return None
    fb = src.GetPrim().GetAttribute("inputs:fallback")
    if not fb or not fb.HasAuthoredValue():
        return None
    v = fb.Get(ctx.time)
    ctx.check_finite(v, src.GetPrim(), "inputs:fallback")
    v = [float(str(np.float32(x))) for x in v]
    out = src.GetBaseName() if hasattr(src, "GetBaseName") else src.GetName().split(":")[-1]
    if out in _CHANNELS:
        return v[_CHANNELS[out]]
    return tuple((v + [1.0] * 4)[:3]) if out in ("rgb", "xyz") else None


def primvar_reader(shader: UsdShade.Shader, name: str) -> Optional[str]:
    """The primvar name when ``inputs:name`` is connected to a UsdPrimvarReader_* (else None)."""
    inp = shader.GetInput(name)
    if not inp or not inp.HasConnectedSource():
        return None
    for attr in inp.GetValueProducingAttributes():
        if UsdShade.Input.IsInput(attr):
            return None
        src = UsdShade.Shader(attr.GetPrim())
        if src and str(src.GetShaderId() or "").startswith("UsdPrimvarReader_"):
            vn = src.GetInput("varname")
            v = vn.Get() if vn else None
            return str(v) if v else None
    return None


def _input(ctx: ReadContext, shader: UsdShade.Shader, name: str, default: Any, *,
           connected_default: Any = None, textured: bool = False) -> Any:
    """Resolved value of ``inputs:name``: interface connections followed, textures noted and skipped.

    An input connected to a shader output (texture, primvar reader, node graph) uses, in order: the
    UsdUVTexture's authored ``inputs:fallback``; ``connected_default`` when given; the input's own
    authored value; ``default``.  ``textured``: the connection is modelled (a :class:`Texture`), so it
    is not noted; the value returned is the constant used where the texture cannot be.
    """
    inp = shader.GetInput(name)
    if not inp:
        return default
    sprim = shader.GetPrim()
    attr_name = "inputs:" + name
    if inp.HasConnectedSource():
        for attr in inp.GetValueProducingAttributes():
            if UsdShade.Input.IsInput(attr):
                v = attr.Get(ctx.time)
                if v is not None:
                    ctx.check_finite(v, attr.GetPrim(), attr.GetName())
                    return widen(v, attr)
            else:  # an output of another shader: a texture or primvar reader
                fb = _texture_fallback(ctx, attr)
                used = ("the texture's inputs:fallback" if fb is not None else
                        "the default" if connected_default is not None else "the input's own value or the default")
                if not textured:
                    ctx.ignore(sprim, f"{attr_name} connection",
                               f"connected to {attr.GetPath()} (this shader network is not modelled); "
                               f"{used} is used")
                if fb is not None:
                    return fb
                if connected_default is not None:
                    return connected_default
                break
    v = inp.GetAttr().Get(ctx.time) if inp.GetAttr().HasAuthoredValue() else None
    if v is None:
        return default
    ctx.check_finite(v, sprim, attr_name)
    return widen(v, inp.GetAttr())


def _color(ctx, shader, name, default, **kw) -> tuple[float, float, float]:
    v = _input(ctx, shader, name, default, **kw)
    try:
        return rgb(v)
    except (TypeError, ValueError):
        raise ctx.error(f"expected a colour, got {v!r}", shader.GetPrim(), "inputs:" + name) from None


def _float(ctx, shader, name, default, **kw) -> float:
    v = _input(ctx, shader, name, default, **kw)
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ctx.error(f"expected a number, got {v!r}", shader.GetPrim(), "inputs:" + name) from None


def _phong(ctx: ReadContext, shader: UsdShade.Shader, name: str) -> Material:
    kd_tex = texture_input(ctx, shader, "diffuseColor")
    kd = _color(ctx, shader, "diffuseColor", PHONG_DEFAULTS["diffuseColor"], textured=kd_tex is not None)
    ka_inp = shader.GetInput("ambientColor")
    ka_authored = bool(ka_inp) and (ka_inp.HasConnectedSource() or ka_inp.GetAttr().HasAuthoredValue())
    ka_tex = texture_input(ctx, shader, "ambientColor") if ka_authored else kd_tex  # ka defaults to kd
    ka = _color(ctx, shader, "ambientColor", kd, textured=ka_tex is not None)
    ks = _color(ctx, shader, "specularColor", PHONG_DEFAULTS["specularColor"])
    n = _float(ctx, shader, "shininess", PHONG_DEFAULTS["shininess"])
    if n < 0.0:
        raise ctx.error(f"shininess (the exponent n) must be >= 0, got {n:g}", shader.GetPrim(), "inputs:shininess")
    e = _color(ctx, shader, "emissiveColor", PHONG_DEFAULTS["emissiveColor"])
    lobe = str(_input(ctx, shader, "lobe", "phong"))
    if lobe not in ("phong", "blinn"):
        raise ctx.error(f"lobe must be 'phong' or 'blinn', got {lobe!r}", shader.GetPrim(), "inputs:lobe")
    return Material(name=name, ka=ka, kd=kd, ks=ks, exponent=n, emission=e, lobe=lobe,  # type: ignore[arg-type]
                    kd_texture=kd_tex, ka_texture=ka_tex)


def preview_exponent(roughness: float) -> float:
    """n = 2 / roughness^4 - 2, roughness clamped to [1e-3, 1], n clamped to [0, 1e6]."""
    r = min(max(roughness, MIN_ROUGHNESS), 1.0)
    return float(min(max(2.0 / r ** 4 - 2.0, 0.0), MAX_EXPONENT))


def _preview(ctx: ReadContext, shader: UsdShade.Shader, name: str) -> Material:
    sprim = shader.GetPrim()
    kd_tex = texture_input(ctx, shader, "diffuseColor")
    # a texture, or a primvar reader of displayColor (each prim's own colour: material_for), is modelled
    modelled = kd_tex is not None or primvar_reader(shader, "diffuseColor") == "displayColor"
    diffuse = np.array(_color(ctx, shader, "diffuseColor", PREVIEW_DEFAULTS["diffuseColor"], textured=modelled))
    rough = _float(ctx, shader, "roughness", PREVIEW_DEFAULTS["roughness"])
    if rough < 0.0:
        raise ctx.error(f"roughness must be >= 0, got {rough:g}", sprim, "inputs:roughness")
    spec_wf = int(_float(ctx, shader, "useSpecularWorkflow", PREVIEW_DEFAULTS["useSpecularWorkflow"]))
    if spec_wf:
        kd = diffuse
        ks = np.array(_color(ctx, shader, "specularColor", PREVIEW_DEFAULTS["specularColor"]))
    else:
        ior = _float(ctx, shader, "ior", PREVIEW_DEFAULTS["ior"])
        if ior <= 0.0:
            raise ctx.error(f"ior must be > 0, got {ior:g}", sprim, "inputs:ior")
        metallic = min(max(_float(ctx, shader, "metallic", PREVIEW_DEFAULTS["metallic"]), 0.0), 1.0)
        f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
        ks = (1.0 - metallic) * f0 + metallic * diffuse
        kd = diffuse * (1.0 - metallic)
        if kd_tex is not None and metallic > 0.0:
            # kd = texture * (1 - metallic) is folded into the texture's scale and bias (exact); the
            # metal's ks = lerp(F0, texture, metallic) would need a second texture: constant instead.
            k = 1.0 - metallic
            kd_tex = replace(kd_tex, scale=tuple(c * k for c in kd_tex.scale[:3]) + kd_tex.scale[3:],
                             bias=tuple(c * k for c in kd_tex.bias[:3]) + kd_tex.bias[3:])
            ctx.approximate(sprim, "UsdPreviewSurface inputs:metallic with a diffuseColor texture",
                            "kd = texture * (1 - metallic); ks uses the constant diffuseColor fallback, not the texture")
    # A texture-driven emission is mostly dark texels: a constant stand-in (the input's own value, often
    # (1, 1, 1) as a multiplier) would make the whole surface glow, so a textured emission falls back to 0.
    e = _color(ctx, shader, "emissiveColor", PREVIEW_DEFAULTS["emissiveColor"],
               connected_default=PREVIEW_DEFAULTS["emissiveColor"])
    for extra, neutral in (("opacity", 1.0), ("clearcoat", 0.0), ("normal", None), ("displacement", 0.0),
                           ("occlusion", 1.0), ("opacityThreshold", 0.0)):
        inp = shader.GetInput(extra)
        if inp and (inp.HasConnectedSource() or (inp.GetAttr().HasAuthoredValue()
                                                  and neutral is not None and inp.Get(ctx.time) != neutral)):
            ctx.ignore(sprim, f"UsdPreviewSurface inputs:{extra}", "not part of the Phong model", warn=False)
    kd_t, ks_t = rgb(kd), rgb(ks)
    return Material(name=name, ka=kd_t, kd=kd_t, ks=ks_t, exponent=preview_exponent(rough), emission=e, lobe="phong",
                    kd_texture=kd_tex, ka_texture=kd_tex)


# MaterialX physically based surfaces, by input name and default (Autodesk Standard Surface 1.0.1 and
# OpenPBR Surface 1.0 as MaterialX's ND_ nodes declare them).
PBR_NODES: dict[str, dict[str, tuple[str, Any]]] = {
    "ND_standard_surface_surfaceshader": {
        "weight": ("base", 1.0), "color": ("base_color", (0.8, 0.8, 0.8)), "metalness": ("metalness", 0.0),
        "spec_weight": ("specular", 1.0), "spec_color": ("specular_color", (1.0, 1.0, 1.0)),
        "roughness": ("specular_roughness", 0.2), "ior": ("specular_IOR", 1.5),
        "emission": ("emission", 0.0), "emission_color": ("emission_color", (1.0, 1.0, 1.0))},
    "ND_open_pbr_surface_surfaceshader": {
        "weight": ("base_weight", 1.0), "color": ("base_color", (0.8, 0.8, 0.8)),
        "metalness": ("base_metalness", 0.0), "spec_weight": ("specular_weight", 1.0),
        "spec_color": ("specular_color", (1.0, 1.0, 1.0)), "roughness": ("specular_roughness", 0.3),
        "ior": ("specular_ior", 1.5), "emission": ("emission_luminance", 0.0),
        "emission_color": ("emission_color", (1.0, 1.0, 1.0))},
}


def _pbr_surface(ctx: ReadContext, shader: UsdShade.Shader, name: str, names: dict) -> Material:
    """Standard Surface / OpenPBR -> Phong, the UsdPreviewSurface metalness rule (docs/model.md §4):

    albedo = weight * color; F0 = spec_weight * spec_color * ((ior - 1)/(ior + 1))^2;
    ks = (1 - metalness) * F0 + metalness * albedo; kd = ka = albedo * (1 - metalness);
    n = 2/roughness^4 - 2 (clamped as for UsdPreviewSurface); e = emission * emission_color.
    """
    sprim = shader.GetPrim()
    f = lambda key: _float(ctx, shader, names[key][0], names[key][1])  # noqa: E731
    c = lambda key: np.array(_color(ctx, shader, names[key][0], names[key][1]))  # noqa: E731
    albedo = f("weight") * c("color")
    metal = min(max(f("metalness"), 0.0), 1.0)
    ior = f("ior")
    if ior <= 0.0:
        raise ctx.error(f"IOR must be > 0, got {ior:g}", sprim, "inputs:" + names["ior"][0])
    rough = f("roughness")
    if rough < 0.0:
        raise ctx.error(f"roughness must be >= 0, got {rough:g}", sprim, "inputs:" + names["roughness"][0])
    f0 = f("spec_weight") * c("spec_color") * ((ior - 1.0) / (ior + 1.0)) ** 2
    ks = (1.0 - metal) * f0 + metal * albedo
    kd = albedo * (1.0 - metal)
    e = f("emission") * c("emission_color")
    kd_t = rgb(kd)
    return Material(name=name, ka=kd_t, kd=kd_t, ks=rgb(ks), exponent=preview_exponent(rough), emission=rgb(e),
                    lobe="phong")


def display_color_material(ctx: ReadContext, prim: Usd.Prim) -> Material:
    """kd = ka = primvars:displayColor (constant, or averaged with a note), else DEFAULT_MATERIAL.

    The prim's own displayColor, else a constant one inherited from an ancestor (UsdGeom's primvar
    inheritance, ``FindPrimvarWithInheritance``: an Xform's displayColor colours the gprims below it)."""
    gp = UsdGeom.Gprim(prim)
    if not gp:
        return DEFAULT_MATERIAL
    pv = gp.GetDisplayColorPrimvar()
    if not pv or not pv.HasAuthoredValue():
        pv = UsdGeom.PrimvarsAPI(prim).FindPrimvarWithInheritance("displayColor")
    if not pv or not pv.HasAuthoredValue():
        return DEFAULT_MATERIAL
    vals = pv.ComputeFlattened(ctx.time)
    if vals is None or len(vals) == 0:
        return DEFAULT_MATERIAL
    a = np.asarray(vals, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(a)):
        raise ctx.error("displayColor contains NaN or Inf", prim, "primvars:displayColor")
    interp = pv.GetInterpolation()
    if interp == UsdGeom.Tokens.constant or a.shape[0] == 1:
        c = [float(str(np.float32(x))) for x in a[0]]  # the authored decimal, not its float32 widening
    else:
        c = a.mean(axis=0)
        ctx.ignore(prim, "primvars:displayColor", f"{interp} displayColor averaged to one colour", warn=False)
    kd = rgb(c)
    return Material(name=f"displayColor:{prim.GetPath()}", ka=kd, kd=kd)
