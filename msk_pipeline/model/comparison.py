"""The path models a run does not use, on its subject and movement (no file access).

``validate`` compares them with the run's own paths (Figs. 9.12-9.13 of the thesis and the
corridor share of every path model); the scorecard counts their hits.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from msk_pipeline.config.load import Run
from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.paths import PATH_MODELS
from msk_pipeline.errors import MskError
from msk_pipeline.model.simulation import forces_for_paths, kinematics_of, paths_of


def other_path_models(run: Run, model: ShoulderModel, *,
                      with_forces: bool = True) -> tuple[pd.DataFrame, list[str], dict[str, float]]:
    """Lengths (and forces) of the path models the run does not use, on its subject and movement (long table).

    Also returns the notes on the path models that could not be compared and, per line, the
    first angle [deg] at which its obstacle-set path lifts off its obstacle (NaN: never; empty
    when the obstacle set was not computed).
    """
    notes, frames, lift_off = [], [], {}
    kin = kinematics_of(run)
    parts = np.array(model.line_parts)
    for pm in (m for m in PATH_MODELS if m != run.config.paths.model):
        try:
            res = paths_of(run, model, kin.rotation, path_model=pm, with_points=False)
        except (ImportError, NotImplementedError, MskError, ValueError) as exc:
            notes.append(f"path model {pm!r} not compared: {exc.__class__.__name__}: {exc}")
            continue
        if pm == "obstacle_set":
            off = (res.flags & PathFlag.LIFT_OFF) != 0
            lift_off = {lid: (float(kin.angles_deg[np.argmax(off[:, j])]) if off[:, j].any() else np.nan)
                        for j, lid in enumerate(model.line_ids)}
        quantities = {"length": res.lengths * 1000.0}
        if with_forces:
            try:
                quantities["force"] = forces_for_paths(run, model, kin, res).total_force_n
            except (MskError, ValueError, np.linalg.LinAlgError) as exc:
                notes.append(f"forces of path model {pm!r} not computed: {exc}")
        for q, values in quantities.items():
            f, n = values.shape
            frames.append(pd.DataFrame({
                "path_model": pm, "movement": kin.movement, "angle_deg": np.repeat(kin.angles_deg, n),
                "line_id": np.tile(np.array(model.line_ids), f), "part": np.tile(parts, f), "quantity": q,
                "value": values.reshape(-1)}))
    out = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["path_model", "movement", "angle_deg", "line_id", "part", "quantity", "value"])
    return out, notes, lift_off


def path_model_differences(others: pd.DataFrame, lengths: pd.DataFrame,
                           simulation: pd.DataFrame | None) -> pd.DataFrame:
    """Per other path model and line: the largest difference from this run's model in length (and
    force) and the angle where it occurs."""
    own = {"length": lengths.set_index(["angle_deg", "line_id"])["length_mm"]}
    if simulation is not None:
        own["force"] = simulation.set_index(["angle_deg", "line_id"])["force_n"]
    rows = []
    for (pm, q, lid), g in others.groupby(["path_model", "quantity", "line_id"], sort=True):
        if q not in own:
            continue
        ref = own[q].reindex(list(zip(g["angle_deg"], g["line_id"], strict=True))).to_numpy(float)
        diff = g["value"].to_numpy(float) - ref
        if not np.isfinite(diff).any():
            continue
        i = int(np.nanargmax(np.abs(diff)))
        rows.append({"path_model": pm, "quantity": q, "line_id": lid, "part": g["part"].iloc[0],
                     "max_abs_difference": float(abs(diff[i])), "signed_difference": float(diff[i]),
                     "at_angle_deg": float(g["angle_deg"].iloc[i]),
                     "units": "mm" if q == "length" else "N"})
    return pd.DataFrame(rows)
