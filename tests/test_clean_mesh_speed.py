"""The shortcuts of clean-mesh's speed work give the answers of the plain computations."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import msk_pipeline.mesh.jobs as J
import msk_pipeline.mesh.metrics as M
from msk_pipeline.config.mesh import CleanMeshOptions
from msk_pipeline.errors import MeshError
from msk_pipeline.io.meshes import mesh_bytes
from msk_pipeline.mesh import repair


def _bumpy_open_mesh(seed: int = 0) -> trimesh.Trimesh:
    """An icosphere with displaced vertices and a few faces removed (holes, an open surface)."""
    rng = np.random.default_rng(seed)
    ball = trimesh.creation.icosphere(3, radius=10.0)
    v = ball.vertices * (1.0 + 0.05 * rng.standard_normal((len(ball.vertices), 1)))
    keep = rng.random(len(ball.faces)) > 0.03
    return trimesh.Trimesh(v, ball.faces[keep], process=False)


def test_primed_r_tree_gives_trimesh_closest_points():
    mesh = _bumpy_open_mesh()
    pts = np.random.default_rng(1).uniform(-12.0, 12.0, (3000, 3))
    plain = mesh.copy()
    primed = mesh.copy()
    M.prime_triangles_tree(primed)
    assert "triangles_tree" in primed._cache.cache
    for a, b in zip(trimesh.proximity.closest_point(plain, pts), trimesh.proximity.closest_point(primed, pts),
                    strict=True):
        assert np.array_equal(a, b)
    lo, hi = pts - 1.0, pts + 1.0
    for a, b in zip(plain.triangles_tree.intersection_v(lo, hi), primed.triangles_tree.intersection_v(lo, hi),
                    strict=True):
        assert np.array_equal(a, b)                      # the same candidates in the same order


def test_primed_r_tree_follows_a_changed_mesh():
    mesh = _bumpy_open_mesh()
    M.prime_triangles_tree(mesh)
    mesh.vertices = mesh.vertices + [100.0, 0.0, 0.0]    # the cached tree belongs to the old position
    M.prime_triangles_tree(mesh)
    d = trimesh.proximity.closest_point(mesh, np.array([[100.0, 0.0, 0.0]]))[1]
    assert 8.0 < d[0] < 12.0


@pytest.mark.parametrize("ignore_boundary", [False, True])
def test_max_distance_in_blocks_is_the_largest_exact_distance(monkeypatch, ignore_boundary):
    mesh = _bumpy_open_mesh(2)
    pts = trimesh.creation.icosphere(2, radius=11.0).vertices
    pts = np.concatenate([pts, np.random.default_rng(3).uniform(-9.0, 9.0, (500, 3))])
    every = M.distances_to_surface(pts, mesh, ignore_boundary=ignore_boundary)
    expected = float(np.nanmax(every))
    monkeypatch.setattr(M, "MAX_BLOCK", 10**9)
    one_call = M.max_distance_to_surface(pts, mesh, ignore_boundary=ignore_boundary)
    monkeypatch.setattr(M, "MAX_BLOCK", 97)
    blocks = M.max_distance_to_surface(pts, mesh, ignore_boundary=ignore_boundary)
    assert blocks == one_call == expected
    assert M.max_distance_to_surface(np.zeros((0, 3)), mesh) == 0.0


def test_boundary_face_edges_are_the_edges_of_one_face():
    mesh = _bumpy_open_mesh(4)
    count: dict = {}
    for f in mesh.faces:
        for k in range(3):
            key = frozenset((int(f[k]), int(f[(k + 1) % 3])))
            count[key] = count.get(key, 0) + 1
    expected = [[count[frozenset((int(f[k]), int(f[(k + 1) % 3])))] == 1 for k in range(3)] for f in mesh.faces]
    got = M.boundary_face_edges(mesh.faces, len(mesh.vertices))
    assert got.tolist() == expected and got.any()
    assert M.boundary_face_edges(np.zeros((0, 3), dtype=np.int64), 0).shape == (0, 3)


def test_a_retried_attempt_measures_one_distance_and_the_last_error_names_both(monkeypatch):
    calls = []
    real = repair.directed_hausdorff_mm

    def counting(a, b, **kw):
        calls.append(len(a.faces))
        return real(a, b, **kw)

    monkeypatch.setattr(repair, "directed_hausdorff_mm", counting)
    ball = trimesh.creation.icosphere(3, radius=10.0)
    with pytest.raises(MeshError, match=r"input->output [0-9.]+, output->input [0-9.]+\)"):
        repair.clean_mesh(ball, target_edge_mm=2.0, name="ball", options=CleanMeshOptions(max_hausdorff_mm=1e-4))
    assert len(calls) == 3          # first attempt: input->output only; the last attempt: both directions


def test_clean_all_one_mesh_at_a_time_gives_the_loop_in_task_order(tmp_path, monkeypatch):
    tasks = []
    for k, (radius, n_faces) in enumerate(((12.0, 100), (20.0, 300), (16.0, 200))):   # started 1, 2, 0
        path = tmp_path / f"ball{k}.stl"
        trimesh.creation.icosphere(3, radius=radius).export(path)
        tasks.append((path, "mm", f"ball{k}", n_faces, {"target_edge_mm": 3.0, "name": f"ball{k}"}))
    loop = [J._clean_one(t) for t in tasks]
    monkeypatch.setattr(J, "PARALLEL_FACES", 0)
    monkeypatch.setattr(J, "WORKERS_BUDGET_MB", 1.0)          # every mesh alone
    told = []
    pooled = J.clean_all(tasks, progress=lambda name, done, total: told.append((name, done, total)))
    assert told == [(f"ball{k}", k, 3) for k in range(3)]
    for (m1, log1), (m2, log2) in zip(loop, pooled, strict=True):
        assert mesh_bytes(m1) == mesh_bytes(m2) and log1["hausdorff_mm"] == log2["hausdorff_mm"]


def test_used_vertices_are_the_unique_indices():
    faces = np.random.default_rng(5).integers(0, 500, (300, 3))
    assert np.array_equal(M.used_vertices(faces, 600), np.unique(faces))
    assert M.used_vertices(np.zeros((0, 3), dtype=np.int64), 4).size == 0


def test_clean_all_in_parallel_raises_the_first_failure_in_task_order(tmp_path, monkeypatch):
    disc = trimesh.creation.annulus(r_min=0.0, r_max=10.0, height=1.0)
    flat = trimesh.Trimesh(disc.vertices * [1, 1, 0], disc.faces, process=False)     # encloses nothing
    meshes = [("ball", trimesh.creation.icosphere(3, radius=12.0)), ("flat", flat), ("flat2", flat.copy()),
              ("ball2", trimesh.creation.icosphere(3, radius=16.0))]
    tasks = []
    for name, mesh in meshes:
        path = tmp_path / f"{name}.stl"
        mesh.export(path)
        tasks.append((path, "mm", name, len(mesh.faces), {"target_edge_mm": 3.0, "name": name}))
    monkeypatch.setattr(J, "PARALLEL_FACES", 0)
    with pytest.raises(MeshError, match=r"mesh flat: check 'volume'"):
        J.clean_all(tasks)
