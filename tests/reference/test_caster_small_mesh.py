"""Small meshes are cast face by face (ray_mesh.SMALL_MESH_FACES): the same hits, bitwise, as the BVH
path, including rays through a shared edge (equal t on two faces: the lower face index wins)."""
from __future__ import annotations

import numpy as np

from scenecompiler.model import TriangleMesh
from scenecompiler.reference import ray_mesh


def _assert_face_by_face_is_the_bvh(monkeypatch, mesh: TriangleMesh, o: np.ndarray, d: np.ndarray, min_hits: int):
    """The face-by-face hits of rays (o, d) are the BVH's (SMALL_MESH_FACES = 0), bitwise; more than
    ``min_hits`` of them hit."""
    got = ray_mesh._mesh(mesh, o, d, 0.0, np.inf)
    monkeypatch.setattr(ray_mesh, "SMALL_MESH_FACES", 0)
    want = ray_mesh._mesh(mesh, o, d, 0.0, np.inf)
    assert np.isfinite(want[0]).sum() > min_hits
    for g, w in zip(got[:4], want[:4]):
        np.testing.assert_array_equal(g, w)


def test_face_by_face_equals_the_bvh(monkeypatch):
    rng = np.random.default_rng(3)
    pos = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    mesh = TriangleMesh("/M", pos, np.array([[0, 1, 2], [0, 2, 3], [0, 1, 4], [2, 3, 4]]))
    o = rng.uniform(-1, 1, (4000, 3)) + np.array([0.0, 3.0, 0.0])
    d = rng.normal(size=(4000, 3)) * np.array([0.3, 1.0, 0.3])
    d[:, 1] = -np.abs(d[:, 1])
    # rays aimed at the diagonal 0-2 that both floor triangles share
    tgt = np.linspace(-1, 1, 200)[:, None] * np.array([1.0, 0.0, 1.0])
    o = np.vstack([o, np.tile([0.3, 2.0, -0.2], (200, 1))])
    d = np.vstack([d, tgt - o[-200:]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    _assert_face_by_face_is_the_bvh(monkeypatch, mesh, o, d, min_hits=1000)


def test_a_box_of_twelve_triangles_face_by_face_equals_the_bvh(monkeypatch):
    """A Cube's 12 triangles (the largest small mesh), rays from all round, some through its edges and
    corners (equal t on two or three faces)."""
    c = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    box = TriangleMesh("/Box", c, np.array([t for a, b, cc, dd in quads for t in ((a, b, cc), (a, cc, dd))]))
    assert box.indices.shape[0] == ray_mesh.SMALL_MESH_FACES
    rng = np.random.default_rng(5)
    o = rng.normal(size=(3000, 3))
    o *= (4.0 / np.linalg.norm(o, axis=1))[:, None]
    tgt = np.vstack([rng.uniform(-1.2, 1.2, (2400, 3)), c[rng.integers(0, 8, 300)],
                     np.repeat(c[:4], 75, axis=0) * np.array([1.0, 1.0, 0.0]) + rng.uniform(-1, 1, (300, 1)) * [0, 0, 1]])
    d = tgt - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    _assert_face_by_face_is_the_bvh(monkeypatch, box, o, d, min_hits=2000)
