"""Everything ``msk export-osim`` writes, in memory: the OpenSim model, its movement and the results.

:func:`export_files` turns a run's model, kinematics and simulation arrays into file contents
(``.osim``, reserve actuators, ``.mot`` and ``.sto`` files in OpenSim's layouts) and the table
of the torus fit.  No file access: the stage reads the artefacts and writes the files.
"""

from __future__ import annotations

import struct

import numpy as np

from msk_pipeline.config.load import Run
from msk_pipeline.core.kinematics import Kinematics
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.errors import ArtefactError
from msk_pipeline.export import osim
from msk_pipeline.export.coordinates import COORDINATES, MAX_AXIAL_DEG, axis_jacobian, coordinates_of
from msk_pipeline.export.torus_fit import MARGIN_DEG, coordinate_gradients, fit_torus, lengths_function
from msk_pipeline.io.sto import format_sto


def stl_bytes(vertices: np.ndarray, faces: np.ndarray, name: str) -> bytes:
    """Binary STL (fixed header, no timestamp)."""
    tri = vertices[faces]                                        # (m, 3, 3)
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.divide(nrm, ln, out=np.zeros_like(nrm), where=ln > 0)
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = nrm
    rec["v"] = tri
    header = f"msk-pipeline {name} (m)".encode()[:80].ljust(80, b" ")
    return header + struct.pack("<I", len(faces)) + rec.tobytes()


