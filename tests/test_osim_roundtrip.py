"""Round trip through OpenSim 4.6 (the ``opensim`` extra): the exported model loads without
warnings; OpenSim's lengths, moment arms, StaticOptimization and JointReaction on the exported
model and movement agree with the project's (docs/interpretation.md, "OpenSim round trip").

Bounds: lengths 0.1 mm (straight, via point, torus), moment arms 0.5 mm (the torus one against
the derivative of the fitted function; against the project's own moment arm within the fit error
that osim_fit.csv reports), forces 2 % of the movement's peak force on frames where OpenSim's
optimiser converges and the project needs no reserve.  The obstacle set is reported, not bounded
where it wraps (OpenSim wraps one side of one object per wrap set).
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

try:
    import opensim  # noqa: F401
except ImportError:
    pytest.skip("needs the 'opensim' extra (pip install -e '.[opensim]'): import opensim failed",
                allow_module_level=True)

from msk_pipeline.config.load import load_run_config
from msk_pipeline.core.dynamics import joint_reaction_force, required_moment
from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.optimisation import static_optimisation
from msk_pipeline.export import opensim_check as oc
from msk_pipeline.export.coordinates import COORDINATES, axis_jacobian
from msk_pipeline.export.polyfit import exponents, term_gradients
from msk_pipeline.io.sto import read_sto
from msk_pipeline.model.simulation import kinematics_of, paths_of
from msk_pipeline.pipeline import STAGE_BY_NAME, is_fresh, run_stage
from msk_pipeline.stages.export_osim import export_folder
from msk_pipeline.stages.inputs import model_of

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SUBJECT = ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"
#: stress of the ideal actuators in the comparison: max isometric force = PCSA x SIGMA_PA
SIGMA_PA = 5.0e6
RESERVE_OPTIMAL_FORCE_NM = 0.01
LENGTH_TOL_M = 0.1e-3
ARM_TOL_M = 0.5e-3
FORCE_TOL = 0.02


def _config(tmp: Path, model: str) -> Path:
    cfg = {"name": f"rt_{model}", "subject": str(SUBJECT),
           "movement": {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 2, "duration_s": 2.0},
           "paths": {"model": model, "bulging": model == "torus", "bone_correction": model == "torus"},
           "dynamics": {"enforce": "all", "cost_exponent": 3},
           "output": {"root": str(tmp / "processed"), "reports": str(tmp / "reports")}}
    path = tmp / f"rt_{model}.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")
    return path


_CACHE: dict = {}


def exported(tmp_path_factory, model: str):
    """Simulate and export a thesis-subject abduction with ``model`` paths; OpenSim loads it."""
    if model not in _CACHE:
        tmp = tmp_path_factory.mktemp(f"rt_{model}")
        run = load_run_config(_config(tmp, model))
        run_stage(run, STAGE_BY_NAME["simulate"])
        run_stage(run, STAGE_BY_NAME["export-osim"])
        out = export_folder(run)
        name = run.config.name
        with oc.opensim_messages("Warn") as messages:
            osim_model, state = oc.load(out / f"{name}.osim")
        mot = read_sto(out / f"{name}.mot")
        q = np.radians(mot.data[list(COORDINATES)].to_numpy())
        L, arms, t_osim = oc.lengths_and_moment_arms(osim_model, state, q)
        project_model = model_of(run)
        kin = kinematics_of(run)
        t0 = time.perf_counter()
        paths = paths_of(run, project_model, kin.rotation, with_points=False)
        t_project = time.perf_counter() - t0
        _CACHE[model] = dict(run=run, out=out, name=name, messages=messages, q=q, L=L, arms=arms, t_osim=t_osim,
                             t_project=t_project, model=project_model, kin=kin, paths=paths,
                             sim=np.load(run.folder / "simulation.npz"))
    return _CACHE[model]


def project_sto(e, stem: str) -> np.ndarray:
    return read_sto(e["out"] / f"{e['name']}_{stem}.sto").data.drop(columns="time").to_numpy()


@pytest.mark.parametrize("model", ["straight", "via_point", "torus", "obstacle_set"])
def test_model_loads_without_warnings(tmp_path_factory, model):
    e = exported(tmp_path_factory, model)
    assert e["messages"] == []
    assert e["L"].shape == e["sim"]["lengths_m"].shape


@pytest.mark.parametrize("model", ["straight", "via_point", "torus"])
def test_lengths_match(tmp_path_factory, model):
    e = exported(tmp_path_factory, model)
    diff = np.abs(e["L"] - e["sim"]["lengths_m"])
    print(f"\n{model}: max length difference {diff.max() * 1e3:.5f} mm "
          f"(per line {np.round(diff.max(axis=0) * 1e3, 5).tolist()})")
    assert diff.max() <= LENGTH_TOL_M


@pytest.mark.parametrize("model", ["straight", "via_point"])
def test_moment_arms_match(tmp_path_factory, model):
    e = exported(tmp_path_factory, model)
    for k, c in enumerate(COORDINATES):
        ours = project_sto(e, f"MuscleAnalysis_MomentArm_{c}")
        diff = np.abs(e["arms"][..., k] - ours)
        print(f"\n{model}: moment arm about {c}: max difference {diff.max() * 1e3:.5f} mm")
        assert diff.max() <= ARM_TOL_M


def _fitted_gradients(e) -> np.ndarray:
    """dL/dq (F, n, 3) of the polynomials written into the .osim file, evaluated by the project."""
    root = ET.parse(e["out"] / f"{e['name']}.osim").getroot()
    coefs, orders = [], []
    for m in root.findall(".//ForceSet/objects/DeGrooteFregly2016Muscle"):
        f = m.find("FunctionBasedPath/length_function/MultivariatePolynomialFunction")
        coefs.append(np.array(f.find("coefficients").text.split(), dtype=float))
        orders.append(int(f.find("order").text))
    exps = exponents(3, orders[0])
    return np.einsum("fdt,nt->fnd", term_gradients(e["q"], exps), np.array(coefs))


def test_torus_moment_arms_through_the_fitted_function(tmp_path_factory):
    e = exported(tmp_path_factory, "torus")
    fitted = -_fitted_gradients(e)
    diff = np.abs(e["arms"] - fitted)
    print(f"\ntorus: OpenSim computeMomentArm against the fitted function: {diff.max() * 1e3:.6f} mm")
    assert diff.max() <= ARM_TOL_M
    # against the project's own moment arm (finite differences of its torus lengths): the fit error,
    # which osim_fit.csv reports honestly
    import pandas as pd

    fit = pd.read_csv(e["run"].folder / "osim_fit.csv")
    reported = fit["max_moment_arm_error_mm"].to_numpy() * 1e-3
    for k, c in enumerate(COORDINATES):
        ours = project_sto(e, f"MuscleAnalysis_MomentArm_{c}")
        d = np.abs(e["arms"][..., k] - ours).max(axis=0)
        print(f"torus: moment arm about {c} against the project's: max {d.max() * 1e3:.3f} mm "
              f"(per line {np.round(d * 1e3, 3).tolist()})")
        assert np.all(d <= reported + 0.05e-3)
    print(f"torus: polynomial order {int(fit['polynomial_order'].iloc[0])}, "
          f"max length fit error {fit['max_length_error_mm'].max():.4f} mm, "
          f"max moment-arm fit error {fit['max_moment_arm_error_mm'].max():.3f} mm")


def test_obstacle_set_lengths_reported(tmp_path_factory):
    """The default obstacle set is one sphere per line, wrapped the shorter way: OpenSim's WrapSphere
    (quadrant all) finds the same geodesic, so the lengths agree where the path wraps as well as where
    it is straight.  (Differences arise for what OpenSim cannot express: several objects on one
    line, a fixed sense about a cylinder, the project's discrete ellipsoid geodesic.)"""
    e = exported(tmp_path_factory, "obstacle_set")
    flags = e["paths"].flags
    straight = (flags & int(PathFlag.LIFT_OFF)) != 0
    diff = np.abs(e["L"] - e["sim"]["lengths_m"])
    wrapped = ~straight
    print(f"\nobstacle set: {straight.sum()} straight and {wrapped.sum()} wrapping (frame, line) pairs; "
          f"max difference straight {diff[straight].max(initial=0) * 1e3:.4f} mm, "
          f"wrapping {diff[wrapped].max(initial=0) * 1e3:.3f} mm (mean {diff[wrapped].mean() * 1e3:.3f} mm)")
    assert wrapped.sum() > 0                    # the comparison includes wrapping paths
    assert diff.max() <= LENGTH_TOL_M


def _matched_project_forces(e, enforce):
    """The project's static optimisation in the configuration OpenSim's matches: ideal actuators
    (capacity PCSA x sigma, no passive forces), cost sum (F/PCSA)^3, all three moment components
    (``all``; OpenSim: three free coordinates) or the one about the movement axis (``movement_axis``;
    OpenSim: the other two coordinates locked), moment arms of the exported paths (global moments
    from OpenSim's -dL/dq by J^-T)."""
    m, kin = e["model"], e["kin"]
    J = axis_jacobian(e["q"])
    arms_g = np.linalg.solve(np.swapaxes(J, 1, 2)[:, None], e["arms"][..., None])[..., 0]
    M = required_moment(kin.rotation, kin.omega, kin.alpha, m.segment, m.gh_h, e["run"].config.dynamics.gravity_m_s2)
    cap = np.broadcast_to(m.pcsa * SIGMA_PA, e["L"].shape)
    t0 = time.perf_counter()
    opt = static_optimisation(arms_g, M, cap, m.pcsa, cost_exponent=3, enforce=enforce, axis=kin.axis)
    return opt, time.perf_counter() - t0


_SO: dict = {}


def opensim_so(tmp_path_factory, model, enforce):
    if (model, enforce) not in _SO:
        e = exported(tmp_path_factory, model)
        # the movement is an abduction: its axis is the gh_abduction coordinate's
        locked = () if enforce == "all" else ("gh_axial_rotation", "gh_flexion")
        res = oc.static_optimisation(e["out"] / f"{e['name']}.osim", e["out"] / f"{e['name']}.mot",
                                     tmp_path_factory.mktemp(f"so_{model}"), iso_force_n=e["model"].pcsa * SIGMA_PA,
                                     reserve_optimal_force_nm=RESERVE_OPTIMAL_FORCE_NM, locked=locked)
        _SO[(model, enforce)] = (res, *_matched_project_forces(e, enforce))
    return _SO[(model, enforce)]


SO_CASES = [("straight", "movement_axis"), ("via_point", "all"), ("via_point", "movement_axis"),
            ("torus", "all"), ("torus", "movement_axis")]


@pytest.mark.parametrize("model,enforce", SO_CASES)
def test_static_optimisation_matches(tmp_path_factory, model, enforce):
    e = exported(tmp_path_factory, model)
    res, opt, t_project = opensim_so(tmp_path_factory, model, enforce)
    assert np.allclose(res.time_s, e["kin"].time_s, atol=1e-6)
    F, Fo = opt.active_n, res.forces_n
    failed_frames = np.isin(np.round(res.time_s, 6), np.round(res.failed_times_s, 6))
    assert failed_frames.sum() == res.failed_frames
    ok = ~opt.needs_reserve & ~failed_frames
    # first and last frame: OpenSim differentiates a spline through the .mot, whose end conditions
    # do not give minimum jerk's zero acceleration there (0.09 N m of spurious moment at rest)
    ok[[0, -1]] = False
    failed = res.failed_frames
    peak = F.max()
    diff = np.abs(F - Fo)[ok].max(axis=0)
    print(f"\n{model} ({enforce}): OpenSim StaticOptimization failed at {failed} of {len(F)} frames; "
          f"project reserves at {int(opt.needs_reserve.sum())}; {int(ok.sum())} frames compared; max force "
          f"difference {diff.max():.3f} N = {diff.max() / peak * 100:.2f} % of the "
          f"peak {peak:.1f} N (per line {np.round(diff / peak * 100, 2).tolist()} %); max OpenSim activation "
          f"{res.activation.max():.3f}; max |reserve| OpenSim {np.abs(res.reserves_nm).max():.2e} N m")
    print(f"{model}: timing: static optimisation OpenSim {res.seconds:.3f} s, project {t_project:.4f} s "
          f"(ratio {res.seconds / t_project:.0f} x); paths OpenSim {e['t_osim']:.4f} s, project "
          f"{e['t_project']:.4f} s (ratio {e['t_osim'] / e['t_project']:.1f} x)")
    assert failed <= len(F) // 10
    assert ok.sum() >= len(F) // 2
    assert np.all(diff <= FORCE_TOL * peak)
    assert res.activation.max() < 1.0          # no actuator saturates: the bounds do not act


@pytest.mark.parametrize("model,enforce", SO_CASES)
def test_joint_reaction(tmp_path_factory, model, enforce):
    """OpenSim's JointReaction (force on the humerus, ground frame) against the project's
    joint_reaction_force with the same line forces.  A FunctionBasedPath applies generalised
    forces only (no force on the bodies), so for the torus OpenSim's reaction carries no muscle
    pull: it is compared with the project's reaction without the lines."""
    e = exported(tmp_path_factory, model)
    res, _, _ = opensim_so(tmp_path_factory, model, enforce)
    m, kin = e["model"], e["kin"]
    g = e["run"].config.dynamics.gravity_m_s2
    forces = res.forces_n if model != "torus" else np.zeros_like(res.forces_n)
    ours = joint_reaction_force(kin.rotation, kin.omega, kin.alpha, m.segment, m.gh_h, forces,
                                e["paths"].action_dir, g)
    diff = np.linalg.norm(res.reaction_n - ours, axis=1)
    peak = np.linalg.norm(ours, axis=1).max()
    with_lines = joint_reaction_force(kin.rotation, kin.omega, kin.alpha, m.segment, m.gh_h, res.forces_n,
                                      e["paths"].action_dir, g)
    print(f"\n{model} ({enforce}): joint reaction: max difference {diff.max():.3f} N "
          f"({diff.max() / peak * 100:.2f} % of "
          f"{peak:.1f} N); project's reaction with the lines peaks at "
          f"{np.linalg.norm(with_lines, axis=1).max():.1f} N")
    assert diff.max() <= 0.02 * peak


def test_result_files_open_in_opensim(tmp_path_factory):
    """Every exported .sto/.mot reads with OpenSim's own readers (Storage, as the plotter does, and
    TimeSeriesTable), with its time column and the project's values."""
    import opensim as osim

    e = exported(tmp_path_factory, "via_point")
    files = sorted(e["out"].glob("*.sto")) + sorted(e["out"].glob("*.mot"))
    assert len(files) == 10
    for path in files:
        ours = read_sto(path).data
        with oc.opensim_messages("Warn") as messages:
            storage = osim.Storage(str(path))
            table = osim.TimeSeriesTable(str(path))
        assert messages == [], (path.name, messages)
        assert storage.getSize() == len(ours) and table.getNumRows() == len(ours)
        assert storage.getColumnLabels().get(0) == "time"
        assert list(table.getColumnLabels()) == list(ours.columns[1:])
        times = np.array([table.getIndependentColumn()[i] for i in range(table.getNumRows())])
        assert np.allclose(times, ours["time"])
        col = ours.columns[1]
        values = table.getDependentColumn(col).to_numpy()
        assert np.allclose(values, ours[col])
    assert osim.Storage(str(e["out"] / f"{e['name']}.mot")).isInDegrees()


def test_damping_maps_to_the_thesis_dashpot(tmp_path_factory):
    """OpenSim's fibre damping force of the exported muscle is the thesis's F_DE = k_DE v (Eq. 8.7)."""
    from msk_pipeline.core import hill

    e = exported(tmp_path_factory, "straight")
    osim_model, state = oc.load(e["out"] / f"{e['name']}.osim")
    cs = osim_model.getCoordinateSet()
    cs.get("gh_abduction").setValue(state, 0.5)
    cs.get("gh_abduction").setSpeedValue(state, 1.0)
    osim_model.realizeDynamics(state)
    k = hill.derive(e["model"].hill).k_de
    muscles = osim_model.getMuscles()
    for i in range(muscles.getSize()):
        mu = opensim.DeGrooteFregly2016Muscle.safeDownCast(muscles.get(i))
        v = mu.getFiberVelocity(state)
        assert abs(v) > 1e-3
        assert mu.getPassiveFiberDampingForce(state) == pytest.approx(k[i] * v, rel=1e-9)


@pytest.fixture(scope="module")
def bundled_runs(tmp_path_factory):
    """The bundled subject generated into a temporary folder and run to `simulate` for abduction,
    then for flexion from a copy of that run folder (the mesh stages stay fresh: only the movement
    changed)."""
    import shutil
    import subprocess
    import sys

    base = tmp_path_factory.mktemp("bundled")
    raw = base / "raw"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "make_synthetic_subject.py"), "--out", str(raw)],
                   check=True, capture_output=True)
    text = (ROOT / "configs" / "subjects" / "synthetic_shoulder.yaml").read_text()
    (base / "subject.yaml").write_text(text.replace("../../data/raw/synthetic_shoulder/", f"{raw}/"))
    runs = {}
    for name in ("abduction", "flexion"):
        cfg = yaml.safe_load((ROOT / "configs" / f"{name}.yaml").read_text())
        cfg.update({"subject": "subject.yaml", "output": {"root": str(base / "processed"),
                                                          "reports": str(base / "reports")}})
        path = base / f"{name}.yaml"
        path.write_text(yaml.safe_dump(cfg, sort_keys=False))
        if name == "flexion":
            shutil.copytree(base / "processed" / "abduction", base / "processed" / "flexion")
        run = load_run_config(path)
        for stage in ("clean-mesh", "attachments", "tori", "simulate"):
            if name == "abduction" or stage == "simulate":
                run_stage(run, STAGE_BY_NAME[stage])
            else:
                assert is_fresh(run, STAGE_BY_NAME[stage]), stage
        runs[name] = run
    return runs


