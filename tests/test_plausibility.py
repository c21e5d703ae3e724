"""Force jumps and their causes (core/plausibility.py), on constructed cases and the shipped configs."""

from __future__ import annotations

import numpy as np
import pytest

from msk_pipeline.core.plausibility import force_jumps, plausibility_warnings
from tests.conftest import CONFIGS

ANGLES = np.arange(0.0, 11.0)


def _jumps(forces, **kw):
    kw.setdefault("needs_reserve", np.zeros(ANGLES.size, bool))
    kw.setdefault("crossings", {})
    kw.setdefault("prime_movers", set())
    return force_jumps(ANGLES, forces, ["A", "B"], **kw)


def test_smooth_forces_have_no_jump():
    forces = np.stack([25.0 * ANGLES, 300.0 - 29.0 * ANGLES], axis=1)     # 25 and 29 N/deg
    assert _jumps(forces) == []


def test_causes():
    forces = np.zeros((ANGLES.size, 2))
    forces[6:, 0] = 100.0                       # line A jumps between 5 and 6 deg
    assert [j["cause"] for j in _jumps(forces)] == ["unexplained"]
    near = _jumps(forces, crossings={"B": [7.5]}, prime_movers={"B"})
    assert near[0]["cause"] == "prime_mover_crossing" and "B at 7.5" in near[0]["detail"]
    far = _jumps(forces, crossings={"B": [8.5]}, prime_movers={"B"})      # more than two frames away
    assert far[0]["cause"] == "unexplained"
    not_prime = _jumps(forces, crossings={"B": [5.5]}, prime_movers=set())
    assert not_prime[0]["cause"] == "unexplained"
    reserve = np.zeros(ANGLES.size, bool)
    reserve[6] = True
    assert _jumps(forces, needs_reserve=reserve)[0]["cause"] == "saturated"
    full = np.zeros(forces.shape, bool)
    full[5, 1] = True
    sat = _jumps(forces, at_capacity=full)[0]
    assert sat["cause"] == "saturated" and sat["detail"] == "at capacity: B"
    assert sat["from_angle_deg"] == 5.0 and sat["to_angle_deg"] == 6.0 and sat["jump_n_per_deg"] == 100.0


@pytest.mark.parametrize("config", ["thesis_abduction.yaml", "thesis_flexion.yaml", "thesis_abduction_axis.yaml",
                                    "thesis_flexion_axis.yaml", "thesis_abduction_literal.yaml",
                                    "thesis_flexion_literal.yaml", "extension.yaml"])
def test_shipped_configs_pull_and_every_jump_has_a_cause(config):
    from msk_pipeline import build_model, simulate
    from msk_pipeline.config import load_run_config
    from msk_pipeline.model.tables import simulation_tables

    run = load_run_config(CONFIGS / config)
    res = simulate(run, build_model(run))
    assert (res.forces.total_force_n >= 0).all()
    table = simulation_tables(res)["plausibility.csv"]
    jumps = table[table["kind"] == "force_jump"]
    assert (jumps["cause"] != "unexplained").all(), jumps[jumps["cause"] == "unexplained"].to_dict("records")
    # the jumps the table lists are exactly those above 30 N per degree
    rate = np.abs(np.diff(res.forces.total_force_n, axis=0)) / np.diff(res.kinematics.angles_deg)[:, None]
    assert len(jumps) == int((rate > 30.0).sum())
    for line in plausibility_warnings(table):
        assert "\n" not in line
