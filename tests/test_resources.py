"""Reference data and the reproduction document are package resources; user folders belong to the run."""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

import msk_pipeline
from msk_pipeline.config.load import load_run_config
from msk_pipeline.resources import resource_path
from msk_pipeline.stages.validate import user_reference_dirs
from msk_pipeline.validation import references as R
from msk_pipeline.validation import report as T

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(msk_pipeline.__file__).parent


def test_the_vendored_references_are_found_inside_the_package():
    assert R.DEFAULT_REFERENCE_DIR == PACKAGE / "resources" / "reference"
    refs = R.builtin_references()
    assert {"opensim_4models", "ackland2010_rtsa", "seth2019_rmr_tsm"} <= set(refs["source"])
    table, onsets = R.emg_references()
    assert set(table["part"]) == {"AC", "CL", "SC"} and {"onset_minus_movement_onset_s", "load_kg"} <= set(onsets)


def test_emg_references_are_none_where_a_folder_has_none(tmp_path):
    assert R.emg_references(tmp_path) == [None, None]


def test_every_resource_file_is_declared_package_data():
    """What the wheel ships: every file under msk_pipeline/resources/ matches a package-data pattern."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    patterns = config["msk_pipeline.resources"]
    base = resource_path()
    files = [p.relative_to(base).as_posix() for p in base.rglob("*")
             if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".py"]
    assert "reproduction.md" in files and "reference/emg/seth2019_emg_by_elevation.csv" in files
    # setuptools' "**" also matches files directly in the folder ("reference/**/*" covers reference/README.md)
    unshipped = [f for f in files if not any(fnmatch.fnmatch(f, p) or fnmatch.fnmatch(f, p.replace("**/", ""))
                                             for p in patterns)]
    assert unshipped == []


def test_the_report_shows_the_reproduction_document_only_when_it_is_shipped(monkeypatch, tmp_path):
    text = T.reproduction_markdown()
    assert text == (PACKAGE / "resources" / "reproduction.md").read_text(encoding="utf-8")
    monkeypatch.setattr(T, "resource_path", lambda *parts: tmp_path.joinpath(*parts))
    assert T.reproduction_markdown() is None


def test_user_reference_folders_are_relative_to_the_run(tmp_path):
    cfg = tmp_path / "configs" / "run.yaml"
    cfg.parent.mkdir()
    cfg.write_text(f"name: r\nsubject: {ROOT / 'configs' / 'subjects' / 'thesis_deltoid.yaml'}\n"
                   "movement: {kind: abduction}\noutput: {root: ../data/processed, reports: ../reports}\n")
    dirs = user_reference_dirs(load_run_config(cfg))
    assert [d.resolve() for d in dirs] == [tmp_path / "data" / "reference" / "user",
                                           tmp_path / "configs" / "references"]
