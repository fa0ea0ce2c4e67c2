"""The interactive image viewer of a report section: self-contained HTML, inline JS and CSS, no network.

- :func:`probe_arrays` -- the float32 images a viewer embeds (render, reference, every term) and the
  worst pixels, downsampled when an image has more than :data:`MAX_PROBE_PIXELS` pixels.
- :func:`values_npz` / :func:`read_values` -- those arrays as the ``values`` file the image writer
  (:mod:`scenecompiler.report.images`) puts under ``images/``, and read back for a page.
- :func:`viewer_html` -- one viewer: render, reference, error and term panels with synchronised zoom
  (wheel) and pan (drag), an A/B flip (button or key ``f``), an exposure control, a pixel probe that
  shows every image's value at the pointer, the worst pixels listed with x and y (click: probe
  there), and the error on a fixed scale tied to the tolerance.
- :data:`VIEWER_JS`, :data:`VIEWER_CSS` -- the script and style, included once per page by
  :func:`scenecompiler.report.html.page`-built pages that hold a viewer.

Values are embedded as base64 little-endian float32 arrays (H, W, 3), exact up to
:data:`MAX_PROBE_PIXELS` pixels per image; a larger image is embedded every ``stride``-th pixel in x and
y (the viewer says so and its probe reports full-resolution x, y of the embedded pixels).

The error panel is e = |render - reference| / max(1, |reference|) (max over channels: the
tolerance's scale, docs/model.md §5, absolute up to 1 and relative above) divided by the tolerance,
on one fixed logarithmic scale: black below 1e-3 tol, dark blue to cyan up to tol, yellow to red above it (up to
1e3 tol), so a PASS far inside the tolerance reads black, never a self-scaled red floor
(docs/model.md §5 defines the tolerance).

A physical image with extended sources has a Monte Carlo part, judged statistically (docs/model.md
§5, :mod:`scenecompiler.validation.statistics`), not by tol: its row shows that part's render (the K-pass
mean) and reference, and a z panel, z = |render - reference| / sqrt(se^2 + err^2) per pixel and
channel (:func:`scenecompiler.validation.statistics.pixel_z`, the statistic rule (a) compares with t_crit), on a
fixed linear scale 0 .. 2 t_crit (cyan at t_crit: the per-pixel threshold), silhouette pixels (left
out of the check) grey; the probe adds the part's value, reference, standard error, reference error
and z (``data-mc-excluded`` on ``.probe`` is 1 on a silhouette), a second list ranks the compared
pixels by z, and the z canvas carries ``data-over`` (compared pixels with max-channel z > t_crit)
and ``data-excluded``.  The probe's results are also written into the DOM
(``.probe`` with ``data-x``, ``data-y``, and one ``tr[data-key]`` per image with ``data-values``; each
error canvas carries ``data-over``, its count of pixels over the tolerance),
and ``report.html#probe=x,y`` probes pixel (x, y) on load (``&zoom=z``, ``&ev=e``, ``&flip`` set the
zoom about it, the exposure and the flip; the viewer's ``data-view`` says zoom, x, y, EV), which the
browser tests read.
"""
from __future__ import annotations

import base64
import html
import io
import json
from typing import Any, Mapping, Optional

import numpy as np

__all__ = ["MAX_PROBE_PIXELS", "WORST_COUNT", "probe_arrays", "values_npz", "read_values", "viewer_html",
           "VIEWER_JS", "VIEWER_CSS"]

#: Pixels per embedded image above which it is downsampled (256 x 256: 768 KiB of float32 per image).
MAX_PROBE_PIXELS = 256 * 256
#: Worst pixels listed per viewer.
WORST_COUNT = 10