@pytest.mark.slow
@pytest.mark.parametrize("run_name", ["abduction", "flexion"])
def test_bundled_subject_exports_load_with_meshes(bundled_runs, tmp_path, run_name):
    """The bundled mesh subject's runs export a model with bone meshes that OpenSim loads without
    warnings."""
    from msk_pipeline.stages.export_osim import export_run

    run = bundled_runs[run_name]
    files, fit, _, _ = export_run(run)
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    assert {"humerus.stl", "scapula.stl", "clavicle.stl"} <= set(files)
    with oc.opensim_messages("Warn") as messages:
        osim_model, state = oc.load(tmp_path / f"{run_name}.osim")
        hum = osim_model.getBodySet().get("humerus")
        assert hum.getPropertyByName("attached_geometry").size() == 1
    assert messages == []
    q = np.radians(read_sto(tmp_path / f"{run_name}.mot").data[list(COORDINATES)].to_numpy())
    L, _, _ = oc.lengths_and_moment_arms(osim_model, state, q)
    sim = np.load(run.folder / "simulation.npz")
    diff = np.abs(L - sim["lengths_m"]).max(axis=0)
    reported = fit["max_length_error_movement_mm"].to_numpy() * 1e-3
    print(f"\n{run_name}: torus polynomial order {int(fit['polynomial_order'].iloc[0])}, "
          f"max length difference {diff.max() * 1e3:.4f} mm (line {fit['line_id'].iloc[int(np.argmax(diff))]}); "
          f"{int((diff > LENGTH_TOL_M).sum())} line(s) above {LENGTH_TOL_M * 1e3:g} mm")
    # OpenSim evaluates the exported function as the project does: its difference from the project's
    # lengths is the fit error osim_fit.csv reports (the bundled subject's AC3 in abduction turns its
    # moment arm by 57 mm within 3 deg near 82 deg: order 30 follows it to 0.09 mm)
    assert np.all(diff <= reported + 1e-6)
    assert diff.max() <= LENGTH_TOL_M


