"""The attachments and tori stages on the real BodyParts3D right shoulder (../shared).

The raw atlas meshes are written into the run folder as if ``clean-mesh`` had
made them (cleaning is tested in test_clean_mesh.py), so this file tests only
the geometry front end.  Anatomical expectations: PROVENANCE.md of the data
(contacts, deltoid tuberosity about 45-50 % of the humerus length below the
head top) and the LPS scan frame (+X left, +Y posterior, +Z superior).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tests.conftest import CONFIGS, shared_or_skip

pytestmark = pytest.mark.shared

BP3D = ("data", "real", "bodyparts3d")


@pytest.fixture(scope="module")
def bp3d(tmp_path_factory):
    shared_or_skip(*BP3D, "right_humerus.ply")
    from msk_pipeline.config import load_run_config
    from msk_pipeline.io.manifest import RunFolder
    from msk_pipeline.io.meshes import load_mesh, mesh_bytes
    from msk_pipeline.mesh.jobs import mesh_name
    from msk_pipeline.stages.attachments import run_attachments
    from msk_pipeline.stages.tori import run_tori

    run = load_run_config(CONFIGS / "bodyparts3d_abduction.yaml")
    out = tmp_path_factory.mktemp("bp3d")
    run = run.with_config(run.config.set_params(**{"output.root": str(out)}))
    mc = run.subject.meshes
    meshes = {"humerus": mc.humerus, "scapula": mc.scapula, "clavicle": mc.clavicle,
              **{k: v.mesh for k, v in mc.parts.items()}}
    loaded = {}
    folder = RunFolder(run.folder)
    for name, rel in meshes.items():
        loaded[name] = load_mesh(run.subject_file(rel))
        folder.write_bytes(mesh_name(name), mesh_bytes(loaded[name]), stage="clean-mesh")
    written = run_attachments(run) + run_tori(run)
    tables = {p.name: pd.read_csv(p) for p in written if p.suffix == ".csv"}
    import json
    frames = json.loads((run.folder / "frames.json").read_text())
    return run, loaded, tables, frames


def _scan(frames, points_h):
    T = np.asarray(frames["scan_to_humerus"])
    return (np.asarray(points_h, float) - T[:3, 3]) @ T[:3, :3]


def _scan_from_global(frames, points_g):
    T = np.asarray(frames["scan_to_global"])
    return (np.asarray(points_g, float) - T[:3, 3]) @ T[:3, :3]


def test_stage_outputs(bp3d):
    run, _, t, _ = bp3d
    lines, pcsa, tori = t["attachments.csv"], t["pcsa.csv"], t["tori.csv"]
    assert list(pcsa["part"]) == ["AC", "CL", "SC"]
    assert (pcsa["n_lines"] >= 1).all()
    assert pcsa.groupby("part")["n_lines"].first().to_dict() == lines.groupby("part").size().to_dict()
    assert list(lines["line_id"]) == list(tori["line_id"])
    for part, n in zip(pcsa["part"], pcsa["n_lines"], strict=True):
        assert list(lines.loc[lines["part"] == part, "line_id"]) == [f"{part}{k}" for k in range(1, n + 1)]
    # PCSA = volume / length with the atlas volumes (PROVENANCE.md: 93.17, 54.99, 170.27 cm3)
    assert pcsa["volume_cm3"].round(1).tolist() == [93.2, 55.0, 170.3]
    assert np.allclose(pcsa["pcsa_cm2"], pcsa["volume_cm3"] * 1000 / pcsa["length_mm"] / 100, rtol=1e-5)
    assert pcsa["length_mm"].between(120, 200).all()     # the deltoid is 12-20 cm long


def test_gh_centre_sits_against_the_glenoid(bp3d):
    import trimesh
    _, m, _, frames = bp3d
    gh = np.asarray(frames["gh_center_scan_mm"])
    r = frames["head_radius_mm"]
    assert 20.0 < r < 27.0                                 # adult humeral head
    _, gap, _ = trimesh.proximity.closest_point(m["scapula"], [gh])
    assert 0.0 < gap[0] - r < 4.0                           # the joint space is a few mm


def test_default_lateral_from_anatomy_matches_the_scan(bp3d):
    from msk_pipeline.mesh.frames import build_frames

    _, m, _, _ = bp3d
    fr = build_frames(m["humerus"], m["scapula"], m["clavicle"])
    lateral_scan = np.array([-1.0, 0.0, 0.0])              # LPS: right is -X
    assert np.degrees(np.arccos(fr.rotation[0] @ lateral_scan)) < 12.0
    assert np.degrees(np.arccos(fr.rotation[2] @ [0, 1, 0])) < 15.0   # posterior = +Y
    assert np.degrees(np.arccos(fr.rotation[1] @ [0, 0, 1])) < 12.0   # superior ~ +Z


def test_insertions_on_the_deltoid_tuberosity(bp3d):
    _, m, t, frames = bp3d
    lines = t["attachments.csv"]
    ins_h = lines[["insertion_x_mm", "insertion_y_mm", "insertion_z_mm"]].to_numpy(float)
    top_z = frames["humerus_top_humerus_mm"][2]
    frac = (ins_h[:, 2] - top_z) / frames["humerus_length_mm"]
    assert ((frac > 0.33) & (frac < 0.55)).all(), frac      # about 40 % down the humerus
    assert (ins_h[:, 0] > 5.0).all()                        # lateral of the long axis
    d = np.abs(m["humerus"].nearest.signed_distance(_scan(frames, ins_h)))
    assert (d < 2.5).all()                                  # on the bone (contact tolerance 2 mm)


def test_origins_on_acromion_clavicle_and_spine(bp3d):
    import trimesh
    _, m, t, frames = bp3d
    lines = t["attachments.csv"]
    for part, bone in (("AC", "scapula"), ("CL", "clavicle"), ("SC", "scapula")):
        sel = lines[lines["part"] == part]
        o_scan = _scan_from_global(frames, sel[["origin_x_mm", "origin_y_mm", "origin_z_mm"]].to_numpy(float))
        _, d, _ = trimesh.proximity.closest_point(m[bone], o_scan)
        assert (d < 2.5).all(), (part, d)
        if part == "AC":      # acromion: top of the scapula, lateral
            assert (o_scan[:, 2] > 1328).all() and (o_scan[:, 0] < -140).all()
        if part == "CL":      # lateral third of the clavicle (X -145 ... -10)
            assert (o_scan[:, 0] < -100).all()
        if part == "SC":      # posterior (scan +Y) of the acromial origins
            ac = _scan_from_global(frames, lines.loc[lines["part"] == "AC", ["origin_x_mm", "origin_y_mm",
                                                                             "origin_z_mm"]].to_numpy(float))
            assert o_scan[:, 1].mean() > ac[:, 1].mean()
    # all origins above the GH centre (global Y), as the torus radius needs
    assert (lines["origin_y_mm"] > 5.0).all()


def test_tori_outside_the_humerus_in_the_gh_plane(bp3d):
    _, m, t, frames = bp3d
    tori, lines, ell = t["tori.csv"], t["attachments.csv"], t["bone_ellipse.csv"]
    gh = frames["gh_center_humerus_mm"]
    assert np.allclose(tori["z_mm"], gh[2], atol=1e-6)
    t_h = tori[["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    assert not m["humerus"].contains(_scan(frames, t_h)).any()
    # radius = height of the origin above the torus plane (Step II), via both frames
    assert np.allclose(tori["radius_mm"], lines["origin_y_mm"], atol=1e-5)
    # parts around the head: clavicular anterior (humerus -Y), scapular posterior (+Y)
    by = tori.groupby("part")["y_mm"].mean()
    assert by["CL"] < by["AC"] < by["SC"]
    # the humeral-head section: an ellipse of the head's size around the GH centre
    e = ell.iloc[0]
    assert 18 < e["b_mm"] <= e["a_mm"] < 28
    assert np.hypot(e["center_x_mm"] - gh[0], e["center_y_mm"] - gh[1]) < 5.0
