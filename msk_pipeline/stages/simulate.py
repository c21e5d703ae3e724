"""``msk simulate``: paths and forces of every line through the movement of a run.

Artefacts in the run folder: ``paths.npz``, ``lengths.csv``,
``simulation.npz``, ``simulation.csv``, ``derived_parameters.csv`` and
``diagnostics.csv`` (degenerate geometry and reserve torques).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from msk_pipeline.config.load import Run
from msk_pipeline.core.kinematics import Kinematics, movement_kinematics
from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.core.moment_arms import virtual_work_moments
from msk_pipeline.core.paths import PathResult, compute_paths
from msk_pipeline.core.torus import FLAG_INSIDE, FLAG_ON_AXIS
from msk_pipeline.errors import Diagnostics
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.stages.model_build import build_model, segment_of

STAGE = "simulate"
#: thesis global frame -> ISB thorax frame (Wu et al. 2005: X anterior, Y superior, Z lateral)
TO_ISB = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def kinematics_of(run: Run) -> Kinematics:
    m = run.config.movement
    return movement_kinematics(m.kind, start_deg=m.start_deg, stop_deg=m.stop_deg, step_deg=m.step_deg,
                               duration_s=m.duration_s, profile=m.profile, plane_deg=m.plane_deg,
                               name=m.name)


def paths_of(run: Run, model: ShoulderModel, rotation: np.ndarray, *, path_model: str | None = None,
             with_points: bool = True) -> PathResult:
    p = run.config.paths
    obstacles = None
    chosen = path_model or p.model
    if chosen == "obstacle_set":
        obstacles = obstacles_of(p.obstacles, model)
    return compute_paths(model, rotation, path_model=chosen, bulging=p.bulging,
                         bone_correction_on=p.bone_correction, arc_points=p.arc_points, obstacles=obstacles,
                         with_points=with_points, torus_radius=p.torus_radius)


def obstacles_of(cfg, model: ShoulderModel):
    """The obstacle set of a run: the configured shapes, or one sphere on the humeral head."""
    from msk_pipeline.core.obstacle_set import Obstacles, default_obstacles

    if not cfg.shapes:
        head = None if cfg.head_radius_mm is None else cfg.head_radius_mm * 1e-3
        return default_obstacles(model, head, margin=cfg.margin_mm * 1e-3)
    shapes, line_obstacle, sense = [], np.full(model.n_lines, -1), np.zeros(model.n_lines, dtype=int)
    for k, spec in enumerate(cfg.shapes):
        shape = {"kind": spec.kind, "centre_h": np.asarray(spec.centre_mm) * 1e-3, "name": f"{spec.kind}{k}"}
        if spec.radius_mm is not None:
            shape["radius"] = spec.radius_mm * 1e-3
        if spec.axis is not None:
            shape["axis_h"] = np.asarray(spec.axis)
        if spec.semi_axes_mm is not None:
            shape["semi_axes"] = np.asarray(spec.semi_axes_mm) * 1e-3
        shapes.append(shape)
        for j, lid in enumerate(model.line_ids):
            if spec.lines is None or lid in spec.lines:
                line_obstacle[j], sense[j] = k, spec.sense
    return Obstacles.build(shapes, line_obstacle, sense)


@dataclass(frozen=True)
class SimulationResult:
    """Everything computed for one run, in SI units."""

    model: ShoulderModel
    kinematics: Kinematics
    paths: PathResult
    forces: object        # msk_pipeline.core.forces.ForceResult
    diagnostics: Diagnostics
    enforce: str = "all"
    segment_table: pd.DataFrame | None = None

    @property
    def active(self) -> np.ndarray:
        return self.forces.active_force_n

    @property
    def line_ids(self):
        return self.model.line_ids

    @property
    def angles_deg(self):
        return self.kinematics.angles_deg


def _add_frame_range(diag: Diagnostics, kind: str, hit: np.ndarray, angles_deg: np.ndarray, movement: str,
                     template: str, line_id: str = "") -> None:
    """One diagnostic for the frames where ``hit`` (F,) is true; ``template`` may use {n}, {first}, {last}."""
    frames = np.flatnonzero(hit)
    first, last = float(angles_deg[frames[0]]), float(angles_deg[frames[-1]])
    diag.add(kind, template.format(n=frames.size, first=f"{first:g}", last=f"{last:g}"), movement=movement,
             line_id=line_id, n_frames=int(frames.size), first_angle_deg=first, last_angle_deg=last)


def path_diagnostics(movement: str, angles_deg: np.ndarray, line_ids, flags: np.ndarray) -> Diagnostics:
    diag = Diagnostics()
    for bit, kind, text in ((FLAG_INSIDE, "attachment_inside_torus",
                             "attachment inside its torus circle: wrapped on the circle through it"),
                            (FLAG_ON_AXIS, "attachment_on_torus_axis",
                             "attachment on the torus axis: wrapping plane undefined")):
        hit = (flags & bit) != 0
        for j in np.flatnonzero(hit.any(axis=0)):
            _add_frame_range(diag, kind, hit[:, j], angles_deg, movement,
                             f"{line_ids[j]}: {text} at {{n}} frame(s), {{first}}-{{last}} deg", line_ids[j])
    return diag


def forces_for_paths(run: Run, model: ShoulderModel, kin: Kinematics, paths: PathResult):
    """Hill model, inverse dynamics and static optimisation for given paths (a ForceResult)."""
    from msk_pipeline.core.forces import muscle_forces

    d = run.config.dynamics
    if d.passive_slack == "rest_length":
        slack = paths_of(run, model, A_REST[None], path_model=paths.model, with_points=False).lengths[0]
        model = model.replace(hill=dataclasses.replace(model.hill, l_ofib=slack))
    if d.line_moments == "virtual_work":
        arms = virtual_work_moments(lambda rot: paths_of(run, model, rot, path_model=paths.model,
                                                         with_points=False).lengths, kin.rotation)
    else:
        arms = paths.arms
    return muscle_forces(model, kin.time_s, kin.rotation, kin.omega, kin.alpha, paths.lengths, arms,
                         gravity_m_s2=d.gravity_m_s2, cost_exponent=d.cost_exponent, enforce=d.enforce,
                         axis=kin.axis, reserve_weight=d.reserve_weight, include_passive=d.include_passive)


def simulate_model(run: Run, model: ShoulderModel, *, with_points: bool = True) -> SimulationResult:
    """Paths and forces of ``model`` through the run's movement (pure: no files)."""
    kin = kinematics_of(run)
    paths = paths_of(run, model, kin.rotation, with_points=with_points)
    forces = forces_for_paths(run, model, kin, paths)
    diag = path_diagnostics(kin.movement, kin.angles_deg, model.line_ids, paths.flags)
    need = np.asarray(forces.needs_reserve)
    if need.any():
        peak = float(np.linalg.norm(forces.reserve_nm, axis=1).max())
        _add_frame_range(diag, "reserve_torque", need, kin.angles_deg, kin.movement,
                         f"{{n}} frame(s) need reserve torques ({{first}}-{{last}} deg, peak {peak:.3g} N m)")
    bad = ~np.asarray(forces.converged)
    if bad.any():
        _add_frame_range(diag, "optimisation_not_converged", bad, kin.angles_deg, kin.movement,
                         "static optimisation did not converge at {n} frame(s) ({first}-{last} deg)")
    _, seg_table = segment_of(run.subject)
    return SimulationResult(model=model, kinematics=kin, paths=paths, forces=forces, diagnostics=diag,
                            enforce=run.config.dynamics.enforce, segment_table=seg_table)