def per_coordinate(moment_nm: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Generalised forces (F, 3) in N m of global moments (F, 3): ``J(q)^T M``."""
    return np.einsum("fik,fi->fk", axis_jacobian(q), moment_nm)


def export_files(run: Run, model: ShoulderModel, kin: Kinematics, sim, meshes: dict[str, list[str]]
                 ) -> tuple[dict[str, bytes], list[dict]]:
    """The files of the export (name -> bytes, without the meshes) and the rows of ``osim_fit.csv``.

    ``sim`` holds the arrays of ``simulation.npz``; ``meshes`` the display mesh files per body.
    """
    from msk_pipeline.model.simulation import obstacles_of

    name = run.config.name
    q = coordinates_of(kin.rotation)
    q = np.column_stack([np.unwrap(q[:, k]) for k in range(3)])
    if np.abs(np.degrees(q[:, 1])).max() > MAX_AXIAL_DEG:
        raise ArtefactError(f"the movement reaches an axial rotation of {np.degrees(np.abs(q[:, 1])).max():.0f} deg, "
                            f"too near the gimbal lock of the exported joint (limit {MAX_AXIAL_DEG:g} deg)",
                            file=str(run.config_path), field="movement")
    margin = np.radians(MARGIN_DEG)
    q_range = np.column_stack([q.min(axis=0) - margin, q.max(axis=0) + margin])
    cfg = run.config
    path_model = cfg.paths.model
    lengths = lengths_function(run, model, path_model)

    fit_rows = []
    wraps: tuple[osim.WrapObject, ...] = ()
    if path_model == "torus":
        fit, _ = fit_torus(lengths, q)
        paths = tuple(osim.LinePath("function", coefficients=fit.coefficients[i], order=fit.order)
                      for i in range(model.n_lines))
        on_move = fit.value(q) - lengths(q)
        for i, lid in enumerate(model.line_ids):
            fit_rows.append({"line_id": lid, "part": model.line_parts[i], "path_model": path_model,
                             "polynomial_order": fit.order, "n_terms": fit.exponents.shape[0],
                             "n_fitted_terms": int(np.count_nonzero(fit.coefficients[i])),
                             "rms_length_error_mm": fit.rms_length_m[i] * 1e3,
                             "max_length_error_mm": fit.max_length_m[i] * 1e3,
                             "max_length_error_movement_mm": float(np.abs(on_move[:, i]).max()) * 1e3,
                             "max_moment_arm_error_mm": fit.max_gradient_m[i] * 1e3})
    else:
        obstacles = obstacles_of(cfg.paths.obstacles, model) if path_model == "obstacle_set" else None
        paths = osim.geometry_paths(model, path_model, obstacles)
        if obstacles is not None:
            wraps = osim.wrap_objects(obstacles)
        for i, lid in enumerate(model.line_ids):
            fit_rows.append({"line_id": lid, "part": model.line_parts[i], "path_model": path_model,
                             "polynomial_order": 0, "n_terms": 0, "n_fitted_terms": 0, "rms_length_error_mm": 0.0,
                             "max_length_error_mm": 0.0, "max_length_error_movement_mm": 0.0,
                             "max_moment_arm_error_mm": 0.0})

    files: dict[str, bytes] = {}
    spec = osim.ModelExport(
        name=name, model=model, paths=paths, coordinate_range_rad=q_range, default_q_rad=q[0],
        gravity_m_s2=float(np.linalg.norm(np.atleast_1d(cfg.dynamics.gravity_m_s2))), wraps=wraps, meshes=meshes,
        description=f"msk-pipeline run {name}: subject {run.subject.name}, path model {path_model}, "
                    f"movement {kin.movement}")
    files[f"{name}.osim"] = osim.model_xml(spec).encode()
    files[f"{name}_reserves.xml"] = osim.reserves_xml().encode()

    t = kin.time_s
    deg = np.degrees(q)
    files[f"{name}.mot"] = format_sto(f"{name} coordinates", t, dict(zip(COORDINATES, deg.T, strict=True)),
                                      in_degrees=True).encode()
    lines = list(model.line_ids)
    force = sim["force_n"]
    reserve_q = per_coordinate(sim["reserve_moment_nm"], q)
    cols = {lid: force[:, i] for i, lid in enumerate(lines)}
    cols.update({osim.reserve_name(c): reserve_q[:, k] for k, c in enumerate(COORDINATES)})
    files[f"{name}_StaticOptimization_force.sto"] = format_sto(
        "Static Optimization (msk-pipeline)", t, cols, comment="units=N (muscles), N m (reserves)").encode()
    files[f"{name}_StaticOptimization_activation.sto"] = format_sto(
        "Static Optimization (msk-pipeline)", t, {lid: sim["activation"][:, i] for i, lid in enumerate(lines)},
        comment="units=1").encode()
    L = sim["lengths_m"]
    files[f"{name}_MuscleAnalysis_Length.sto"] = format_sto(
        "Length", t, {lid: L[:, i] for i, lid in enumerate(lines)}, comment="units=m").encode()
    arms = -coordinate_gradients(lengths, q)                              # (F, n, 3) m, -dL/dq
    for k, c in enumerate(COORDINATES):
        files[f"{name}_MuscleAnalysis_MomentArm_{c}.sto"] = format_sto(
            f"Moment arm about {c}", t, {lid: arms[:, i, k] for i, lid in enumerate(lines)},
            comment="units=m (-dL/dq)").encode()
    moments = {}
    for label, key in (("reserve", "reserve_moment_nm"), ("residual", "residual_nm")):
        m = sim[key]
        per_q = per_coordinate(m, q)
        cols = {f"{label}_{ax}": m[:, k] for k, ax in enumerate("xyz")}
        cols.update({f"{label}_{c}": per_q[:, k] for k, c in enumerate(COORDINATES)})
        moments[label] = cols
        files[f"{name}_{label}_moments.sto"] = format_sto(
            f"{label} moments", t, cols,
            comment="units=N m (x, y, z: global frame; per coordinate: J^T M)").encode()
    if "joint_reaction_n" in sim:
        jr = sim["joint_reaction_n"]
        pre = f"{osim.JOINT}_on_humerus_in_ground"
        cols = {f"{pre}_f{ax}": jr[:, k] for k, ax in enumerate("xyz")}
        cols.update({f"{pre}_m{ax}": np.zeros(len(t)) for ax in "xyz"})
        cols.update({f"{pre}_p{ax}": np.zeros(len(t)) for ax in "xyz"})
        files[f"{name}_JointReaction_ReactionLoads.sto"] = format_sto(
            "Joint Reaction (msk-pipeline)", t, cols, comment="units=N, N m, m").encode()
    return files, fit_rows
