"""Benchmark: obstacle-set paths (one sphere, thesis subject, 12 lines x 91 frames of abduction).

Prints ``BENCH obstacle_set_movement_s=<median s> s`` (target <= 2 ms) and the ellipsoid
variant ``BENCH obstacle_set_ellipsoid_movement_s`` (one ellipsoid of semi-axes 40, 36, 44 mm
centred 10 mm off the GH centre; issue 16's target <= 10 ms; 725 wraps, 87 of them nearly
opposite; line 5's origin is inside it from 20 deg, flagged, straight) with its process CPU
time ``obstacle_set_ellipsoid_movement_cpu_s`` (what other jobs on a shared machine do not
dilute).  docs/interpretation.md, "Ellipsoid wrap speed".
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench, cpu_time, median_time

from msk_pipeline.config import load_subject
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.obstacle_set import Obstacles, default_obstacles
from msk_pipeline.core.paths.obstacle_set import obstacle_set_paths
from msk_pipeline.model.build import model_from_tables

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    model = model_from_tables(load_subject(ROOT / "configs/subjects/thesis_deltoid.yaml"))
    kin = movement_kinematics("abduction", step_deg=1.0)
    sphere = default_obstacles(model)
    bench("obstacle_set_movement_s",
          median_time(lambda: obstacle_set_paths(model, kin.rotation, obstacles=sphere, arc_points=8), repeat=200),
          "s")
    ell = Obstacles.build([{"kind": "ellipsoid", "centre_h": model.gh_h + [0.01, 0.0, 0.0],
                            "semi_axes": [0.04, 0.036, 0.044], "axes_h": np.eye(3)}],
                          np.zeros(model.n_lines, dtype=int))
    run = lambda: obstacle_set_paths(model, kin.rotation, obstacles=ell, arc_points=8)  # noqa: E731
    bench("obstacle_set_ellipsoid_movement_s", median_time(run, repeat=20, warmup=2), "s")
    bench("obstacle_set_ellipsoid_movement_cpu_s", cpu_time(run, repeat=20, warmup=1), "s")


if __name__ == "__main__":
    main()
