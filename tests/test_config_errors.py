"""Bad input at the command line: one line naming the file, the field (or mesh) and what was
expected; exit code 2; no traceback; no artefact written.

Each case runs ``msk simulate CONFIG`` (or ``msk clean-mesh`` for meshes) on a config written
into ``tmp_path``.  The messages each case produces are listed in docs/notes/robustness.md.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

from tests.test_cli import (
    SUBJECT,
    artefacts_in,
    assert_user_error,
    copy_subject,
    invoke,
    run_config,
    write_run,
)


def _no_output(tmp_path: Path) -> None:
    assert artefacts_in(tmp_path / "processed") == []
    assert not (tmp_path / "reports").exists()


def _simulate(tmp_path: Path, cfg_path: Path, *words: str) -> str:
    res = invoke("simulate", cfg_path)
    line = assert_user_error(res, *words)
    _no_output(tmp_path)
    return line


# -- files that are not YAML mappings ---------------------------------------------------------------
@pytest.mark.parametrize("text, words", [
    ("name: t\nmovement: {kind: abduction\nsubject: x.yaml\n", ["line 3, column 8", "YAML does not parse"]),
    ("name: t\n  subject: x\n", ["line 2, column 10", "YAML does not parse"]),
    ("name: t\n\tsubject: x\n", ["line 2, column 1", "YAML does not parse"]),
    ("name: [t\n", ["YAML does not parse"]),
    ("", ["file is empty, expected a YAML mapping"]),
    ("# only a comment\n\n", ["file is empty"]),
    ("- name: t\n- subject: x\n", ["top level is a list, expected a mapping of keys"]),
    ("just a sentence\n", ["top level is a str, expected a mapping"]),
    ("name: t\nname: u\nsubject: x.yaml\n", ["line 2, column 1", "key 'name' is given twice (first on line 1)"]),
    ("name: t\x00\n", ["YAML does not parse", "unacceptable character"]),
])
def test_config_that_is_not_a_yaml_mapping(tmp_path, text, words):
    cfg = write_run(tmp_path, text=text)
    _simulate(tmp_path, cfg, str(cfg), *words)


def test_config_that_is_not_utf8(tmp_path):
    cfg = tmp_path / "run.yaml"
    cfg.write_bytes(b"name: t\nsubject: \xff\xfe\n")
    _simulate(tmp_path, cfg, str(cfg), "is not UTF-8 text (byte 0xff at offset 17)")


def test_config_file_missing_or_a_directory(tmp_path):
    line = _simulate(tmp_path, tmp_path / "nope.yaml", str(tmp_path / "nope.yaml"), "file not found")
    assert line
    (tmp_path / "adir.yaml").mkdir()
    _simulate(tmp_path, tmp_path / "adir.yaml", "adir.yaml", "is a directory, expected a YAML file")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root reads files whatever their mode (CI runs as root); the directory and "
                           "invalid-UTF-8 cases cover unreadable input there")
def test_config_without_read_permission(tmp_path):
    cfg = write_run(tmp_path)
    cfg.chmod(0)
    try:
        _simulate(tmp_path, cfg, str(cfg), "permission denied")
    finally:
        cfg.chmod(0o644)


# -- run config fields ---------------------------------------------------------------------------------
def _with(tmp_path, change):
    cfg = run_config(tmp_path)
    change(cfg)
    return write_run(tmp_path, cfg)


RUN_CASES = {
    "unknown top-level key": (lambda c: c.update(subjet=c.pop("subject")),
                              ["subjet: unknown key (did you mean 'subject'?)"]),
    "unknown nested key": (lambda c: c["movement"].update(stop_dg=90),
                           ["movement.stop_dg: unknown key (did you mean 'stop_deg'?)"]),
    "unknown key, no close match": (lambda c: c.update(colour="red"),
                                    ["colour: unknown key (expected one of: name, subject, movement"]),
    "missing movement": (lambda c: c.pop("movement"), ["movement: required key is missing"]),
    "missing movement kind": (lambda c: c["movement"].pop("kind"), ["movement.kind: required key is missing"]),
    "wrong type: step text": (lambda c: c["movement"].update(step_deg="ten"),
                              ["movement.step_deg: Input should be a valid number", "'ten'"]),
    "wrong type: movement scalar": (lambda c: c.update(movement=5), ["movement: expected a mapping of keys (got 5)"]),
    "wrong type: bulging": (lambda c: c.update(paths={"bulging": "sometimes"}),
                            ["paths.bulging: Input should be a valid boolean", "'sometimes'"]),
    "bad choice": (lambda c: c["movement"].update(kind="circumduction"),
                   ["movement.kind: Input should be 'abduction', 'flexion', 'extension' or 'elevation'"]),
    "step zero": (lambda c: c["movement"].update(step_deg=0),
                  ["movement.step_deg: Input should be greater than 0 (got 0)"]),
    "step negative": (lambda c: c["movement"].update(step_deg=-1),
                      ["movement.step_deg: Input should be greater than 0"]),
    "reversed range": (lambda c: c["movement"].update(start_deg=60, stop_deg=30),
                       ["movement: stop_deg (30.0) must be greater than start_deg (60.0)"]),
    "more than 180 deg": (lambda c: c["movement"].update(stop_deg=200),
                          ["movement.stop_deg: Input should be less than or equal to 180 (got 200)"]),
    "negative start": (lambda c: c["movement"].update(start_deg=-10),
                       ["movement.start_deg: Input should be greater than or equal to 0"]),
    "zero duration": (lambda c: c["movement"].update(duration_s=0),
                      ["movement.duration_s: Input should be greater than 0 (got 0)"]),
    "cost exponent below 1": (lambda c: c.update(dynamics={"cost_exponent": 0.5}),
                              ["dynamics.cost_exponent: Input should be greater than or equal to 1 (got 0.5)"]),
    "negative gravity": (lambda c: c.update(dynamics={"gravity_m_s2": -9.81}),
                         ["dynamics.gravity_m_s2: Input should be greater than or equal to 0"]),
    "infinite duration": (lambda c: c["movement"].update(duration_s=float("inf")),
                          ["movement.duration_s: must be a finite number (got inf)"]),
    "nan step": (lambda c: c["movement"].update(step_deg=float("nan")),
                 ["movement.step_deg: must be a finite number (got nan)"]),
    "elevation without plane": (lambda c: c["movement"].update(kind="elevation"),
                                ["movement: kind 'elevation' needs plane_deg"]),
    "unit-less key": (lambda c: c["movement"].update(step=10),
                      ["movement.step: unknown key: the unit is part of the key name; did you mean "
                       "'step_deg' (value in deg)?"]),
    "other unit in the key": (lambda c: c["movement"].update(duration_ms=2000),
                              ["movement.duration_ms: unknown key: this value is given in s, not ms: use "
                               "'duration_s' and convert the value"]),
    "unit in the value": (lambda c: c["movement"].update(step_deg="10 deg"),
                          ["movement.step_deg: expected a plain number (got '10 deg'); the unit is fixed by "
                           "the key name (deg)"]),
    "negative seed": (lambda c: c.update(seed=-1), ["seed: Input should be greater than or equal to 0"]),
    "null byte in the subject path": (lambda c: c.update(subject="a\x00b.yaml"),
                                      ["subject: subject 'a\\x00b.yaml' is not a usable file name "
                                       "(embedded null byte)"]),
    "subject path too long": (lambda c: c.update(subject="x" * 5000),
                              ["subject:", "is not a usable file name (File name too long)"]),
    "run name too long": (lambda c: c.update(name="r" * 300), ["name: String should have at most 100 characters"]),
}


@pytest.mark.parametrize("case", list(RUN_CASES))
def test_bad_run_config_field(tmp_path, case):
    change, words = RUN_CASES[case]
    cfg = _with(tmp_path, change)
    _simulate(tmp_path, cfg, str(cfg), *words)


def test_output_root_that_cannot_be_created(tmp_path):
    (tmp_path / "afile").write_text("not a folder")
    cfg = _with(tmp_path, lambda c: c["output"].update(root=str(tmp_path / "afile" / "processed")))
    res = invoke("simulate", cfg)
    assert_user_error(res, str(tmp_path / "afile" / "processed" / "t"), "cannot create the run folder")


def test_subject_file_missing_or_a_directory(tmp_path):
    cfg = _with(tmp_path, lambda c: c.update(subject="missing.yaml"))
    _simulate(tmp_path, cfg, str(cfg), "subject:", f"subject file {tmp_path / 'missing.yaml'} not found")
    (tmp_path / "subjdir").mkdir()
    cfg = _with(tmp_path, lambda c: c.update(subject="subjdir"))
    _simulate(tmp_path, cfg, str(cfg), "subject:", "is not a file, expected a YAML subject file")


def test_subject_file_not_utf8(tmp_path):
    bad = tmp_path / "subject.yaml"
    bad.write_bytes(SUBJECT.read_bytes().replace(b"deltoid", b"delt\xe9id", 1))
    cfg = _with(tmp_path, lambda c: c.update(subject=str(bad)))
    _simulate(tmp_path, cfg, str(bad), "is not UTF-8 text")


# -- subject fields ------------------------------------------------------------------------------------
def _part(d, i=0):
    return d["muscles"][0]["parts"][i]


SUBJECT_CASES = {
    "zero lines": (lambda d: _part(d).update(lines=[]),
                   ["muscles.deltoid.parts.AC: part AC has zero lines"]),
    "unknown key in a part": (lambda d: _part(d).update(hil=_part(d).pop("hill")),
                              ["muscles.deltoid.parts.AC.hil: unknown key (did you mean 'hill'?)"]),
    "missing frames": (lambda d: d.pop("frames"), ["frames: required key is missing"]),
    "missing f_max": (lambda d: _part(d, 1).pop("f_max_n"),
                      ["muscles.deltoid.parts.CL.f_max_n: required key is missing"]),
    "short vector": (lambda d: _part(d)["lines"][2].update(origin_mm=[1.0, 2.0]),
                     ["muscles.deltoid.parts.AC.lines.AC3.origin_mm: has 2 value(s), expected 3"]),
    "long vector": (lambda d: _part(d)["lines"][0].update(torus_mm=[1.0, 2.0, 3.0, 4.0]),
                    ["muscles.deltoid.parts.AC.lines.AC1.torus_mm:"]),
    "text in a vector": (lambda d: _part(d)["lines"][0].update(insertion_mm=[1.0, "x", 3.0]),
                         ["muscles.deltoid.parts.AC.lines.AC1.insertion_mm.1: Input should be a valid number"]),
    "nan coordinate": (lambda d: _part(d)["lines"][0].update(insertion_mm=[1.0, float("nan"), 3.0]),
                       ["insertion_mm.1: must be a finite number (got nan)"]),
    "negative length": (lambda d: _part(d)["hill"].update(l_fib_m=-0.1),
                        ["muscles.deltoid.parts.AC.hill.l_fib_m: Input should be greater than 0 (got -0.1)"]),
    "negative mass": (lambda d: d["segment"].update(mass_kg=-2.0),
                      ["segment.mass_kg: Input should be greater than 0 (got -2.0)"]),
    "zero pcsa": (lambda d: _part(d).update(pcsa_cm2=0), ["parts.AC.pcsa_cm2: Input should be greater than 0"]),
    "negative torus radius": (lambda d: _part(d)["lines"][0].update(torus_radius_mm=-5),
                              ["lines.AC1.torus_radius_mm: Input should be greater than 0"]),
    "negative semi-axis": (lambda d: d["bone_ellipse"].update(a_mm=-24),
                           ["bone_ellipse.a_mm: Input should be greater than 0"]),
    "fraction above 1": (lambda d: _part(d)["hill"].update(c_fast=1.5),
                         ["hill.c_fast: Input should be less than or equal to 1"]),
    "inner layer wider": (lambda d: d["segment"]["bone"].update(a_m=0.5),
                          ["segment: layer bone must fit inside layer soft_tissue"]),
    "duplicate line id": (lambda d: _part(d, 1)["lines"][0].update(id="AC1"),
                          ["(top level): line id AC1 is used twice"]),
    "no muscles": (lambda d: d.update(muscles=[]), ["muscles: List should have at least 1 item"]),
    "bad side": (lambda d: d.update(side="middle"), ["side: Input should be 'right' or 'left' (got 'middle')"]),
    "mm value under an m key": (lambda d: _part(d)["hill"].update(l_opt_m=165),
                                ["hill: l_opt_m = 165 m is not a plausible length for an arm", "given in mm?"]),
    "m values under mm keys": (lambda d: [ln.update(origin_mm=[x / 1000 for x in ln["origin_mm"]],
                                                    insertion_mm=[x / 1000 for x in ln["insertion_mm"]],
                                                    torus_mm=[x / 1000 for x in ln["torus_mm"]])
                                          for m in d["muscles"] for p in m["parts"] for ln in p["lines"]],
                               ["(top level): every line coordinate is below 1 mm: were they given in metres?"]),
    "mm key given in metres": (lambda d: _part(d)["hill"].update(l_fib_mm=108),
                               ["hill.l_fib_mm: unknown key: this value is given in m, not mm: use 'l_fib_m'"]),
    "unit in a subject value": (lambda d: _part(d)["hill"].update(l_fib_m="108 mm"),
                                ["hill.l_fib_m: expected a plain number (got '108 mm'); the unit is fixed by the "
                                 "key name (m)"]),
    "mesh unit": (lambda d: d.update(meshes={"unit": "inch", "humerus": "h.stl", "scapula": "s.stl",
                                             "clavicle": "c.stl", "parts": {}}),
                  ["meshes.unit: Input should be 'mm', 'cm' or 'm' (got 'inch')"]),
}


@pytest.mark.parametrize("case", list(SUBJECT_CASES))
def test_bad_subject_field(tmp_path, case):
    change, words = SUBJECT_CASES[case]
    subject = copy_subject(tmp_path, mutate=change)
    cfg = _with(tmp_path, lambda c: c.update(subject=str(subject)))
    _simulate(tmp_path, cfg, str(subject), *words)


def test_stage_errors_without_a_file_name_the_subject(tmp_path):
    """model_build raises 'torus radius is zero' with no file: the CLI names the subject."""
    def flat(d):
        ln = _part(d)["lines"][0]
        ln["origin_mm"] = [ln["origin_mm"][0], -45.15, ln["origin_mm"][2]]   # in the torus plane after the offset
    subject = copy_subject(tmp_path, mutate=flat)
    cfg = _with(tmp_path, lambda c: c.update(subject=str(subject)))
    res = invoke("simulate", cfg)
    assert_user_error(res, str(subject), "torus radius is zero")
    _no_output(tmp_path)


# -- meshes ---------------------------------------------------------------------------------------------
HAS_CLEAN_MESH = importlib.util.find_spec("msk_pipeline.stages.clean_mesh") is not None

GOOD_OBJ = "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
PLY_OUT_OF_RANGE = (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                    b"0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
BAD_MESHES = {
    "missing": (None, "humerus.stl", ["file not found"]),
    "directory": ("<dir>", "humerus.stl", ["is not a file"]),
    "empty": (b"", "humerus.stl", ["file is empty (0 bytes)"]),
    "not a mesh": (b"this is not an STL file at all\n" * 3, "humerus.stl", ["mesh: file holds no triangle mesh"]),
    "garbage bytes": (bytes(range(256)) * 4, "humerus.obj", ["mesh:"]),
    "nan vertices": (GOOD_OBJ.replace("v 10 0 0", "v nan 0 0").encode(), "humerus.obj",
                     ["NaN or infinite", "expected finite coordinates"]),
    "inf vertices": (GOOD_OBJ.replace("v 0 10 0", "v 0 inf 0").encode(), "humerus.obj", ["NaN or infinite"]),
    "no faces": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "humerus.obj", ["mesh:", "no faces"]),
    "faces out of range (OBJ)": ((GOOD_OBJ + "f 1 2 9\n").encode(), "humerus.obj", ["mesh:", "out of"]),
    "faces out of range (PLY)": (PLY_OUT_OF_RANGE, "humerus.ply",
                                 ["mesh: face 0 indexes vertex 7, but the mesh has 3 vertices (0..2)"]),
    "unsupported type": (b"solid x\n", "humerus.txt", ["file type 'txt' is not supported"]),
}


def _write_bad_mesh(folder: Path, content, name: str) -> Path:
    path = folder / name
    if content == "<dir>":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    return path


@pytest.mark.parametrize("case", list(BAD_MESHES))
def test_bad_mesh(tmp_path, case):
    content, name, words = BAD_MESHES[case]
    mesh_dir = tmp_path / "meshes"
    mesh_dir.mkdir()
    bad = _write_bad_mesh(mesh_dir, content, name)
    if not HAS_CLEAN_MESH:
        from msk_pipeline.errors import MeshError
        from msk_pipeline.io.meshes import load_mesh

        with pytest.raises(MeshError) as info:
            load_mesh(bad)
        line = str(info.value)
        assert "\n" not in line and line.startswith(str(bad))
        for word in words:
            assert word in line
        return
    import trimesh

    for bone in ("scapula", "clavicle", "AC"):
        trimesh.creation.icosphere(subdivisions=2, radius=20.0).export(mesh_dir / f"{bone}.stl")

    def meshes(d):
        d["meshes"] = {"unit": "mm", "humerus": f"meshes/{name}", "scapula": "meshes/scapula.stl",
                       "clavicle": "meshes/clavicle.stl",
                       "parts": {"AC": {"mesh": "meshes/AC.stl", "origin": {"bone": "scapula"},
                                        "insertion": {"bone": "humerus"}}}}
    subject = copy_subject(tmp_path, mutate=meshes)
    cfg = _with(tmp_path, lambda c: c.update(subject=str(subject)))
    res = invoke("clean-mesh", cfg)
    assert_user_error(res, str(bad), *words)
    _no_output(tmp_path)
