"""The command line: logging levels, the run log, --debug, degenerate numerics and --strict,
locks, and where outputs land.

Also holds the small helpers the other robustness test files import
(``write_run``, ``invoke``, ``assert_user_error``): configs are written into
``tmp_path`` with ``output: {root: <tmp>/processed, reports: <tmp>/reports}``
and point at the repository's thesis subject by absolute path.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from msk_pipeline.cli import cli
from msk_pipeline.pipeline import STAGE_BY_NAME

ROOT = Path(__file__).resolve().parents[1]
SUBJECT = ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"
MSK = Path(sys.executable).with_name("msk")
#: files a run folder holds besides artefacts
NOT_ARTEFACTS = {"msk.log", ".msk.lock"}
TINY_MOVEMENT = {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 10}
#: artefacts the simulate stage declares (and writes)
N_SIMULATE = len(STAGE_BY_NAME["simulate"].outputs)


# -- helpers shared by the robustness tests -------------------------------------------------------
def run_config(tmp_path: Path, name: str = "t", **sections) -> dict:
    """A run config (as a dict) with outputs in ``tmp_path`` and the thesis subject."""
    cfg = {"name": name, "subject": str(SUBJECT), "movement": dict(TINY_MOVEMENT),
           "output": {"root": str(tmp_path / "processed"), "reports": str(tmp_path / "reports")}}
    cfg.update(sections)
    return cfg


def write_run(tmp_path: Path, cfg: dict | None = None, *, text: str | None = None,
              file: str = "run.yaml", **sections) -> Path:
    """Write a run config into ``tmp_path`` (a dict, or raw ``text``); returns its path."""
    path = tmp_path / file
    path.parent.mkdir(parents=True, exist_ok=True)
    if text is None:
        text = yaml.safe_dump(cfg if cfg is not None else run_config(tmp_path, **sections), sort_keys=False)
    path.write_text(text, encoding="utf-8")
    return path


def copy_subject(tmp_path: Path, name: str = "subject.yaml", mutate=None) -> Path:
    """The thesis subject copied into ``tmp_path`` (optionally changed by ``mutate(dict)``)."""
    data = yaml.safe_load(SUBJECT.read_text())
    if mutate is not None:
        mutate(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def invoke(*args: str):
    """Run ``msk ARGS`` in-process; returns click's Result (exit_code, stdout, stderr)."""
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=True)


def artefacts_in(folder: Path) -> list[Path]:
    """Files of a run folder other than the log and the lock."""
    if not folder.exists():
        return []
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.name not in NOT_ARTEFACTS)


