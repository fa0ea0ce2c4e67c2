"""Scene model -> Mitsuba 3 XML file (meshes written beside it as binary PLY, textures as EXR).

- :func:`write_xml` -- the file Mitsuba loads (``mi.load_file``) once
  ``phong_plugin.register()`` ran; it renders the same image as the dict path
  because it is written *from* that build (:func:`build.build_scene`).
- :func:`write_ply` -- a binary little-endian PLY with optional vertex normals and
  texture coordinates (``u``, ``v``: Mitsuba's PLY reader does not flip them by default).
- Bitmap textures: the dict's float32 linear texels are written as float32 EXR files
  (``<stem>_textures/texN.exr``), loaded with ``raw = true``: the same numbers as the dict path.

Writes go to temporary names renamed into place, so an error never leaves a
half-written scene behind.
"""
from __future__ import annotations

import os
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..util.errors import SceneError, output_error
from ..util.fsutil import write_atomically, write_text_atomically
from ..model import Scene, TriangleMesh
from .build import BuildOptions, BuiltScene, build_scene

_SHAPES = {"sphere", "disk", "rectangle", "cylinder", "cube", "ply", "obj", "serialized", "mesh"}
_EMITTERS_PREFIX = ("phong_point", "phong_spot", "phong_directional", "phong_distant", "phong_area")
_EMITTERS = {"area", "constant", "point", "spot", "directional", "envmap", "projector"} | set(_EMITTERS_PREFIX)
_POINTS = {"position", "center", "p0", "p1", "origin", "target"}
_KEY_TAGS = {"integrator", "sensor", "film", "sampler", "rfilter", "bsdf", "emitter", "texture"}


def _num(x: float) -> str:
    return repr(float(x))


def _tag_for(key: str, value: dict) -> str:
    if key in _KEY_TAGS:
        return key
    t = value.get("type", "")
    if t in _SHAPES:
        return "shape"
    if t in _EMITTERS:
        return "emitter"
    if t in ("bitmap", "checkerboard", "mesh_attribute"):
        return "texture"
    return "bsdf"


def _value_xml(name: str, v: Any, indent: str) -> list[str]:
    import mitsuba as mi
    q = quoteattr(name)
    if isinstance(v, bool):
        return [f'{indent}<boolean name={q} value="{"true" if v else "false"}"/>']
    if isinstance(v, int):
        return [f'{indent}<integer name={q} value="{v}"/>']
    if isinstance(v, float):
        return [f'{indent}<float name={q} value="{_num(v)}"/>']
    if isinstance(v, str):
        return [f'{indent}<string name={q} value={quoteattr(v)}/>']
    if isinstance(v, mi.ScalarTransform4f):
        m = np.array(v.matrix, dtype=np.float64).reshape(4, 4)
        vals = " ".join(_num(x) for x in m.ravel())
        return [f'{indent}<transform name={q}>', f'{indent}    <matrix value="{vals}"/>', f'{indent}</transform>']
    if isinstance(v, (mi.ScalarVector3f, mi.ScalarPoint3f)) or (isinstance(v, (list, tuple)) and len(v) == 3):
        x, y, z = (float(c) for c in v)
        tag = "point" if name in _POINTS else "vector"
        return [f'{indent}<{tag} name={q} x="{_num(x)}" y="{_num(y)}" z="{_num(z)}"/>']
    if isinstance(v, dict) and v.get("type") == "rgb":
        vals = ", ".join(_num(c) for c in v["value"])
        return [f'{indent}<rgb name={q} value="{vals}"/>']
    if isinstance(v, mi.ScalarTransform3f):
        # a 2D affine map (a bitmap's to_uv): scale, then translate (XML transforms compose in order)
        m = np.array(v.matrix, dtype=np.float64).reshape(3, 3)
        if m[0, 1] != 0 or m[1, 0] != 0:
            raise SceneError(f"cannot write the non-axis-aligned 2D transform {name!r} to Mitsuba XML")
        return [f'{indent}<transform name={q}>', f'{indent}    <scale x="{_num(m[0, 0])}" y="{_num(m[1, 1])}"/>',
                f'{indent}    <translate x="{_num(m[0, 2])}" y="{_num(m[1, 2])}"/>', f'{indent}</transform>']
    if isinstance(v, dict) and v.get("type") == "ref":
        return [f'{indent}<ref name={q} id={quoteattr(v["id"])}/>']
    if isinstance(v, dict):
        return _plugin_xml(name, v, indent, named=True)
    raise SceneError(f"cannot write parameter {name!r} of type {type(v).__name__} to Mitsuba XML")


def _plugin_xml(key: str, d: dict, indent: str, named: bool = False, plugin_id: str | None = None) -> list[str]:
    tag = _tag_for(key, d)
    attrs = f' type={quoteattr(d["type"])}'
    if plugin_id:
        attrs += f" id={quoteattr(plugin_id)}"
    elif named and tag == "texture":
        attrs += f" name={quoteattr(key)}"
    lines = [f"{indent}<{tag}{attrs}>"]
    for k, v in d.items():
        if k == "type":
            continue
        lines += _value_xml(k, v, indent + "    ")
    lines.append(f"{indent}</{tag}>")
    return lines


