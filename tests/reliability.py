"""Helpers of the reliability tests (tests/test_reliability_*.py): a tiny capsule subject, and
snapshots that show what a command changed outside its run folder.

The capsule subject is the synthetic subject's parameters with capsules for meshes (bones
of adult length, coarse 10 mm edges, no smoothing), so that ``msk clean-mesh`` takes seconds.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import trimesh
import yaml

from msk_pipeline.io.meshes import mesh_bytes
from tests.test_cli import ROOT, TINY_MOVEMENT, invoke  # noqa: F401  (re-exported)

#: mesh file -> (length, radius) of its capsule, mm
CAPSULES = {"humerus.ply": (300, 12), "scapula.ply": (150, 20), "clavicle.ply": (140, 8),
            "ac.ply": (120, 15), "cl.ply": (110, 12), "sc.ply": (105, 11)}
_SYNTH = "../../data/raw/synthetic_shoulder/"
_RENAME = {"humerus.stl": "humerus.ply", "scapula.ply": "scapula.ply", "clavicle.obj": "clavicle.ply",
           "deltoid_acromial.ply": "ac.ply", "deltoid_clavicular.stl": "cl.ply", "deltoid_scapular.obj": "sc.ply"}


def capsule(length: float, radius: float, scale: float = 1.0) -> trimesh.Trimesh:
    m = trimesh.creation.capsule(height=length - 2 * radius, radius=radius, count=[12, 12])
    m.vertices = m.vertices * scale
    return m


def capsule_subject(folder: Path, *, mutate=None, scale: float = 1.0) -> Path:
    """Write the capsule meshes and a subject file naming them into ``folder``; returns the subject.

    ``mutate(dict)`` changes the subject before it is written; ``scale`` scales the meshes' coordinates.
    """
    folder.mkdir(parents=True, exist_ok=True)
    for name, (length, radius) in CAPSULES.items():
        (folder / name).write_bytes(mesh_bytes(capsule(length, radius, scale)))
    text = (ROOT / "configs" / "subjects" / "synthetic_shoulder.yaml").read_text()
    for old, new in _RENAME.items():
        text = text.replace(_SYNTH + old, new)
    data = yaml.safe_load(text)
    data["meshes"]["clean"] = {"bone_edge_mm": 10.0, "muscle_edge_mm": 10.0, "max_hausdorff_mm": 3.0,
                               "max_volume_change": 0.05, "smoothing_iterations": 0}
    if mutate is not None:
        mutate(data)
    path = folder / "subject.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def capsule_run(tmp_path: Path, *, name: str = "cap", mutate=None, scale: float = 1.0, **sections) -> Path:
    """A run config (``tmp_path/run.yaml``) of the capsule subject in ``tmp_path/subject``, outputs in
    ``tmp_path/out`` and ``tmp_path/rep``; returns its path."""
    subject = capsule_subject(tmp_path / "subject", mutate=mutate, scale=scale)
    cfg = {"name": name, "subject": os.path.relpath(subject, tmp_path), "movement": dict(TINY_MOVEMENT),
           "output": {"root": "out", "reports": "rep"}, **sections}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")
    return path


def snapshot(root: Path, *, skip: tuple[Path, ...] = ()) -> dict[str, tuple]:
    """Every file, link and folder below ``root`` (but not below ``skip``): its kind and content hash."""
    found = {}
    skip = tuple(Path(s) for s in skip)
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = [d for d in dirnames if here / d not in skip]
        for name in dirnames + filenames:
            p = here / name
            if p.is_symlink():
                found[str(p)] = ("link", os.readlink(p))
            elif p.is_dir():
                found[str(p)] = ("dir",)
            elif p.is_file():
                found[str(p)] = ("file", hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mode & 0o777)
    return found


def assert_one_line_error(result, *words: str) -> str:
    """Exit 2, one ``error:`` line naming ``words``, no traceback, nothing that says 'internal error'."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) >= 1 and "Traceback" not in result.output and "internal error" not in result.output, lines
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert len(errors) == 1, lines
    for word in words:
        assert word in errors[0], f"{word!r} not in {errors[0]!r}"
    return errors[0]
