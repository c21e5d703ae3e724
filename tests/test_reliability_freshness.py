"""Reliability of make-like reruns (issue 17): a stage is up to date only when every file it wrote is
there with its bytes, and its inputs are found and unchanged whatever the current directory.

Also: a stage's errors that name no file get the run config's and the subject's names, and no
table with NaN or infinite values is written.
"""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.load import load_run_config
from msk_pipeline.io.atomic import atomic_write_bytes
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.pipeline import STAGE_BY_NAME, is_fresh
from tests.reliability import assert_one_line_error, capsule, capsule_run, invoke, mesh_bytes
from tests.test_cli import run_config, write_run

VALIDATE_FILES = ("validation.csv", "path_model_differences.csv", "anatomy_envelope.csv")


def _stage_lines(stderr: str) -> dict[str, str]:
    return {ln.split(":")[0]: ln for ln in stderr.splitlines() if ":" in ln}


@pytest.fixture
def small_validate(monkeypatch):
    """A validate stage that writes what the real one writes, in kind: run-folder tables and a report
    with a figure in the report folder (the real one takes ~10 s)."""
    import msk_pipeline.stages.validate as validate_stage

    def run_validate(run):
        folder = RunFolder(run.folder)
        ma = folder.read_csv("moment_arms.csv", expect_stage="moment-arms")
        kw = dict(stage="validate", inputs={"moment_arms.csv": folder.hash_of("moment_arms.csv")})
        written = [folder.write_csv(name, ma.head(3), **kw) for name in VALIDATE_FILES]
        written.append(atomic_write_bytes(run.report_folder / "figures" / "f.png", b"png"))
        written.append(atomic_write_bytes(run.report_folder / "report.html", b"<html></html>"))
        return written

    monkeypatch.setattr(validate_stage, "run_validate", run_validate)


def _run(cfg):
    res = invoke("run", cfg)
    assert res.exit_code == 0, res.output
    return _stage_lines(res.stderr)


# -- Medium 1: every file a stage wrote -------------------------------------------------------------
@pytest.mark.parametrize("victim", ["report.html", "figures/f.png", *VALIDATE_FILES[1:]])
@pytest.mark.parametrize("how", ["delete", "flip"])
def test_a_missing_or_changed_output_makes_its_stage_stale(tmp_path, small_validate, victim, how):
    cfg = write_run(tmp_path)
    _run(cfg)
    assert _run(cfg)["validate"] == "validate: up to date"
    path = (tmp_path / "reports" / "t" / victim) if victim in ("report.html", "figures/f.png") else \
        (tmp_path / "processed" / "t" / victim)
    original = path.read_bytes()
    if how == "delete":
        path.unlink()
    else:
        path.write_bytes(bytes([original[0] ^ 1]) + original[1:])
    lines = _run(cfg)
    assert lines["validate"].startswith("validate: wrote"), lines
    assert lines["simulate"] == "simulate: up to date"
    assert path.read_bytes() == original


def test_a_deleted_report_is_rewritten_by_msk_run(tmp_path, small_validate):
    cfg = write_run(tmp_path)
    _run(cfg)
    (tmp_path / "reports" / "t" / "report.html").unlink()
    _run(cfg)
    assert (tmp_path / "reports" / "t" / "report.html").is_file()


@pytest.fixture(scope="module")
def cleaned(tmp_path_factory):
    """The capsule subject after `msk clean-mesh` (run once; tests copy it)."""
    base = tmp_path_factory.mktemp("capsule")
    cfg = capsule_run(base)
    res = invoke("clean-mesh", cfg)
    assert res.exit_code == 0, res.output
    return base


def _copy(cleaned, tmp_path):
    dest = tmp_path / "c"
    shutil.copytree(cleaned, dest, symlinks=True)
    return load_run_config(dest / "run.yaml")


@pytest.mark.slow
@pytest.mark.parametrize("how", ["delete", "flip"])
def test_a_deleted_or_flipped_clean_mesh_makes_clean_mesh_stale(cleaned, tmp_path, how):
    run = _copy(cleaned, tmp_path)
    stage = STAGE_BY_NAME["clean-mesh"]
    assert is_fresh(run, stage)
    ply = run.folder / "meshes" / "scapula.ply"
    if how == "delete":
        ply.unlink()
    else:
        data = bytearray(ply.read_bytes())
        data[-1] ^= 1
        ply.write_bytes(bytes(data))
    assert not is_fresh(run, stage)


