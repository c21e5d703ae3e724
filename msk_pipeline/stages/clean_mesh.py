"""Stage ``clean-mesh``: the HyperMesh step of thesis Section 8.2.1 on every mesh of a subject.

Reads every mesh named by ``subject.meshes`` (paths relative to the subject
file, unit ``meshes.unit``), cleans it with
:func:`msk_pipeline.mesh.repair.clean_mesh` (bones and muscle envelopes as
closed surfaces at ``clean.bone_edge_mm`` / ``clean.muscle_edge_mm``,
attachment footprints as open surfaces at ``clean.footprint_edge_mm``) and
writes, through :class:`~msk_pipeline.io.manifest.RunFolder`:

* ``meshes/<name>.ply``: the cleaned mesh, scan frame, millimetres (names:
  ``humerus``, ``scapula``, ``clavicle``, each part id, and
  ``<part>_origin_footprint`` / ``<part>_insertion_footprint``);
* ``mesh_report.csv``: one row per mesh and state (``raw``, ``clean``) with the
  metrics of :func:`msk_pipeline.mesh.metrics.mesh_metrics` (units in the
  column names), plus ``volume_change`` and ``hausdorff_mm`` on the clean rows.

Nothing is written for a mesh until every mesh is clean: a mesh that cannot be
repaired stops the stage with a :class:`~msk_pipeline.errors.MeshError`
naming it and the failed check, and leaves the previous artefacts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.errors import MeshError
from msk_pipeline.io.atomic import sha256_file
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.io.meshes import UNIT_TO_MM, load_mesh, mesh_bytes
from msk_pipeline.mesh.metrics import METRIC_KEYS, face_components
from msk_pipeline.mesh.repair import clean_mesh

STAGE = "clean-mesh"
REPORT = "mesh_report.csv"
BONES = ("humerus", "scapula", "clavicle")

#: Adult bone lengths (largest extent of the mesh), mm.
BONE_LENGTH_MM = {"humerus": (200.0, 400.0), "scapula": (100.0, 250.0), "clavicle": (100.0, 200.0)}
#: A bone this many times shorter or longer than its range is taken for a unit slip (smaller
#: slips are left to the checks of the later stages; test meshes are up to ~15 times small).
UNIT_SLIP_FACTOR = 20.0
#: A second body with at least this share of the largest one's area: two bones in one file.
SECOND_BODY_SHARE = 0.5
_UNIT_WORDS = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}


def mesh_name(name: str) -> str:
    """Run-folder name of a cleaned mesh."""
    return f"meshes/{name}.ply"


def footprint_mesh(part: str, end: str) -> str:
    """Name of the footprint mesh of one end ('origin' or 'insertion') of a part."""
    return f"{part}_{end}_footprint"


def mesh_jobs(meshes) -> list[dict]:
    """What to clean: ``[{name, file, kind, closed, edge_mm}]`` for a ``MeshSubjectConfig``.

    ``kind`` is bone, muscle or footprint; footprints are open surfaces.
    """
    opts = meshes.clean
    jobs = [{"name": b, "file": getattr(meshes, b), "kind": "bone", "closed": True,
             "edge_mm": opts.bone_edge_mm} for b in BONES]
    for pid, spec in meshes.parts.items():
        jobs.append({"name": pid, "file": spec.mesh, "kind": "muscle", "closed": True,
                     "edge_mm": opts.muscle_edge_mm})
        for end in ("origin", "insertion"):
            footprint = getattr(spec, end).footprint
            if footprint:
                jobs.append({"name": footprint_mesh(pid, end), "file": footprint, "kind": "footprint",
                             "closed": False, "edge_mm": opts.footprint_edge_mm})
    return jobs


def job_field(job: dict) -> str:
    """The subject-file field that names a job's mesh."""
    if job["kind"] == "bone":
        return f"meshes.{job['name']}"
    if job["kind"] == "muscle":
        return f"meshes.parts.{job['name']}.mesh"
    part, end, _ = job["name"].rsplit("_", 2)
    return f"meshes.parts.{part}.{end}.footprint"


