"""Artefacts are never half-written or stale.

* Atomic writes: real ``msk simulate`` processes are SIGKILLed at spread-out times while they
  write (their writes slowed down in the child so that most kills land inside a write); after
  every kill each artefact is absent, or a complete one (the previous or the new) that loads
  and matches its manifest hash.  The three steps of a write (announce, rename, commit) are
  also interrupted deterministically.
* Manifest checks: a stage refuses an input artefact that another version or stage wrote, that
  was changed or copied from another run, that has no entry, or that is stale.
* ``msk run`` reruns only what changed (content hashes, not times); ``--force`` reruns all.
"""

from __future__ import annotations

import hashlib
import io
import json
import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline import __version__
from msk_pipeline.errors import ArtefactError
from msk_pipeline.io.manifest import RunFolder
from tests.test_cli import artefacts_in, assert_user_error, copy_subject, invoke, run_config, write_run

SIM_OUTPUTS = ("paths.npz", "lengths.csv", "simulation.npz", "simulation.csv", "derived_parameters.csv",
               "diagnostics.csv")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _loads(path: Path) -> None:
    data = path.read_bytes()
    if path.suffix == ".npz":
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            for k in z.files:
                z[k]
    else:
        pd.read_csv(io.BytesIO(data))


# -- atomic writes under SIGKILL ------------------------------------------------------------------
CHUNK = 16 * 1024
PAUSE_S = 0.004


def _slow_child(config: str) -> None:
    """`msk -q simulate CONFIG` with slow, chunked writes and slow fsyncs (forked child only)."""
    import msk_pipeline.io.atomic as atomic

    real_fdopen, real_fsync = os.fdopen, os.fsync

    class SlowFile:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            for i in range(0, len(data), CHUNK):
                self.fh.write(data[i:i + CHUNK])
                self.fh.flush()
                time.sleep(PAUSE_S)
            return len(data)

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.fh.__exit__(*exc)

    def slow_fsync(fd):
        real_fsync(fd)
        time.sleep(0.01)

    atomic.os.fdopen = lambda fd, mode="r", *a, **k: SlowFile(real_fdopen(fd, mode, *a, **k))
    atomic.os.fsync = slow_fsync
    from msk_pipeline.cli import cli

    try:
        cli(["-q", "simulate", config], standalone_mode=False)
    finally:
        os._exit(0)


def _fork_run(config: Path):
    ctx = multiprocessing.get_context("fork")
    proc = ctx.Process(target=_slow_child, args=(str(config),))
    proc.start()
    return proc


def _check_folder(folder: Path, allowed: dict[str, set[str]]) -> dict:
    """Every artefact absent or complete and matching its manifest entry; returns what was seen."""
    manifest = RunFolder(folder).load()["artefacts"]          # parses, resolves pending entries
    seen = {"absent": 0, "tmp_files": len(list(folder.glob(".*.tmp")))}
    for name in SIM_OUTPUTS:
        path = folder / name
        if not path.exists():
            seen["absent"] += 1
            assert name not in manifest, f"{name} is absent but listed in the manifest"
            continue
        digest = _sha(path)
        assert name in manifest, f"{name} exists but has no manifest entry"
        assert manifest[name]["sha256"] == digest, f"{name} does not match its manifest entry"
        assert digest in allowed[name], f"{name} is neither the previous nor the new artefact"
        _loads(path)
        RunFolder(folder).read_bytes(name, expect_stage="simulate")
    return seen


