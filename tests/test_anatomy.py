"""Anatomical checks on analytic meshes (box envelope, sphere bone) and on BodyParts3D."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.model import A_REST
from msk_pipeline.validation.anatomy import (
    attachment_checks,
    bone_penetration,
    path_envelope_share,
    penetration_summary,
    sample_polyline,
)

BP3D = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "bodyparts3d"


def test_sample_polyline_lengths():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(4, 6, 3)) * 0.05
    s, w = sample_polyline(p, 1e-3)
    assert np.allclose(w.sum(-1), np.linalg.norm(np.diff(p, axis=1), axis=-1).sum(-1))
    assert s.shape[:2] == w.shape


def test_envelope_share_of_a_line_leaving_a_box():
    box = trimesh.creation.box(extents=[0.02, 0.1, 0.02])        # y from -0.05 to 0.05
    pts = np.array([[[0.0, -0.03, 0.0], [0.0, 0.07, 0.0]],        # 0.08 inside of 0.1
                    [[0.0, -0.04, 0.0], [0.0, 0.04, 0.0]]])       # fully inside
    df = path_envelope_share(pts, ["a", "b"], ["P", "P"], {"P": box}, spacing=2e-4)
    assert df.loc[0, "inside_share"] == pytest.approx(0.8, abs=2e-3)
    assert df.loc[0, "max_outside_mm"] == pytest.approx(20.0, abs=0.2)
    assert df.loc[1, "inside_share"] == pytest.approx(1.0)
    assert df.loc[1, "max_outside_mm"] == 0.0
    assert df.loc[0, "length_mm"] == pytest.approx(100.0)


def test_penetration_of_a_moving_sphere_bone():
    # a humeral "head" sphere of radius 20 mm whose centre sits 30 mm down the humerus from the GH
    # centre; a fixed horizontal line at height -30 mm through the rest position of that centre
    r = 0.02
    head_rest = np.array([0.0, -0.03, 0.0])
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=r)
    sphere.apply_translation(head_rest)
    kin = movement_kinematics("abduction", stop_deg=60, step_deg=30)
    line = np.array([[-0.05, -0.03, 0.005], [0.05, -0.03, 0.005]])
    pts = np.broadcast_to(line, (kin.n_frames, 1, 2, 3))
    df = bone_penetration(pts, kin.rotation, {"humerus": sphere}, line_ids=["L"],
                          angles_deg=kin.angles_deg, spacing=3e-4)
    # analytic: the centre moves to R(theta) head_rest; chord 2 sqrt(r^2 - d^2), depth r - d
    n_cut = 0
    for f, theta in enumerate(np.radians(kin.angles_deg)):
        c = np.array([0.03 * np.sin(theta), -0.03 * np.cos(theta), 0.0])
        d = np.linalg.norm(np.cross(c - line[0], line[1] - line[0])) / np.linalg.norm(line[1] - line[0])
        chord = 2 * np.sqrt(max(r * r - d * d, 0.0)) * 1e3
        n_cut += chord > 0
        depth = max(r - d, 0.0) * 1e3
        row = df.iloc[f]
        assert row["inside_length_mm"] == pytest.approx(chord, abs=0.3)
        assert row["max_depth_mm"] == pytest.approx(depth, abs=0.2)
    summ = penetration_summary(df)
    assert summ.loc[0, "n_frames_penetrating"] == n_cut
    # a fixed bone (scapula) at the same place does not move
    fixed = bone_penetration(pts, kin.rotation, {"scapula": sphere}, line_ids=["L"], spacing=3e-4)
    assert np.allclose(fixed["inside_length_mm"], fixed["inside_length_mm"].iloc[0])


def test_penetration_by_frame_chunks_is_the_whole_answer(monkeypatch):
    # 20 frames of a line growing and sweeping through a sphere: the pieces per segment are those of the
    # longest segment over all frames, so checking 1, 8 or all frames at a time gives the same table
    from msk_pipeline.validation import anatomy
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    kin = movement_kinematics("abduction", stop_deg=95, step_deg=5)
    grow = np.linspace(0.5, 2.0, kin.n_frames)[:, None, None, None]
    line = np.array([[[-0.03, 0.0, 0.004], [0.0, 0.002, 0.0], [0.03, -0.01, 0.004]],
                     [[0.0, -0.04, 0.0], [0.0, 0.0, 0.019], [0.0, 0.04, 0.0]]])
    pts = line[None] * grow
    tables = []
    for chunk in (1, 8, kin.n_frames):
        monkeypatch.setattr(anatomy, "FRAME_CHUNK", chunk)
        tables.append(bone_penetration(pts, kin.rotation, {"humerus": sphere, "scapula": sphere},
                                       line_ids=["A", "B"], angles_deg=kin.angles_deg, spacing=1e-3))
    assert (tables[0]["inside_length_mm"] > 0).any() and (tables[0]["inside_length_mm"] == 0).any()
    for t in tables[1:]:
        assert t.equals(tables[0])


def test_attachment_distance_and_region():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.02)
    pts = np.array([[0.0, 0.025, 0.0], [0.0, 0.0, 0.01]])
    df = attachment_checks(pts, line_ids=["a", "b"], attachment="origin", bone_names=["s", "s"],
                           bones={"s": sphere},
                           regions=[((None, 20.0, None), (None, None, None)), None],
                           region_names=["top", ""])
    assert df.loc[0, "distance_mm"] == pytest.approx(5.0, abs=0.05)
    assert df.loc[0, "in_region"] == True  # noqa: E712
    assert df.loc[1, "inside_bone"] and df.loc[1, "in_region"] is None
    assert df.loc[1, "distance_mm"] == pytest.approx(10.0, abs=0.05)


@pytest.mark.shared
@pytest.mark.skipif(not BP3D.is_dir(), reason="../shared/data/real/bodyparts3d is absent")
def test_straight_line_on_bodyparts3d():
    def load(name):
        m = trimesh.load(BP3D / f"right_{name}.ply", process=False)
        m.apply_scale(1e-3)                      # LPS, mm -> m; the checks only need one frame
        return m

    env = load("deltoid_acromial")
    scap, hum = load("scapula"), load("humerus")
    env_big = env.split(only_watertight=True)
    env = max(env_big, key=lambda m: m.volume) if len(env_big) else env
    top = env.vertices[np.argmax(env.vertices[:, 2])]
    low = env.vertices[np.argmin(env.vertices[:, 2])]
    origin = scap.nearest.on_surface([top])[0][0]
    insertion = hum.nearest.on_surface([low])[0][0]
    line = np.array([[origin, insertion]])
    share = path_envelope_share(line, ["AC"], ["AC"], {"AC": env}, spacing=1e-3)
    # the straight acromion -> tuberosity line cuts through the humeral head, under the muscle
    # shell: mostly outside its envelope (why the deltoid needs an obstacle at all)
    assert share.loc[0, "inside_share"] < 0.5 and share.loc[0, "max_outside_mm"] > 5.0
    att = attachment_checks(np.array([origin, insertion]), line_ids=["AC", "AC"], attachment="both",
                            bone_names=["scapula", "humerus"], bones={"scapula": scap, "humerus": hum})
    assert np.all(att["distance_mm"] < 0.5)
    # the meshes are in their rest pose: rotation A_REST maps them onto themselves
    pen = bone_penetration(line[None], A_REST[None], {"humerus": hum, "scapula": scap}, line_ids=["AC"],
                           spacing=1e-3)
    hum_row = pen[pen["bone"] == "humerus"].iloc[0]
    assert hum_row["inside_length_mm"] > 10.0 and hum_row["max_depth_mm"] > 2.0
