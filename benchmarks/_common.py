"""Helpers for the benchmark scripts: medians of repeated runs, BENCH lines, the temporary
folder mirroring the repository (configs/ beside data/raw/) that the whole-run benchmarks use."""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["ROOT", "SHARED", "backends", "bench", "child_env", "copy_configs", "cpu_time", "make_subject",
           "median_time"]

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def child_env() -> dict[str, str]:
    """Environment of a child process: this checkout's package first, the interpreter's bin on PATH."""
    return {"PYTHONPATH": str(ROOT), "PATH": str(Path(sys.executable).parent)}


def make_subject(base: Path) -> Path:
    """The bundled synthetic subject generated into ``base``/data/raw/synthetic_shoulder (returned)."""
    raw = base / "data" / "raw" / "synthetic_shoulder"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "make_synthetic_subject.py"), "--out", str(raw)],
                   check=True, stdout=subprocess.DEVNULL)
    return raw


def copy_configs(dst: Path) -> Path:
    """The repository's configs/ copied to ``dst`` (returned), the subjects' mesh paths into ../shared
    made absolute so that the copy reads them from anywhere."""
    shutil.copytree(ROOT / "configs", dst)
    for subject in (dst / "subjects").glob("*.yaml"):
        text = subject.read_text(encoding="utf-8")
        subject.write_text(text.replace("../../../shared/", f"{SHARED}/"), encoding="utf-8")
    return dst


def median_time(fn, *, repeat: int = 20, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cpu_time(fn, *, repeat: int = 200, warmup: int = 5) -> float:
    """Mean process CPU time of ``fn`` over ``repeat`` calls: what other jobs on a shared machine do not dilute."""
    for _ in range(warmup):
        fn()
    c0 = time.process_time()
    for _ in range(repeat):
        fn()
    return (time.process_time() - c0) / repeat


def bench(name: str, value: float, unit: str, backend: str | None = None) -> None:
    """One ``BENCH name=value unit`` line (``backend=...``: the interior point it ran)."""
    print(f"BENCH {name}={value:.6g} {unit}" + (f" backend={backend}" if backend else ""), flush=True)


def backends():
    """Each available implementation of the interior point ("numpy", then "numba" if it imports
    and ``MSK_NUMBA`` is not 0), selected in turn, each warmed up (``optimisation.warm_up``).  Yields the
    backend's name."""
    import os

    from msk_pipeline.core import optimisation

    saved = os.environ.get(optimisation.NUMBA_ENV)
    names = ["numpy"] if saved == "0" else ["numpy", "numba"]
    try:
        for name in names:
            os.environ[optimisation.NUMBA_ENV] = "1" if name == "numba" else "0"
            optimisation._compiled_kernel.cache_clear()
            if optimisation.backend() != name:
                print(f"# backend {name} not available (pip install -e '.[fast]')", flush=True)
                continue
            optimisation.warm_up()
            yield name
    finally:
        if saved is None:
            os.environ.pop(optimisation.NUMBA_ENV, None)
        else:
            os.environ[optimisation.NUMBA_ENV] = saved
        optimisation._compiled_kernel.cache_clear()