def test_sigkill_during_writes_leaves_previous_or_new_complete_artefacts(tmp_path):
    old_cfg = write_run(tmp_path, file="old.yaml")
    new_movement = {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 1}
    new_cfg = write_run(tmp_path, file="new.yaml", movement=new_movement)
    ref_cfg = write_run(tmp_path / "ref", movement=new_movement)
    assert invoke("-q", "simulate", old_cfg).exit_code == 0
    assert invoke("-q", "simulate", ref_cfg).exit_code == 0
    folder, ref = tmp_path / "processed" / "t", tmp_path / "ref" / "processed" / "t"
    old = {n: _sha(folder / n) for n in SIM_OUTPUTS}
    new = {n: _sha(ref / n) for n in SIM_OUTPUTS}
    assert all(old[n] != new[n] for n in ("paths.npz", "simulation.npz", "lengths.csv"))
    allowed = {n: {old[n], new[n]} for n in SIM_OUTPUTS}

    # how long a whole slow run takes (into a scratch folder)
    scratch = write_run(tmp_path / "scratch", movement=new_movement)
    t0 = time.perf_counter()
    proc = _fork_run(scratch)
    proc.join(120)
    total = time.perf_counter() - t0
    assert proc.exitcode == 0 and (tmp_path / "scratch" / "processed" / "t" / "diagnostics.csv").exists()

    rng = np.random.default_rng(7)
    n_kills = 8
    interrupted = mid_write = 0
    for k in range(n_kills):
        delay = total * (0.15 + 0.8 * (k + rng.uniform(0.0, 1.0)) / n_kills)
        proc = _fork_run(new_cfg)
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.join(30)
        assert proc.exitcode == -signal.SIGKILL or proc.exitcode == 0
        seen = _check_folder(folder, allowed)
        digests = {_sha(folder / n) for n in SIM_OUTPUTS}
        mixed = bool(digests & set(old.values())) and bool(digests & set(new.values()))
        interrupted += bool(seen["tmp_files"]) or mixed
        mid_write += bool(seen["tmp_files"])
        print(f"KILL {k} after {delay:.2f} s of {total:.2f} s: temp files {seen['tmp_files']}, "
              f"absent {seen['absent']}, old and new side by side {mixed}")
    # the kills did land inside the writes (a temp file left behind, or old and new side by side)
    assert interrupted >= 1, "no kill interrupted a write; slow the child down further"
    print(f"KILLS {n_kills}: {mid_write} inside a file write, {interrupted} inside the stage")

    # a killed writer releases the lock; the next run cleans its temp files and completes
    res = invoke("-q", "simulate", new_cfg)
    assert res.exit_code == 0, res.output
    assert list(folder.rglob(".*.tmp")) == []
    assert {n: _sha(folder / n) for n in SIM_OUTPUTS} == new


def test_sigkill_on_a_first_run_leaves_nothing_half_written(tmp_path):
    cfg = write_run(tmp_path, movement={"kind": "flexion", "start_deg": 0, "stop_deg": 90, "step_deg": 1})
    ref = write_run(tmp_path / "ref", movement={"kind": "flexion", "start_deg": 0, "stop_deg": 90, "step_deg": 1})
    assert invoke("-q", "simulate", ref).exit_code == 0
    new = {n: {_sha(tmp_path / "ref" / "processed" / "t" / n)} for n in SIM_OUTPUTS}
    folder = tmp_path / "processed" / "t"
    for delay in (0.3, 0.6, 0.9):
        proc = _fork_run(cfg)
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.join(30)
        if folder.exists():
            _check_folder(folder, new)


class _Died(BaseException):
    """Stands for SIGKILL at a chosen point of a write."""