# -- High 2: inputs resolved as the stage read them, whatever the current directory ---------------------
@pytest.mark.slow
@pytest.mark.parametrize("cwd", ["root", "subject", "elsewhere"])
def test_an_edited_raw_mesh_is_seen_from_any_directory(cleaned, tmp_path, monkeypatch, cwd):
    run = _copy(cleaned, tmp_path)
    stage = STAGE_BY_NAME["clean-mesh"]
    where = {"root": tmp_path / "c", "subject": tmp_path / "c" / "subject", "elsewhere": tmp_path}[cwd]
    monkeypatch.chdir(where)
    assert is_fresh(run, stage)
    (tmp_path / "c" / "subject" / "humerus.ply").write_bytes(mesh_bytes(capsule(310, 12)))
    assert not is_fresh(run, stage)


@pytest.mark.slow
def test_msk_run_from_another_directory_reruns_clean_mesh_after_an_edit(cleaned, tmp_path, monkeypatch):
    run = _copy(cleaned, tmp_path)
    monkeypatch.chdir(tmp_path)                       # the "checkout root": not the subject's folder
    res = invoke("run", run.config_path)              # the capsules have no attachment areas:
    assert "clean-mesh: up to date" in res.stderr     # attachments fails after clean-mesh
    (tmp_path / "c" / "subject" / "humerus.ply").write_bytes(mesh_bytes(capsule(310, 12)))
    res = invoke("run", run.config_path)
    assert "clean-mesh: wrote 7 artefact(s)" in res.stderr, res.stderr
    assert "internal error" not in res.output


@pytest.mark.slow
def test_a_missing_raw_mesh_means_stale_and_the_stage_names_it(cleaned, tmp_path, monkeypatch):
    run = _copy(cleaned, tmp_path)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c" / "subject" / "clavicle.ply").unlink()
    assert not is_fresh(run, STAGE_BY_NAME["clean-mesh"])
    assert_one_line_error(invoke("run", tmp_path / "c" / "run.yaml"), "clavicle.ply", "file not found")


# -- Low: errors of the core name the config and the subject --------------------------------------------
def test_an_error_of_the_core_names_the_config_and_the_subject(tmp_path, monkeypatch):
    import msk_pipeline.stages.simulate as simulate
    from msk_pipeline.errors import MskError

    def failing(run):      # what the core raises for a required moment it cannot compute
        raise MskError("non-finite value at index [0, 0]", field="required_moment")

    monkeypatch.setattr(simulate, "run_simulate", failing)
    cfg = write_run(tmp_path)
    subject = load_run_config(cfg).subject_path
    assert_one_line_error(invoke("simulate", cfg), f"{cfg} (subject {subject}): required_moment: non-finite")


def test_a_layer_that_does_not_fit_names_the_subject(tmp_path):
    from tests.test_cli import copy_subject

    subject = copy_subject(tmp_path, mutate=lambda d: d["segment"]["canal"].update(l_m=0.5))
    cfg = write_run(tmp_path, run_config(tmp_path, subject=str(subject)))
    assert_one_line_error(invoke("simulate", cfg), str(subject), "segment: layer canal (a, b, l) must fit "
                                                                 "inside layer bone")


# -- Medium 2: no NaN or inf in a table ---------------------------------------------------------------
def test_a_table_with_nan_forces_is_not_written(tmp_path, monkeypatch):
    import msk_pipeline.stages.simulate as simulate

    real = simulate.simulation_tables

    def with_nan(result):
        tables = real(result)
        tables["simulation.csv"].loc[3, "force_n"] = np.nan
        return tables

    monkeypatch.setattr(simulate, "simulation_tables", with_nan)
    cfg = write_run(tmp_path)
    assert_one_line_error(invoke("simulate", cfg), str(cfg), "simulation.csv: force_n has 1 non-finite value(s)",
                          "not written")
    folder = tmp_path / "processed" / "t"
    assert not (folder / "simulation.csv").exists()
    assert not is_fresh(load_run_config(cfg), STAGE_BY_NAME["simulate"])     # the stage reruns


def test_an_infinite_value_is_refused_in_any_table(tmp_path):
    from msk_pipeline.errors import ArtefactError

    folder = RunFolder(tmp_path / "f")
    with pytest.raises(ArtefactError, match="x has 1 non-finite"):
        folder.write_csv("v.csv", pd.DataFrame({"x": [1.0, np.inf], "y": [np.nan, 1.0]}), stage="validate")
    folder.write_csv("w.csv", pd.DataFrame({"y": [np.nan, 1.0]}), stage="validate")   # NaN: not applicable


def test_a_nan_layer_is_not_weightless():
    from msk_pipeline.core.inertia import segment_from_layers

    # a skin density of 1e308 overflows the skin's mass to NaN; the arm must not weigh 2.09 kg
    seg, table = segment_from_layers((0.0717, 0.0446, 0.306, 1e308), (0.0611, 0.0349, 0.306, 1000),
                                     (0.0136, 0.0098, 0.306, 1900), (0.0075, 0.0059, 0.2909, None))
    assert np.isnan(table.loc[0, "mass_kg"]) and np.isnan(seg.mass)
