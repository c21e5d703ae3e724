"""Reliability of the mesh front end (issue 17): unit slips and bad mesh files end in one line.

Each attack runs ``msk clean-mesh`` on the capsule subject (tests/reliability.py) with one thing
wrong, and checks exit 2, the one-line message, and that nothing outside the run folder changed.
"""

from __future__ import annotations

import os

import pytest

from msk_pipeline.errors import MeshError
from msk_pipeline.mesh.repair import MAX_FACES, clean_mesh
from tests.reliability import CAPSULES, assert_one_line_error, capsule, capsule_run, invoke, mesh_bytes, snapshot


def _refused(tmp_path, cfg, *words):
    before = snapshot(tmp_path, skip=(tmp_path / "out",))
    line = assert_one_line_error(invoke("clean-mesh", cfg), *words)
    assert snapshot(tmp_path, skip=(tmp_path / "out",)) == before
    assert not (tmp_path / "out" / "cap" / "meshes").exists()
    return line


def test_unit_m_on_meshes_in_mm_is_refused_before_refining(tmp_path):
    cfg = capsule_run(tmp_path, mutate=lambda d: d["meshes"].update(unit="m"))
    line = _refused(tmp_path, cfg, "humerus.ply", "mesh humerus",
                    "humerus is 3e+05 mm long, expected 200-400 mm: is the file in millimetres? "
                    "Set meshes.unit: mm (meshes.unit is m)")
    assert "subject" in line


def test_a_raw_mesh_1000_times_too_large_is_refused(tmp_path):
    cfg = capsule_run(tmp_path, scale=1000.0)
    _refused(tmp_path, cfg, "humerus is 3e+05 mm long, expected 200-400 mm: check the scale of the file")


def test_a_raw_mesh_1000_times_too_small_names_the_unit(tmp_path):
    cfg = capsule_run(tmp_path, scale=0.001)
    _refused(tmp_path, cfg, "humerus is 0.3 mm long, expected 200-400 mm: is the file in metres? "
                            "Set meshes.unit: m")


def test_a_tiny_bone_edge_is_refused_by_the_face_estimate(tmp_path):
    cfg = capsule_run(tmp_path, mutate=lambda d: d["meshes"]["clean"].update(bone_edge_mm=0.001))
    _refused(tmp_path, cfg, "mesh humerus", "at clean.bone_edge_mm = 0.001 mm needs about",
             f"faces, at most {MAX_FACES}: raise clean.bone_edge_mm")


def test_the_face_estimate_guards_the_library_call_too():
    with pytest.raises(MeshError, match="needs about .* faces, at most"):
        clean_mesh(capsule(300, 12), target_edge_mm=0.001, name="humerus")


def test_a_muscle_smaller_than_two_edges_is_refused(tmp_path):
    def tiny_muscle(d):
        d["meshes"]["parts"]["AC"]["mesh"] = "tiny.ply"

    cfg = capsule_run(tmp_path, mutate=tiny_muscle)
    (tmp_path / "subject" / "tiny.ply").write_bytes(mesh_bytes(capsule(12, 3)))
    _refused(tmp_path, cfg, "tiny.ply", "mesh AC", "is 12 mm across, smaller than two edges of "
                                                   "clean.muscle_edge_mm (10 mm)")


def test_a_truncated_stl_is_named_as_truncated(tmp_path):
    cfg = capsule_run(tmp_path, mutate=lambda d: d["meshes"].update(humerus="humerus.stl"))
    data = capsule(300, 12).export(file_type="stl")
    (tmp_path / "subject" / "humerus.stl").write_bytes(data[: len(data) // 2])
    line = _refused(tmp_path, cfg, "humerus.stl", "is not a complete STL file: the header announces",
                    "(truncated?)")
    assert "charset" not in line


def test_two_humeri_in_one_file_are_refused(tmp_path):
    import trimesh

    cfg = capsule_run(tmp_path)
    one = capsule(300, 12)
    two = trimesh.util.concatenate([one, one.copy().apply_translation((60.0, 0.0, 0.0))])
    (tmp_path / "subject" / "humerus.ply").write_bytes(mesh_bytes(two))
    _refused(tmp_path, cfg, "humerus.ply", "holds 2 separate surfaces of similar size",
             "expected one humerus: are two meshes in one file?")


def test_the_same_file_for_every_bone_and_muscle_is_refused(tmp_path):
    def same(d):
        m = d["meshes"]
        m["scapula"] = m["clavicle"] = "humerus.ply"
        for part in m["parts"].values():
            part["mesh"] = "humerus.ply"

    cfg = capsule_run(tmp_path, mutate=same)
    _refused(tmp_path, cfg, "meshes.scapula", "has the same content as humerus.ply (the humerus); "
                                              "each bone and muscle needs its own mesh")


def test_a_mesh_path_that_is_a_symlink_loop_is_refused(tmp_path):
    cfg = capsule_run(tmp_path, mutate=lambda d: d["meshes"].update(humerus="loop.ply"))
    os.symlink("loop2.ply", tmp_path / "subject" / "loop.ply")
    os.symlink("loop.ply", tmp_path / "subject" / "loop2.ply")
    _refused(tmp_path, cfg, str(tmp_path / "subject" / "subject.yaml"), "meshes",
             "is a loop of symbolic links")


def test_smoothing_iterations_are_bounded(tmp_path):
    cfg = capsule_run(tmp_path, mutate=lambda d: d["meshes"]["clean"].update(smoothing_iterations=int(1e9)))
    assert_one_line_error(invoke("clean-mesh", cfg), "meshes.clean.smoothing_iterations",
                          "less than or equal to 1000")


@pytest.mark.slow
def test_the_capsule_subject_cleans(tmp_path):
    """The fixture itself: every capsule passes the checks (so the refusals above are the attacks')."""
    cfg = capsule_run(tmp_path)
    res = invoke("clean-mesh", cfg)
    assert res.exit_code == 0, res.output
    meshes = sorted(p.name for p in (tmp_path / "out" / "cap" / "meshes").iterdir())
    assert len(meshes) == len(CAPSULES)