def simulate_in_memory(run: Run, *, with_points: bool = False) -> SimulationResult:
    """Build the model of ``run`` and simulate it (used by ``sensitivity``; no polylines by default)."""
    return simulate_model(run, build_model(run), with_points=with_points)


def _long(kin: Kinematics, model: ShoulderModel, columns: dict[str, np.ndarray]) -> pd.DataFrame:
    """A tidy table: one row per frame and line, frames outer."""
    n_f, n = kin.n_frames, model.n_lines
    data = {"movement": np.repeat(kin.movement, n_f * n),
            "angle_deg": np.repeat(kin.angles_deg, n),
            "line_id": np.tile(np.array(model.line_ids), n_f),
            "part": np.tile(np.array(model.line_parts), n_f)}
    for name, values in columns.items():
        values = np.asarray(values)
        data[name] = values.reshape(n_f * n) if values.shape == (n_f, n) else np.repeat(values, n)
    return pd.DataFrame(data)


def diagnostics_frame(diag: Diagnostics) -> pd.DataFrame:
    cols = ["kind", "movement", "line_id", "n_frames", "first_angle_deg", "last_angle_deg", "message"]
    return pd.DataFrame([{c: item.get(c, "") for c in cols} for item in diag.items], columns=cols)


def derived_table(result: SimulationResult) -> pd.DataFrame:
    """Segment mass and inertia (Table 8.5) and derived Hill parameters (Table 8.7)."""
    seg = result.segment_table
    rows = [{"name": "mass", "part": "segment", "value": float(seg.loc[seg.layer == "total", "mass_kg"].iloc[0]),
             "unit": "kg"}]
    for _, r in seg.iterrows():
        rows.append({"name": f"mass_{r['layer']}", "part": "segment", "value": r["mass_kg"], "unit": "kg"})
        for ax in ("xx", "yy", "zz"):
            rows.append({"name": f"i_{ax}_{r['layer']}", "part": "segment", "value": r[f"i{ax}_kg_m2"],
                         "unit": "kg m^2"})
    return pd.concat([pd.DataFrame(rows), result.forces.derived_parameters], ignore_index=True)