def assert_user_error(result, *words: str) -> str:
    """Exit code 2, exactly one line on stderr beginning 'error: ', no traceback; returns the line."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert len(errors) == 1, lines
    assert "Traceback" not in result.output
    line = errors[0]
    for word in words:
        assert word in line, f"{word!r} not in {line!r}"
    return line


# -- logging ---------------------------------------------------------------------------------------
def test_quiet_default_and_verbose_levels(tmp_path):
    cfg = write_run(tmp_path)
    default = invoke("simulate", cfg)
    assert default.exit_code == 0, default.output
    assert f"simulate: wrote {N_SIMULATE} artefact(s)" in default.stderr
    assert str(tmp_path / "processed" / "t" / "paths.npz") not in default.stderr   # debug detail hidden

    quiet = invoke("-q", "simulate", cfg)
    assert quiet.exit_code == 0
    assert "wrote" not in quiet.stderr                       # info hidden ...
    assert "warning: simulate:" in quiet.stderr               # ... warnings kept

    verbose = invoke("-v", "simulate", cfg)
    assert verbose.exit_code == 0
    assert str(tmp_path / "processed" / "t" / "paths.npz") in verbose.stderr
    assert "versions: msk-pipeline" in verbose.stderr


def test_run_log_has_command_versions_timings_and_errors(tmp_path):
    cfg = write_run(tmp_path)
    assert invoke("-q", "simulate", cfg).exit_code == 0
    log = (tmp_path / "processed" / "t" / "msk.log").read_text()
    assert "command: msk" in log
    assert re.search(r"versions: msk-pipeline \S+, python \S+, numpy \S+", log)
    assert re.search(rf"simulate: wrote {N_SIMULATE} artefact\(s\) in \d+\.\d+ s", log)
    assert re.search(r"done in \d+\.\d+ s", log)
    # a failing stage is logged too (the log is appended to, one block per command)
    (tmp_path / "processed" / "t" / "paths.npz").unlink()
    res = invoke("moment-arms", cfg)
    assert_user_error(res, "paths.npz", "artefact is missing")
    log = (tmp_path / "processed" / "t" / "msk.log").read_text()
    assert log.count("command: msk") == 2
    assert "ERROR error: " in log and "paths.npz: artefact is missing" in log


def test_log_file_records_the_real_command_line(tmp_path):
    """Through the console script the log holds the exact argv."""
    cfg = write_run(tmp_path)
    proc = subprocess.run([str(MSK), "-q", "simulate", str(cfg)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    log = (tmp_path / "processed" / "t" / "msk.log").read_text()
    assert f"command: msk -q simulate {cfg}" in log


def test_debug_shows_the_traceback_and_plain_errors_do_not(tmp_path):
    cfg = write_run(tmp_path, text="name: t\nsubject: nowhere.yaml\nmovement: {kind: abduction}\n")
    plain = subprocess.run([str(MSK), "simulate", str(cfg)], capture_output=True, text=True, timeout=120)
    assert plain.returncode == 2
    assert plain.stderr.strip().count("\n") == 0 and plain.stderr.startswith("error: ")
    assert "Traceback" not in plain.stderr
    debug = subprocess.run([str(MSK), "--debug", "simulate", str(cfg)], capture_output=True, text=True,
                           timeout=120)
    assert debug.returncode != 0
    assert "Traceback" in debug.stderr and "ConfigError" in debug.stderr


def test_internal_errors_are_one_line_with_exit_1(tmp_path, monkeypatch):
    import msk_pipeline.stages.simulate as sim

    def boom(run):
        raise ZeroDivisionError("synthetic failure")

    monkeypatch.setattr(sim, "run_simulate", boom)
    res = invoke("simulate", write_run(tmp_path))
    assert res.exit_code == 1
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == ["internal error: ZeroDivisionError: synthetic failure (rerun with --debug for the traceback)"]


# -- degenerate numerics: keep going, say so; --strict stops -------------------------------------
#: The thesis reading of Step II at rest only (Section 7.2): several acromial origins then fall
#: inside their torus circle as the arm rises.  (The default radius, recomputed at every pose,
#: never has an attachment inside.)
REST_RADIUS = {"model": "torus", "torus_radius": "rest"}


def test_degenerate_numerics_are_warned_and_listed(tmp_path):
    cfg = write_run(tmp_path, paths=REST_RADIUS)
    res = invoke("simulate", cfg)
    assert res.exit_code == 0
    assert re.search(r"warning: simulate: attachment_inside_torus: \d+ case\(s\); first: \w+: attachment "
                     r"inside its torus circle", res.stderr)
    assert re.search(r"warning: simulate: reserve_torque: 1 case\(s\); first: \d+ frame\(s\) need reserve "
                     r"torques", res.stderr)
    diag = pd.read_csv(tmp_path / "processed" / "t" / "diagnostics.csv")
    assert {"attachment_inside_torus", "reserve_torque"} <= set(diag["kind"])
    inside = diag[diag["kind"] == "attachment_inside_torus"]
    # the thesis subject has acromial lines whose origin falls inside the wrapping circle
    assert inside["line_id"].str.startswith("AC").sum() >= 3
    assert (inside["n_frames"] >= 1).all() and (inside["first_angle_deg"] <= inside["last_angle_deg"]).all()
    # and the simulation is complete: forces in every frame
    sim = pd.read_csv(tmp_path / "processed" / "t" / "simulation.csv")
    assert sim["force_n"].notna().all() and len(sim) == 10 * 12
    # the per-pose radius (default) has no attachment inside its circle
    res = invoke("simulate", write_run(tmp_path / "default"))
    assert res.exit_code == 0 and "attachment_inside_torus" not in res.stderr


def test_strict_turns_degenerate_numerics_into_an_error(tmp_path, fast_validate):
    cfg = write_run(tmp_path, paths=REST_RADIUS)
    res = invoke("--strict", "simulate", cfg)
    line = assert_user_error(res, "simulate:", "degenerate case(s) and --strict is set")
    assert "attachment inside its torus circle" in line
    # the stage is up to date afterwards, but a strict `msk run` still refuses it
    res = invoke("--strict", "run", cfg)
    assert_user_error(res, "simulate:", "recorded by its last run and --strict is set")
    assert "moment-arms: wrote" not in res.stderr
    # without --strict the recorded warnings are repeated for the up-to-date stage
    res = invoke("run", cfg)
    assert "simulate: up to date" in res.stderr
    assert "warning: simulate (last run): attachment_inside_torus" in res.stderr


def test_no_degenerate_case_passes_strict(tmp_path):
    """Straight lines have no wrapping flags, and about the movement axis alone they need no reserve."""
    cfg = write_run(tmp_path, paths={"model": "straight"}, dynamics={"enforce": "movement_axis"},
                    movement={"kind": "abduction", "start_deg": 10, "stop_deg": 50, "step_deg": 10})
    res = invoke("--strict", "simulate", cfg)
    assert res.exit_code == 0, res.output
    assert "warning" not in res.stderr


# -- locks -----------------------------------------------------------------------------------------
def test_second_writer_fails_with_the_lock_message(tmp_path):
    from msk_pipeline.io.lock import folder_lock

    cfg = write_run(tmp_path)
    folder = tmp_path / "processed" / "t"
    with folder_lock(folder):
        res = invoke("simulate", cfg)
        line = assert_user_error(res, str(folder), "another msk run is writing into this folder",
                                 "--wait SECONDS")
        assert artefacts_in(folder) == []
        t0 = time.perf_counter()
        res = invoke("--wait", "0.5", "simulate", cfg)
        assert time.perf_counter() - t0 >= 0.5
        assert_user_error(res, "waited 0.5 s")
    assert line


def test_wait_lets_the_second_run_go_once_the_first_is_done(tmp_path):
    """A real second process holds the lock for 1.5 s; --wait 30 waits for it and then runs."""
    cfg = write_run(tmp_path)
    folder = tmp_path / "processed" / "t"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\n"
        "from msk_pipeline.io.lock import folder_lock\n"
        f"with folder_lock({str(folder)!r}):\n"
        "    print('locked', flush=True)\n"
        "    time.sleep(1.5)\n")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        busy = invoke("simulate", cfg)
        assert_user_error(busy, "another msk run is writing into this folder")
        t0 = time.perf_counter()
        res = invoke("--wait", "30", "simulate", cfg)
        assert res.exit_code == 0, res.output
        assert time.perf_counter() - t0 < 30
        assert (folder / "paths.npz").is_file()
    finally:
        holder.wait(timeout=30)


@pytest.mark.slow                      # two processes, 1801 frames each
def test_two_concurrent_processes_one_wins(tmp_path):
    """Two real `msk simulate` started together into one folder: one writes, the other is refused
    with the lock message; never a traceback, never a mixed folder.

    The movement (1801 frames, about 2 s of simulation) outlasts the difference in start-up of
    two processes launched together, so the second reaches the folder lock while the first holds
    it; without the lock both would run and both exit 0, which fails here.
    """
    cfg = write_run(tmp_path, movement={"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 0.05})
    procs = [subprocess.Popen([str(MSK), "-q", "simulate", str(cfg)], stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert sorted(c for c, _ in outs) == [0, 2], (
        f"expected one run to write and one to be refused by the folder lock; exit codes {[c for c, _ in outs]}, "
        f"last stderr lines {[e.strip().splitlines()[-1:] for _, e in outs]}")
    for code, err in outs:
        assert "Traceback" not in err
        if code == 2:
            assert "another msk run is writing into this folder" in err
    from msk_pipeline.io.manifest import RunFolder

    folder = RunFolder(tmp_path / "processed" / "t")
    for name in ("paths.npz", "simulation.csv", "diagnostics.csv"):
        folder.read_bytes(name, expect_stage="simulate")      # intact and matching the manifest


# -- where outputs land -----------------------------------------------------------------------------
def test_paths_resolve_relative_to_the_config_not_the_cwd(tmp_path, monkeypatch):
    conf_dir = tmp_path / "configs" / "deep"
    conf_dir.mkdir(parents=True)
    (tmp_path / "subjects").mkdir()
    copy_subject(tmp_path / "subjects", "s.yaml")
    cfg = write_run(conf_dir, {"name": "rel", "subject": "../../subjects/s.yaml", "movement": TINY_MOVEMENT,
                               "output": {"root": "../out", "reports": "../rep"}})
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    res = invoke("simulate", os.path.relpath(cfg, elsewhere))
    assert res.exit_code == 0, res.output
    assert (tmp_path / "configs" / "out" / "rel" / "paths.npz").is_file()
    assert list(elsewhere.iterdir()) == []


@pytest.mark.parametrize("name", ["../escape", "..", ".", "a/b", "/abs", "x y", ""])
def test_run_names_that_would_leave_the_output_root_are_refused(tmp_path, name):
    res = invoke("simulate", write_run(tmp_path, name=name))
    assert_user_error(res, str(tmp_path / "run.yaml"), "name")
    assert not (tmp_path / "processed").exists() or artefacts_in(tmp_path / "processed") == []
    assert not (tmp_path / "escape").exists()


def test_a_symlinked_run_folder_pointing_outside_is_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (tmp_path / "processed").mkdir()
    (tmp_path / "processed" / "t").symlink_to(outside, target_is_directory=True)
    res = invoke("simulate", write_run(tmp_path))
    assert_user_error(res, "would land outside output.root")
    assert list(outside.iterdir()) == []


def test_version_and_help():
    res = invoke("--version")
    assert res.exit_code == 0 and re.match(r"msk, version \d+\.\d+", res.output)
    res = invoke("--help")
    assert res.exit_code == 0
    for stage in ("clean-mesh", "attachments", "tori", "simulate", "moment-arms", "validate", "sensitivity", "run"):
        assert stage in res.output
