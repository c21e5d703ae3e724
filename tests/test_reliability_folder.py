"""Reliability of run folders (issue 17): msk writes only into folders of its own, deletes only its
own temporary files, follows no link planted in a run folder, recovers a manifest of the wrong
shape, and turns write failures (disk full, read-only media) into one line."""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import subprocess
import zipfile

import numpy as np
import pytest

from msk_pipeline.io import atomic
from msk_pipeline.io.manifest import RunFolder
from tests.reliability import assert_one_line_error, invoke, snapshot
from tests.test_cli import run_config, write_run


def _simulated(tmp_path):
    cfg = write_run(tmp_path)
    res = invoke("-q", "simulate", cfg)
    assert res.exit_code == 0, res.output
    return cfg, tmp_path / "processed" / "t"


# -- High 3: only msk's folders, only msk's temporary files ---------------------------------------
def test_an_existing_user_folder_is_not_taken_as_a_run_folder(tmp_path):
    victim = tmp_path / "parent" / "victim"
    (victim / "sub").mkdir(parents=True)
    for name, text in {".notes.tmp": "notes", "sub/.draft.tmp": "draft", "lengths.csv": "mine"}.items():
        (victim / name).write_text(text)
    cfg = write_run(tmp_path, run_config(tmp_path, name="victim", output={"root": str(tmp_path / "parent")}))
    before = snapshot(tmp_path)
    assert_one_line_error(invoke("simulate", cfg), str(victim), "folder exists and is not an msk run folder "
                                                                "(no manifest.json", "choose another name")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("root, name", [("../../..", "proj"), ("/", "etc")])
def test_a_project_tree_or_a_system_folder_is_refused(tmp_path, root, name):
    project = tmp_path / "proj"
    (project / "a" / "b").mkdir(parents=True)
    (project / "README").write_text("project")
    cfg = write_run(project / "a" / "b", run_config(tmp_path, name=name, output={"root": root}))
    before = snapshot(tmp_path)
    assert_one_line_error(invoke("simulate", cfg), "is not an msk run folder")
    assert snapshot(tmp_path) == before


def test_only_msks_own_temporaries_are_removed(tmp_path):
    cfg, folder = _simulated(tmp_path)
    ours = [folder / ".paths.npz.a1b2c3d4.tmp", folder / "meshes" / ".humerus.ply.zz99__xx.tmp"]
    theirs = [folder / ".notes.tmp", folder / "sub" / ".draft.paths.tmp", folder / "sub" / ".x.ab12cd34.tmp",
              folder / "notes.ab12cd34.tmp"]
    for p in ours + theirs:
        p.parent.mkdir(exist_ok=True)
        p.write_text("x")
    assert invoke("-q", "simulate", cfg).exit_code == 0
    assert not any(p.exists() for p in ours)
    assert all(p.exists() for p in theirs)


@pytest.mark.parametrize("name", ["msk.log", ".msk.lock", "meshes"])
def test_symlinks_planted_in_a_run_folder_are_not_followed(tmp_path, name):
    cfg, folder = _simulated(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "target").write_text("keep")
    target = folder / name
    if target.exists():
        target.unlink()
    target.symlink_to(outside if name == "meshes" else outside / "target")
    before = snapshot(tmp_path, skip=(folder,))
    assert_one_line_error(invoke("simulate", cfg), str(folder), f"{name} is a symbolic link; msk does not "
                                                                "follow links in a run folder")
    assert snapshot(tmp_path, skip=(folder,)) == before


def test_a_lock_that_is_not_a_file_is_refused(tmp_path):
    cfg, folder = _simulated(tmp_path)
    (folder / ".msk.lock").unlink()
    (folder / ".msk.lock").mkdir()
    assert_one_line_error(invoke("simulate", cfg), ".msk.lock is not a regular file")


def test_a_write_through_a_linked_subfolder_is_refused_by_the_manifest_writer(tmp_path):
    folder = RunFolder(tmp_path / "run")
    (tmp_path / "run").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "run" / "meshes").symlink_to(tmp_path / "elsewhere")
    from msk_pipeline.errors import ArtefactError

    with pytest.raises(ArtefactError, match="would be written outside the run folder"):
        folder.write_bytes("meshes/x.ply", b"x", stage="clean-mesh")
    assert list((tmp_path / "elsewhere").iterdir()) == []


# -- Low: modes and durability -------------------------------------------------------------------
def test_artefacts_respect_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        _, folder = _simulated(tmp_path)
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in folder.iterdir() if p.name.endswith((".csv", ".npz", ".json"))}
    assert modes and set(modes.values()) == {0o644}, modes


