"""Perturbing config-level inputs: target patterns, derived baselines, re-validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from msk_pipeline.config.sensitivity import GlobalParameter, SensitivityConfig
from msk_pipeline.errors import ConfigError
from msk_pipeline.sensitivity.parameters import (
    Perturbation,
    Variable,
    derived_values,
    expand_pattern,
    resolve_targets,
    with_movement,
)
from tests.test_sensitivity_toy import make_run

LINES = "subject.muscles.*.parts.*.lines.*"


@pytest.fixture
def run(tmp_path):
    return make_run(tmp_path)


def test_patterns_find_every_line_value_by_index_wildcard_and_id(run):
    ins = resolve_targets(run, [f"{LINES}.insertion_mm.2"], field="t")
    assert len(ins) == 12
    # the table's z values (Table 8.3), in subject order
    expected = [line.insertion_mm[2] for p in run.subject.parts for line in p.lines]
    assert [t.baseline for t in ins] == expected
    ac = resolve_targets(run, ["subject.muscles.deltoid.parts.AC.pcsa_cm2"], field="t")
    assert [t.baseline for t in ac] == [6.78]
    both = resolve_targets(run, ["subject.segment.*.a_m", "subject.segment.*.b_m"], field="t")
    assert len(both) == 8            # skin, soft tissue, bone, canal; a and b


def test_expand_pattern_ignores_missing_keys_and_out_of_range_indices():
    data = {"a": [{"id": "x", "v": 1.0}], "b": 2.0}
    assert expand_pattern(data, "a.3.v") == []
    assert expand_pattern(data, "a.y.v") == []
    assert expand_pattern(data, "*.0.v") == [("a", 0, "v")]


def test_derived_mass_is_the_mass_of_the_nested_cylinders(run):
    # Eq. 5.33 by hand: rho * pi * l * (a_o b_o - a_i b_i) per tissue layer (Table 8.5)
    s = run.subject.segment
    layers = [s.skin, s.soft_tissue, s.bone, s.canal]
    mass = sum(o.density_kg_m3 * math.pi * (o.a_m * o.b_m * o.l_m - i.a_m * i.b_m * i.l_m)
               for o, i in zip(layers, layers[1:], strict=False))
    (target,) = resolve_targets(run, ["subject.segment.mass_kg"], field="t")
    assert target.derived and target.baseline == pytest.approx(mass, rel=1e-12)


def test_derived_radius_follows_a_moved_torus(run):
    # Step II of Section 7.2: R = |z_torus - z_origin| in the humerus frame at rest.  Move every
    # torus by +2 % in z and scale the (derived) radius by +3 %: the radius must be 1.03 times the
    # Step-II radius of the moved torus, computed here by hand.
    torus = Variable("torus_z", resolve_targets(run, [f"{LINES}.torus_mm.2"], field="t"))
    radius = Variable("radius", resolve_targets(run, [f"{LINES}.torus_radius_mm"], field="t"))
    new = Perturbation(run, (torus, radius))(np.array([2.0, 3.0]))
    off = np.asarray(run.subject.origin_offset_mm)
    gh_z = run.subject.frames.gh_center_humerus_mm[2]
    for p in new.subject.parts:
        for line in p.lines:
            origin_g = np.asarray(line.origin_mm) + off
            z_origin_h = -origin_g[1] + gh_z            # humerus z = -global y, origin at the COG
            step2 = abs(line.torus_mm[2] - z_origin_h)
            assert line.torus_mm[2] == pytest.approx(-135.51 * 1.02, rel=1e-12)
            assert line.torus_radius_mm == pytest.approx(1.03 * step2, rel=1e-9)


def test_zero_change_leaves_the_files_values_untouched(run):
    var = Variable("mass", resolve_targets(run, ["subject.segment.mass_kg"], field="t"))
    same = Perturbation(run, (var,))(np.array([0.0]))
    assert same.subject == run.subject and same.subject.segment.mass_kg is None


def test_absolute_and_run_config_targets(run):
    var = Variable("p", resolve_targets(run, ["run.dynamics.cost_exponent"], field="t"), mode="absolute")
    new = Perturbation(run, (var,))(np.array([2.5]))
    assert new.config.dynamics.cost_exponent == 2.5 and run.config.dynamics.cost_exponent == 3.0


def test_invalid_perturbed_value_is_a_one_line_config_error(run):
    var = Variable("step", resolve_targets(run, ["run.movement.step_deg"], field="t"), mode="absolute")
    with pytest.raises(ConfigError) as err:
        Perturbation(run, (var,))(np.array([-1.0]))
    assert "movement.step_deg" in str(err.value) and "\n" not in str(err.value)


def test_unknown_target_names_the_pattern_and_the_config_field(run):
    with pytest.raises(ConfigError) as err:
        resolve_targets(run, ["subject.segment.skin.c_m"], field="sensitivity.parameters.3")
    assert "sensitivity.parameters.3.targets.0" in str(err.value)
    assert "subject.segment.skin.c_m" in str(err.value)


def test_movement_override(run):
    flex = with_movement(run, "flexion")
    assert flex.config.movement.kind == "flexion" and run.config.movement.kind == "abduction"


def test_config_refuses_bad_sections():
    with pytest.raises(ValidationError, match="power of 2"):
        SensitivityConfig.model_validate({"sobol": {"n": 100}})
    with pytest.raises(ValidationError, match="exactly one pair"):
        GlobalParameter(name="x", targets=["run.seed"], low_pct=-1, high_pct=1, low=0, high=1)
    with pytest.raises(ValidationError, match="extra"):
        SensitivityConfig.model_validate({"oat": {"drawz": 3}})
    with pytest.raises(ValidationError, match="run.' or 'subject.'"):
        GlobalParameter(name="x", targets=["segment.mass_kg"], low_pct=-1, high_pct=1)


def test_derived_values_skip_what_the_file_gives(run):
    sub = run.subject.set_params(**{"segment.mass_kg": 3.2})
    vals = derived_values(run.with_config(run.config, sub))
    assert "subject.segment.mass_kg" not in vals and len(vals) == 12
