"""phong_area on a mesh with shading normals: emitter samples weighted by the density of the geometry
(phong_plugin/mesh_sampling.py) against Lambert's polygon formula (tests/helpers/lambert.py).

The lamp is a unit square 1 m above a diffuse floor, its faces facing down, its authored vertex normal
tilted 40 degrees off the faces' (still toward the floor seen from below it): Mitsuba's own mesh
sampling weights each sample by the shading normal's cosine, 1 / cos 40 = 1.31x too bright on the floor
from emitter samples alone."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers.lambert import polygon_irradiance  # noqa: E402  (tests/helpers/lambert.py)

KD, L, RES = 0.5, 2.0, 4
SQUARE = np.array([[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.5, 0.5, 1.0], [-0.5, 0.5, 1.0]])


@pytest.fixture(autouse=True)
def _our_variant(variant):
    """Other test modules switch variants (scalar_rgb): render these in the session's variant."""
    from scenecompiler.mitsuba.variants import set_variant
    set_variant(variant)


def _lamp_ply(path) -> str:
    t = math.radians(40.0)
    n = (math.sin(t), 0.0, -math.cos(t))
    head = ["ply", "format ascii 1.0", "element vertex 4", "property float x", "property float y",
            "property float z", "property float nx", "property float ny", "property float nz",
            "element face 2", "property list uchar int vertex_indices", "end_header"]
    verts = [f"{x} {y} {z} {n[0]} {n[1]} {n[2]}" for x, y, z in SQUARE]
    # wound clockwise seen from above: the faces' normal is -Z, toward the floor
    faces = ["3 0 2 1", "3 0 3 2"]
    p = path / "lamp.ply"
    p.write_text("\n".join(head + verts + faces) + "\n")
    return str(p)


def _expected() -> np.ndarray:
    """(RES, RES) kd/pi * L * E/L at 8 x 8 points of each pixel of the floor's [-0.5, 0.5]^2, averaged."""
    out = np.zeros((RES, RES))
    up = np.array([0.0, 0.0, 1.0])
    sub = (np.arange(8) + 0.5) / 8
    for r in range(RES):
        for c in range(RES):
            vals = [polygon_irradiance(np.array([-0.5 + (c + u) / RES, 0.5 - (r + v) / RES, 0.0]), up, SQUARE)
                    for u in sub for v in sub]
            out[r, c] = KD / math.pi * L * float(np.mean(vals))
    return out


@pytest.mark.parametrize("integrator", [{"type": "direct", "bsdf_samples": 0}, {"type": "direct"},
                                        {"type": "path", "max_depth": 2}], ids=["emitter_only", "mis", "path"])
def test_a_mesh_lamp_with_tilted_shading_normals_lights_the_floor_as_lambert_says(variant, tmp_path, integrator):
    import mitsuba as mi
    scene = mi.load_dict({
        "type": "scene", "integrator": integrator,
        "sensor": {"type": "orthographic",
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 0.5], target=[0, 0, 0], up=[0, 1, 0])
                   @ mi.ScalarTransform4f().scale([0.5, 0.5, 1.0]),
                   "film": {"type": "hdrfilm", "width": RES, "height": RES, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent"}},
        "floor": {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": KD}},
        "lamp": {"type": "ply", "filename": _lamp_ply(tmp_path), "bsdf": {"type": "diffuse", "reflectance": 0.0},
                 "emitter": {"type": "phong_area", "radiance": L}}})
    passes = [np.array(mi.render(scene, spp=1024, seed=k))[..., 0] for k in range(8)]
    mean = np.mean(passes, axis=0)
    se = np.std(passes, axis=0, ddof=1) / math.sqrt(len(passes))
    expected = _expected()
    assert np.all(np.abs(mean - expected) < 5.0 * se + 2e-3 * expected), (mean / expected)
