"""Cleaning guarantees on generated raw meshes and on BodyParts3D, failures, footprints and the stage."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from msk_pipeline.config import load_run_config, load_subject
from msk_pipeline.config.mesh import CleanMeshOptions
from msk_pipeline.errors import MeshError
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.io.meshes import load_mesh, mesh_bytes, mesh_from_bytes
from msk_pipeline.mesh.metrics import edge_counts, face_components
from msk_pipeline.mesh.repair import clean_mesh
from msk_pipeline.mesh.synth import RAW_FILES, write_synthetic_subject
from msk_pipeline.stages.clean_mesh import run_clean_mesh

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(__file__).resolve().parents[2] / "shared"
BP3D = SHARED / "data" / "real" / "bodyparts3d"


def _kd_distance(points, mesh, n=400_000):
    """Independent check: distance to dense samples of the surface (an upper bound, +/- ~0.05 mm)."""
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=7)
    d, _ = cKDTree(np.vstack([pts, mesh.vertices])).query(points)
    return d


def _check_guarantees(raw_main, clean, edge, *, volume):
    assert clean.is_watertight and clean.is_winding_consistent
    assert len(face_components(clean)) and face_components(clean).max() == 0          # one piece, no specks
    assert abs(clean.volume / volume - 1.0) <= 0.02
    assert _kd_distance(clean.vertices, raw_main).max() <= 1.0 + 0.1
    assert _kd_distance(raw_main.vertices, clean).max() <= 1.0 + 0.1
    e, _ = edge_counts(clean.faces, len(clean.vertices))
    median = np.median(np.linalg.norm(clean.vertices[e[:, 0]] - clean.vertices[e[:, 1]], axis=1))
    assert 0.6 * edge <= median <= 1.6 * edge


@pytest.fixture(scope="module")
def raw_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("raw")
    write_synthetic_subject(out, load_subject(ROOT / "configs/subjects/thesis_deltoid.yaml"),
                            seed=0, raw_edge_mm=1.5)
    return out


@pytest.mark.parametrize("name", ["clavicle", "part_CL", "part_SC"])
def test_generated_raw_meshes_meet_the_guarantees(raw_dir, name):
    truth = json.loads((raw_dir / "ground_truth.json").read_text())
    raw = load_mesh(raw_dir / RAW_FILES[name])
    assert not raw.is_watertight                                   # the defects are there
    assert face_components(raw).max() > 0                          # specks
    clean, log = clean_mesh(raw, target_edge_mm=2.0, name=name)
    # the raw mesh without its specks, for the distance checks
    labels = face_components(raw)
    main = trimesh.Trimesh(raw.vertices, raw.faces[labels == np.bincount(labels).argmax()], process=False)
    main.remove_unreferenced_vertices()
    # volume against the defect-free solid the generator started from
    _check_guarantees(main, clean, 2.0, volume=truth["solid_volume_mm3"][name])
    assert log["steps"]["specks"] >= 6


def test_unrepairable_meshes_name_the_mesh_and_the_check():
    disc = trimesh.creation.annulus(r_min=0.0, r_max=10.0, height=1.0)
    flat = trimesh.Trimesh(disc.vertices * [1, 1, 0], disc.faces, process=False)   # encloses nothing
    with pytest.raises(MeshError, match=r"mesh flat: check 'volume'"):
        clean_mesh(flat, target_edge_mm=2.0, name="flat")
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)                         # only degenerate faces
    with pytest.raises(MeshError, match=r"mesh line: check 'faces'"):
        clean_mesh(trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 1]], process=False), target_edge_mm=1.0, name="line")
    ball = trimesh.creation.icosphere(3, radius=10.0)
    with pytest.raises(MeshError, match=r"ball.stl: mesh ball: check 'hausdorff' failed"):
        clean_mesh(ball, target_edge_mm=2.0, name="ball", file="ball.stl",
                   options=CleanMeshOptions(max_hausdorff_mm=1e-4))


def test_open_footprint_keeps_its_border_and_fills_a_small_hole():
    grid = trimesh.creation.icosphere(5, radius=30.0)
    keep = grid.triangles_center[:, 2] > 22.0                       # a cap: an open patch
    patch = trimesh.Trimesh(grid.vertices, grid.faces[keep], process=False)
    patch.remove_unreferenced_vertices()
    centre = patch.triangles_center
    hole = np.linalg.norm(centre[:, :2] - [3.0, 0.0], axis=1) < 1.2
    holed = trimesh.Trimesh(patch.vertices, patch.faces[~hole], process=False)
    clean, log = clean_mesh(holed, target_edge_mm=1.0, closed=False, name="fp")
    assert log["steps"]["holes_filled"] == 1
    edges, counts = edge_counts(clean.faces, len(clean.vertices))
    loops = trimesh.graph.connected_components(edges[counts == 1])
    assert len(loops) == 1                                           # only the outer border is left
    assert clean.area == pytest.approx(patch.area, rel=0.02)
    assert log["hausdorff_mm"] <= 1.0


@pytest.mark.shared
@pytest.mark.parametrize("stem", ["right_humerus", "right_clavicle", "right_deltoid_acromial",
                                  "right_deltoid_spinal"])
def test_bodyparts3d_meshes_meet_the_guarantees(stem):
    if not BP3D.exists():
        pytest.skip(f"real meshes not available ({BP3D} is absent)")
    raw = load_mesh(BP3D / f"{stem}.ply")
    labels = face_components(raw)
    main = trimesh.Trimesh(raw.vertices, raw.faces[labels == np.bincount(labels).argmax()], process=False)
    clean, _ = clean_mesh(raw, target_edge_mm=2.0, name=stem)
    _check_guarantees(main, clean, 2.0, volume=main.volume)


@pytest.mark.shared
def test_bodyparts3d_clavicular_part_is_refused_by_the_hausdorff_check():
    if not BP3D.exists():
        pytest.skip(f"real meshes not available ({BP3D} is absent)")
    raw = load_mesh(BP3D / "right_deltoid_clavicular.ply")       # genus 26, 79 self-intersecting faces
    with pytest.raises(MeshError, match=r"right_deltoid_clavicular.ply: mesh right_deltoid_clavicular: "
                                        r"check 'hausdorff' failed"):
        clean_mesh(raw, target_edge_mm=2.0)


def _small_subject(tmp_path):
    """A subject whose meshes are small solids, with the synthetic subject's parameters."""
    text = (ROOT / "configs/subjects/synthetic_shoulder.yaml").read_text()
    rng = np.random.default_rng(0)
    files = {}
    for k, name in enumerate(["humerus.stl", "scapula.ply", "clavicle.obj", "ac.ply", "cl.ply", "sc.ply"]):
        m = trimesh.creation.icosphere(3, radius=8.0 + k)
        m.vertices = m.vertices + rng.uniform(-0.1, 0.1, m.vertices.shape)
        data = mesh_bytes(m) if name.endswith(".ply") else m.export(file_type=name.rsplit(".", 1)[1])
        (tmp_path / name).write_bytes(data if isinstance(data, bytes) else data.encode())
        files[name] = name
    for old, new in [("../../data/raw/synthetic_shoulder/humerus.stl", "humerus.stl"),
                     ("../../data/raw/synthetic_shoulder/scapula.ply", "scapula.ply"),
                     ("../../data/raw/synthetic_shoulder/clavicle.obj", "clavicle.obj"),
                     ("../../data/raw/synthetic_shoulder/deltoid_acromial.ply", "ac.ply"),
                     ("../../data/raw/synthetic_shoulder/deltoid_clavicular.stl", "cl.ply"),
                     ("../../data/raw/synthetic_shoulder/deltoid_scapular.obj", "sc.ply")]:
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "subject.yaml").write_text(text)
    (tmp_path / "run.yaml").write_text("name: r1\nsubject: subject.yaml\nmovement: {kind: abduction}\n"
                                       "output: {root: out, reports: rep}\n")
    return load_run_config(tmp_path / "run.yaml")