def test_the_folder_is_fsynced_after_the_rename(tmp_path, monkeypatch):
    synced = []
    real = atomic.os.fsync

    def fsync(fd):
        synced.append(os.path.isdir(f"/proc/self/fd/{fd}"))
        return real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    atomic.atomic_write_bytes(tmp_path / "a.txt", b"x")
    assert synced == [False, True]           # the file, then its folder


# -- Low: --wait -----------------------------------------------------------------------------------
@pytest.mark.parametrize("wait", ["nan", "-1", "inf"])
def test_wait_must_be_a_finite_number_of_seconds(tmp_path, wait):
    cfg = write_run(tmp_path)
    before = snapshot(tmp_path)
    assert_one_line_error(invoke("--wait", wait, "simulate", cfg), "--wait must be a finite number of seconds >= 0")
    assert snapshot(tmp_path) == before


# -- Medium 4: a manifest of the wrong shape ---------------------------------------------------------
@pytest.mark.parametrize("text, words", [
    ("[" * 100000, "manifest is nested too deeply"),
    ('{"schema": 1, "artefacts": {"paths.npz": 5}}', "entry 'paths.npz' is not an artefact record"),
    ('{"schema": 1, "artefacts": []}', "'artefacts' is a list, expected a mapping"),
    ('{"schema": 1, "artefacts": {"paths.npz": {"sha256": 3}}}', "entry 'paths.npz' is not an artefact record"),
])
def test_a_manifest_of_the_wrong_shape_is_refused_and_force_recovers(tmp_path, fast_validate, text, words):
    cfg, folder = _simulated(tmp_path)
    (folder / "manifest.json").write_text(text)
    assert_one_line_error(invoke("moment-arms", cfg), str(folder / "manifest.json"), words, "rerun with --force")
    assert_one_line_error(invoke("run", cfg), words)
    (folder / "manifest.json").write_text(text)
    res = invoke("-q", "simulate", cfg)
    assert res.exit_code == 0, res.output
    (folder / "manifest.json").write_text(text)
    res = invoke("-q", "run", "--force", cfg)
    assert res.exit_code == 0, res.output
    for name in ("paths.npz", "moment_arms.csv", "validation.csv"):
        RunFolder(folder).read_bytes(name)


def test_a_pickled_npz_with_a_forged_hash_is_refused(tmp_path):
    cfg, folder = _simulated(tmp_path)
    buf = io.BytesIO()
    np.savez(buf, angles_deg=np.array([{"evil": 1}], dtype=object))
    data = buf.getvalue()
    (folder / "paths.npz").write_bytes(data)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["artefacts"]["paths.npz"]["sha256"] = atomic.sha256_bytes(data)
    (folder / "manifest.json").write_text(json.dumps(manifest))
    assert zipfile.is_zipfile(folder / "paths.npz")
    assert_one_line_error(invoke("moment-arms", cfg), str(folder / "paths.npz"), "is not a plain NPZ artefact")


# -- Low: disk full and read-only media ------------------------------------------------------------
@contextlib.contextmanager
def _mounted(where, *options):
    where.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", *options, str(where)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"needs permission to mount a file system ({res.stderr.strip()})")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_disk_full_is_one_line_naming_the_file(tmp_path):
    with _mounted(tmp_path / "small", "-t", "tmpfs", "-o", "size=64k", "tmpfs") as small:
        cfg = write_run(tmp_path, run_config(tmp_path, output={"root": str(small), "reports": str(small)}))
        with contextlib.suppress(OSError), open(small / "filler", "wb") as fh:     # fill the disk
            while True:
                fh.write(b"\0" * 4096)
                fh.flush()
        res = invoke("simulate", cfg)
        line = assert_one_line_error(res, str(small / "t"), "cannot write the file (No space left on device)")
        assert "Logging error" not in res.output and "Traceback" not in res.output, line
        leftovers = [p.name for p in (small / "t").iterdir() if atomic.TEMP_PATTERN.match(p.name)]
        assert leftovers == []


def test_a_finished_run_on_read_only_media_says_up_to_date(tmp_path, fast_validate):
    cfg = write_run(tmp_path)
    assert invoke("-q", "run", cfg).exit_code == 0
    folder = tmp_path / "processed"
    before = snapshot(folder)
    with _mounted(folder, "--bind", "-o", "ro", str(folder)):
        subprocess.run(["mount", "-o", "remount,ro,bind", str(folder)], check=True)
        with pytest.raises(OSError) as info:
            (folder / "t" / "probe").write_text("x")
        assert info.value.errno == errno.EROFS
        res = invoke("run", cfg)
        assert res.exit_code == 0, res.output
        assert "simulate: up to date" in res.stderr and "validate: up to date" in res.stderr
        res = invoke("simulate", cfg)               # a stage that must write says why it cannot
        assert_one_line_error(res, str(folder / "t"), "Read-only file system")
    assert snapshot(folder) == before