def write_ply(path: str, mesh: TriangleMesh) -> None:
    """Binary little-endian PLY: float32 x y z (nx ny nz) (u v), faces as uchar count + int32 indices."""
    n_v, n_f = mesh.positions.shape[0], mesh.indices.shape[0]
    has_n = mesh.normals is not None
    has_uv = mesh.texcoords is not None
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + ([("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")] if has_n else [])
    fields += [("u", "<f4"), ("v", "<f4")] if has_uv else []
    verts = np.empty(n_v, dtype=fields)
    verts["x"], verts["y"], verts["z"] = mesh.positions.T.astype(np.float32)
    if has_n:
        verts["nx"], verts["ny"], verts["nz"] = mesh.normals.T.astype(np.float32)
    if has_uv:
        verts["u"], verts["v"] = mesh.texcoords.T.astype(np.float32)
    faces = np.empty(n_f, dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = mesh.indices.astype(np.int32)
    header = ["ply", "format binary_little_endian 1.0", f"comment {mesh.prim_path}", f"element vertex {n_v}",
              "property float x", "property float y", "property float z"]
    if has_n:
        header += ["property float nx", "property float ny", "property float nz"]
    if has_uv:
        header += ["property float u", "property float v"]
    header += [f"element face {n_f}", "property list uchar int vertex_indices", "end_header"]
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(verts.tobytes())
        f.write(faces.tobytes())


def _externalise_bitmaps(d: Any, texture_dir: str, bitmaps: list) -> None:
    """Replace each bitmap texture's ``mi.Bitmap`` by a ``filename`` (in place); collect (path, bitmap)."""
    import mitsuba as mi
    if isinstance(d, dict):
        if d.get("type") in ("bitmap", "envmap") and isinstance(d.get("bitmap"), mi.Bitmap):
            for rel, b in bitmaps:  # one file per distinct texture object
                if b is d["bitmap"]:
                    break
            else:
                rel = f"{texture_dir}/tex{len(bitmaps)}.exr"
                bitmaps.append((rel, d["bitmap"]))
            items = list(d.items())
            d.clear()
            for k, v in items:
                if k == "bitmap":
                    d["filename"] = rel
                else:
                    d[k] = v
            return
        for v in d.values():
            _externalise_bitmaps(v, texture_dir, bitmaps)


def scene_xml(built: BuiltScene, mesh_files: dict[str, str], texture_dir: str = "textures",
              bitmaps: list | None = None, source: str = "") -> str:
    """The XML text of a built scene; ``mesh_files`` maps each mesh's id to its PLY path relative to the XML.

    Bitmap textures refer to ``<texture_dir>/texN.exr``; ``bitmaps`` (when given) receives the
    (relative path, ``mi.Bitmap``) pairs the caller must write.
    """
    plugins = dict(built.plugins)
    bsdfs = dict(built.bsdfs)
    bitmaps = bitmaps if bitmaps is not None else []
    _externalise_bitmaps(bsdfs, texture_dir, bitmaps)
    _externalise_bitmaps(plugins, texture_dir, bitmaps)
    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             f"<!-- written by scenecompiler from {source or 'a scene model'}; needs phong_plugin.register() -->",
             '<scene version="3.0.0">']
    for key in ("integrator", "sensor"):
        if key in plugins:
            lines += _plugin_xml(key, plugins.pop(key), "    ")
    for key, value in bsdfs.items():  # declared before the shapes that refer to them
        lines += _plugin_xml(key, value, "    ", plugin_id=key)
    for key, value in plugins.items():
        if key != "type":  # with the ids of the dict scene, so that mi.traverse names them alike
            lines += _plugin_xml(key, value, "    ", plugin_id=key)
    for m in built.meshes:
        lines.append(f'    <shape type="ply" id={quoteattr(m.id)}>')
        lines.append(f'        <string name="filename" value={quoteattr(mesh_files[m.id])}/>')
        if m.mesh.normals is None:
            lines.append('        <boolean name="face_normals" value="true"/>')
        lines.append(f'        <ref id={quoteattr(m.bsdf_id)}/>')
        if m.emitter is not None:
            lines += _plugin_xml("emitter", m.emitter, "        ")
        lines.append("    </shape>")
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def write_xml(scene: Scene, path: str | os.PathLike, opts: BuildOptions = BuildOptions()) -> list[str]:
    """Write ``path``, its meshes (``<stem>_meshes/shapeN.ply``) and textures (``<stem>_textures/texN.exr``);
    returns the files written."""
    path = os.fspath(path)
    out_dir = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(out_dir):
        raise SceneError("output directory does not exist", file=path)
    stem = os.path.splitext(os.path.basename(path))[0]
    mesh_dir_rel = f"{stem}_meshes"
    built = build_scene(scene, opts)
    d_meshes = [(m.id, m.mesh) for m in built.meshes]
    mesh_files = {key: f"{mesh_dir_rel}/{key}.ply" for key, _ in d_meshes}
    bitmaps: list = []
    text = scene_xml(built, mesh_files, texture_dir=f"{stem}_textures", bitmaps=bitmaps, source=scene.source)
    written: list[str] = []
    target = path
    try:
        if bitmaps:
            os.makedirs(os.path.join(out_dir, f"{stem}_textures"), exist_ok=True)
            for rel, bmp in bitmaps:
                target = os.path.join(out_dir, rel)
                write_atomically(target, bmp.write)
                written.append(target)
        if d_meshes:
            os.makedirs(os.path.join(out_dir, mesh_dir_rel), exist_ok=True)
            for key, mesh in d_meshes:
                target = os.path.join(out_dir, mesh_files[key])
                write_atomically(target, lambda tmp, mesh=mesh: write_ply(tmp, mesh))
                written.append(target)
        target = path
        write_text_atomically(path, text)
    except BaseException as e:
        # no scene without its files, no files without their scene: remove what this call wrote
        for f in written:
            if os.path.exists(f):
                os.unlink(f)
        if isinstance(e, (OSError, RuntimeError)):
            raise output_error(target, e) from None
        raise
    written.append(path)
    return written
