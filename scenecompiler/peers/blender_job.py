"""The Blender side of the Cycles peer: run inside a Python that imports ``bpy`` (a separate process).

``python -m scenecompiler.peers.blender_job JOB.json``: JOB holds ``scene`` (a USD file), ``camera``
(the USD camera's prim path), ``width``, ``height``, ``spp``, ``seeds`` and ``outputs`` (one EXR per
seed), ``direct`` (direct light only), ``has_dome`` (the stage has a DomeLight) and ``import_options``
(``bpy.ops.wm.usd_import`` keywords).  It imports the stage with Blender's USD importer, renders it with
Cycles on the CPU (no denoiser, no clamping, a box pixel filter 0.01 pixel wide: Cycles' minimum, rays
through the pixel centres; the ``Standard`` view transform with no look, so the EXR holds scene-linear
Rec.709 values) and writes one linear float EXR per seed; it prints one JSON line
with what Blender made of the lights and the camera (docs/peers.md).

Imports nothing of scenecompiler but this file: ``bpy`` wheels pin their own numpy (docs/peers.md).
"""
from __future__ import annotations

import json
import sys


def _usd_camera_object(bpy, prim_path: str):
    """The Blender object the importer made of ``prim_path`` (its name is the prim's name)."""
    name = prim_path.rsplit("/", 1)[-1]
    cams = [o for o in bpy.data.objects if o.type == "CAMERA"]
    for o in cams:
        if o.name == name or o.name.split(".")[0] == name:
            return o
    return cams[0] if cams else None


def _lights(bpy) -> list[dict]:
    out = []
    for o in bpy.data.objects:
        if o.type != "LIGHT":
            continue
        d = o.data
        info = {"name": o.name, "type": d.type, "energy": float(d.energy), "color": list(d.color),
                "normalize": bool(getattr(d, "normalize", False)), "exposure": float(getattr(d, "exposure", 0.0)),
                "use_temperature": bool(getattr(d, "use_temperature", False)),
                "temperature": float(getattr(d, "temperature", 6500.0))}
        for k in ("shadow_soft_size", "angle", "spot_size", "spot_blend", "shape", "size", "size_y"):
            if hasattr(d, k):
                v = getattr(d, k)
                info[k] = v if isinstance(v, str) else float(v)
        out.append(info)
    return out


def _world(world) -> str | None:
    """What the importer made of a DomeLight: the world's Background colour and strength, or its texture."""
    if world is None:
        return None
    parts = [world.name]
    nodes = world.node_tree.nodes if world.node_tree is not None else []
    for n in nodes:
        if n.type == "BACKGROUND":
            c = tuple(round(float(v), 4) for v in n.inputs["Color"].default_value[:3])
            linked = n.inputs["Color"].is_linked
            parts.append(f"Background colour {'from a texture' if linked else c}, strength "
                         f"{float(n.inputs['Strength'].default_value):.6g}")
        elif n.type == "TEX_ENVIRONMENT" and n.image is not None:
            parts.append(f"environment texture {n.image.name}")
    return ", ".join(parts)


def run(job: dict) -> dict:
    import bpy
    # the startup scene, emptied (read_factory_settings would also unload Cycles, an add-on)
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o, do_unlink=True)
    for coll in (bpy.data.meshes, bpy.data.lights, bpy.data.cameras, bpy.data.materials):
        for d in list(coll):
            coll.remove(d)
    bpy.ops.wm.usd_import(filepath=job["scene"], **job.get("import_options", {}))
    sc = bpy.context.scene
    cam = _usd_camera_object(bpy, job["camera"]) if job.get("camera") else None
    info: dict = {"blender": bpy.app.version_string, "lights": _lights(bpy), "camera": None,
                  "world": _world(sc.world) if job.get("has_dome", False) else None}
    if cam is not None:
        sc.camera = cam
        c = cam.data
        info["camera"] = {"name": cam.name, "type": c.type, "lens": c.lens, "sensor_width": c.sensor_width,
                          "sensor_height": c.sensor_height, "sensor_fit": c.sensor_fit, "ortho_scale": c.ortho_scale,
                          "clip_start": c.clip_start, "clip_end": c.clip_end}
    if sc.world is None or not job.get("has_dome", False):
        # no DomeLight in the stage: a black world (the factory one is grey)
        sc.world = bpy.data.worlds.new("black")
        sc.world.color = (0.0, 0.0, 0.0)
        if sc.world.node_tree is not None:
            for n in sc.world.node_tree.nodes:
                if n.type == "BACKGROUND":
                    n.inputs["Strength"].default_value = 0.0
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = int(job["spp"])
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 0.01   # Cycles' minimum: the rays through the pixel centres
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = 0.0
    if job.get("direct", True):
        # bounces 0: camera ray, then light sampling at the first hit (with MIS): direct light only
        cy.max_bounces = 0
        cy.diffuse_bounces = cy.glossy_bounces = cy.transmission_bounces = 0
        cy.volume_bounces = cy.transparent_max_bounces = 0
    cy.caustics_reflective = cy.caustics_refractive = False
    sc.render.film_transparent = False
    sc.render.resolution_x = int(job["width"])
    sc.render.resolution_y = int(job["height"])
    sc.render.resolution_percentage = 100
    sc.render.pixel_aspect_x = sc.render.pixel_aspect_y = 1.0
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0
    st = sc.render.image_settings
    st.file_format = "OPEN_EXR"
    st.color_depth = "32"
    st.exr_codec = "ZIP"
    st.color_mode = "RGB"
    for seed, out in zip(job["seeds"], job["outputs"]):
        cy.seed = int(seed)
        sc.render.filepath = out
        bpy.ops.render.render(write_still=True)
    return info


def main(argv: list[str]) -> int:
    with open(argv[1]) as f:
        job = json.load(f)
    info = run(job)
    print("SCENECOMPILER_PEER " + json.dumps(info))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
