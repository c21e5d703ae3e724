"""The mesh front end run as the CLI runs it: clean-mesh -> attachments -> tori -> simulate.

On the bundled subject (generated into a temporary folder) the recovered geometry must land
near what the generator was built around; on the BodyParts3D meshes (../shared) the stages must
meet the cleaning guarantees and put the geometry where anatomy has it.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.load import load_run_config
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.pipeline import STAGE_BY_NAME, run_stage
from tests.conftest import CONFIGS, ROOT, shared_or_skip

FRONT = ("clean-mesh", "attachments", "tori", "simulate")


def _run_front_end(tmp_path, subject_path, name: str):
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(f"name: {name}\nsubject: {subject_path}\n"
                   "movement: {kind: abduction, start_deg: 0, stop_deg: 90, step_deg: 5}\n"
                   f"output: {{root: {tmp_path / 'processed'}, reports: {tmp_path / 'reports'}}}\n")
    run = load_run_config(cfg)
    for stage in FRONT:
        run_stage(run, STAGE_BY_NAME[stage])
    return run


@pytest.mark.slow
def test_bundled_subject_round_trip(tmp_path):
    import shutil
    import subprocess
    import sys

    raw = tmp_path / "raw"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "make_synthetic_subject.py"), "--out", str(raw)],
                   check=True, capture_output=True)
    subject = tmp_path / "subject.yaml"
    text = (CONFIGS / "subjects" / "synthetic_shoulder.yaml").read_text()
    subject.write_text(text.replace("../../data/raw/synthetic_shoulder/", f"{raw}/"))
    shutil.copy(raw / "ground_truth.json", tmp_path / "ground_truth.json")
    run = _run_front_end(tmp_path, subject, "synthetic")
    folder = RunFolder(run.folder)
    report = folder.read_csv("mesh_report.csv")
    clean = report[report["state"] == "clean"]
    assert clean["watertight"].all()
    assert (clean["n_components"] == 1).all()
    assert (clean["volume_change"].abs() <= 0.02).all() and (clean["hausdorff_mm"] <= 1.0).all()
    pcsa = folder.read_csv("pcsa.csv").set_index("part")
    assert pcsa["n_lines"].to_dict() == {"AC": 7, "CL": 3, "SC": 2}           # Table 8.1
    sys.path.insert(0, str(ROOT / "scripts"))
    from compare_synthetic import compare

    res = compare(run.folder, tmp_path / "ground_truth.json")
    assert res["gh_centre_mm"] < 1.0
    for key, limit in (("origin", 15.0), ("insertion", 25.0), ("torus", 20.0)):
        d = np.array(list(res[key].values()))
        assert d.max() < limit, (key, res[key])
        assert np.median(d) < limit / 2
    sim = folder.read_csv("simulation.csv")
    assert np.isfinite(sim["force_n"]).all() and (sim["active_force_n"] >= -1e-9).all()


@pytest.mark.slow
def test_bodyparts3d_front_end_is_anatomical(tmp_path):
    shared_or_skip("data", "real", "bodyparts3d", "right_humerus.ply")
    run = _run_front_end(tmp_path, CONFIGS / "subjects" / "bodyparts3d.yaml", "bp3d")
    folder = RunFolder(run.folder)
    clean = folder.read_csv("mesh_report.csv")
    clean = clean[clean["state"] == "clean"]
    assert clean["watertight"].all() and (clean["volume_change"].abs() <= 0.02).all()
    limits = {"CL": 8.0}                       # the documented per-mesh override (genus-26 atlas part)
    for row in clean.itertuples():
        assert row.hausdorff_mm <= limits.get(row.mesh, 1.0), row.mesh
    frames = json.loads(folder.read_bytes("frames.json"))
    att = folder.read_csv("attachments.csv")
    tori = folder.read_csv("tori.csv")
    gh = np.asarray(frames["gh_center_humerus_mm"])
    length = frames["humerus_length_mm"]
    # insertions on the lateral humerus, 30-60 % of its length below the head
    below = att["insertion_z_mm"] - (gh[2] - frames["head_radius_mm"])
    assert ((below > 0.3 * length) & (below < 0.6 * length)).all()
    assert (att["insertion_x_mm"] > 0).all()
    # origins above the joint, clavicular -> acromial -> scapular from anterior to posterior,
    # acromial lateral of the others
    o = att.groupby("part")[["origin_x_mm", "origin_z_mm"]].mean()
    assert (att["origin_y_mm"] > 0).all()
    assert o.loc["CL", "origin_z_mm"] < o.loc["AC", "origin_z_mm"] < o.loc["SC", "origin_z_mm"]
    assert o.loc["AC", "origin_x_mm"] > max(o.loc["CL", "origin_x_mm"], o.loc["SC", "origin_x_mm"])
    # torus centres outside the humeral head section
    e = folder.read_csv("bone_ellipse.csv").iloc[0]
    level = ((tori["x_mm"] - e.center_x_mm) / e.a_mm) ** 2 + ((tori["y_mm"] - e.center_y_mm) / e.b_mm) ** 2
    assert (level > 1).all()
    assert isinstance(folder.read_csv("simulation.csv"), pd.DataFrame)
