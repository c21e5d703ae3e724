"""Shared fixtures (the repository root, ../shared (optional), the thesis model) and the slow marks."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
CONFIGS = ROOT / "configs"


#: Tests that take more than about 5 s on two busy cores (``pytest --durations``) and are marked
#: ``slow`` here, so that ``make test-fast`` (``-m "not slow and not shared and not browser"``)
#: stays under two minutes; ``make test`` runs them all.  Modules whose fixtures run stages on
#: meshes, tests that use such a fixture, and single tests (name without parameters, or with
#: its parameter id).  The mark belongs in the module: move it there when the module is edited.
SLOW_MODULES = {"test_report.py", "test_crossings_run.py", "test_clean_mesh.py", "test_synth.py",
                "test_fuzz_config.py", "test_sensitivity_execution.py"}
SLOW_FIXTURES = {"toy_run", "synthetic_round_trip"}
SLOW_TESTS = {
    "test_path_registry.py": {"test_every_core_module_imports_alone"},
    "test_sensitivity_global.py": {"test_global_stage_on_the_toy"},
    "test_artefact_integrity.py": {"test_sigkill_during_writes_leaves_previous_or_new_complete_artefacts"},
    "test_determinism.py": {"test_separate_processes_with_other_hash_seed_cwd_locale_and_threads_agree"},
    "test_continuity.py": {"bundled", "bodyparts3d"},        # the subjects built from meshes
    "test_figure_catalogue.py": {"test_each_input_adds_the_figures_that_need_it"},
    "test_reliability_mesh.py": {"test_a_muscle_smaller_than_two_edges_is_refused",
                                 "test_the_same_file_for_every_bone_and_muscle_is_refused"},
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.path.name
        names = {getattr(item, "originalname", item.name)}
        callspec = getattr(item, "callspec", None)
        if callspec is not None:
            names |= {str(v) for v in callspec.params.values()}
        if (module in SLOW_MODULES or SLOW_FIXTURES & set(getattr(item, "fixturenames", ()))
                or names & SLOW_TESTS.get(module, set())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture
def fast_validate(monkeypatch):
    """Replace the validate stage (slow: literature, figures, report) by a small real consumer:
    it reads moment_arms.csv through the manifest checks and writes validation.csv."""
    import msk_pipeline.stages.validate as validate_stage
    from msk_pipeline.io.manifest import RunFolder

    def run_validate(run):
        folder = RunFolder(run.folder)
        ma = folder.read_csv("moment_arms.csv", expect_stage="moment-arms")
        peak = ma.groupby("line_id", sort=True)["moment_arm_mm"].max().reset_index()
        return [folder.write_csv("validation.csv", peak.rename(columns={"moment_arm_mm": "peak_moment_arm_mm"}),
                                 stage="validate", inputs={"moment_arms.csv": folder.hash_of("moment_arms.csv")})]

    monkeypatch.setattr(validate_stage, "run_validate", run_validate)
    return run_validate


def shared_or_skip(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"needs {path} (the ../shared folder beside the clone is absent)")
    return path


@pytest.fixture(scope="session")
def thesis_model():
    from msk_pipeline.config import load_subject
    from msk_pipeline.model.build import model_from_tables

    return model_from_tables(load_subject(CONFIGS / "subjects" / "thesis_deltoid.yaml"))


@pytest.fixture(scope="session")
def literal_model():
    from msk_pipeline.config import load_subject
    from msk_pipeline.model.build import model_from_tables

    return model_from_tables(load_subject(CONFIGS / "subjects" / "thesis_deltoid_literal.yaml"))
