"""Same inputs and seed give byte-identical CSV and NPZ artefacts.

Runs into two different output folders (in-process, and in a separate process with another
hash seed, working directory and locale) must hash the same, file by file; so must a
``--force`` rerun into the same folder.  The writers themselves are checked for independence
from dict order and array memory layout.
"""

from __future__ import annotations

import hashlib
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.io.atomic import csv_bytes, npz_bytes
from tests.test_cli import MSK, artefacts_in, invoke, run_config, write_run

MOVEMENT = {"kind": "elevation", "plane_deg": 30, "start_deg": 5, "stop_deg": 95, "step_deg": 10}


def _hashes(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in artefacts_in(folder) if p.suffix in (".csv", ".npz")}


def _config(root: Path, **extra) -> Path:
    cfg = run_config(root, name="det", movement=MOVEMENT, seed=3)
    cfg.update(extra)
    return write_run(root, cfg)


def test_two_runs_into_two_folders_are_byte_identical(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        cfg = _config(root)
        for stage in ("simulate", "moment-arms"):
            res = invoke("-q", stage, cfg)
            assert res.exit_code == 0, res.output
    ha, hb = _hashes(a / "processed" / "det"), _hashes(b / "processed" / "det")
    assert set(ha) >= {"paths.npz", "lengths.csv", "simulation.npz", "simulation.csv",
                       "derived_parameters.csv", "diagnostics.csv", "moment_arms.csv"}
    assert ha == hb


def test_separate_processes_with_other_hash_seed_cwd_locale_and_threads_agree(tmp_path):
    """Two fresh processes (not the test process, whose imported code and global state other
    tests may have changed): different hash seeds, working directories, locales, time zones
    and BLAS thread counts."""
    envs = [dict(os.environ, PYTHONHASHSEED="1", LC_ALL="C", TZ="UTC", OPENBLAS_NUM_THREADS="1",
                 OMP_NUM_THREADS="1", MKL_NUM_THREADS="1"),
            dict(os.environ, PYTHONHASHSEED="12345", LC_ALL="C.UTF-8", TZ="Pacific/Chatham")]
    hashes = []
    for i, env in enumerate(envs):
        root = tmp_path / f"p{i}"
        cfg = _config(root)
        cwd = tmp_path / f"cwd{i}"
        cwd.mkdir()
        proc = subprocess.run([str(MSK), "-q", "simulate", str(cfg)], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        hashes.append(_hashes(root / "processed" / "det"))
    differ = sorted(k for k in hashes[0] if hashes[0][k] != hashes[1].get(k))
    assert not differ, f"artefacts differ between the two processes: {differ}"
    assert len(hashes[0]) >= 6


def test_force_rerun_rewrites_the_same_bytes(tmp_path):
    cfg = _config(tmp_path)
    assert invoke("-q", "simulate", cfg).exit_code == 0
    folder = tmp_path / "processed" / "det"
    first = _hashes(folder)
    manifest_first = (folder / "manifest.json").read_text()
    assert invoke("-q", "simulate", cfg).exit_code == 0
    assert _hashes(folder) == first
    assert (folder / "manifest.json").read_text() == manifest_first


def test_a_different_movement_gives_different_bytes(tmp_path):
    """The hash comparison can fail: change one input and the artefacts change."""
    a = _config(tmp_path / "a")
    b = _config(tmp_path / "b", movement=dict(MOVEMENT, plane_deg=31))
    for cfg in (a, b):
        assert invoke("-q", "simulate", cfg).exit_code == 0
    ha, hb = _hashes(tmp_path / "a" / "processed" / "det"), _hashes(tmp_path / "b" / "processed" / "det")
    assert ha["paths.npz"] != hb["paths.npz"] and ha["lengths.csv"] != hb["lengths.csv"]


def test_writers_ignore_dict_order_and_memory_layout():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 3))
    one = npz_bytes({"a_m": x, "b_n": np.arange(5), "ids": np.array(["L1", "L2"])})
    two = npz_bytes({"ids": np.array(["L1", "L2"]), "b_n": np.arange(5), "a_m": np.asfortranarray(x)})
    assert one == two
    with np.load(io.BytesIO(one)) as z:
        np.testing.assert_array_equal(z["a_m"], x)
    df = pd.DataFrame({"angle_deg": [0.0, 10.0], "length_mm": [101.123456789, 99.5]})
    assert csv_bytes(df) == csv_bytes(df.copy())
    assert csv_bytes(df) == b"angle_deg,length_mm\n0.000000,101.123457\n10.000000,99.500000\n"


def test_msk_is_on_the_venv_path():
    assert MSK.exists(), f"{MSK} missing: install the package into the venv (pip install -e .)"
    assert Path(sys.executable).parent == MSK.parent
