"""One PathFlag for all degenerate path geometry, and its diagnostics (msk_pipeline.core.flags)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from msk_pipeline.config.load import load_run_config
from msk_pipeline.core.flags import DEGENERATE, PathFlag, flag_diagnostics
from msk_pipeline.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
ALL = PathFlag(sum(int(m) for m in PathFlag))


def test_bit_values_are_those_of_the_artefacts():
    # paths.npz keeps these bits: changing one changes every artefact with a flag
    assert {m.name: int(m) for m in PathFlag} == {
        "INSIDE_SPHERE": 1, "ON_AXIS": 2, "BONE_SHIFT": 4, "LIFT_OFF": 8, "INSIDE_OBSTACLE": 16,
        "WRONG_SIDE": 32, "AMBIGUOUS": 64, "NOT_CONVERGED": 128}


def test_every_member_has_one_kind_and_one_message():
    kinds = [m.kind for m in PathFlag]
    assert len(set(kinds)) == len(kinds)
    for m in PathFlag:
        assert m.kind.isidentifier() and m.message and isinstance(m.degenerate, bool)
    # the kinds of diagnostics.csv that existed before stay the same
    assert PathFlag.INSIDE_SPHERE.kind == "attachment_inside_torus"
    assert PathFlag.ON_AXIS.kind == "attachment_on_torus_axis"
    assert PathFlag.INSIDE_SPHERE.message == "attachment inside its torus circle: wrapped on the circle through it"
    assert PathFlag.ON_AXIS.message == "attachment on the torus axis: wrapping plane undefined"
    # lift-off is the obstacle-set method working as designed, not degenerate
    assert DEGENERATE == ALL & ~PathFlag.LIFT_OFF


def test_every_member_reaches_the_diagnostics():
    members = list(PathFlag)
    angles = np.arange(0.0, 10.0)
    flags = np.zeros((10, len(members) + 1), dtype=np.int64)
    for j, m in enumerate(members):                 # line j has member j at frames j/2 .. j/2 + 3
        flags[j // 2: j // 2 + 4, j] |= m
    flags[[1, 7], -1] = int(PathFlag.WRONG_SIDE | PathFlag.AMBIGUOUS)   # two members, two separate frames
    line_ids = [f"L{j}" for j in range(flags.shape[1])]
    diag = flag_diagnostics(flags, angles, line_ids, "abduction", include=ALL)
    got = {(i["kind"], i["line_id"]): i for i in diag.items}
    assert len(got) == len(diag.items) == len(members) + 2
    for j, m in enumerate(members):
        item = got[(m.kind, f"L{j}")]
        first = float(j // 2)
        assert (item["n_frames"], item["first_angle_deg"], item["last_angle_deg"]) == (4, first, first + 3)
        assert item["movement"] == "abduction"
        assert item["message"] == f"L{j}: {m.message} at 4 frame(s), {first:g}-{first + 3:g} deg"
    last = line_ids[-1]
    for m in (PathFlag.WRONG_SIDE, PathFlag.AMBIGUOUS):
        item = got[(m.kind, last)]
        assert (item["n_frames"], item["first_angle_deg"], item["last_angle_deg"]) == (2, 1.0, 7.0)
    # by default the informational lift-off is left out, every degenerate member is in
    default = flag_diagnostics(flags, angles, line_ids, "abduction")
    assert {i["kind"] for i in default.items} == {m.kind for m in PathFlag if m.degenerate}
    assert not flag_diagnostics(np.zeros_like(flags), angles, line_ids, "abduction", include=ALL)


def test_flag_diagnostics_refuses_mismatched_shapes():
    with pytest.raises(InputError, match="shape"):
        flag_diagnostics(np.zeros((3, 2), dtype=np.int64), np.arange(4.0), ["A", "B"], "abduction")


def test_attachments_inside_a_large_obstacle_are_reported(tmp_path):
    # the probe of issue 12: the thesis subject, obstacle_set paths over a 150 mm head sphere; every
    # attachment lies inside it, so every line falls back to the straight line at every frame
    from msk_pipeline.model.build import build_model
    from msk_pipeline.model.simulation import kinematics_of, paths_of

    cfg = {"name": "probe", "subject": str(ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"),
           "movement": {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 1},
           "paths": {"model": "obstacle_set", "obstacles": {"head_radius_mm": 150}},
           "output": {"root": str(tmp_path / "out"), "reports": str(tmp_path / "reports")}}
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(cfg))
    run = load_run_config(tmp_path / "run.yaml")
    model, kin = build_model(run), kinematics_of(run)
    r = paths_of(run, model, kin.rotation)
    assert r.model == "obstacle_set"
    assert np.all(r.flags & PathFlag.INSIDE_OBSTACLE)
    chord = np.linalg.norm(model.to_humerus(model.origin_g, kin.rotation) - model.insertion_h, axis=-1)
    assert np.allclose(r.lengths, chord, rtol=0, atol=1e-12)          # the straight-line fallback
    diag = flag_diagnostics(r.flags, kin.angles_deg, model.line_ids, kin.movement)
    assert [i["kind"] for i in diag.items] == ["attachment_inside_obstacle"] * model.n_lines
    assert [i["line_id"] for i in diag.items] == list(model.line_ids)
    assert all(i["n_frames"] == kin.n_frames and i["first_angle_deg"] == 0 and i["last_angle_deg"] == 90
               for i in diag.items)
    assert "fell back to a straight line" in diag.items[0]["message"]


@pytest.mark.parametrize("config", ["thesis_abduction.yaml", "thesis_flexion.yaml"])
def test_thesis_configs_have_no_path_flags(config):
    # diagnostics.csv of the thesis runs stays as it was: their paths raise no flag at all
    from msk_pipeline.model.build import build_model
    from msk_pipeline.model.simulation import kinematics_of, paths_of

    run = load_run_config(ROOT / "configs" / config)
    model, kin = build_model(run), kinematics_of(run)
    r = paths_of(run, model, kin.rotation, with_points=False)
    assert not r.flags.any()
    assert not flag_diagnostics(r.flags, kin.angles_deg, model.line_ids, kin.movement)


def test_probe_head_inside_obstacle_reaches_diagnostics():
    """The thesis subject with a 150 mm head: every line falls back to a straight line, and says so."""
    from msk_pipeline import load_run, simulate
    from tests.conftest import CONFIGS

    run = load_run(CONFIGS / "thesis_abduction.yaml")
    run = run.with_config(run.config.set_params(**{"paths.model": "obstacle_set",
                                                   "paths.obstacles.head_radius_mm": 150.0,
                                                   "movement.step_deg": 10.0}))
    result = simulate(run)
    items = [d for d in result.diagnostics.items if d["kind"] == "attachment_inside_obstacle"]
    assert {d["line_id"] for d in items} == set(result.line_ids)
    assert all(d["n_frames"] == result.kinematics.n_frames for d in items)
