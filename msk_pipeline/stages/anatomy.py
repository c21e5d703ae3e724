"""Anatomical checks of the paths of a mesh subject (thesis Sections 9.1-9.2; part of ``validate``).

Reads the cleaned meshes (``meshes/*.ply``, scan frame, mm) and ``frames.json``
from the run folder, puts them in the global frame (m, rest pose) and runs
the pure checks of :mod:`msk_pipeline.validation.anatomy` on the run's paths:
the share of each line inside its part's envelope at rest, the penetration of
the bones per frame, and each attachment's distance to its bone and region.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from msk_pipeline.config.load import Run
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.io.meshes import mesh_from_bytes
from msk_pipeline.stages.clean_mesh import BONES, STAGE as CLEAN_STAGE, mesh_name
from msk_pipeline.validation import anatomy as A


def global_meshes(run: Run, names) -> tuple[dict, np.ndarray]:
    """Cleaned meshes of the run folder in the global frame (m, rest pose), and the scan -> global 4x4."""
    folder = RunFolder(run.folder)
    frames = json.loads(folder.read_bytes("frames.json", expect_stage="attachments"))
    to_global = np.asarray(frames["scan_to_global"], dtype=float)
    meshes = {}
    for name in names:
        mesh = mesh_from_bytes(folder.read_bytes(mesh_name(name), expect_stage=CLEAN_STAGE), "ply",
                               label=str(folder.root / mesh_name(name)))
        mesh.apply_transform(to_global)
        mesh.apply_scale(1e-3)
        meshes[name] = mesh
    return meshes, to_global


def anatomical_checks(run: Run, paths: dict) -> dict[str, pd.DataFrame] | None:
    """Tables of the anatomical checks, or None for a subject without meshes."""
    mc = run.subject.meshes
    if mc is None:
        return None
    line_ids = [str(x) for x in paths["line_ids"]]
    parts = [str(x) for x in paths["parts"]]
    meshes, to_global = global_meshes(run, [*BONES, *sorted(set(parts))])
    bones = {b: meshes[b] for b in BONES}
    envelopes = {p: meshes[p] for p in set(parts)}
    points = np.asarray(paths["points_m"])
    envelope = A.path_envelope_share(points[0], line_ids, parts, envelopes)
    penetration = A.bone_penetration(points, np.asarray(paths["rotation"]), bones, line_ids=line_ids,
                                     angles_deg=np.asarray(paths["angles_deg"]))
    global_to_scan = np.linalg.inv(to_global) @ np.diag([1000.0, 1000.0, 1000.0, 1.0])
    checks = []
    for end, index in (("origin", 0), ("insertion", -1)):
        specs = [getattr(mc.parts[p], end) for p in parts]
        regions = [None if s.region is None else (s.region.min_mm, s.region.max_mm) for s in specs]
        checks.append(A.attachment_checks(points[0, :, index], line_ids=line_ids, attachment=end,
                                          bone_names=[s.bone for s in specs], bones=bones, regions=regions,
                                          region_names=[s.region_name or "" for s in specs],
                                          global_to_region=global_to_scan))
    return {"anatomy_envelope": envelope,
            "anatomy_penetration_summary": A.penetration_summary(penetration, tolerance_mm=0.5),
            "anatomy_penetration": penetration,
            "anatomy_attachments": pd.concat(checks, ignore_index=True)}