def test_torus_function_holds_inside_the_exported_range(tmp_path_factory):
    """Off the movement, anywhere in the exported coordinate range (the movement +- 2 deg in every
    coordinate), OpenSim's torus lengths stay within the fit error of the project's: the fit keeps
    only low powers of the off-movement coordinates, which a full basis would blow up between the
    samples (by kilometres: tested while building it)."""
    from msk_pipeline.export.coordinates import humerus_rotation
    from msk_pipeline.export.torus_fit import MARGIN_DEG

    e = exported(tmp_path_factory, "torus")
    rng = np.random.default_rng(7)
    q = e["q"][rng.integers(0, len(e["q"]), 200)] + rng.uniform(-1, 1, (200, 3)) * np.radians(MARGIN_DEG)
    osim_model, state = oc.load(e["out"] / f"{e['name']}.osim")
    L, _, _ = oc.lengths_and_moment_arms(osim_model, state, q)
    ours = paths_of(e["run"], e["model"], humerus_rotation(q), with_points=False).lengths
    diff = np.abs(L - ours)
    print(f"\ntorus inside the exported range: max length difference {diff.max() * 1e3:.4f} mm")
    assert diff.max() <= LENGTH_TOL_M


@pytest.mark.parametrize("model", ["straight", "via_point", "torus"])
def test_moment_arm_about_the_movement_axis_is_the_projects(tmp_path_factory, model):
    """OpenSim's computeMomentArm about gh_abduction (the movement's own coordinate) against the
    project's moment_arms.csv columns (positive = elevating): the finite-difference one, and for
    straight and via-point paths the line-of-action one."""
    import pandas as pd

    from msk_pipeline.model.moment_arms import moment_arm_table

    e = exported(tmp_path_factory, model)
    table = moment_arm_table(e["run"], e["model"])
    n = e["model"].n_lines
    fd = table["moment_arm_fd_mm"].to_numpy().reshape(-1, n) * 1e-3
    geom = table["moment_arm_geom_mm"].to_numpy().reshape(-1, n) * 1e-3
    osim_arm = e["arms"][..., 0]
    d_fd = np.abs(osim_arm - fd).max(axis=0)
    print(f"\n{model}: moment arm about the movement axis: OpenSim - project (fd) max {d_fd.max() * 1e3:.4f} mm, "
          f"- project (line of action) max {np.abs(osim_arm - geom).max() * 1e3:.4f} mm")
    if model == "torus":
        fit = pd.read_csv(e["run"].folder / "osim_fit.csv")
        assert np.all(d_fd <= fit["max_moment_arm_error_mm"].to_numpy() * 1e-3 + 0.05e-3)
    else:
        assert d_fd.max() <= ARM_TOL_M
        assert np.abs(osim_arm - geom).max() <= ARM_TOL_M