@pytest.mark.parametrize("when", ["before_rename", "after_rename"])
def test_an_interrupted_write_resolves_to_a_consistent_entry(tmp_path, monkeypatch, when):
    import msk_pipeline.io.manifest as manifest_mod

    folder = RunFolder(tmp_path / "f")
    folder.write_csv("a.csv", pd.DataFrame({"x_mm": [1.0, 2.0]}), stage="simulate")
    old_bytes = (tmp_path / "f" / "a.csv").read_bytes()
    real = manifest_mod.atomic_write_bytes

    def dying(path, data):
        if Path(path).name == "a.csv":
            if when == "after_rename":
                real(path, data)
            raise _Died()
        return real(path, data)

    monkeypatch.setattr(manifest_mod, "atomic_write_bytes", dying)
    with pytest.raises(_Died):
        folder.write_csv("a.csv", pd.DataFrame({"x_mm": [3.0, 4.0, 5.0]}), stage="simulate")
    monkeypatch.setattr(manifest_mod, "atomic_write_bytes", real)
    raw = json.loads((tmp_path / "f" / "manifest.json").read_text())
    assert "pending" in raw["artefacts"]["a.csv"]               # the kill left the journal entry
    data = folder.read_bytes("a.csv")                           # ... which resolves on reading
    if when == "before_rename":
        assert data == old_bytes
    else:
        assert pd.read_csv(io.BytesIO(data))["x_mm"].tolist() == [3.0, 4.0, 5.0]


def test_a_first_write_interrupted_before_its_rename_leaves_no_entry(tmp_path, monkeypatch):
    import msk_pipeline.io.manifest as manifest_mod

    real = manifest_mod.atomic_write_bytes

    def dying(path, data):
        if Path(path).name == "n.csv":
            raise _Died()
        return real(path, data)

    folder = RunFolder(tmp_path / "f")
    monkeypatch.setattr(manifest_mod, "atomic_write_bytes", dying)
    with pytest.raises(_Died):
        folder.write_text("n.csv", "x\n1\n", stage="s")
    monkeypatch.setattr(manifest_mod, "atomic_write_bytes", real)
    assert "pending" in json.loads((tmp_path / "f" / "manifest.json").read_text())["artefacts"]["n.csv"]
    assert folder.entry("n.csv") is None
    with pytest.raises(ArtefactError, match="artefact is missing"):
        folder.read_bytes("n.csv")


def test_temp_files_of_a_killed_writer_are_removed_under_the_lock(tmp_path):
    from msk_pipeline.io.lock import folder_lock

    folder = tmp_path / "f"
    (folder / "meshes").mkdir(parents=True)
    stale = [folder / ".paths.npz.abc123.tmp", folder / "meshes" / ".humerus.ply.x1.tmp"]
    for p in stale:
        p.write_bytes(b"half")
    keep = folder / "notes.tmp"                                   # not one of ours: kept
    keep.write_text("user file")
    with folder_lock(folder):
        assert not any(p.exists() for p in stale)
    assert keep.exists()


# -- a stage refuses a bad input artefact -----------------------------------------------------------
@pytest.fixture
def simulated(tmp_path):
    cfg = write_run(tmp_path)
    res = invoke("-q", "simulate", cfg)
    assert res.exit_code == 0, res.output
    return cfg, tmp_path / "processed" / "t"


def _edit_manifest(folder: Path, change) -> None:
    path = folder / "manifest.json"
    data = json.loads(path.read_text())
    change(data["artefacts"])
    path.write_text(json.dumps(data))


def test_moment_arms_refuses_paths_from_another_version(simulated):
    cfg, folder = simulated
    _edit_manifest(folder, lambda a: a["paths.npz"].update(package_version="0.0.1"))
    res = invoke("moment-arms", cfg)
    assert_user_error(res, str(folder / "paths.npz"),
                      f"artefact was written by msk-pipeline 0.0.1, this is {__version__}; rerun the stage")
    assert not (folder / "moment_arms.csv").exists()


def test_moment_arms_refuses_paths_changed_by_hand(simulated):
    cfg, folder = simulated
    with open(folder / "paths.npz", "ab") as fh:
        fh.write(b"\0")
    res = invoke("moment-arms", cfg)
    assert_user_error(res, str(folder / "paths.npz"), "artefact content does not match its manifest hash",
                      "rerun `msk simulate`")
    assert not (folder / "moment_arms.csv").exists()


