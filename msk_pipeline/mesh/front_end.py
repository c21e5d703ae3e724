"""Frames, PCSA and attachment points of a mesh subject (the ``attachments`` stage's computation).

Pure: the meshes come through ``mesh(name)`` (the stage's reader, which records what it
read); nothing is written here.
"""

from __future__ import annotations

import json
from dataclasses import asdict, fields

import numpy as np
import pandas as pd

from msk_pipeline.errors import MskError
from msk_pipeline.mesh import attachments as att
from msk_pipeline.mesh.frames import ShoulderFrames, build_frames
from msk_pipeline.mesh.jobs import footprint_mesh, mesh_name
from msk_pipeline.mesh.pcsa import PartPcsa, midline_length_mm, part_pcsa
from msk_pipeline.mesh.sections import part_section

#: The lines of a part are numbered along their origins from anterior to posterior
#: (global +Z), or medial to lateral when the origins spread across that (global +X).
ORDER_PREFERENCE = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0))


def footprint_name(part: str, end: str) -> str:
    """Run-folder name of a cleaned footprint mesh (``end`` is 'origin' or 'insertion')."""
    return mesh_name(footprint_mesh(part, end))


def mesh_parts(run) -> list:
    """Subject parts that get their geometry from meshes, in subject order (validated)."""
    mc = run.subject.meshes
    ids = [p.id for p in run.subject.parts]
    unknown = sorted(set(mc.parts) - set(ids))
    if unknown:
        raise MskError(f"mesh parts {unknown} are not part ids of the subject (known: {ids})",
                       file=str(run.subject_path), field="meshes.parts")
    missing = [p.id for p in run.subject.parts if p.lines is None and p.id not in mc.parts]
    if missing:
        raise MskError(f"parts {missing} have no lines and no mesh", file=str(run.subject_path),
                       field="meshes.parts")
    return [p for p in run.subject.parts if p.id in mc.parts]


def frames_table(fr: ShoulderFrames) -> pd.DataFrame:
    rows = [("gh_center_humerus", "humerus", fr.gh_humerus_mm),
            ("humerus_top", "humerus", fr.humerus_top_humerus_mm),
            ("gh_center_scan", "scan", fr.gh_scan),
            ("humerus_cog_scan", "scan", fr.cog_scan),
            ("humerus_top_scan", "scan", fr.humerus_top_scan)]
    return pd.DataFrame({"name": [r[0] for r in rows], "frame": [r[1] for r in rows],
                         "x_mm": [float(r[2][0]) for r in rows], "y_mm": [float(r[2][1]) for r in rows],
                         "z_mm": [float(r[2][2]) for r in rows]})


def frames_json(fr: ShoulderFrames) -> str:
    return json.dumps(fr.to_dict(), indent=2, sort_keys=True) + "\n"


def _area_nodes(run, reader, bone_dist: dict, fr: ShoulderFrames, part_id: str, end: str):
    mc = run.subject.meshes
    spec = getattr(mc.parts[part_id], end)
    where = f"meshes.parts.{part_id}.{end}"
    if spec.footprint is not None:
        nodes = att.surface_nodes(reader.mesh(footprint_name(part_id, end)), spacing_mm=mc.grid_spacing_mm)
        how = "footprint"
    else:
        if spec.bone not in bone_dist:
            bone_dist[spec.bone] = att.TriangleSoupDistance.of_mesh(reader.mesh(mesh_name(spec.bone)))
        nodes = att.contact_nodes(reader.mesh(mesh_name(part_id)), bone_dist[spec.bone],
                                  tolerance_mm=spec.contact_tolerance_mm, spacing_mm=mc.grid_spacing_mm)
        how = f"contact with the {spec.bone} within {spec.contact_tolerance_mm} mm"
    if spec.region is not None and len(nodes):
        pts = fr.to_frame(nodes.points, spec.region.frame)
        nodes = nodes.subset(att.box_mask(pts, spec.region.min_mm, spec.region.max_mm))
        how += f" inside the {spec.region.frame}-frame region"
        if spec.region_name:
            how += f" ({spec.region_name})"
    if len(nodes) == 0:
        raise MskError(f"the attachment area is empty ({how})", file=str(run.subject_path), field=where)
    return nodes


def compute_attachments(run, reader):
    """Everything the stage writes, as data frames and the frames object (nothing written).

    ``reader.mesh(name)`` gives the cleaned mesh of a run-folder name (:func:`mesh_name`).
    """
    mc = run.subject.meshes
    parts = mesh_parts(run)
    fr = build_frames(reader.mesh(mesh_name("humerus")), reader.mesh(mesh_name("scapula")),
                      reader.mesh(mesh_name("clavicle")), overrides=mc.frames, side=run.subject.side)
    gh_z = float(fr.gh_humerus_mm[2])
    bone_dist: dict = {}
    pcsa_rows, line_rows = [], []
    for part in parts:
        muscle = reader.mesh(mesh_name(part.id))
        o_nodes = _area_nodes(run, reader, bone_dist, fr, part.id, "origin")
        i_nodes = _area_nodes(run, reader, bone_dist, fr, part.id, "insertion")
        section = part_section(muscle, to_humerus=fr.scan_to_humerus, z_mm=gh_z, gh_z_mm=gh_z,
                               name=f"meshes.parts.{part.id} ({mesh_name(part.id)})")
        via = np.array([section.centroid.x, section.centroid.y, gh_z])
        length = midline_length_mm(fr.to_humerus(o_nodes.centroid), fr.to_humerus(i_nodes.centroid), via)
        res = part_pcsa(part.id, volume_mm3=float(muscle.volume), length_mm=length,
                        lines_per_cm2=mc.lines_per_cm2, n_lines=part.n_lines,
                        pcsa_for_lines_cm2=part.pcsa_cm2)
        pcsa_rows.append(res)
        n = res.n_lines
        seed, n_init = run.config.seed, mc.kmeans_inits
        origins = att.attachment_points(o_nodes, n, seed=seed, n_init=n_init,
                                        what=f"meshes.parts.{part.id}.origin")
        insertions = att.attachment_points(i_nodes, n, seed=seed, n_init=n_init,
                                           what=f"meshes.parts.{part.id}.insertion")
        insertions = insertions[att.pair_min_distance(origins, insertions)]
        o_g = fr.to_global(origins)
        i_h = fr.to_humerus(insertions)
        order = att.order_across(o_g, prefer=ORDER_PREFERENCE)
        for k, j in enumerate(order):
            line_rows.append({"line_id": f"{part.id}{k + 1}", "part": part.id,
                              "origin_x_mm": o_g[j, 0], "origin_y_mm": o_g[j, 1], "origin_z_mm": o_g[j, 2],
                              "insertion_x_mm": i_h[j, 0], "insertion_y_mm": i_h[j, 1],
                              "insertion_z_mm": i_h[j, 2]})
    pcsa = pd.DataFrame([asdict(r) for r in pcsa_rows], columns=[f.name for f in fields(PartPcsa)])
    return fr, pcsa, pd.DataFrame(line_rows)
