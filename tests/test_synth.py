"""The synthetic shoulder: deterministic, shaped like the thesis subject, in a scan frame that is not the model
frame."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely.geometry
import trimesh

from msk_pipeline.config import load_subject
from msk_pipeline.io.meshes import load_mesh
from msk_pipeline.mesh.repair import capped_volume, drop_specks, weld_and_drop
from msk_pipeline.mesh.synth import RAW_FILES, write_synthetic_subject

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"
RAW_EDGE = 1.5   # coarser than the default 1 mm, to keep the tests fast


@pytest.fixture(scope="module")
def subject_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    write_synthetic_subject(out, load_subject(THESIS), seed=0, raw_edge_mm=RAW_EDGE)
    return out


@pytest.fixture(scope="module")
def truth(subject_dir):
    return json.loads((subject_dir / "ground_truth.json").read_text())


def _to_global(points, truth):
    m = np.array(truth["scan_from_global"]["matrix_4x4"])
    return (np.asarray(points) - m[:3, 3]) @ m[:3, :3]


def _clean_part(subject_dir, name):
    mesh = load_mesh(subject_dir / RAW_FILES[name])
    return drop_specks(weld_and_drop(mesh)[0], fraction=0.01)[0]


def test_same_seed_same_bytes_other_seed_other_bytes(subject_dir, tmp_path):
    files = write_synthetic_subject(tmp_path / "a", load_subject(THESIS), seed=0, raw_edge_mm=RAW_EDGE)
    for f in files:
        assert f.read_bytes() == (subject_dir / f.name).read_bytes(), f.name
    other = write_synthetic_subject(tmp_path / "b", load_subject(THESIS), seed=1, raw_edge_mm=RAW_EDGE)
    assert other[0].read_bytes() != files[0].read_bytes()


def test_scan_frame_is_a_rotated_offset_lps_frame(truth):
    m = np.array(truth["scan_from_global"]["matrix_4x4"])
    r = m[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)
    assert not np.allclose(r, np.eye(3), atol=0.1)
    # right shoulder in LPS: lateral is about -x, superior about +z, posterior about +y
    assert np.dot(truth["lateral_scan"], [-1, 0, 0]) > 0.98
    assert np.dot(truth["superior_scan"], [0, 0, 1]) > 0.98
    assert np.dot(truth["posterior_scan"], [0, 1, 0]) > 0.98
    assert np.linalg.norm(truth["gh_center_scan_mm"]) > 1000


def test_humerus_length_and_head_sphere(subject_dir, truth):
    hum = _clean_part(subject_dir, "humerus")
    v = _to_global(hum.vertices, truth)
    assert np.ptp(v[:, 1]) == pytest.approx(306.0, abs=1.0)             # Table 8.5 length
    assert v[:, 1].max() == pytest.approx(24.0, abs=0.5)                 # head top 24 mm above GH
    # least-squares sphere through the top of the head: centre at the GH centre, radius ~24 mm
    cap = v[v[:, 1] > 10.0]
    a = np.c_[2 * cap, np.ones(len(cap))]
    sol, *_ = np.linalg.lstsq(a, (cap ** 2).sum(axis=1), rcond=None)
    centre, radius = sol[:3], np.sqrt(sol[3] + sol[:3] @ sol[:3])
    assert np.linalg.norm(centre) < 1.0
    assert radius == pytest.approx(24.0, abs=0.5)


def test_attachments_touch_their_bones(subject_dir, truth):
    bones = {b: _clean_part(subject_dir, b) for b in ("humerus", "scapula", "clavicle")}
    bone_of = {"AC": "scapula", "SC": "scapula", "CL": "clavicle"}
    for lid, line in truth["lines"].items():
        _, d_o, _ = trimesh.proximity.closest_point(bones[bone_of[line["part"]]], [line["origin_scan_mm"]])
        _, d_i, _ = trimesh.proximity.closest_point(bones["humerus"], [line["insertion_scan_mm"]])
        assert d_o[0] < 4.0, lid
        assert d_i[0] < 2.0, lid


def test_part_volume_over_length_gives_table_8_1_pcsa(subject_dir, truth):
    pcsa = {"AC": 6.78, "CL": 2.72, "SC": 1.85}                           # Table 8.1
    for pid, table in pcsa.items():
        mesh = _clean_part(subject_dir, f"part_{pid}")
        lines = [ln for ln in truth["lines"].values() if ln["part"] == pid]
        length = np.mean([np.linalg.norm(np.subtract(ln["torus_scan_mm"], ln["origin_scan_mm"]))
                          + np.linalg.norm(np.subtract(ln["insertion_scan_mm"], ln["torus_scan_mm"]))
                          for ln in lines])
        assert capped_volume(mesh) / length / 100.0 == pytest.approx(table, rel=0.05), pid


def test_section_at_gh_plane_holds_the_torus_centres(subject_dir, truth):
    for pid in ("AC", "CL", "SC"):
        mesh = _clean_part(subject_dir, f"part_{pid}")
        mesh = trimesh.Trimesh(_to_global(mesh.vertices, truth), mesh.faces, process=False)
        section = mesh.section(plane_origin=[0, 0, 0], plane_normal=[0, 1, 0])
        polys = [shapely.geometry.Polygon(np.asarray(e)[:, [0, 2]]).buffer(0)
                 for e in section.discrete if len(e) > 3]
        area = shapely.union_all(polys)
        for line in (ln for ln in truth["lines"].values() if ln["part"] == pid):
            t = _to_global(line["torus_scan_mm"], truth)
            assert abs(t[1]) < 1e-3                          # JSON keeps 6 decimals
            assert area.distance(shapely.geometry.Point(t[0], t[2])) < 1.0, pid
