"""Benchmark: `msk run` of flexion after abduction on the bundled subject (target <= 10 s).

The subject is generated into a temporary folder (scripts/make_synthetic_subject.py) with both
run configs beside it; abduction cleans the meshes and places attachments and tori, flexion
gets them from the stage cache (msk_pipeline/io/cache.py) and still simulates and validates.
Prints ``BENCH run_flexion_after_abduction_s=<s> s``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench, copy_configs, make_subject


def _msk(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "msk_pipeline.cli", "-q", *args], check=True)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        make_subject(base)
        copy_configs(base / "configs")
        _msk("run", str(base / "configs" / "abduction.yaml"))
        t0 = time.perf_counter()
        _msk("run", str(base / "configs" / "flexion.yaml"))
        seconds = time.perf_counter() - t0
        log = (base / "data" / "processed" / "flexion" / "msk.log").read_text(encoding="utf-8")
        stages = [ln.split(" INFO ", 1)[1] for ln in log.splitlines()
                  if " INFO " in ln and ("from cache" in ln or " in " in ln and "wrote" in ln)]
        print("# flexion: " + "; ".join(ln.split(" to /")[0] for ln in stages))
        bench("run_flexion_after_abduction_s", seconds, "s")


if __name__ == "__main__":
    main()
