"""The sensitivity stage: the real evaluation, manifests, resume, the YAML section, bad input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.sensitivity import SensitivityConfig
from msk_pipeline.errors import ConfigError
from msk_pipeline.stages.sensitivity import run_sensitivity
from tests.test_sensitivity_toy import make_run, toy_simulate

ONLY_OAT = {"movements": None, "sobol": {"enabled": False}, "morris": {"enabled": False}}
CALLS = []


def counting(run):
    CALLS.append(1)
    return toy_simulate(run)


def test_real_simulation_baseline_matches_a_direct_simulation(tmp_path):
    from msk_pipeline import simulate as simulate_in_memory

    run = make_run(tmp_path, step_deg=10.0)
    cfg = SensitivityConfig.model_validate({**ONLY_OAT, "oat": {"draws": 2, "parameters": [
        {"name": "mass", "targets": ["subject.segment.mass_kg"]}]}})
    paths = run_sensitivity(run, jobs=1, config=cfg, progress=False, plots=False)
    t = pd.read_csv(run.folder / "sensitivity_oat.csv")
    direct = simulate_in_memory(run).forces.total_n.max(axis=0)
    np.testing.assert_allclose(t["base_n"], direct, atol=1e-6)       # CSV keeps 6 decimals
    assert list(t["line_id"]) == list(simulate_in_memory(run).line_ids)
    manifest = json.loads((run.folder / "manifest.json").read_text())["artefacts"]
    for p in paths:
        assert manifest[p.name]["stage"] == "sensitivity"


def test_rerun_resumes_everything_and_gives_the_same_bytes(tmp_path):
    run = make_run(tmp_path)
    cfg = SensitivityConfig.model_validate({**ONLY_OAT, "oat": {"draws": 4}, "execution": {"chunk_size": 3}})
    CALLS.clear()
    run_sensitivity(run, jobs=1, evaluator=counting, config=cfg, progress=False, plots=False)
    first = (run.folder / "sensitivity_oat.csv").read_bytes()
    assert len(CALLS) == 1 + 4 * 4
    CALLS.clear()
    run_sensitivity(run, jobs=1, evaluator=counting, config=cfg, progress=False, plots=False)
    assert CALLS == [] and (run.folder / "sensitivity_oat.csv").read_bytes() == first
    # a different summary is computed from the same stored evaluations
    run_sensitivity(run, jobs=1, evaluator=counting, config=cfg.model_copy(update={"summary": "mean"}),
                    progress=False, plots=False)
    assert CALLS == []
    run_sensitivity(run, jobs=1, evaluator=counting, config=cfg, resume=False, progress=False, plots=False)
    assert len(CALLS) == 17 and (run.folder / "sensitivity_oat.csv").read_bytes() == first


def test_changed_inputs_invalidate_the_store(tmp_path):
    run = make_run(tmp_path)
    cfg = SensitivityConfig.model_validate({**ONLY_OAT, "oat": {"draws": 2}})
    run_sensitivity(run, jobs=1, evaluator=counting, config=cfg, progress=False, plots=False)
    CALLS.clear()
    heavier = run.with_config(run.config, run.subject.set_params(**{"segment.bone.density_kg_m3": 2000.0}))
    run_sensitivity(heavier, jobs=1, evaluator=counting, config=cfg, progress=False, plots=False)
    assert len(CALLS) == 1 + 4 * 2


def test_bad_target_is_a_config_error_naming_the_field(tmp_path):
    run = make_run(tmp_path)
    cfg = SensitivityConfig.model_validate({**ONLY_OAT, "oat": {"parameters": [
        {"name": "x", "targets": ["subject.segment.mass_kgg"]}]}})
    with pytest.raises(ConfigError, match=r"sensitivity\.oat\.parameters\.0\.targets\.0"):
        run_sensitivity(run, jobs=1, evaluator=toy_simulate, config=cfg, progress=False)
    assert not (run.folder / "sensitivity_oat.csv").exists()


def test_yaml_section_drives_the_stage(tmp_path):
    run = make_run(tmp_path, sensitivity="""\
        movements: [flexion]
        summary: mean
        oat: {draws: 2, parameters: [{name: mass, targets: [subject.segment.mass_kg]}]}
        sobol: {enabled: false}
        morris: {enabled: false}
        execution: {jobs: 1, progress: false}
        """)
    run_sensitivity(run, evaluator=toy_simulate, plots=False)
    t = pd.read_csv(run.folder / "sensitivity_oat.csv")
    assert set(t["movement"]) == {"flexion"} and set(t["summary"]) == {"mean"} and set(t["parameter"]) == {"mass"}
