"""Wall time and peak memory of `msk validate` on a temp copy of the bundled subject, at 91 and 151 frames.

Writes the synthetic subject (scripts/make_synthetic_subject.py) into a temp folder mirroring the
repository (configs/ beside data/raw/), runs `msk run` once per frame count (abduction 0-90 deg in
steps of 1 and 0.6 deg) and then times one more `msk validate` in a fresh process, whose peak
resident memory it reads with resource.getrusage (and its CPU time: the figure to trust on a busy
machine).  That validate finds what depends on the subject alone in the value cache the run filled
(``.msk_cache/validate``: the meshes' inside grids, the rest-pose checks, the model-only figures,
plotly.js packed), as every validate of a subject after its first does; ``..._cold_...`` times one
more with that cache emptied first (a subject's first validate).  Takes a few minutes.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench, child_env, copy_configs, make_subject

from msk_pipeline.io.cache import CACHE_DIR

VALIDATE = """
import resource, sys, time
from msk_pipeline.config.load import load_run_config
from msk_pipeline.stages.validate import run_validate
run = load_run_config(sys.argv[1])
t0, c0 = time.perf_counter(), time.process_time()
run_validate(run)
print(time.perf_counter() - t0, time.process_time() - c0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def _python(*args: str, cwd: Path) -> str:
    return subprocess.run([sys.executable, *args], cwd=cwd, env=child_env(), check=True, capture_output=True,
                          text=True).stdout


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        make_subject(base)
        for frames, step in ((91, "1"), (151, "0.6")):
            configs = base / f"f{frames}" / "configs"
            copy_configs(configs)
            shutil.copytree(base / "data" / "raw", configs.parent / "data" / "raw")
            config = configs / "abduction.yaml"
            config.write_text(config.read_text().replace("step_deg: 1,", f"step_deg: {step},"))
            _python("-m", "msk_pipeline.cli", "run", str(config), cwd=configs.parent)
            for cold in ("", "_cold"):
                if cold:
                    shutil.rmtree(configs.parent / "data" / "processed" / CACHE_DIR / "validate")
                seconds, cpu, peak_mb = map(float, _python("-c", VALIDATE, str(config), cwd=configs.parent).split())
                bench(f"validate_bundled_{frames}{cold}_s", seconds, "s")
                bench(f"validate_bundled_{frames}{cold}_cpu_s", cpu, "s")
                bench(f"validate_peak_mb_{frames}{cold}", peak_mb, "MB")


if __name__ == "__main__":
    main()
