"""Benchmark: whole `msk run`s where users wait (targets: bundled abduction fresh <= 30 s and <= 1 GB,
flexion after it <= 10 s, BodyParts3D abduction fresh <= 60 s and <= 1.5 GB).

The bundled subject is generated into a temporary folder mirroring the repository (configs/ beside
data/raw/); BodyParts3D runs from the same folder with its mesh paths pointed at ../shared (skipped
with a message when ../shared is absent).  Each `msk run` is a fresh process started by a fresh
wrapper process, which reports the wall time, the CPU time and the peak resident memory of the
process tree (the sum over `msk run` and its clean-mesh workers, sampled every 50 ms with psutil; at
least the largest process's ``resource.getrusage(RUSAGE_CHILDREN)`` peak).
Prints ``BENCH run_<name>_s``, ``run_<name>_cpu_s`` and ``run_<name>_peak_mb`` and, as comments,
the stage times from the run's msk.log.  Takes several minutes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import SHARED, bench, child_env, copy_configs, make_subject

WRAPPER = r"""
import json, resource, subprocess, sys, time
import psutil
t0 = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)
tree, peak = psutil.Process(proc.pid), 0
while proc.poll() is None:
    try:
        rss = sum(p.memory_info().rss for p in [tree, *tree.children(recursive=True)])
    except psutil.Error:
        rss = 0
    peak = max(peak, rss)
    time.sleep(0.05)
assert proc.returncode == 0, proc.returncode
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime,
                  "peak_mb": max(peak / 2**20, ru.ru_maxrss / 1024)}))
"""


def _timed_run(config: Path, cwd: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", WRAPPER, sys.executable, "-m", "msk_pipeline.cli", "-q", "run",
                          str(config)], cwd=cwd, env=child_env(), check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _stage_times(log: Path) -> str:
    lines = [ln.split(" INFO ", 1)[1] for ln in log.read_text(encoding="utf-8").splitlines() if " INFO " in ln]
    return "; ".join(ln.split(" to /")[0].replace("wrote ", "").replace(" artefact(s)", "") for ln in lines)


def _report(name: str, res: dict, log: Path) -> None:
    print(f"# {name}: {_stage_times(log)}", flush=True)
    bench(f"run_{name}_s", res["s"], "s")
    bench(f"run_{name}_cpu_s", res["cpu_s"], "s")
    bench(f"run_{name}_peak_mb", res["peak_mb"], "MB")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        make_subject(base)
        configs = copy_configs(base / "configs")
        processed = base / "data" / "processed"
        _report("bundled_abduction_fresh", _timed_run(configs / "abduction.yaml", base),
                processed / "abduction" / "msk.log")
        _report("bundled_flexion_after_abduction", _timed_run(configs / "flexion.yaml", base),
                processed / "flexion" / "msk.log")
        if not SHARED.is_dir():
            print(f"# {SHARED} absent: run_bodyparts3d_abduction_fresh skipped")
            return
        _report("bodyparts3d_abduction_fresh", _timed_run(configs / "bodyparts3d_abduction.yaml", base),
                processed / "bodyparts3d_abduction" / "msk.log")


if __name__ == "__main__":
    main()
