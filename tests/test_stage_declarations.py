"""Stages declare inputs, params and outputs; one freshness check reads them (pipeline.is_fresh)."""

from __future__ import annotations

import shutil

import pytest
import yaml

from msk_pipeline.config import load_run_config
from msk_pipeline.pipeline import STAGE_BY_NAME, STAGES, is_fresh, params_digest, run_stage
from tests.reliability import capsule_run, invoke
from tests.test_cli import write_run


def test_every_declared_input_is_an_output_of_an_earlier_stage():
    seen: set[str] = set()
    for stage in STAGES:
        assert set(stage.inputs) <= seen | {"sensitivity_oat.csv", "sensitivity_sobol.csv",
                                            "sensitivity_morris.csv"}, stage.name
        seen |= set(stage.outputs) | {"frames.json"}


def test_params_select_config_keys(tmp_path):
    run = load_run_config(write_run(tmp_path))
    moved = run.with_config(run.config.set_params(**{"movement.stop_deg": 80.0}))
    simulate, clean = STAGE_BY_NAME["simulate"], STAGE_BY_NAME["clean-mesh"]
    assert params_digest(moved, simulate) != params_digest(run, simulate)
    assert params_digest(moved, clean) == params_digest(run, clean)


def test_a_changed_upstream_artefact_makes_a_declared_reader_stale(tmp_path):
    run = load_run_config(write_run(tmp_path))
    for name in ("simulate", "moment-arms"):
        run_stage(run, STAGE_BY_NAME[name])
    stage = STAGE_BY_NAME["moment-arms"]
    assert is_fresh(run, stage)
    run_stage(run.with_config(run.config.set_params(**{"dynamics.gravity_m_s2": 9.0})), STAGE_BY_NAME["simulate"])
    assert is_fresh(run, stage)              # paths.npz has the same bytes: forces do not move paths
    run_stage(run.with_config(run.config.set_params(**{"paths.bulging": False})), STAGE_BY_NAME["simulate"])
    assert not is_fresh(run, stage)          # paths.npz changed under it


@pytest.fixture(scope="module")
def cleaned(tmp_path_factory):
    base = tmp_path_factory.mktemp("capsule")
    res = invoke("clean-mesh", capsule_run(base))
    assert res.exit_code == 0, res.output
    return base


@pytest.mark.slow
def test_editing_the_movement_does_not_rerun_clean_mesh(cleaned, tmp_path):
    dest = tmp_path / "c"
    shutil.copytree(cleaned, dest, symlinks=True)
    cfg = dest / "run.yaml"
    data = yaml.safe_load(cfg.read_text())
    data["movement"]["stop_deg"] = 60
    cfg.write_text(yaml.safe_dump(data, sort_keys=False))
    run = load_run_config(cfg)
    assert is_fresh(run, STAGE_BY_NAME["clean-mesh"])
    res = invoke("run", cfg)                    # the capsules have no attachment areas: attachments fails
    assert "clean-mesh: up to date" in res.stderr, res.stderr
    subject = dest / "subject" / "subject.yaml"
    sub = yaml.safe_load(subject.read_text())
    clean = sub["meshes"].setdefault("clean", {})
    clean["smoothing_iterations"] = run.subject.meshes.clean.smoothing_iterations + 1
    subject.write_text(yaml.safe_dump(sub, sort_keys=False))
    assert not is_fresh(load_run_config(cfg), STAGE_BY_NAME["clean-mesh"])   # a cleaning param does