def test_moment_arms_refuses_paths_copied_from_another_run(simulated, tmp_path):
    cfg, folder = simulated
    other = write_run(tmp_path / "other", movement={"kind": "flexion", "start_deg": 0, "stop_deg": 60,
                                                    "step_deg": 15})
    assert invoke("-q", "simulate", other).exit_code == 0
    other_folder = tmp_path / "other" / "processed" / "t"
    (folder / "paths.npz").write_bytes((other_folder / "paths.npz").read_bytes())
    res = invoke("moment-arms", cfg)
    assert_user_error(res, "paths.npz", "does not match its manifest hash")
    # the other run's manifest copied along with it: the content check passes, the movement check refuses
    (folder / "manifest.json").write_bytes((other_folder / "manifest.json").read_bytes())
    res = invoke("moment-arms", cfg)
    assert_user_error(res, "paths.npz was made for another movement; rerun `msk simulate`")


@pytest.mark.parametrize("change, words", [
    (lambda a: a.pop("paths.npz"), ["artefact has no entry in manifest.json"]),
    (lambda a: a["paths.npz"].update(stage="attachments"), ["written by stage 'attachments', expected 'simulate'"]),
])
def test_moment_arms_refuses_paths_with_a_wrong_entry(simulated, change, words):
    cfg, folder = simulated
    _edit_manifest(folder, change)
    assert_user_error(invoke("moment-arms", cfg), str(folder / "paths.npz"), *words)


def test_a_broken_manifest_is_refused_and_force_recovers(simulated, fast_validate):
    cfg, folder = simulated
    (folder / "manifest.json").write_text('{"schema": 1, "artefacts": {"paths.npz": ')
    res = invoke("moment-arms", cfg)
    assert_user_error(res, str(folder / "manifest.json"), "manifest is not valid JSON", "rerun with --force")
    res = invoke("run", cfg)
    assert_user_error(res, "manifest is not valid JSON")
    res = invoke("-q", "run", "--force", cfg)
    assert res.exit_code == 0, res.output
    for name in SIM_OUTPUTS + ("moment_arms.csv", "validation.csv"):
        RunFolder(folder).read_bytes(name)
    (folder / "manifest.json").write_text('{"schema": 99, "artefacts": {}}')
    assert_user_error(invoke("moment-arms", cfg), "manifest schema 99 is not 1; rerun with --force")


def test_an_artefact_replaced_by_a_directory_is_refused(simulated):
    cfg, folder = simulated
    (folder / "paths.npz").unlink()
    (folder / "paths.npz").mkdir()
    assert_user_error(invoke("moment-arms", cfg), str(folder / "paths.npz"), "is not a file")


def test_a_stale_input_is_refused(simulated, fast_validate, tmp_path):
    """moment_arms.csv made from an older paths.npz: validate must not use it."""
    cfg, folder = simulated
    assert invoke("-q", "moment-arms", cfg).exit_code == 0
    write_run(tmp_path, movement={"kind": "abduction", "start_deg": 0, "stop_deg": 80, "step_deg": 10})
    assert invoke("-q", "simulate", cfg).exit_code == 0
    res = invoke("validate", cfg)
    assert_user_error(res, str(folder / "moment_arms.csv"),
                      "artefact is stale: it was made from another version of paths.npz; rerun `msk moment-arms`")
    assert not (folder / "validation.csv").exists()


# -- make-like reruns ------------------------------------------------------------------------------
def _stage_lines(stderr: str) -> dict[str, str]:
    out = {}
    for line in stderr.splitlines():
        for stage in ("simulate", "moment-arms", "validate"):
            if line.startswith(f"{stage}: "):
                out[stage] = "up to date" if "up to date" in line else ("wrote" if " wrote " in line else line)
    return out