def _stride(h: int, w: int) -> int:
    s = 1
    while (h // s) * (w // s) > MAX_PROBE_PIXELS:
        s += 1
    return s


def probe_arrays(render: np.ndarray, reference: np.ndarray,
                 terms: Optional[Mapping[str, tuple[np.ndarray, np.ndarray]]] = None,
                 mc: Optional[Mapping[str, Any]] = None) -> dict[str, np.ndarray]:
    """name -> float32 (h, w, 3) for ``render``, ``reference`` and ``term:<part>:render|reference``,
    every ``stride``-th pixel (:data:`MAX_PROBE_PIXELS`); ``stride`` and ``worst`` ((k, 4): x, y,
    max-channel |render - reference| and max-channel e = |render - reference| / max(1, |reference|) of
    the :data:`WORST_COUNT` full-resolution pixels of largest e, the tolerance's scale).

    ``mc``: the Monte Carlo part of a physical image (docs/model.md §5), a mapping with ``render``
    (the K-pass mean), ``stderr``, ``reference``, ``reference_error``, ``z`` (H, W, 3:
    :func:`scenecompiler.validation.statistics.pixel_z`), ``mask`` (H, W: the pixels the check compares;
    False on silhouettes) and the floats ``t_crit``, ``dof``, ``pixel_alpha``; embedded as
    ``mc:<name>`` (``mc:mask`` uint8), with ``mc:worst`` ((k, 4): x, y, max-channel z, max-channel
    |render - reference| of the :data:`WORST_COUNT` compared pixels of largest z) and ``mc:params``
    (t_crit, dof, pixel_alpha)."""
    render = np.asarray(render)
    h, w = render.shape[:2]
    s = _stride(h, w)
    out: dict[str, np.ndarray] = {}

    def put(name: str, a: np.ndarray) -> None:
        out[name] = np.ascontiguousarray(np.asarray(a, np.float32)[::s, ::s, :3])

    put("render", render)
    put("reference", reference)
    for t, (r, ref) in (terms or {}).items():
        put(f"term:{t}:render", r)
        put(f"term:{t}:reference", ref)
    ref64 = np.asarray(reference, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.abs(render.astype(np.float64) - ref64)
        e = d / np.maximum(1.0, np.abs(ref64))
    err = np.where(np.isfinite(d.max(axis=-1)), d.max(axis=-1), np.inf)
    scaled = np.where(np.isfinite(e.max(axis=-1)), e.max(axis=-1), np.inf)
    k = min(WORST_COUNT, scaled.size)
    flat = np.argsort(-scaled, axis=None, kind="stable")[:k]
    ys, xs = np.unravel_index(flat, scaled.shape)
    out["worst"] = np.stack([xs, ys, err[ys, xs], scaled[ys, xs]], axis=-1).astype(np.float64)
    out["stride"] = np.array([s, w, h], np.int64)
    if mc is not None:
        for name in ("render", "reference", "stderr", "reference_error", "z"):
            put(f"mc:{name}", mc[name])
        mask = np.asarray(mc["mask"], bool)
        out["mc:mask"] = np.ascontiguousarray(mask[::s, ::s].astype(np.uint8))
        z = np.asarray(mc["z"], np.float64).max(axis=-1)
        z = np.where(np.isnan(z), np.inf, z)
        dmax = np.abs(np.asarray(mc["render"], np.float64) - np.asarray(mc["reference"], np.float64)).max(axis=-1)
        ys, xs = np.nonzero(mask)          # the ranking covers the compared pixels only (as the rule does)
        order = np.argsort(-z[ys, xs], kind="stable")[:WORST_COUNT]
        ys, xs = ys[order], xs[order]
        out["mc:worst"] = np.stack([xs, ys, z[ys, xs], dmax[ys, xs]], axis=-1).astype(np.float64).reshape(-1, 4)
        out["mc:params"] = np.array([mc["t_crit"], mc["dof"], mc["pixel_alpha"]], np.float64)
    return out


def values_npz(arrays: Mapping[str, np.ndarray]) -> bytes:
    """The arrays of :func:`probe_arrays` as the bytes of an ``.npz`` file."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k.replace(":", "__"): v for k, v in arrays.items()})
    return buf.getvalue()


def read_values(path: str) -> dict[str, np.ndarray]:
    """The arrays :func:`values_npz` wrote."""
    with np.load(path) as z:
        return {k.replace("__", ":"): z[k] for k in z.files}


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, "<f4").tobytes()).decode()


_TERM_LABEL = {"deterministic": "deterministic part (delta lights, emission; judged by tol)", "emission": "emission e", "ambient": "ambient ka*A + \u03a3 ka*Ca", "diffuse": "diffuse \u03a3 Cd*kd*(L.N)",
               "specular": "specular \u03a3 Cs*ks*S"}


def viewer_html(values: Mapping[str, np.ndarray], tol: float, uid: str, exr: Optional[Mapping[str, str]] = None,
                labels: Optional[Mapping[str, str]] = None) -> str:
    """One viewer (a ``div.viewer``) for the arrays of :func:`probe_arrays`; ``exr``: label -> relative
    path of the linear EXR files, linked beside it; ``labels``: part -> its row label (e.g. a light's prim)."""
    labels = {**_TERM_LABEL, **(labels or {})}
    s, fw, fh = (int(v) for v in values["stride"])
    img = values["render"]
    h, w = img.shape[:2]
    images = [{"key": "render", "label": "render", "b64": _b64(values["render"])},
              {"key": "reference", "label": "float64 reference", "b64": _b64(values["reference"])}]
    rows = [["total", "render", "reference", "total"]]
    for k in values:
        if k.startswith("term:") and k.endswith(":render"):
            t = k.split(":")[1]
            images.append({"key": f"{t}.render", "label": f"{t} (render)", "b64": _b64(values[k])})
            images.append({"key": f"{t}.reference", "label": f"{t} (reference)",
                           "b64": _b64(values[f"term:{t}:reference"])})
            rows.append([labels.get(t, t), f"{t}.render", f"{t}.reference", t])
    # x, y, max |d|, max e (a values file written before e was kept: e = |d|)
    worst = [[int(r[0]), int(r[1]), float(r[2]), float(r[3] if len(r) > 3 else r[2])]
             for r in np.asarray(values["worst"], np.float64)]
    data = {"w": w, "h": h, "stride": s, "full_w": fw, "full_h": fh, "tol": float(tol), "images": images,
            "rows": rows, "worst": worst}
    mc_note = mc_side = ""
    if "mc:z" in values:
        t_crit, dof, alpha = (float(v) for v in values["mc:params"])
        for k, label in (("render", "Monte Carlo render (K-pass mean)"), ("reference", "float64 reference"),
                         ("stderr", "standard error of the render"),
                         ("reference_error", "reference error (quadrature)"),
                         ("z", "z = |d| / √(se² + err²)")):
            images.append({"key": f"mc.{k}", "label": label, "b64": _b64(values[f"mc:{k}"])})
        mask = np.ascontiguousarray(values["mc:mask"], np.uint8)
        data["mc"] = {"t_crit": t_crit, "mask": base64.b64encode(mask.tobytes()).decode(),
                      "worst": [[int(x), int(y), _finite(z), float(e)] for x, y, z, e in np.asarray(values["mc:worst"])]}
        mc_note = (f'<p class="vnote">Monte Carlo part (extended sources, docs/model.md §5): judged on its own '
                   f"noise, not by tol. z panel: max over channels of z = |render &minus; reference| / "
                   f"√(se² + err²) (se: the render's standard error over its passes, err: the reference's "
                   f"quadrature error; floored at the tolerance where the noise is below it), fixed scale 0 .. "
                   f"2 t<sub>crit</sub>: {_z_legend(t_crit)}. A pixel with z &le; t<sub>crit</sub> = {t_crit:.3g} "
                   f"(Student t, {dof:.0f} dof) is explained by noise; noise alone puts {100 * alpha:.3g}% of the "
                   "pixels beyond it, and the check fails only when more exceed than the binomial bound under "
                   "Metrics allows.</p>")
        mc_side = ('<h4>Worst pixels, Monte Carlo part (by z)</h4><div class="mcworst"></div>')
    data["images"] = images
    note = (f"values embedded for every pixel ({fw}x{fh})" if s == 1 else
            f"image {fw}x{fh} is over {MAX_PROBE_PIXELS} pixels: embedded one pixel in {s} along x and y ({w}x{h}); "
            "the probe shows those pixels (full-resolution x, y), the EXRs have every pixel")
    links = " &middot; ".join(f'<a href="{html.escape(p)}">{html.escape(k)}</a>' for k, p in (exr or {}).items())
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return (f'<div class="viewer" id="{html.escape(uid)}">'
            '<div class="vctl"><label>exposure <input type="range" class="ev" min="-24" max="24" step="0.25" value="0">'
            ' <span class="evv">0</span> EV</label> <button type="button" class="flip">A/B flip (f)</button>'
            ' <label><input type="checkbox" class="autoflip"> auto flip</label>'
            ' <button type="button" class="reset">reset zoom</button>'
            ' <span class="hint">wheel: zoom &middot; drag: pan &middot; move: probe &middot; click: pin</span></div>'
            f'<p class="vnote">{html.escape(note)}. Error panels: max over channels of e = |render &minus; reference| '
            f'/ max(1, |reference|), the tolerance\'s scale, over tol (tol = {tol:.3g}), fixed log scale: {_legend()}</p>' + mc_note +
            '<div class="vgrid"></div><div class="vside"><h4>Probe</h4><div class="probe" data-x="" data-y="">'
            'move the pointer over an image</div><h4>Worst pixels' + (" (total, by e / tol)" if mc_side else "")
            + '</h4><div class="worst"></div>' + mc_side + '</div>'
            + (f"<p>linear EXR: {links}</p>" if links else "")
            + f'<script type="application/json" class="vdata">{payload}</script></div>')


def _finite(v: float) -> Optional[float]:
    """A float for strict JSON: None for inf / NaN (the viewer writes 'inf')."""
    v = float(v)
    return v if np.isfinite(v) else None


def _z_legend(t_crit: float) -> str:
    stops = [("0", "#000"), (f"{t_crit / 2:.3g}", "#0c3838"), (f"{t_crit:.3g} (= t<sub>crit</sub>)", "#30e0e0"),
             ("just over t<sub>crit</sub>", "#ffd000"), (f"&ge; {2 * t_crit:.3g}", "#ff0000"), ("silhouette, left out of the check", "#888"),
             ("NaN/Inf", "#ff00ff")]
    return " ".join(f'<span class="sw" style="background:{c}"></span>{t}' for t, c in stops)


def _legend() -> str:
    stops = [("&lt; 1e-3", "#000"), ("1e-2", "#0a2a6a"), ("1e-1", "#1060c0"), ("1 (= tol)", "#30e0e0"),
             ("10", "#ffd000"), ("&ge; 1e3", "#ff0000")]
    return " ".join(f'<span class="sw" style="background:{c}"></span>{t}' for t, c in stops)


VIEWER_CSS = """.viewer{border:1px solid #ddd;padding:.5em;margin:.5em 0;display:grid;grid-template-columns:auto 430px;gap:.5em}
.vctl,.vnote{grid-column:1/3;margin:0;font-size:13px}.vgrid{display:grid;grid-template-columns:repeat(4,auto);gap:4px;align-items:start;align-content:start}
.vgrid canvas{border:1px solid #999;cursor:crosshair;image-rendering:pixelated;background:#000}.vgrid .rl{font-size:12px;align-self:center}
.vgrid figure{margin:0}.vgrid figcaption{font-size:11px}.vside{font-size:12px;position:sticky;top:0;align-self:start}.vside table{font-size:12px}
.sw{display:inline-block;width:12px;height:12px;border:1px solid #888;margin:0 2px 0 8px;vertical-align:middle}
.hint{color:#777}.probe td,.worst td,.mcworst td{font-family:monospace}.worst tr,.mcworst tr{cursor:pointer}.mcx{color:#666}"""

VIEWER_JS = r"""
window.addEventListener("error",function(e){var b=document.body,o=b.getAttribute("data-js-errors")||"";
  b.setAttribute("data-js-errors",o+(o?" | ":"")+(e.message||"error"));});
(function(){
"use strict";
var SIZE=200;
function f32(b64){var s=atob(b64),u=new Uint8Array(s.length);for(var i=0;i<s.length;i++)u[i]=s.charCodeAt(i);return new Float32Array(u.buffer);}
function srgb(v){v=v<=0?0:v>=1?1:v;return v<=0.0031308?12.92*v:1.055*Math.pow(v,1/2.4)-0.055;}
function errColour(e){ // e = err / tol on a fixed log scale
  if(!(e>=1e-3))return e!==e||e===Infinity?[255,0,255]:[0,0,0];
  var l=Math.log10(e);
  if(l<=0){var t=(l+3)/3;return [Math.round(48*t*t),Math.round(224*t*t),Math.round(60+164*t)];}
  var u=Math.min(l/3,1);return [255,Math.round(208*(1-u)),0];}
function zColour(u){ // u = z / t_crit on a fixed linear scale: black 0, cyan 1 (= t_crit), yellow to red up to 2
  if(!(u<Infinity))return [255,0,255];if(u<=1)return [Math.round(48*u*u),Math.round(224*u*u),Math.round(224*u*u)];
  var v=Math.min(u-1,1);return [255,Math.round(208*(1-v)),0];}
function u8(b64){var s=atob(b64),u=new Uint8Array(s.length);for(var i=0;i<s.length;i++)u[i]=s.charCodeAt(i);return u;}
function fmt(v){return v===0?"0":Math.abs(v)>=1e5||Math.abs(v)<1e-3?v.toExponential(4):v.toPrecision(6);}
function Viewer(root){
  var d=JSON.parse(root.querySelector(".vdata").textContent),w=d.w,h=d.h,self=this;
  var img={};d.images.forEach(function(m){img[m.key]={label:m.label,v:f32(m.b64)};});
  var mc=d.mc||null,mk=mc?u8(mc.mask):null; // the Monte Carlo part: mk[i] = 1 where the statistical check compares
  var view={z:1,x:0,y:0},ev=0,flipB=false,pinned=null,cur=null;
  var panels=[];var grid=root.querySelector(".vgrid");
  function panel(kind,a,b,label){
    var fig=document.createElement("figure"),c=document.createElement("canvas"),cap=document.createElement("figcaption");
    var sc=w>=SIZE||h>=SIZE?SIZE/Math.max(w,h):Math.floor(SIZE/Math.max(w,h));c.width=Math.round(w*sc);c.height=Math.round(h*sc);
    cap.textContent=label;fig.appendChild(c);fig.appendChild(cap);grid.appendChild(fig);
    var off=document.createElement("canvas");off.width=w;off.height=h;
    var p={kind:kind,a:a,b:b,c:c,off:off,cap:cap,sc:sc};panels.push(p);hook(p);return p;}
  function fill(p){
    var ctx=p.off.getContext("2d"),id=ctx.createImageData(w,h),o=id.data,k=Math.pow(2,ev);
    if(p.kind==="err"){var A=img[p.a].v,B=img[p.b].v,over=0;
      for(var i=0;i<w*h;i++){var e=0;for(var c=0;c<3;c++){var x=Math.abs(A[3*i+c]-B[3*i+c])/Math.max(1,Math.abs(B[3*i+c]));if(!(x<=e))e=x;}
        if(!(e<=d.tol))over++;var col=errColour(e/d.tol);o[4*i]=col[0];o[4*i+1]=col[1];o[4*i+2]=col[2];o[4*i+3]=255;}
      p.c.setAttribute("data-over",over);p.c.setAttribute("data-key",p.a+"-"+p.b);}
    else if(p.kind==="z"){var Z=img["mc.z"].v,zo=0,ex=0;
      for(var n=0;n<w*h;n++){var z=0;for(var r=0;r<3;r++){var zz=Z[3*n+r];if(!(zz<=z))z=zz;}var cz;
        if(!mk[n]){ex++;cz=[136,136,136];}else{if(!(z<=mc.t_crit))zo++;cz=zColour(z/mc.t_crit);}
        o[4*n]=cz[0];o[4*n+1]=cz[1];o[4*n+2]=cz[2];o[4*n+3]=255;}
      p.c.setAttribute("data-over",zo);p.c.setAttribute("data-excluded",ex);p.c.setAttribute("data-key","mc.z");}
    else{var key=p.kind==="flip"?(flipB?p.b:p.a):p.a,V=img[key].v;
      for(var j=0;j<w*h;j++){for(var q=0;q<3;q++)o[4*j+q]=Math.round(255*srgb(V[3*j+q]*k));o[4*j+3]=255;}
      if(p.kind==="flip")p.cap.textContent="A/B flip: showing "+(flipB?"B = reference":"A = render");}
    ctx.putImageData(id,0,0);}
  function draw(p){var ctx=p.c.getContext("2d");ctx.setTransform(1,0,0,1,0,0);ctx.fillStyle="#000";ctx.fillRect(0,0,p.c.width,p.c.height);
    ctx.imageSmoothingEnabled=false;var s=p.sc*view.z;ctx.setTransform(s,0,0,s,-view.x*s,-view.y*s);ctx.drawImage(p.off,0,0);
    if(cur){ctx.setTransform(1,0,0,1,0,0);ctx.strokeStyle=pinned?"#ff00ff":"#ffffff";ctx.lineWidth=1; // the probed pixel, on every panel
      ctx.strokeRect(Math.round((cur[0]-view.x)*s)-1.5,Math.round((cur[1]-view.y)*s)-1.5,Math.max(s,1)+3,Math.max(s,1)+3);}}
  function redraw(refill){panels.forEach(function(p){if(refill===true||refill===p.kind)fill(p);draw(p);});}
  this.redrawAll=function(){redraw(true);};
  function toPix(p,ev_){var r=p.c.getBoundingClientRect();var s=p.sc*view.z;
    return [view.x+(ev_.clientX-r.left)/s,view.y+(ev_.clientY-r.top)/s];}
  function hook(p){var drag=null;
    p.c.addEventListener("wheel",function(e){e.preventDefault();var q=toPix(p,e),f=e.deltaY<0?1.25:0.8;
      var z=Math.min(64,Math.max(1,view.z*f));view.x=q[0]-(q[0]-view.x)*view.z/z;view.y=q[1]-(q[1]-view.y)*view.z/z;view.z=z;clampView();redraw(false);},{passive:false});
    p.c.addEventListener("mousedown",function(e){drag={x:e.clientX,y:e.clientY,vx:view.x,vy:view.y,moved:false};});
    window.addEventListener("mouseup",function(e){if(drag&&!drag.moved&&e.target===p.c){var q=toPix(p,e);pinned=[Math.floor(q[0]),Math.floor(q[1])];probe(pinned[0],pinned[1]);}drag=null;});
    p.c.addEventListener("mousemove",function(e){
      if(drag&&(e.buttons&1)){var s=p.sc*view.z,dx=e.clientX-drag.x,dy=e.clientY-drag.y;if(Math.abs(dx)+Math.abs(dy)>2)drag.moved=true;
        view.x=drag.vx-dx/s;view.y=drag.vy-dy/s;clampView();redraw(false);return;}
      if(pinned)return;var q=toPix(p,e);probe(Math.floor(q[0]),Math.floor(q[1]));});}
  function clampView(){var m=w-w/view.z,n=h-h/view.z;view.x=Math.min(Math.max(view.x,0),m);view.y=Math.min(Math.max(view.y,0),n);}
  function probe(px,py){if(px<0||py<0||px>=w||py>=h)return;var i=3*(py*w+px),pr=root.querySelector(".probe");
    cur=[px,py];redraw(false);
    var fx=px*d.stride,fy=py*d.stride;pr.setAttribute("data-x",fx);pr.setAttribute("data-y",fy);
    var t="<p>pixel x = "+fx+", y = "+fy+(d.stride>1?" (embedded pixel "+px+", "+py+")":"")+(pinned?" &mdash; pinned, click again to move":"")+"</p><table><tr><th>image</th><th>R</th><th>G</th><th>B</th></tr>";
    function row(key,label,v){t+='<tr data-key="'+key+'" data-values="'+v.join(",")+'"><td>'+label+"</td>"+v.map(function(x){return "<td>"+fmt(x)+"</td>";}).join("")+"</tr>";}
    d.rows.forEach(function(r){var A=img[r[1]].v,B=img[r[2]].v,a=[A[i],A[i+1],A[i+2]],b=[B[i],B[i+1],B[i+2]];
      row(r[1],img[r[1]].label,a);row(r[2],img[r[2]].label,b);row(r[1]+"-"+r[2],r[3]+": render \u2212 ref.",a.map(function(x,k){return x-b[k];}));});
    if(mc){var left=!mk[py*w+px];pr.setAttribute("data-mc-excluded",left?"1":"0");
      t+='<tr><th colspan="4">Monte Carlo part'+(left?' &mdash; <span class="mcx">silhouette: left out of the statistical check</span>':
        " (z &le; "+fmt(mc.t_crit)+": explained by noise)")+"</th></tr>";
      var g=function(k){var V=img[k].v;return [V[i],V[i+1],V[i+2]];},ma=g("mc.render"),mb=g("mc.reference");
      row("mc.render",img["mc.render"].label,ma);row("mc.reference",img["mc.reference"].label,mb);
      row("mc.render-mc.reference","render \u2212 ref.",ma.map(function(x,k){return x-mb[k];}));
      ["mc.stderr","mc.reference_error","mc.z"].forEach(function(k){row(k,img[k].label,g(k));});}
    pr.innerHTML=t+"</table>";pr.setAttribute("data-ready","1");}
  this.probeFull=function(fx,fy){probe(Math.floor(fx/d.stride),Math.floor(fy/d.stride));};
  // layout: a row per comparison (label, render, reference, error); the A/B flip beside the totals
  d.rows.forEach(function(r,k){var l=document.createElement("div");l.className="rl";l.textContent=r[0];grid.appendChild(l);
    panel("img",r[1],null,img[r[1]].label);panel("img",r[2],null,img[r[2]].label);panel("err",r[1],r[2],"error / tol");
    if(k===0){grid.style.gridTemplateColumns="auto repeat(4,auto)";panel("flip","render","reference","A/B flip");}
    else{grid.appendChild(document.createElement("div"));}});
  if(mc){var ml=document.createElement("div");ml.className="rl";ml.textContent="extended sources (Monte Carlo)";grid.appendChild(ml);
    panel("img","mc.render",null,img["mc.render"].label);panel("img","mc.reference",null,"reference (extended sources)");
    panel("z","mc.z",null,"z / t_crit (fixed scale; grey: left out)");grid.appendChild(document.createElement("div"));}
  var wl=root.querySelector(".worst"),wt="<table><tr><th>#</th><th>x</th><th>y</th><th>max |d|</th><th>e / tol</th></tr>";
  d.worst.forEach(function(p,k){wt+='<tr data-x="'+p[0]+'" data-y="'+p[1]+'"><td>'+(k+1)+"</td><td>"+p[0]+"</td><td>"+p[1]+"</td><td>"+fmt(p[2])+"</td><td>"+fmt(p[3]/d.tol)+"</td></tr>";});
  wl.innerHTML=wt+"</table>";
  var zl=root.querySelector(".mcworst");
  if(mc&&zl){var zt="<table><tr><th>#</th><th>x</th><th>y</th><th>z</th><th>/ t_crit</th><th>max |d|</th></tr>";
    mc.worst.forEach(function(p,k){var z=p[2]===null?Infinity:p[2];zt+='<tr data-x="'+p[0]+'" data-y="'+p[1]+'" data-z="'+z+'"><td>'+(k+1)+"</td><td>"+p[0]+"</td><td>"+p[1]+"</td><td>"+fmt(z)+"</td><td>"+fmt(z/mc.t_crit)+"</td><td>"+fmt(p[3])+"</td></tr>";});
    zl.innerHTML=zt+"</table>";}
  root.querySelectorAll(".worst tr[data-x], .mcworst tr[data-x]").forEach(function(tr){tr.addEventListener("click",function(){
    var x=Math.floor(+tr.getAttribute("data-x")/d.stride),y=Math.floor(+tr.getAttribute("data-y")/d.stride);pinned=[x,y];probe(x,y);});});
  var evIn=root.querySelector(".ev"),evv=root.querySelector(".evv");
  evIn.addEventListener("input",function(){ev=+evIn.value;evv.textContent=ev;redraw(true);});
  function flip(){flipB=!flipB;redraw("flip");}
  root.querySelector(".flip").addEventListener("click",flip);
  root.querySelector(".reset").addEventListener("click",function(){view={z:1,x:0,y:0};redraw(false);});
  var timer=null;root.querySelector(".autoflip").addEventListener("change",function(e){if(timer){clearInterval(timer);timer=null;}if(e.target.checked)timer=setInterval(flip,700);});
  this.flip=flip;
  this.setView=function(z,fx,fy,e){if(e!==null){ev=e;evIn.value=e;evv.textContent=e;}
    if(z){view.z=z;view.x=fx/d.stride-w/(2*z);view.y=fy/d.stride-h/(2*z);clampView();}
    root.setAttribute("data-view",[view.z,view.x,view.y,ev].join(","));};
  redraw(true);}
var viewers=[];
window.addEventListener("keydown",function(e){if(e.key==="f"&&viewers.length)viewers.forEach(function(v){v.flip();});});
document.querySelectorAll(".viewer").forEach(function(r){viewers.push(new Viewer(r));});
var m=/probe=(\d+),(\d+)/.exec(location.hash);
// the fragment sets the state a person would reach by hand (the browser tests use it):
// #probe=x,y&zoom=z&ev=e&flip  (zoom centred on the probed pixel)
var hz=/zoom=([\d.]+)/.exec(location.hash),he=/ev=(-?[\d.]+)/.exec(location.hash);
viewers.forEach(function(v){if(hz||he)v.setView(hz?+hz[1]:0,m?+m[1]:0,m?+m[2]:0,he?+he[1]:null);
  if(/flip/.test(location.hash))v.flip();if(he||hz)v.redrawAll();if(m)v.probeFull(+m[1],+m[2]);});
document.body.setAttribute("data-viewers-ready",String(viewers.length));
})();
"""
