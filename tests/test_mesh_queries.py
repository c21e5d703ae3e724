"""The exact mesh queries of msk_pipeline.mesh.queries against trimesh's own queries on every point.

The engine is meant to give the same answers as ``mesh.contains`` and the largest of
``trimesh.proximity.closest_point`` distances, not approximations of them: the tests compare bit
for bit, on shapes with a hole (torus), a cavity (a box inside a box) and the BodyParts3D bones.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.model import A_REST
from msk_pipeline.mesh.metrics import distances_to_surface, max_distance_to_surface
from msk_pipeline.mesh.queries import contains, group_max_distance, one_ring_distance
from msk_pipeline.validation.anatomy import _sample, bone_penetration
from tests.conftest import SHARED

BP3D = SHARED / "data" / "real" / "bodyparts3d"


def _box_with_cavity() -> trimesh.Trimesh:
    outer = trimesh.creation.box((40.0, 30.0, 20.0))
    inner = trimesh.creation.box((20.0, 10.0, 8.0))
    inner.invert()
    return trimesh.util.concatenate([outer, inner])


SHAPES = {"ball": lambda: trimesh.creation.icosphere(3, radius=10.0),
          "torus": lambda: trimesh.creation.torus(major_radius=20.0, minor_radius=6.0),
          "box_with_cavity": _box_with_cavity}


def _probe_points(mesh: trimesh.Trimesh, n: int = 4000, seed: int = 0) -> np.ndarray:
    """Points all over the box, and points just off the surface on either side."""
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    cloud = rng.uniform(lo - 1.0, hi + 1.0, (n, 3))
    on, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    offset = rng.choice([-1.0, 1.0], n)[:, None] * rng.uniform(1e-3, 0.5, (n, 1))
    return np.concatenate([cloud, on + offset * mesh.face_normals[face]])


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_contains_is_the_ray_test_on_every_point(shape):
    mesh = SHAPES[shape]()
    assert mesh.is_watertight
    pts = _probe_points(mesh)
    inside = contains(mesh, pts)
    assert np.array_equal(inside, mesh.contains(pts))
    assert 0.05 < inside.mean() < 0.95                    # both answers are exercised
    if shape == "box_with_cavity":                       # the cavity is outside
        assert not contains(mesh, np.zeros((1, 3)))[0]


def test_contains_on_an_open_mesh_is_the_ray_test():
    box = trimesh.creation.box((10.0, 10.0, 10.0))
    open_box = trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5], process=False)
    pts = _probe_points(box)
    assert np.array_equal(contains(open_box, pts), open_box.contains(pts))


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_group_maxima_are_the_exact_maxima(shape):
    mesh = SHAPES[shape]()
    pts = _probe_points(mesh, n=3000, seed=1)
    exact = trimesh.proximity.closest_point(mesh, pts)[1]
    # an upper bound, but for trimesh's pick between near-equidistant triangles (tol.merge in the square)
    assert np.all(one_ring_distance(mesh, pts) ** 2 + trimesh.tol.merge >= exact ** 2)
    groups = np.random.default_rng(2).integers(0, 40, len(pts))
    groups[groups == 7] = 8                                           # group 7 is empty
    calls: list[int] = []

    def query(p):
        calls.append(len(p))
        return trimesh.proximity.closest_point(mesh, p)[1]

    for first_ask in (1, 40, 2000):                                   # what is asked first changes no answer
        calls.clear()
        best = group_max_distance(mesh, pts, groups, 40, exact=query, first_ask=first_ask)
        for g in range(40):
            assert best[g] == (exact[groups == g].max() if (groups == g).any() else -np.inf)
        assert calls[0] <= max(first_ask, 40) and sum(calls) <= len(pts)


def test_max_distance_ignoring_the_border_of_an_open_surface():
    ball = trimesh.creation.icosphere(4, radius=10.0)
    cap = trimesh.Trimesh(ball.vertices, ball.faces[ball.triangles_center[:, 2] < 6.0], process=False)
    pts = _probe_points(ball, n=3000, seed=3) * 1.05
    full = distances_to_surface(pts, cap, ignore_boundary=True)
    assert np.isnan(full).any() and np.isfinite(full).any()
    assert max_distance_to_surface(pts, cap, ignore_boundary=True) == np.nanmax(full)
    assert max_distance_to_surface(pts, cap) == distances_to_surface(pts, cap).max()


def _penetration_by_trimesh(points, rotation, bones, frames, lines, sub):
    """Inside length and deepest point of some (frame, line) pairs with plain trimesh queries."""
    out = {}
    for f, j in zip(frames, lines, strict=True):
        samples, weights = _sample(points[f, j], sub)
        for name, mesh in bones.items():
            local = samples @ (rotation[f] @ A_REST.T) if name == "humerus" else samples
            ins = mesh.contains(local)
            depth = trimesh.proximity.closest_point(mesh, local[ins])[1].max() if ins.any() else 0.0
            out[f, j, name] = (weights[ins].sum() * 1e3, depth * 1e3)
    return out


def _lines_through(bones, n_lines: int, n_points: int = 12, seed: int = 0) -> np.ndarray:
    """Polylines from above the scapula down through the region of the humeral head (global, m)."""
    rng = np.random.default_rng(seed)
    lo = np.min([m.bounds[0] for m in bones.values()], axis=0)
    hi = np.max([m.bounds[1] for m in bones.values()], axis=0)
    a = rng.uniform(lo, hi, (n_lines, 3))
    b = rng.uniform(lo, hi, (n_lines, 3))
    t = np.linspace(0.0, 1.0, n_points)[:, None]
    return a[:, None] + (b - a)[:, None] * t


def _check_every_frame(bones, spacing):
    kin = movement_kinematics("abduction", start_deg=0.0, stop_deg=90.0, step_deg=3.0)
    lines = _lines_through(bones, 6)
    n_f = len(kin.angles_deg)
    points = np.broadcast_to(lines, (n_f, *lines.shape)).copy()   # the lines stay, the humerus moves
    sub = max(int(np.ceil(np.linalg.norm(np.diff(lines, axis=1), axis=-1).max() / spacing)), 1)
    table = bone_penetration(points, kin.rotation, bones, line_ids=[f"L{j}" for j in range(6)], spacing=spacing)
    frames = np.arange(n_f)
    ref = _penetration_by_trimesh(points, kin.rotation, bones, frames, frames % 6, sub)   # one line per frame
    got = table.set_index(["frame", "line_id", "bone"])
    for (f, j, name), (length, depth) in ref.items():
        row = got.loc[(f, f"L{j}", name)]
        assert row["max_depth_mm"] == depth, (f, j, name)
        assert row["inside_length_mm"] == pytest.approx(length, rel=1e-12, abs=1e-12), (f, j, name)  # summation order
    assert (table["inside_length_mm"] > 0).any()


def test_penetration_matches_plain_trimesh_on_every_frame():
    humerus = trimesh.creation.capsule(height=0.25, radius=0.022)
    humerus.apply_translation([0.0, 0.0, -0.1])                     # rest pose: long axis along Z
    scapula = trimesh.creation.box((0.03, 0.12, 0.1))
    scapula.apply_translation([-0.04, 0.02, 0.04])
    _check_every_frame({"humerus": humerus, "scapula": scapula}, spacing=1e-3)


@pytest.mark.shared
@pytest.mark.skipif(not BP3D.is_dir(), reason="../shared/data/real/bodyparts3d is absent")
def test_penetration_matches_plain_trimesh_on_every_frame_bodyparts3d():
    bones = {}
    for name in ("humerus", "scapula", "clavicle"):
        mesh = trimesh.load(BP3D / f"right_{name}.ply", process=False)
        mesh.apply_translation(-mesh.centroid if name == "humerus" else np.zeros(3))
        mesh.apply_scale(1e-3)
        bones[name] = mesh
    _check_every_frame(bones, spacing=1e-3)


def test_clean_all_in_workers_gives_the_meshes_of_a_loop(tmp_path, monkeypatch):
    import msk_pipeline.mesh.jobs as J
    from msk_pipeline.io.meshes import mesh_bytes

    tasks = []
    for k, radius in enumerate((12.0, 20.0)):
        path = tmp_path / f"ball{k}.stl"
        trimesh.creation.icosphere(3, radius=radius).export(path)
        tasks.append((path, "mm", f"ball{k}", 1280, {"target_edge_mm": 3.0, "name": f"ball{k}"}))
    loop = [J._clean_one(t) for t in tasks]
    monkeypatch.setattr(J, "PARALLEL_FACES", 0)
    pooled = J.clean_all(tasks)
    for (m1, log1), (m2, log2) in zip(loop, pooled, strict=True):
        assert mesh_bytes(m1) == mesh_bytes(m2) and log1["hausdorff_mm"] == log2["hausdorff_mm"]
