"""The package as a user gets it: a wheel installed into a fresh venv, used from outside the repository."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    res = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True)
    assert res.returncode == 0, f"{args}\n{res.stdout}\n{res.stderr}"
    return res.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A venv holding the wheel built from this tree; the test venv's packages give the dependencies."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"                     # a copy: the build writes build/ and *.egg-info beside the sources
    shutil.copytree(ROOT / "msk_pipeline", src / "msk_pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input", "-q"]
    run(*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", tmp / "dist", src, cwd=tmp)
    (wheel,) = (tmp / "dist").glob("msk_pipeline-*.whl")
    venv = tmp / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp)
    python = venv / "bin" / "python"
    site = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp).strip())
    deps = {sysconfig.get_paths()[k] for k in ("purelib", "platlib")}    # numpy, pandas, ... of this venv
    (site / "test_deps.pth").write_text("".join(f"{p}\n" for p in sorted(deps)))
    run(*pip, "--python", python, "install", "--no-deps", "--no-index", wheel, cwd=tmp)
    return venv


@pytest.mark.slow
def test_the_installed_wheel_finds_its_references(installed, tmp_path):
    python = installed / "bin" / "python"
    out = run(python, "-c", "import msk_pipeline.validation.references as R, msk_pipeline.validation.report as T; "
              "refs = R.load_references(); print(R.__file__); print(R.DEFAULT_REFERENCE_DIR); "
              "print(len(refs), refs['source'].nunique()); print(T.reproduction_markdown().splitlines()[0])",
              cwd=tmp_path).splitlines()
    assert all(Path(p).is_relative_to(installed) for p in out[:2]), out    # the installed copy, not the tree
    n_rows, n_sources = map(int, out[2].split())
    assert n_rows > 1000 and n_sources >= 8
    assert out[3] == (ROOT / "msk_pipeline" / "resources" / "reproduction.md").read_text().splitlines()[0]


@pytest.mark.slow
def test_the_installed_wheel_runs_a_thesis_config(installed, tmp_path):
    configs = tmp_path / "configs"
    (configs / "subjects").mkdir(parents=True)
    shutil.copy(ROOT / "configs" / "thesis_abduction.yaml", configs)
    shutil.copy(ROOT / "configs" / "subjects" / "thesis_deltoid.yaml", configs / "subjects")
    run(installed / "bin" / "msk", "run", "configs/thesis_abduction.yaml", cwd=tmp_path)
    table = pd.read_csv(tmp_path / "data" / "processed" / "thesis_abduction" / "validation.csv")
    assert {"opensim_4models", "ackland2010_rtsa", "seth2019_emg", "thesis_t9_2_helm"} <= set(table["source"])
    html = (tmp_path / "reports" / "thesis_abduction" / "report.html").read_text()
    assert "Reproduction of the thesis&#x27;s results" in html or "Reproduction of the thesis's results" in html
    assert (tmp_path / "reports" / "thesis_abduction" / "validation.csv").read_bytes() == \
        (tmp_path / "data" / "processed" / "thesis_abduction" / "validation.csv").read_bytes()
