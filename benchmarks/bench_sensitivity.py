"""Benchmark of the sensitivity stage on the thesis subject (configs/thesis_abduction.yaml).

* ``sensitivity_oat_400_s``: the thesis OAT study, 4 inputs x 50 draws x 2 movements
  (402 evaluations with the two baselines), 1 deg frames, all local cores, no plots;
* ``sobol_n256_s`` and ``sobol_n256_evals_per_s``: Sobol indices of 8 variables (the
  four thesis inputs, F_max, L_opt, the acromial PCSA share, the torus radii) at
  N = 256 with second order: 256 (2 x 8 + 2) = 4,608 evaluations, abduction only (all local
  cores, or the scheduler);
* ``sensitivity_evals_per_s_one_core``: the same Sobol study serially in one process
  (target >= 2,000 evaluations per second), per second of wall time and of the process's CPU
  time (``sensitivity_evals_per_cpu_s``, which other jobs on a shared machine do not dilute).

Nothing is resumed (each run starts from an empty store in a temporary folder).
Usage: ``python benchmarks/bench_sensitivity.py [--jobs N] [--scheduler tcp://HOST:PORT]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import backends, bench

from msk_pipeline.config.load import load_run_config
from msk_pipeline.config.sensitivity import SensitivityConfig
from msk_pipeline.core.optimisation import backend, warm_up
from msk_pipeline.stages.sensitivity import run_sensitivity


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=None, help="local processes (default: all cores)")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address")
    ap.add_argument("--config", default=str(ROOT / "configs" / "thesis_abduction.yaml"))
    args = ap.parse_args()

    base = load_run_config(args.config)
    defaults = SensitivityConfig()
    warm_up()       # the default interior point compiled or loaded here, not in the workers while timed
    with tempfile.TemporaryDirectory() as tmp:
        run = base.with_config(base.config.set_params(**{"output.root": tmp, "name": "bench_sensitivity"}))

        oat = defaults.model_copy(update={"sobol": defaults.sobol.model_copy(update={"enabled": False}),
                                          "morris": defaults.morris.model_copy(update={"enabled": False})})
        t0 = time.perf_counter()
        run_sensitivity(run, jobs=args.jobs, scheduler=args.scheduler, resume=False, progress=False,
                        config=oat, plots=False)
        bench("sensitivity_oat_400_s", time.perf_counter() - t0, "s", backend())

        eight = [p for p in defaults.parameters if p.name not in ("cost_exponent", "duration")]
        assert len(eight) == 8
        sobol = SensitivityConfig.model_validate({
            "movements": ["abduction"], "oat": {"enabled": False}, "morris": {"enabled": False},
            "parameters": [p.model_dump(exclude_none=True) for p in eight],
            "sobol": {"n": 256, "second_order": True}})
        n_evals = 256 * (2 * 8 + 2)
        t0 = time.perf_counter()
        run_sensitivity(run, jobs=args.jobs, scheduler=args.scheduler, resume=False, progress=False,
                        config=sobol, plots=False)
        dt = time.perf_counter() - t0
        bench("sobol_n256_s", dt, "s", backend())
        bench("sobol_n256_evals_per_s", n_evals / dt, "1/s", backend())
        # the same study on one core (serial, in this process): evaluations per second per core,
        # with each implementation of the interior point (warmed up by backends())
        for name in backends():
            t0, c0 = time.perf_counter(), time.process_time()
            run_sensitivity(run, jobs=1, resume=False, progress=False, config=sobol, plots=False)
            bench("sensitivity_evals_per_s_one_core", n_evals / (time.perf_counter() - t0), "1/s", name)
            # per second of this process's CPU time: the same figure on a machine shared with other jobs
            bench("sensitivity_evals_per_cpu_s", n_evals / (time.process_time() - c0), "1/s", name)


if __name__ == "__main__":
    main()
