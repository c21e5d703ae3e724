"""Scoring rules of the thesis scorecard on tables whose answer is known by construction, and the
geometric zero of the via-point moment arm at the closed-form torus-plane crossing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.validation import scorecard as S

ANGLES = np.arange(0.0, 91.0)
PARTS = {lid: lid[:2] for lid in S.LINES}
CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def long_table(movement: str, column: str, values: dict[str, np.ndarray]) -> pd.DataFrame:
    return pd.concat([pd.DataFrame({"movement": movement, "angle_deg": ANGLES, "line_id": lid, "part": PARTS[lid],
                                    column: v}) for lid, v in values.items()], ignore_index=True)


def crossing(movement: str, lid: str, deg: float) -> pd.DataFrame:
    return pd.DataFrame({"movement": [movement], "line_id": [lid], "part": [PARTS[lid]], "crossing_deg": [deg]})


# --- roles ----------------------------------------------------------------------------------------

def test_role_that_flips_past_the_crossing_is_a_hit_that_says_so():
    arm = np.where(ANGLES < 70, 20.0, -5.0)                     # elevator until 70 deg, then depressor
    ma = long_table("abduction", "moment_arm_fd_mm", {"AC1": arm})
    r = S.score_roles(ma, "abduction", crossings=crossing("abduction", "AC1", 69.6)).iloc[0]
    assert r["hit"] and "past θc" in r["how"]
    assert r["fraction_agree"] == pytest.approx(70 / 91)
    assert r["first_disagree_deg"] == 70.0 and r["last_disagree_deg"] == 90.0


def test_role_that_flips_before_the_crossing_or_without_one_is_a_miss():
    arm = np.where(ANGLES < 70, 20.0, -5.0)
    ma = long_table("abduction", "moment_arm_fd_mm", {"AC1": arm})
    early = S.score_roles(ma, "abduction", crossings=crossing("abduction", "AC1", 80.0)).iloc[0]
    assert not early["hit"] and "before θc = 80.0°" in early["reason"]
    none = S.score_roles(ma, "abduction").iloc[0]
    assert not none["hit"] and "no torus-plane crossing" in none["reason"]
    # the crossing does not excuse a path model that has no torus plane
    ignored = S.score_roles(ma, "abduction", crossings=crossing("abduction", "AC1", 69.6), use_crossing=False)
    assert not ignored.iloc[0]["hit"]


def test_a_miss_names_what_the_reference_model_does_there():
    ma = long_table("flexion", "moment_arm_fd_mm", {"AC6": np.where((ANGLES > 20) & (ANGLES < 51), -1.0, 2.0)})
    via = long_table("flexion", "moment_arm_fd_mm", {"AC6": np.where(ANGLES < 41, 2.0, -1.0)})
    r = S.score_roles(ma, "flexion", reference=via, reference_name="via_point").iloc[0]
    assert not r["hit"] and r["first_disagree_deg"] == 21.0
    assert r["reason"].endswith("via_point has the stated sign at 20 of these angles")       # 21-40 of 21-50


def test_the_first_of_several_crossings_of_a_line_counts():
    arm = np.where(ANGLES < 50, 20.0, -5.0)
    ma = long_table("abduction", "moment_arm_fd_mm", {"AC1": arm})
    two = pd.concat([crossing("abduction", "AC1", 80.0), crossing("abduction", "AC1", 49.5),
                     crossing("flexion", "AC1", 10.0)], ignore_index=True)
    r = S.score_roles(ma, "abduction", crossings=two).iloc[0]
    assert r["hit"] and r["crossing_deg"] == 49.5


def test_depressor_and_elevator_signs_follow_section_8_6():
    ma = long_table("flexion", "moment_arm_fd_mm", {"AC1": np.full(91, -3.0), "AC4": np.full(91, -3.0),
                                                    "CL2": np.full(91, 4.0)})
    r = S.score_roles(ma, "flexion").set_index("line_id")
    assert r.loc["AC1", "hit"] and r.loc["AC1", "stated_role"] == "depressor"      # stated antagonist in flexion
    assert not r.loc["AC4", "hit"] and r.loc["AC4", "fraction_agree"] == 0.0       # stated agonist, negative arm
    assert r.loc["CL2", "hit"] and r.loc["CL2", "how"] == "agrees at every angle"


def test_a_zero_moment_arm_is_not_an_agreement():
    ma = long_table("abduction", "moment_arm_fd_mm", {"AC2": np.where(ANGLES == 45, 0.0, 10.0)})
    r = S.score_roles(ma, "abduction").iloc[0]
    assert not r["hit"] and r["fraction_agree"] == pytest.approx(90 / 91)


# --- lengths --------------------------------------------------------------------------------------

def test_a_line_that_shortens():
    L = long_table("abduction", "length_mm", {"AC3": 200 - 0.3 * ANGLES, "CL1": 200 - 0.1 * ANGLES,
                                              "SC1": 200 + 0.2 * ANGLES})
    r = S.score_lengths(L, "abduction").set_index("line_id")
    assert r.loc["AC3", "hit"] and r.loc["AC3", "change_mm"] == pytest.approx(-27.0)
    assert not r.loc["CL1", "hit"] and "net change -9.0 mm" in r.loc["CL1", "reason"]   # stated to lengthen
    assert r.loc["SC1", "hit"]


def test_a_line_that_shortens_then_lengthens_reports_its_turn():
    L = long_table("flexion", "length_mm", {"CL1": 200 + 0.02 * (ANGLES - 40.0) ** 2 - 32.0})
    r = S.score_lengths(L, "flexion", crossings=crossing("flexion", "CL1", 40.0)).iloc[0]
    assert not r["hit"] and r["extreme_deg"] == 40.0
    assert "up to 40°" in r["reason"] and "θc = 40.0°" in r["reason"]


# --- forces ---------------------------------------------------------------------------------------

def bump(peak_n: float, at_deg: float, width_deg: float = 15.0) -> np.ndarray:
    return peak_n * np.exp(-0.5 * ((ANGLES - at_deg) / width_deg) ** 2)


def abduction_as_stated() -> dict[str, np.ndarray]:
    f = {lid: bump(50.0, 90.0) for lid in S.AC_BUT_5}
    f.update({"AC5": bump(5.0, 60.0), "CL1": np.zeros(91), "CL2": bump(8.0, 60.0), "CL3": np.zeros(91),
              "SC1": bump(0.1, 20.0), "SC2": bump(0.23, 20.0)})
    return f


def flexion_as_stated() -> dict[str, np.ndarray]:
    f = {lid: bump(2.0, 50.0) for lid in S.LINES}
    f.update({lid: bump(45.0, 82.0) for lid in S.CL})
    f.update({"AC4": bump(40.0, 85.0), "AC6": bump(35.0, 85.0), "SC1": np.zeros(91), "SC2": np.zeros(91)})
    return f


def test_forces_as_the_thesis_states_them_score_10_and_7():
    tables = {"abduction": {"simulation": long_table("abduction", "force_n", abduction_as_stated())},
              "flexion": {"simulation": long_table("flexion", "force_n", flexion_as_stated())}}
    forces = pd.concat([S.score_forces(t["simulation"], m) for m, t in tables.items()], ignore_index=True)
    assert forces["hit"].all(), forces.loc[~forces["hit"], ["id", "model", "reason"]]
    assert (forces["id"].str.startswith("A").sum(), forces["id"].str.startswith("F").sum()) == (10, 7)


@pytest.mark.parametrize("at_deg, hit", [(60.0, True), (68.0, True), (75.0, False)])
def test_force_peak_angle_of_ac5(at_deg, hit):
    f = abduction_as_stated()
    f["AC5"] = bump(5.0, at_deg)
    r = S.score_forces(long_table("abduction", "force_n", f), "abduction").set_index("id").loc["A10"]
    assert r["hit"] == hit and r["model"] == f"AC5 {at_deg:g}°"


def test_force_peak_before_the_thesis_angle_names_the_crossing():
    f = abduction_as_stated()
    f["AC2"] = bump(50.0, 74.0)
    cross = crossing("abduction", "AC2", 76.8)
    r = S.score_forces(long_table("abduction", "force_n", f), "abduction", crossings=cross).set_index("id")
    assert not r.loc["A7", "hit"] and "AC2 at 74°" in r.loc["A7", "reason"] and "AC2 76.8°" in r.loc["A7", "reason"]


def test_force_values_and_inactive_lines():
    f = abduction_as_stated()
    f["AC5"], f["CL3"] = bump(8.0, 60.0), bump(0.5, 40.0)
    r = S.score_forces(long_table("abduction", "force_n", f), "abduction").set_index("id")
    assert not r.loc["A3", "hit"] and "1.60 times" in r.loc["A3", "reason"]
    assert not r.loc["A6", "hit"] and r.loc["A1", "hit"]


def test_a_missed_peak_value_names_the_lines_that_elevate_there():
    f = abduction_as_stated()
    f["AC5"] = bump(40.0, 85.0)
    arms = {lid: np.where(ANGLES < 80, 10.0, -1.0) for lid in S.LINES}
    arms["AC5"] = np.full(91, 10.0)
    arms["CL2"] = np.where(ANGLES < 86, 10.0, -1.0)
    ma = long_table("abduction", "moment_arm_fd_mm", arms)
    r = S.score_forces(long_table("abduction", "force_n", f), "abduction", moment_arms=ma).set_index("id")
    assert r.loc["A3", "reason"] == "8.00 times the thesis's value; at 85° 2 line(s) elevate (AC5, CL2)"


def test_table_9_1_and_the_totals():
    tables = {"abduction": {"simulation": long_table("abduction", "force_n", abduction_as_stated()),
                            "lengths": long_table("abduction", "length_mm", {"AC1": 200 - 0.1 * ANGLES}),
                            "moment_arms": long_table("abduction", "moment_arm_fd_mm", {"AC1": np.ones(91)})},
              "flexion": {"simulation": long_table("flexion", "force_n", flexion_as_stated()),
                          "lengths": long_table("flexion", "length_mm", {"AC1": 200 - 0.1 * ANGLES}),
                          "moment_arms": long_table("flexion", "moment_arm_fd_mm", {"AC1": np.ones(91)})}}
    card = S.scorecard(tables)
    t = card["totals"].iloc[0]
    assert (t["abduction_of_10"], t["flexion_of_7"]) == (10, 7)
    assert (t["roles_of_24"], t["lengths_of_24"]) == (1, 1)     # AC1 elevates in abduction only, shortens in both
    t91 = card["forces"].set_index("id")
    # 45 N at 82 deg (Section 8.6.2) is 23 % above Table 9.1's 36.6 N: the thesis disagrees with itself
    assert not t91.loc["T9.1 CL force", "hit"] and t91.loc["T9.1 CL angle", "hit"]
    assert t91.loc["T9.1 AC force", "hit"] and t91.loc["T9.1 SC force", "hit"]
    assert t["table_9_1_of_6"] == 5


# --- the crossing angle and the proof -------------------------------------------------------------

def test_closed_form_crossing_is_where_the_height_changes_sign():
    rng = np.random.default_rng(3)
    o = rng.uniform([-60, -20, -60], [60, 80, 60], size=(200, 3))
    for movement in S.MOVEMENTS:
        tc = S.crossing_angles(o, movement)
        ok = np.isfinite(tc)
        assert ok.any() and (~ok).any()
        h_at = np.array([S.origin_height_mm(o[j], movement, [tc[j]])[0, 0] for j in np.flatnonzero(ok)])
        assert np.abs(h_at).max() < 1e-9
        # no sign change on a fine grid before the first crossing, nor anywhere for the lines without one
        grid = np.linspace(0.0, 90.0, 9001)
        h = S.origin_height_mm(o, movement, grid)
        for j in range(len(o)):
            changes = grid[1:][np.sign(h[1:, j]) != np.sign(h[:-1, j])]
            assert (changes.size == 0) if not ok[j] else abs(changes[0] - tc[j]) < 0.011


def test_lateral_and_anterior_origins_cross_before_90_deg_whatever_their_height():
    rng = np.random.default_rng(4)
    y = rng.uniform(1e-3, 1e4, 500)                                # any height above the plane at rest
    side = rng.uniform(1e-3, 80.0, 500)
    assert (S.crossing_angles(np.column_stack([side, y, np.zeros(500)]), "abduction") < 90).all()   # x lateral
    assert (S.crossing_angles(np.column_stack([np.zeros(500), y, -side]), "flexion") < 90).all()    # z anterior


@pytest.mark.parametrize("movement", S.MOVEMENTS)
def test_via_point_moment_arm_is_zero_at_the_closed_form_crossing(movement):
    from msk_pipeline.config.load import load_run_config
    from msk_pipeline.core.moment_arms import geometric_moment_arm, perturbation_moment_arm
    from msk_pipeline.core.paths import compute_paths
    from msk_pipeline.model.build import build_model
    from msk_pipeline.model.simulation import kinematics_of

    run = load_run_config(CONFIGS / f"thesis_{movement}.yaml")
    model, kin = build_model(run), kinematics_of(run)
    tc = S.crossing_angles(model.origin_g * 1e3, movement)
    lines = np.flatnonzero(np.isfinite(tc))
    assert len(lines) >= 3                                         # AC lines in abduction, CL lines in flexion
    for j in lines:
        at = kin.at_angles(np.array([tc[j], tc[j] + 3.0]))
        paths = compute_paths(model, at, path_model="via_point", with_points=False)
        arm = geometric_moment_arm(paths.arms, kin.axis)[:, j]
        assert abs(arm[0]) < 1e-6, (model.line_ids[j], arm[0])
        assert arm[1] < 0, model.line_ids[j]                       # a depressor past the crossing
        fd = perturbation_moment_arm(
            lambda rot: compute_paths(model, rot, path_model="via_point", with_points=False).lengths,
            _one_angle(kin, tc[j]))
        assert abs(fd[0, j]) < 1e-6
    # the factorised form of the proof, m = h det[n, C, nu] / |O - C|, at every angle of the movement
    paths = compute_paths(model, kin.rotation, path_model="via_point", with_points=False)
    nu = kin.rotation @ np.array([0.0, 0.0, -1.0])                   # proximal normal of the torus plane
    c, o = paths.action_point, model.origin_g[None]
    h = np.einsum("fnk,fk->fn", np.broadcast_to(o, c.shape), nu)     # the plane passes through the GH centre
    det = np.einsum("k,fnk->fn", kin.axis, np.cross(c, nu[:, None, :]))
    m = h * det / np.linalg.norm(o - c, axis=-1)
    assert np.allclose(geometric_moment_arm(paths.arms, kin.axis), m, atol=1e-12)
    assert np.allclose(h * 1e3, S.origin_height_mm(model.origin_g * 1e3, movement, kin.angles_deg), atol=1e-9)


def _one_angle(kin, angle_deg: float):
    """A stand-in for ``Kinematics`` with one frame at ``angle_deg`` (what perturbation_moment_arm reads)."""
    class One:
        angles_deg = np.array([angle_deg])
        n_frames = 1

        @staticmethod
        def at_angles(a):
            return kin.at_angles(a)
    return One()