def test_obstacle_set_cylinder_and_ellipsoid(tmp_path):
    """A cylinder (the acromial lines) and an ellipsoid (the others) on the humeral head: OpenSim's
    WrapCylinder and WrapEllipsoid find the project's geodesics (the difference is reported)."""
    cfg = {"name": "obs", "subject": str(SUBJECT),
           "movement": {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 2, "duration_s": 2.0},
           "paths": {"model": "obstacle_set", "bulging": False, "bone_correction": False,
                     "obstacles": {"shapes": [
                         {"kind": "cylinder", "centre_mm": [0, 0, -135.51], "radius_mm": 30, "axis": [0, 1, 0],
                          "lines": [f"AC{i}" for i in range(1, 8)]},
                         {"kind": "ellipsoid", "centre_mm": [0, 0, -135.51], "semi_axes_mm": [38, 36, 42],
                          "lines": ["CL1", "CL2", "CL3", "SC1", "SC2"]}]}},
           "dynamics": {"enforce": "movement_axis"},
           "output": {"root": str(tmp_path / "processed"), "reports": str(tmp_path / "reports")}}
    (tmp_path / "obs.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    run = load_run_config(tmp_path / "obs.yaml")
    run_stage(run, STAGE_BY_NAME["simulate"])
    run_stage(run, STAGE_BY_NAME["export-osim"])
    out = export_folder(run)
    with oc.opensim_messages("Warn") as messages:
        osim_model, state = oc.load(out / "obs.osim")
    assert messages == []
    q = np.radians(read_sto(out / "obs.mot").data[list(COORDINATES)].to_numpy())
    L, _, _ = oc.lengths_and_moment_arms(osim_model, state, q)
    sim = np.load(run.folder / "simulation.npz")
    flags = np.load(run.folder / "paths.npz")["flags"]
    wraps = (flags & int(PathFlag.LIFT_OFF)) == 0
    diff = np.abs(L - sim["lengths_m"])
    print(f"\nobstacle set: cylinder lines max {diff[:, :7].max() * 1e3:.4f} mm, ellipsoid lines max "
          f"{diff[:, 7:].max() * 1e3:.4f} mm; {int(wraps[:, :7].sum())} and {int(wraps[:, 7:].sum())} wrapping pairs")
    assert wraps[:, :7].sum() > 0 and wraps[:, 7:].sum() > 0
    assert diff.max() <= 0.5e-3
