"""``msk moment-arms``: moment arms of every line by three methods (Sections 6.4, 8.5).

Writes ``moment_arms.csv``: ``movement, angle_deg, line_id, part,
moment_arm_mm`` (4th-order polynomial fit of L(theta), the thesis's method),
``moment_arm_fd_mm`` (central differences on the path), ``moment_arm_geom_mm``
(line of action about the movement axis), and the moment-arm vector
``r x u`` in the ISB thorax frame (``moment_arm_isb_x_mm`` ...).  Positive =
the line elevates the arm in this movement.
"""

from __future__ import annotations

import numpy as np

from msk_pipeline.config.load import Run
from msk_pipeline.core.moment_arms import geometric_moment_arm, perturbation_moment_arm, polynomial_moment_arm
from msk_pipeline.errors import ArtefactError
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.stages.model_build import build_model
from msk_pipeline.stages.simulate import TO_ISB, _long, kinematics_of, paths_of

STAGE = "moment-arms"


def moment_arm_table(run: Run, model=None):
    """The moment-arm table of a run (pure apart from building the model)."""
    model = model or build_model(run)
    kin = kinematics_of(run)
    paths = paths_of(run, model, kin.rotation)
    ma = run.config.moment_arms
    poly = polynomial_moment_arm(kin.angles_deg, paths.lengths, order=ma.polynomial_order)
    fd = perturbation_moment_arm(lambda rot: paths_of(run, model, rot).lengths, kin, step_deg=ma.fd_step_deg)
    geom = geometric_moment_arm(paths.arms, kin.axis)
    isb = np.einsum("ij,fnj->fni", TO_ISB, paths.arms) * 1e3
    return _long(kin, model, {"moment_arm_mm": poly * 1e3, "moment_arm_fd_mm": fd * 1e3,
                              "moment_arm_geom_mm": geom * 1e3, "moment_arm_isb_x_mm": isb[..., 0],
                              "moment_arm_isb_y_mm": isb[..., 1], "moment_arm_isb_z_mm": isb[..., 2]})


def run_moment_arms(run: Run) -> list:
    folder = RunFolder(run.folder)
    paths_npz = folder.read_npz("paths.npz", expect_stage="simulate")
    table = moment_arm_table(run)
    if len(paths_npz["angles_deg"]) != table["angle_deg"].nunique():
        raise ArtefactError("paths.npz was made for another movement; rerun `msk simulate`",
                            file=str(run.folder / "paths.npz"))
    c = run.config
    cfg = config_hash({"movement": c.movement.model_dump(), "paths": c.paths.model_dump(),
                       "moment_arms": c.moment_arms.model_dump()})
    return [folder.write_csv("moment_arms.csv", table, stage=STAGE,
                             inputs={"paths.npz": folder.hash_of("paths.npz")}, config_sha256=cfg)]
