"""``msk export-osim``: the run as an OpenSim 4.6 model, movement and results.

Writes ``<output.root>/../exports/<run>/`` (``data/exports/<run>/`` for the
bundled configs, beside ``data/processed/``):

* ``<run>.osim``: bodies, the gleno-humeral joint and one muscle per line
  (:mod:`msk_pipeline.export.osim`); ``<run>_reserves.xml``: coordinate
  actuators for OpenSim's StaticOptimization; display meshes (``*.stl``, metres,
  in the bodies' frames) for mesh subjects;
* ``<run>.mot``: the movement as coordinates (degrees);
* results with a ``time`` column in OpenSim's layouts:
  ``<run>_StaticOptimization_force.sto``, ``..._activation.sto``,
  ``<run>_MuscleAnalysis_Length.sto``, ``<run>_MuscleAnalysis_MomentArm_<coordinate>.sto``,
  ``<run>_reserve_moments.sto``, ``<run>_residual_moments.sto``,
  ``<run>_JointReaction_ReactionLoads.sto``.

In the run folder it records ``osim_export.csv`` (every file written, with
its hash) and ``osim_fit.csv`` (per line: path model, polynomial order and fit
errors of the torus function).  Inputs: ``simulation.npz`` and ``moments.csv``
(stage ``simulate``), and for mesh subjects ``frames.json`` and the cleaned
meshes.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.config.load import Run
from msk_pipeline.errors import ArtefactError, Diagnostics
from msk_pipeline.export import osim
from msk_pipeline.export.coordinates import COORDINATES, MAX_AXIAL_DEG, axis_jacobian, coordinates_of, humerus_rotation
from msk_pipeline.export.polyfit import PolynomialFit, fit_lengths
from msk_pipeline.io.atomic import atomic_write_bytes, sha256_bytes
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.io.sto import format_sto

STAGE = "export-osim"
#: margin of the exported coordinate range (and of the torus fit) around the movement, deg
MARGIN_DEG = 2.0
#: samples of the torus fit: along the movement every FIT_STEP_DEG, each with a 3 x 3 x 3 box of +-MARGIN_DEG
FIT_STEP_DEG = 1.0
#: largest sum of the powers of the coordinates other than the movement's main one (see polyfit.fit_lengths)
OFF_ORDER = 2
#: polynomial orders tried for the torus function, lowest first; the first whose largest length error
#: over the samples is below FIT_TARGET_M is used, else the most accurate
FIT_ORDERS = (18, 22, 26, 30)
FIT_TARGET_M = 0.05e-3
#: weight of the gradient rows (1 rad counts as GRADIENT_WEIGHT m)
GRADIENT_WEIGHT = 0.1
FD_STEP_RAD = 1.0e-6
#: bones shown on each body (cleaned meshes of the run folder)
BODY_MESHES = {"humerus": ("humerus",), "scapula": ("scapula", "clavicle")}


def export_folder(run: Run) -> Path:
    """``<output.root>/../exports/<run name>``."""
    return run.output_root.parent / "exports" / run.config.name


def _lengths_fn(run, model, path_model):
    from msk_pipeline.model.simulation import paths_of

    def lengths(q):
        return paths_of(run, model, humerus_rotation(q), path_model=path_model, with_points=False).lengths
    return lengths


def coordinate_gradients(lengths, q: np.ndarray, h: float = FD_STEP_RAD) -> np.ndarray:
    """dL/dq (S, n, 3) by central differences of ``lengths`` (a function of (S, 3) coordinates)."""
    return np.stack([(lengths(q + h * e) - lengths(q - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)


def fit_samples(q_move: np.ndarray, margin_rad: float, step_rad: float) -> np.ndarray:
    """Fit samples (S, 3): the movement resampled every ``step_rad`` (extended by ``margin_rad`` at both
    ends), each point with the 26 neighbours of a 3 x 3 x 3 box of +-``margin_rad``."""
    span = np.linalg.norm(np.diff(q_move, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(span)])
    n = max(int(np.ceil(s[-1] / step_rad)) + 1, 2)
    grid = np.linspace(0.0, s[-1], n)
    line = np.column_stack([np.interp(grid, s, q_move[:, k]) for k in range(3)]) if s[-1] > 0 else q_move[:1]
    # extend the ends by the margin along the movement
    if s[-1] > 0:
        d0 = (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
        d1 = (line[-1] - line[-2]) / np.linalg.norm(line[-1] - line[-2])
        ext = int(np.ceil(margin_rad / step_rad))
        pre = line[0] - d0 * step_rad * np.arange(ext, 0, -1)[:, None]
        post = line[-1] + d1 * step_rad * np.arange(1, ext + 1)[:, None]
        line = np.vstack([pre, line, post])
    stencil = np.stack(np.meshgrid(*([np.array([-1.0, 0.0, 1.0])] * 3), indexing="ij"), -1).reshape(-1, 3)
    return (line[:, None, :] + margin_rad * stencil[None]).reshape(-1, 3)


def fit_torus(lengths, q_move: np.ndarray, *, margin_deg: float = MARGIN_DEG, orders=FIT_ORDERS,
              target_m: float = FIT_TARGET_M) -> tuple[PolynomialFit, np.ndarray]:
    """The torus lengths as polynomials of the coordinates; returns the fit and its samples."""
    x = fit_samples(q_move, np.radians(margin_deg), np.radians(FIT_STEP_DEG))
    L = lengths(x)
    G = coordinate_gradients(lengths, x)
    main = int(np.argmax(np.ptp(q_move, axis=0)))
    best: PolynomialFit | None = None
    for order in orders:
        fit = fit_lengths(x, L, G, order, gradient_weight=GRADIENT_WEIGHT, main=main, off_order=OFF_ORDER)
        if best is None or fit.max_length_m.max() < best.max_length_m.max():
            best = fit
        if fit.max_length_m.max() <= target_m:
            best = fit
            break
    assert best is not None
    return best, x


def _stl_bytes(vertices: np.ndarray, faces: np.ndarray, name: str) -> bytes:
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


def _mesh_files(run: Run, folder: RunFolder) -> tuple[dict, dict, dict]:
    """Display meshes of a mesh subject: {body: [file]}, {file: bytes}, inputs."""
    from msk_pipeline.io.meshes import mesh_from_bytes

    frames = json.loads(folder.read_bytes("frames.json", expect_stage="attachments"))
    to_body = {"humerus": np.asarray(frames["scan_to_humerus"], dtype=float),
               "scapula": np.asarray(frames["scan_to_global"], dtype=float)}
    inputs = {"frames.json": folder.hash_of("frames.json")}
    by_body: dict[str, list[str]] = {}
    files: dict[str, bytes] = {}
    for body, bones in BODY_MESHES.items():
        for bone in bones:
            name = f"meshes/{bone}.ply"
            if folder.entry(name) is None:
                continue
            mesh = mesh_from_bytes(folder.read_bytes(name, expect_stage="clean-mesh"), "ply", label=name)
            inputs[name] = folder.hash_of(name)
            T = to_body[body]
            v = (np.asarray(mesh.vertices) @ T[:3, :3].T + T[:3, 3]) * 1e-3
            fname = f"{bone}.stl"
            files[fname] = _stl_bytes(v, np.asarray(mesh.faces), bone)
            by_body.setdefault(body, []).append(fname)
    return by_body, files, inputs


def _per_coordinate(moment_nm: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Generalised forces (F, 3) in N m of global moments (F, 3): ``J(q)^T M``."""
    return np.einsum("fik,fi->fk", axis_jacobian(q), moment_nm)