def test_run_reruns_only_what_changed(tmp_path, fast_validate):
    subject = copy_subject(tmp_path)
    cfg = write_run(tmp_path, run_config(tmp_path) | {"subject": str(subject)})
    folder = tmp_path / "processed" / "t"
    first = invoke("run", cfg)
    assert first.exit_code == 0, first.output
    assert _stage_lines(first.stderr) == {"simulate": "wrote", "moment-arms": "wrote", "validate": "wrote"}
    for stage in ("clean-mesh", "attachments", "tori"):
        assert f"{stage}: subject thesis_deltoid gives its geometry as tables; nothing to do" in first.stderr
    stamps = {p: p.stat().st_mtime_ns for p in artefacts_in(folder)}

    second = invoke("run", cfg)
    assert second.exit_code == 0
    assert _stage_lines(second.stderr) == {"simulate": "up to date", "moment-arms": "up to date",
                                           "validate": "up to date"}
    assert {p: p.stat().st_mtime_ns for p in artefacts_in(folder)} == stamps

    # a new modification time with the same content changes nothing (hashes, not times)
    os.utime(subject, (time.time() + 5, time.time() + 5))
    assert _stage_lines(invoke("run", cfg).stderr) == {"simulate": "up to date", "moment-arms": "up to date",
                                                      "validate": "up to date"}

    # new subject content: everything built from the subject reruns
    subject.write_text(subject.read_text().replace("f_max_n: 259.9", "f_max_n: 300.0"))
    third = invoke("run", cfg)
    assert _stage_lines(third.stderr) == {"simulate": "wrote", "moment-arms": "wrote", "validate": "wrote"}

    # an artefact deleted or changed by hand: its stage reruns; identical bytes leave the rest fresh
    (folder / "lengths.csv").unlink()
    fourth = invoke("run", cfg)
    assert _stage_lines(fourth.stderr) == {"simulate": "wrote", "moment-arms": "up to date",
                                           "validate": "up to date"}
    with open(folder / "moment_arms.csv", "a") as fh:
        fh.write("tampered\n")
    assert _stage_lines(invoke("run", cfg).stderr) == {"simulate": "up to date", "moment-arms": "wrote",
                                                      "validate": "up to date"}

    # --force reruns every stage, with the same bytes
    before = {p.name: _sha(p) for p in artefacts_in(folder)}
    forced = invoke("run", "--force", cfg)
    assert _stage_lines(forced.stderr) == {"simulate": "wrote", "moment-arms": "wrote", "validate": "wrote"}
    assert {p.name: _sha(p) for p in artefacts_in(folder)} == before


def test_a_changed_run_config_reruns_its_stages(tmp_path, fast_validate):
    cfg = write_run(tmp_path)
    assert invoke("-q", "run", cfg).exit_code == 0
    write_run(tmp_path, movement={"kind": "abduction", "start_deg": 0, "stop_deg": 60, "step_deg": 10})
    res = invoke("run", cfg)
    assert _stage_lines(res.stderr) == {"simulate": "wrote", "moment-arms": "wrote", "validate": "wrote"}
    sim = pd.read_csv(tmp_path / "processed" / "t" / "simulation.csv")
    assert sim["angle_deg"].max() == pytest.approx(60.0)


def test_a_stage_killed_before_it_finished_is_not_fresh(simulated, fast_validate):
    """Outputs without the stage's completion record (params_sha256) are rerun."""
    cfg, folder = simulated
    _edit_manifest(folder, lambda a: a["diagnostics.csv"].pop("params_sha256"))
    res = invoke("run", cfg)
    assert _stage_lines(res.stderr)["simulate"] == "wrote"


@pytest.mark.slow
def test_second_full_run_is_up_to_date_with_the_real_validate(tmp_path):
    cfg = write_run(tmp_path)
    first = invoke("-q", "run", cfg)
    assert first.exit_code == 0, first.output
    second = invoke("run", cfg)
    assert second.exit_code == 0
    assert _stage_lines(second.stderr) == {"simulate": "up to date", "moment-arms": "up to date",
                                           "validate": "up to date"}
