"""Stage ``tori``: torus centres and radii, and the bone ellipse (thesis Sections 7.2, 8.2.3).

Reads ``frames.json`` and ``attachments.csv`` (stage ``attachments``) and the
cleaned humerus and part meshes (stage ``clean-mesh``); writes

* ``tori.csv``: line_id, part, x_mm, y_mm, z_mm, radius_mm (humerus frame);
* ``bone_ellipse.csv``: center_x_mm, center_y_mm, a_mm, b_mm (humerus frame),
  the humerus section in the torus plane replaced by an ellipse.

Per part, the section in the horizontal plane through the GH centre gets a
regular node grid (``grid_spacing_mm``), k-means gives one centre per line;
centres are assigned to lines by minimum total path length origin -> centre ->
insertion, and each radius is ``|z_torus - z_origin|`` (Step II).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.core.model import A_REST
from msk_pipeline.errors import MskError
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.mesh.attachments import assign_tori
from msk_pipeline.mesh.frames import ShoulderFrames
from msk_pipeline.mesh.jobs import mesh_name
from msk_pipeline.mesh.sections import (
    bone_section,
    part_section,
    section_ellipse,
    section_polygon,
    torus_centres,
    torus_radii,
)
from msk_pipeline.stages.attachments import STAGE as ATT_STAGE
from msk_pipeline.stages.attachments import MeshReader

STAGE = "tori"
#: A torus whose radius (height of the origin above the torus plane) is below this is refused.
MIN_RADIUS_MM = 1.0


def compute_tori(run, reader: MeshReader):
    """(tori data frame, bone-ellipse data frame), nothing written."""
    mc = run.subject.meshes
    desc = json.loads(reader.artefact("frames.json", expect_stage=ATT_STAGE))
    fr = ShoulderFrames.from_dict(desc)
    lines = pd.read_csv(io.BytesIO(reader.artefact("attachments.csv", expect_stage=ATT_STAGE)))
    T = fr.scan_to_humerus
    gh_h = np.asarray(desc["gh_center_humerus_mm"], dtype=float)   # the value frames.csv carries
    gh_z = float(gh_h[2])
    rows = []
    for part, group in lines.groupby("part", sort=False):
        n = len(group)
        poly = part_section(reader.mesh(mesh_name(part)), to_humerus=T, z_mm=gh_z, gh_z_mm=gh_z,
                            name=f"meshes.parts.{part} ({mesh_name(part)})")
        c2 = torus_centres(poly, n, spacing_mm=mc.grid_spacing_mm, seed=run.config.seed,
                           n_init=mc.kmeans_inits, what=f"torus plane section of part {part}")
        tori = np.c_[c2, np.full(n, gh_z)]
        o_g = group[["origin_x_mm", "origin_y_mm", "origin_z_mm"]].to_numpy(float)
        o_h = o_g @ A_REST + gh_h          # p_h = A_REST^T p_g + gh_h, row-wise
        i_h = group[["insertion_x_mm", "insertion_y_mm", "insertion_z_mm"]].to_numpy(float)
        tori = tori[assign_tori(o_h, i_h, tori)]
        radius = torus_radii(tori[:, 2], o_h[:, 2])
        for line_id, t, r in zip(group["line_id"], tori, radius, strict=True):
            if r < MIN_RADIUS_MM:
                raise MskError(f"torus radius {r:.3f} mm of line {line_id} is below {MIN_RADIUS_MM} mm: "
                               "its origin lies in the torus plane (Step II of Section 7.2)",
                               file=str(run.folder / "attachments.csv"), field=line_id)
            rows.append({"line_id": line_id, "part": part, "x_mm": t[0], "y_mm": t[1], "z_mm": t[2],
                         "radius_mm": r})
    bone = section_polygon(reader.mesh(mesh_name("humerus")), to_humerus=T, z_mm=gh_z)
    if bone.is_empty:
        raise MskError("the torus plane through the GH centre misses the humerus mesh",
                       field=mesh_name("humerus"))
    ell = section_ellipse(bone_section(bone, near_xy=gh_h[:2]))
    ellipse = pd.DataFrame({"center_x_mm": [ell.center[0]], "center_y_mm": [ell.center[1]],
                            "a_mm": [ell.a], "b_mm": [ell.b]})
    return pd.DataFrame(rows), ellipse


def input_names(run) -> list[str]:
    """Run-folder artefacts the stage reads (for freshness checks)."""
    return sorted({"frames.json", "attachments.csv", mesh_name("humerus"),
                   *(mesh_name(p) for p in run.subject.meshes.parts)})


def stage_config_hash(run) -> str:
    mc = run.subject.meshes
    return config_hash({"grid_spacing_mm": mc.grid_spacing_mm, "kmeans_inits": mc.kmeans_inits,
                        "seed": run.config.seed})


def run_tori(run) -> list[Path]:
    """Run the stage; returns the artefacts written ([] for a subject without meshes)."""
    if run.subject.meshes is None:
        return []
    folder = RunFolder(run.folder)
    reader = MeshReader(folder)
    tori, ellipse = compute_tori(run, reader)
    kw = dict(stage=STAGE, inputs=dict(reader.inputs), config_sha256=stage_config_hash(run))
    return [folder.write_csv("tori.csv", tori, **kw),
            folder.write_csv("bone_ellipse.csv", ellipse, **kw)]