def check_raw_mesh(raw, job: dict, unit: str, file: str) -> None:
    """Refuse a raw mesh whose size betrays a unit slip, or a bone file that holds two bones.

    A bone far outside its adult length (:data:`BONE_LENGTH_MM`) names the unit
    that would bring it into range; any mesh smaller than two target edges is
    refused too (it would be cleaned into nothing).
    """
    size = float(np.ptp(np.asarray(raw.vertices), axis=0).max())
    where = dict(file=file, field=f"mesh {job['name']}")
    if job["kind"] == "bone":
        lo, hi = BONE_LENGTH_MM[job["name"]]
        if not lo / UNIT_SLIP_FACTOR <= size <= hi * UNIT_SLIP_FACTOR:
            fits = [u for u in UNIT_TO_MM if lo <= size / UNIT_TO_MM[unit] * UNIT_TO_MM[u] <= hi]
            hint = f"is the file in {_UNIT_WORDS[fits[0]]}? Set meshes.unit: {fits[0]}" if fits else \
                "check the scale of the file"
            raise MeshError(f"{job['name']} is {size:.3g} mm long, expected {lo:g}-{hi:g} mm: {hint} "
                            f"(meshes.unit is {unit})", **where)
        areas = np.sort(np.bincount(face_components(raw), weights=raw.area_faces))[::-1]
        if len(areas) > 1 and areas[1] >= SECOND_BODY_SHARE * areas[0]:
            raise MeshError(f"holds {int((areas >= SECOND_BODY_SHARE * areas[0]).sum())} separate surfaces of "
                            f"similar size ({areas[0]:.0f} and {areas[1]:.0f} mm2); expected one {job['name']}: "
                            "are two meshes in one file?", **where)
    elif size < 2 * job["edge_mm"]:
        raise MeshError(f"is {size:.3g} mm across, smaller than two edges of clean.{job['kind']}_edge_mm "
                        f"({job['edge_mm']:g} mm): check meshes.unit (it is {unit})", **where)


def _row(job: dict, state: str, metrics: dict, **extra) -> dict:
    row = {"mesh": job["name"], "kind": job["kind"], "state": state}
    row.update({k: metrics[k] for k in METRIC_KEYS})
    row["watertight"] = bool(row["watertight"])
    row.update({"volume_change": float("nan"), "hausdorff_mm": float("nan")})
    row.update(extra)
    return row


def run_clean_mesh(run) -> list[Path]:
    """Clean every mesh of ``run.subject.meshes``; return the paths written ([] without meshes)."""
    meshes = run.subject.meshes
    if meshes is None:
        return []
    folder = RunFolder(run.folder)
    cfg = config_hash({"unit": meshes.unit, "clean": meshes.clean.model_dump(mode="json")})
    cleaned, rows, inputs, solids = [], [], {}, {}
    for job in mesh_jobs(meshes):
        path = run.subject_file(job["file"])
        raw = load_mesh(path, unit=meshes.unit, name=job["name"])
        digest = sha256_file(path)
        if job["closed"]:
            if digest in solids:
                raise MeshError(f"has the same content as {solids[digest]['file']} (the "
                                f"{solids[digest]['name']}); each bone and muscle needs its own mesh",
                                file=str(path), field=job_field(job))
            solids[digest] = job
        inputs[job["file"]] = digest
        check_raw_mesh(raw, job, meshes.unit, str(path))
        mesh, log = clean_mesh(raw, target_edge_mm=job["edge_mm"], closed=job["closed"],
                               options=meshes.clean.for_mesh(job["name"]), name=job["name"], file=str(path),
                               seed=run.config.seed, edge_field=f"clean.{job['kind']}_edge_mm")
        rows.append(_row(job, "raw", log["before"]))
        rows.append(_row(job, "clean", log["after"], volume_change=log["volume_change"],
                         hausdorff_mm=log["hausdorff_mm"]))
        cleaned.append((job, mesh, digest))
    written = []
    for job, mesh, digest in cleaned:
        written.append(folder.write_bytes(mesh_name(job["name"]), mesh_bytes(mesh), stage=STAGE,
                                          inputs={job["file"]: digest}, config_sha256=cfg))
    written.append(folder.write_csv(REPORT, pd.DataFrame(rows), stage=STAGE, inputs=inputs,
                                    config_sha256=cfg))
    return written
