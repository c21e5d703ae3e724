"""OpenSim 4.6 against the project on the project's own model (the ``opensim`` extra).

The thesis subject's abduction 0-90 deg in 91 frames with torus paths is simulated and exported
(``msk export-osim``) into a temporary folder; then, in the same process:

* paths: OpenSim's lengths of all 12 muscles at every frame of the ``.mot`` (setting the
  coordinates and evaluating each FunctionBasedPath) against the project's torus paths with
  bulging and bone correction at the same frames (median of repeats);
* static optimisation: OpenSim's StaticOptimization on the exported model and movement (ideal
  actuators, activation exponent 3, reserves) against the project's static optimisation of the
  same problem (core.optimisation, all three moment components).

Prints ``BENCH opensim_paths_ratio=<OpenSim time / project time> x`` and
``BENCH opensim_so_ratio=<...> x`` (and the times behind them).  Without OpenSim it prints a
message and exits 0.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench, median_time  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SUBJECT = ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"
SIGMA_PA = 5.0e6


def main() -> int:
    try:
        import opensim  # noqa: F401
    except ImportError:
        print("bench_opensim: skipped, OpenSim is not installed (pip install -e '.[opensim]')")
        return 0
    import opensim as osim

    osim.Logger.setLevelString("Error")        # the benchmark prints BENCH lines only
    from msk_pipeline.config.load import load_run_config
    from msk_pipeline.core.dynamics import required_moment
    from msk_pipeline.core.optimisation import static_optimisation
    from msk_pipeline.export import opensim_check as oc
    from msk_pipeline.export.coordinates import COORDINATES, axis_jacobian
    from msk_pipeline.io.sto import read_sto
    from msk_pipeline.model.simulation import kinematics_of, paths_of
    from msk_pipeline.pipeline import STAGE_BY_NAME, run_stage
    from msk_pipeline.stages.export_osim import export_folder
    from msk_pipeline.stages.inputs import model_of

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cfg = {"name": "bench", "subject": str(SUBJECT),
               "movement": {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 1, "duration_s": 2.0},
               "paths": {"model": "torus", "bulging": True, "bone_correction": True},
               "dynamics": {"enforce": "all"},
               "output": {"root": str(tmp / "processed"), "reports": str(tmp / "reports")}}
        (tmp / "bench.yaml").write_text(yaml.safe_dump(cfg))
        run = load_run_config(tmp / "bench.yaml")
        run_stage(run, STAGE_BY_NAME["simulate"])
        run_stage(run, STAGE_BY_NAME["export-osim"])
        out = export_folder(run)
        model = model_of(run)
        kin = kinematics_of(run)
        osim_model, state = oc.load(out / "bench.osim")
        q = np.radians(read_sto(out / "bench.mot").data[list(COORDINATES)].to_numpy())

        # lengths_and_moment_arms also evaluates the moment arms; it returns the time of the lengths alone
        times = [oc.lengths_and_moment_arms(osim_model, state, q)[2] for _ in range(3)]
        t_osim = float(np.median(times))
        t_proj = median_time(lambda: paths_of(run, model, kin.rotation, with_points=False), repeat=10)
        bench("opensim_paths_s", t_osim, "s")
        bench("project_paths_s", t_proj, "s")
        bench("opensim_paths_ratio", t_osim / t_proj, "x")

        _, arms_q, _ = oc.lengths_and_moment_arms(osim_model, state, q)
        res = oc.static_optimisation(out / "bench.osim", out / "bench.mot", tmp / "so",
                                     iso_force_n=model.pcsa * SIGMA_PA, reserve_optimal_force_nm=0.01,
                                     joint_reaction=False)
        J = axis_jacobian(q)
        arms_g = np.linalg.solve(np.swapaxes(J, 1, 2)[:, None], arms_q[..., None])[..., 0]
        M = required_moment(kin.rotation, kin.omega, kin.alpha, model.segment, model.gh_h, 9.81)
        cap = np.broadcast_to(model.pcsa * SIGMA_PA, arms_q.shape[:2])
        t_so = median_time(lambda: static_optimisation(arms_g, M, cap, model.pcsa, cost_exponent=3, enforce="all"),
                           repeat=10)
        bench("opensim_so_s", res.seconds, "s")
        bench("project_so_s", t_so, "s")
        bench("opensim_so_failed_frames", res.failed_frames, "frames")
        bench("opensim_so_ratio", res.seconds / t_so, "x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
