"""UsdRender.Settings and the Phong light model (docs/model.md §4, "Light model").

Render settings prim: the stage's ``renderSettingsPrimPath`` metadata when
authored (``UsdRender.Settings.GetStageRenderSettings``), else the first
RenderSettings prim in traversal order.  From it:

- ``resolution`` (int2) when authored (USD's 2048x1080 fallback is *not*
  used: an unauthored resolution falls through to our default),
- the first RenderProduct of ``products``: its authored resolution and
  camera override the settings' own (UsdRender's rule),
- the ``camera`` relationship (first target; a target that is not a camera
  prim is a SceneError naming the relationship),
- the framing (docs/model.md §6 "Camera"): ``aspectRatioConformPolicy``
  (fallback expandAperture), ``pixelAspectRatio`` (1), ``dataWindowNDC``
  ((0, 0, 1, 1)) and ``disableDepthOfField`` (false), each from the first
  RenderProduct when it authors it, else from the settings prim, else the
  schema fallback (a RenderProduct is a RenderSettingsBase: its own values
  are the ones in force for its image).  A policy outside the schema's
  allowedTokens, a pixelAspectRatio <= 0 and a data window with
  xmin >= xmax or ymin >= ymax are SceneErrors naming the attribute.

Light model, each key looked up in this order (the first authored wins):
the render settings prim, the stage's default prim (or its only root prim),
then the root layer's ``customLayerData`` (keys ``"phong:localViewer"`` ...
or a nested dictionary ``{"phong": {"localViewer": ...}}``):

| attribute | type | default |
|---|---|---|
| phong:localViewer | bool | true |
| phong:twoSided | bool | false |
| phong:shadows | bool | false |
| phong:clamp | bool | true |
| phong:mode | token classic / physical | classic |
| phong:background | color3f (extra: pixels whose ray hits nothing) | (0, 0, 0) |

Arguments of :func:`scenecompiler.usd.read_stage` win over all of these.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from pxr import Usd, UsdGeom, UsdRender

from ..model import rgb
from .context import ReadContext

BOOL_KEYS = {"localViewer": True, "twoSided": False, "shadows": False, "clamp": True}
MODES = ("classic", "physical")
CONFORM_POLICIES = ("expandAperture", "cropAperture", "adjustApertureWidth", "adjustApertureHeight",
                    "adjustPixelAspectRatio")


@dataclass(frozen=True)
class Framing:
    """The UsdRender values that frame the camera (docs/model.md §6 "Camera"), with the prim each
    came from (None: the schema fallback)."""

    conform_policy: str = "expandAperture"
    pixel_aspect: float = 1.0
    data_window: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    disable_dof: bool = False
    source: Optional[str] = None  # the prim authoring dataWindowNDC, else the policy, else pixelAspectRatio


@dataclass
class RenderSettings:
    prim: Optional[Usd.Prim]
    resolution: Optional[tuple[int, int]]
    camera_path: Optional[str]
    local_viewer: bool
    two_sided: bool
    shadows: bool
    clamp: bool
    mode: str
    background: tuple[float, float, float]
    framing: Framing = Framing()


def find_settings_prim(stage: Usd.Stage, found: list[Usd.Prim]) -> Optional[Usd.Prim]:
    s = UsdRender.Settings.GetStageRenderSettings(stage)
    if s and s.GetPrim().IsValid():
        return s.GetPrim()
    return found[0] if found else None


def _root_prim(stage: Usd.Stage) -> Optional[Usd.Prim]:
    p = stage.GetDefaultPrim()
    if p and p.IsValid():
        return p
    roots = list(stage.GetPseudoRoot().GetChildren())
    return roots[0] if len(roots) == 1 else None


def read_settings(ctx: ReadContext, found: list[Usd.Prim]) -> RenderSettings:
    sprim = find_settings_prim(ctx.stage, found)
    resolution = None
    camera_path = None
    framing = Framing()
    if sprim is not None:
        rs = UsdRender.Settings(sprim)
        ra = rs.GetResolutionAttr()
        if ra.HasAuthoredValue():
            res = ctx.get(sprim, ra)
            w, h = int(res[0]), int(res[1])
            if w <= 0 or h <= 0:
                raise ctx.error(f"resolution must be positive, got ({w}, {h})", sprim, "resolution")
            resolution = (w, h)
        targets = rs.GetCameraRel().GetForwardedTargets()
        if targets:
            camera_path = str(targets[0])
            cp = ctx.stage.GetPrimAtPath(targets[0])
            if not cp or not cp.IsA(UsdGeom.Camera):
                raise ctx.error(f"camera {camera_path} {'is not a camera' if cp else 'does not exist'}",
                                sprim, "camera")
        # UsdRender: a RenderProduct's own authored resolution / camera override the settings' (the first
        # product is the image we make).
        products = rs.GetProductsRel().GetForwardedTargets() if rs.GetProductsRel() else []
        if products:
            pprim = ctx.stage.GetPrimAtPath(products[0])
            if pprim and pprim.IsA(UsdRender.Product):
                prod = UsdRender.Product(pprim)
                pra = prod.GetResolutionAttr()
                if pra.HasAuthoredValue():
                    res = ctx.get(pprim, pra)
                    w, h = int(res[0]), int(res[1])
                    if w <= 0 or h <= 0:
                        raise ctx.error(f"resolution must be positive, got ({w}, {h})", pprim, "resolution")
                    resolution = (w, h)
                ptargets = prod.GetCameraRel().GetForwardedTargets()
                if ptargets:
                    cp = ctx.stage.GetPrimAtPath(ptargets[0])
                    if not cp or not cp.IsA(UsdGeom.Camera):
                        raise ctx.error(f"camera {ptargets[0]} {'is not a camera' if cp else 'does not exist'}",
                                        pprim, "camera")
                    camera_path = str(ptargets[0])
                if len(products) > 1:
                    ctx.ignore(sprim, "products", f"{len(products)} render products: the first, "
                               f"{products[0]}, is rendered", warn=False)
        framing = read_framing(ctx, sprim, pprim if products else None)

    sources = [p for p in (sprim, _root_prim(ctx.stage)) if p is not None]
    layer_data = dict(ctx.stage.GetRootLayer().customLayerData or {})

    def lookup(key: str) -> tuple[Any, Optional[Usd.Prim], str]:
        name = "phong:" + key
        for p in sources:
            a = p.GetAttribute(name)
            if a and a.HasAuthoredValue():
                return ctx.get(p, a), p, name
        if name in layer_data:
            return layer_data[name], None, name
        nested = layer_data.get("phong")
        if isinstance(nested, dict) and key in nested:
            return nested[key], None, name
        return None, None, name

    values: dict[str, Any] = {}
    for key, default in BOOL_KEYS.items():
        v, p, name = lookup(key)
        if v is None:
            values[key] = default
        elif isinstance(v, bool) or (isinstance(v, int) and v in (0, 1)):
            values[key] = bool(v)
        else:
            raise ctx.error(f"expected a bool, got {v!r}", p if p is not None else "/", name)
    v, p, name = lookup("mode")
    mode = "classic" if v is None else str(v)
    if mode not in MODES:
        raise ctx.error(f"mode must be 'classic' or 'physical', got {mode!r}", p if p is not None else "/", name)
    v, p, name = lookup("background")
    try:
        background = (0.0, 0.0, 0.0) if v is None else rgb(v)
    except (TypeError, ValueError):
        raise ctx.error(f"expected a colour, got {v!r}", p if p is not None else "/", name) from None
    ctx.check_finite(background, p if p is not None else "/", name)
    return RenderSettings(prim=sprim, resolution=resolution, camera_path=camera_path,
                          local_viewer=values["localViewer"], two_sided=values["twoSided"],
                          shadows=values["shadows"], clamp=values["clamp"], mode=mode, background=background,
                          framing=framing)


def read_framing(ctx: ReadContext, sprim: Usd.Prim, pprim: Optional[Usd.Prim]) -> Framing:
    """aspectRatioConformPolicy, pixelAspectRatio, dataWindowNDC and disableDepthOfField in force:
    the RenderProduct's authored value, else the settings prim's, else the schema fallback."""
    prims = [p for p in (pprim, sprim) if p is not None and p.IsValid() and p.IsA(UsdRender.SettingsBase)]

    def value(name: str) -> tuple[Any, Optional[Usd.Prim]]:
        for p in prims:
            a = p.GetAttribute(name)
            if a and a.HasAuthoredValue():
                return ctx.get(p, a), p
        a = sprim.GetAttribute(name)
        return (ctx.get(sprim, a) if a else None), None

    policy, p_pol = value("aspectRatioConformPolicy")
    policy = "expandAperture" if policy is None else str(policy)
    if policy not in CONFORM_POLICIES:
        raise ctx.error(f"aspectRatioConformPolicy must be one of {', '.join(CONFORM_POLICIES)}, got {policy!r}",
                        p_pol if p_pol is not None else sprim, "aspectRatioConformPolicy")
    par, p_par = value("pixelAspectRatio")
    par = 1.0 if par is None else float(par)
    if not par > 0:
        raise ctx.error(f"pixelAspectRatio must be > 0, got {par:g}", p_par if p_par is not None else sprim,
                        "pixelAspectRatio")
    dw, p_dw = value("dataWindowNDC")
    dw = (0.0, 0.0, 1.0, 1.0) if dw is None else tuple(float(v) for v in dw)
    if not (dw[0] < dw[2] and dw[1] < dw[3]):
        raise ctx.error(f"dataWindowNDC (xmin, ymin, xmax, ymax) must have xmin < xmax and ymin < ymax, got {dw}",
                        p_dw if p_dw is not None else sprim, "dataWindowNDC")
    dof, _ = value("disableDepthOfField")
    used = [p for p in (p_dw, p_pol, p_par) if p is not None]  # the data window's prim first: its errors name it
    return Framing(conform_policy=policy, pixel_aspect=par, data_window=dw,  # type: ignore[arg-type]
                   disable_dof=bool(dof), source=str(used[0].GetPath()) if used else None)
