"""The meshes the ``validate`` stage needs for the anatomical checks and the 3-D views of a mesh subject.

Reads the cleaned meshes (``meshes/*.ply``, scan frame, mm) and ``frames.json`` from the run
folder, hash-checked, and puts them in the global frame (m, rest pose); the checks themselves
are the pure functions of :mod:`msk_pipeline.validation.anatomy`.
"""

from __future__ import annotations

import json

import numpy as np

from msk_pipeline.config.load import Run
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.io.meshes import mesh_from_bytes
from msk_pipeline.mesh.jobs import BONES, mesh_name
from msk_pipeline.stages.clean_mesh import STAGE as CLEAN_STAGE


def subject_meshes(run: Run, parts) -> tuple[dict, dict, np.ndarray]:
    """The bones and the envelopes of ``parts`` (name -> mesh, global frame, m, rest pose) from the
    run folder's cleaned meshes, and the scan -> global 4x4."""
    folder = RunFolder(run.folder)
    frames = json.loads(folder.read_bytes("frames.json", expect_stage="attachments"))
    to_global = np.asarray(frames["scan_to_global"], dtype=float)
    meshes = {}
    for name in [*BONES, *sorted(set(parts))]:
        mesh = mesh_from_bytes(folder.read_bytes(mesh_name(name), expect_stage=CLEAN_STAGE), "ply",
                               label=str(folder.root / mesh_name(name)))
        mesh.apply_transform(to_global)
        mesh.apply_scale(1e-3)
        meshes[name] = mesh
    return {b: meshes.pop(b) for b in BONES}, meshes, to_global