def simulation_tables(result: SimulationResult) -> dict[str, object]:
    """The artefacts of a simulation as data frames and array dicts."""
    kin, model, paths, f = result.kinematics, result.model, result.paths, result.forces
    lengths = _long(kin, model, {"length_mm": paths.lengths * 1e3})
    reserve_norm = np.linalg.norm(f.reserve_nm, axis=1)
    sim = _long(kin, model, {"length_mm": paths.lengths * 1e3, "force_n": f.total_force_n,
                             "active_force_n": f.active_force_n, "passive_force_n": f.passive_force_n,
                             "activation": f.activation, "reserve_moment_nm": reserve_norm})
    isb_points = np.einsum("ij,fnkj->fnki", TO_ISB, paths.points)
    paths_npz = {"angles_deg": kin.angles_deg, "time_s": kin.time_s, "lengths_m": paths.lengths,
                 "points_m": paths.points, "points_isb_m": isb_points, "tori_h_m": paths.tori_h,
                 "k_bulge": paths.k_bulge, "flags": paths.flags, "action_point_m": paths.action_point,
                 "action_dir": paths.action_dir, "rotation": kin.rotation,
                 "line_ids": np.array(model.line_ids), "parts": np.array(model.line_parts),
                 "path_model": np.array(paths.model), "movement": np.array(kin.movement)}
    sim_npz = {"angles_deg": kin.angles_deg, "time_s": kin.time_s, "euler_rad": kin.euler,
               "euler_rate_rad_s": kin.euler_rate, "omega_rad_s": kin.omega, "alpha_rad_s2": kin.alpha,
               "lengths_m": paths.lengths, "velocity_m_s": f.velocity_m_s, "force_n": f.total_force_n,
               "active_force_n": f.active_force_n, "passive_force_n": f.passive_force_n,
               "damping_force_n": f.damping_force_n, "activation": f.activation, "capacity_n": f.capacity_n,
               "required_moment_nm": f.required_moment_nm, "reserve_moment_nm": f.reserve_nm,
               "residual_nm": f.residual_nm, "needs_reserve": f.needs_reserve, "tori_h_m": paths.tori_h,
               "line_ids": np.array(model.line_ids), "parts": np.array(model.line_parts),
               "enforce": np.array(result.enforce), "movement": np.array(kin.movement)}
    return {"paths.npz": paths_npz, "lengths.csv": lengths, "simulation.npz": sim_npz,
            "simulation.csv": sim, "derived_parameters.csv": derived_table(result),
            "diagnostics.csv": diagnostics_frame(result.diagnostics)}


def input_hashes(run: Run) -> dict[str, str]:
    """Hashes of what the model is built from (subject file, mesh-stage artefacts)."""
    from msk_pipeline.io.atomic import sha256_file

    hashes = {"subject": sha256_file(run.subject_path)}
    if not run.subject.has_tables:
        folder = RunFolder(run.folder)
        for name in ("attachments.csv", "tori.csv", "pcsa.csv", "bone_ellipse.csv", "frames.csv"):
            entry = folder.entry(name)
            hashes[name] = entry["sha256"] if entry else "missing"
    return hashes


def stage_config_hash(run: Run) -> str:
    c = run.config
    return config_hash({"movement": c.movement.model_dump(), "paths": c.paths.model_dump(),
                        "dynamics": c.dynamics.model_dump()})


def run_simulate(run: Run) -> tuple[list, Diagnostics]:
    """Write the simulation artefacts of ``run``; returns the paths written and the diagnostics."""
    result = simulate_in_memory(run, with_points=True)
    tables = simulation_tables(result)
    folder = RunFolder(run.folder)
    kw = {"stage": STAGE, "inputs": input_hashes(run), "config_sha256": stage_config_hash(run)}
    written = []
    for name, table in tables.items():
        if name.endswith(".npz"):
            written.append(folder.write_npz(name, table, **kw))
        else:
            written.append(folder.write_csv(name, table, **kw))
    return written, result.diagnostics