def test_stage_writes_meshes_and_report_deterministically(tmp_path):
    run = _small_subject(tmp_path)
    written = run_clean_mesh(run)
    names = sorted(p.name for p in written)
    assert names == sorted(["humerus.ply", "scapula.ply", "clavicle.ply", "AC.ply", "CL.ply", "SC.ply",
                            "mesh_report.csv"])
    folder = RunFolder(run.folder)
    report = folder.read_csv("mesh_report.csv", expect_stage="clean-mesh")
    assert len(report) == 12 and set(report["state"]) == {"raw", "clean"}
    assert {"edge_median_mm", "volume_mm3", "area_mm2", "hausdorff_mm", "n_boundary_edges"} <= set(report)
    clean_rows = report[report["state"] == "clean"]
    assert clean_rows["watertight"].all() and (clean_rows["hausdorff_mm"] <= 1.0).all()
    humerus = mesh_from_bytes(folder.read_bytes("meshes/humerus.ply", expect_stage="clean-mesh"))
    assert humerus.is_watertight
    entry = folder.entry("meshes/humerus.ply")
    assert list(entry["inputs"]) == ["humerus.stl"]
    before = {p.name: p.read_bytes() for p in written}
    again = run_clean_mesh(run)
    assert {p.name: p.read_bytes() for p in again} == before


def test_stage_without_meshes_does_nothing(tmp_path):
    (tmp_path / "run.yaml").write_text(
        f"name: r2\nsubject: {ROOT / 'configs/subjects/thesis_deltoid.yaml'}\nmovement: {{kind: abduction}}\n"
        "output: {root: out, reports: rep}\n")
    run = load_run_config(tmp_path / "run.yaml")
    assert run_clean_mesh(run) == []
    assert not (tmp_path / "out").exists()


def test_stage_bad_mesh_names_the_file_and_writes_nothing(tmp_path):
    run = _small_subject(tmp_path)
    (tmp_path / "clavicle.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 0 1\nf 1 2 3\n")
    with pytest.raises(MeshError, match="clavicle.obj"):
        run_clean_mesh(run)
    assert not (run.folder / "meshes").exists()
