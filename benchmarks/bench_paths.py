"""Speed of the path core: 12 lines x 91 frames (torus + bulging), and 1,000 lines x 181 frames."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench, median_time

from msk_pipeline.config import load_subject
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.paths import compute_paths
from msk_pipeline.model.build import model_from_tables
from msk_pipeline.testing.models import two_line_model

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    model = model_from_tables(load_subject(ROOT / "configs/subjects/thesis_deltoid.yaml"))
    kin = movement_kinematics("abduction", stop_deg=90, step_deg=1)
    # lengths and lines of action (what the dynamics and moment arms use)
    bench("paths_movement_s", median_time(lambda: compute_paths(model, kin.rotation, bulging=True,
                                                                with_points=False), repeat=50), "s")
    # plus the polylines written to paths.npz for plotting
    bench("paths_movement_with_points_s",
          median_time(lambda: compute_paths(model, kin.rotation, bulging=True), repeat=50), "s")
    big = two_line_model(1000, seed=1)
    kin181 = movement_kinematics("abduction", stop_deg=180, step_deg=1)
    bench("paths_1000x181_s", median_time(lambda: compute_paths(big, kin181.rotation, bulging=True,
                                                                with_points=False), repeat=5), "s")


if __name__ == "__main__":
    main()