def export_run(run: Run) -> tuple[dict[str, bytes], pd.DataFrame, pd.DataFrame, dict, Diagnostics]:
    """Everything ``export-osim`` writes, in memory: (files, fit table, file table, inputs, diagnostics)."""
    from msk_pipeline.model.simulation import kinematics_of, obstacles_of
    from msk_pipeline.stages.inputs import model_of
    from msk_pipeline.stages.simulate import input_hashes

    folder = RunFolder(run.folder)
    sim = folder.read_npz("simulation.npz", expect_stage="simulate")
    folder.read_bytes("moments.csv", expect_stage="simulate")
    inputs = {**input_hashes(run), "simulation.npz": folder.hash_of("simulation.npz"),
              "moments.csv": folder.hash_of("moments.csv")}
    model = model_of(run)
    kin = kinematics_of(run)
    cfg = run.config
    path_model = cfg.paths.model
    name = cfg.name
    diag = Diagnostics()
    q = coordinates_of(kin.rotation)
    q = np.column_stack([np.unwrap(q[:, k]) for k in range(3)])
    if np.abs(np.degrees(q[:, 1])).max() > MAX_AXIAL_DEG:
        raise ArtefactError(f"the movement reaches an axial rotation of {np.degrees(np.abs(q[:, 1])).max():.0f} deg, "
                            f"too near the gimbal lock of the exported joint (limit {MAX_AXIAL_DEG:g} deg)",
                            file=str(run.config_path), field="movement")
    margin = np.radians(MARGIN_DEG)
    q_range = np.column_stack([q.min(axis=0) - margin, q.max(axis=0) + margin])
    lengths = _lengths_fn(run, model, path_model)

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
    meshes: dict[str, list[str]] = {}
    if run.subject.meshes is not None:
        meshes, mesh_bytes_, mesh_inputs = _mesh_files(run, folder)
        files.update(mesh_bytes_)
        inputs.update(mesh_inputs)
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
    reserve_q = _per_coordinate(sim["reserve_moment_nm"], q)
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
        per_q = _per_coordinate(m, q)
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
    files = dict(sorted(files.items()))
    table = pd.DataFrame([{"file": f, "bytes": len(b), "sha256": sha256_bytes(b)} for f, b in files.items()])
    return files, pd.DataFrame(fit_rows), table, inputs, diag


def stage_config_hash(run: Run) -> str:
    c = run.config
    return config_hash({"movement": c.movement.model_dump(), "paths": c.paths.model_dump(),
                        "dynamics": c.dynamics.model_dump(), "margin_deg": MARGIN_DEG, "orders": list(FIT_ORDERS),
                        "off_order": OFF_ORDER})


def run_export_osim(run: Run) -> tuple[list, Diagnostics]:
    files, fit, table, inputs, diag = export_run(run)
    out = export_folder(run)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fname, data in files.items():
        atomic_write_bytes(out / fname, data)
        written.append(out / fname)
    folder = RunFolder(run.folder)
    kw = {"stage": STAGE, "inputs": inputs, "config_sha256": stage_config_hash(run)}
    table = table.assign(folder=str(Path("exports") / run.config.name))
    written.append(folder.write_csv("osim_fit.csv", fit, **kw))
    written.append(folder.write_csv("osim_export.csv", table, **kw))
    return written, diag

