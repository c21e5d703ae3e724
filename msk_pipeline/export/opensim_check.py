"""Run an exported model in OpenSim (needs the ``opensim`` extra): lengths, moment arms,
StaticOptimization and JointReaction, for the round-trip tests and the benchmark.

Nothing here is used by the pipeline itself; ``import opensim`` happens inside the
functions, so the module imports without OpenSim.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msk_pipeline.export.coordinates import COORDINATES
from msk_pipeline.export.osim import JOINT, reserve_name


def import_opensim():
    """``opensim``, or ImportError naming the extra."""
    try:
        import opensim  # type: ignore[import-untyped]  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("OpenSim is not installed: pip install -e '.[opensim]'") from exc
    opensim.Logger.removeFileSink()       # no opensim.log in the working directory
    return opensim


@contextlib.contextmanager
def opensim_messages(level: str = "Warn"):
    """Collect OpenSim's log messages at ``level`` and above (a list filled on exit)."""
    osim = import_opensim()
    sink = osim.StringLogSink()
    old = osim.Logger.getLevelString()
    osim.Logger.setLevelString(level)
    osim.Logger.addSink(sink)
    out: list[str] = []
    try:
        yield out
    finally:
        osim.Logger.removeSink(sink)
        osim.Logger.setLevelString(old)
        out.extend(ln for ln in sink.getString().splitlines() if ln.strip())


def load(path: str | Path):
    """(model, state) of an ``.osim`` file."""
    osim = import_opensim()
    model = osim.Model(str(path))
    state = model.initSystem()
    return model, state


def _set_q(model, state, q_rad) -> None:
    cs = model.getCoordinateSet()
    for k, name in enumerate(COORDINATES):
        cs.get(name).setValue(state, float(q_rad[k]), False)
    model.realizePosition(state)


def lengths_and_moment_arms(model, state, q_rad: np.ndarray):
    """OpenSim's path lengths (F, n) in m and ``computeMomentArm`` (F, n, 3) in m at coordinates (F, 3) rad.

    Also returns the seconds spent in OpenSim (setting the pose and evaluating the lengths only).
    """
    muscles = model.getMuscles()
    n = muscles.getSize()
    cs = model.getCoordinateSet()
    coords = [cs.get(c) for c in COORDINATES]
    F = len(q_rad)
    L = np.empty((F, n))
    arms = np.empty((F, n, 3))
    t_len = 0.0
    for f in range(F):
        t0 = time.perf_counter()
        _set_q(model, state, q_rad[f])
        for i in range(n):
            L[f, i] = muscles.get(i).getLength(state)
        t_len += time.perf_counter() - t0
        for i in range(n):
            m = muscles.get(i)
            for k, c in enumerate(coords):
                arms[f, i, k] = m.computeMomentArm(state, c)
    return L, arms, t_len


def muscle_names(model) -> list[str]:
    muscles = model.getMuscles()
    return [muscles.get(i).getName() for i in range(muscles.getSize())]


@dataclass(frozen=True)
class StaticOptimisationRun:
    time_s: np.ndarray
    forces_n: np.ndarray           # (F, n) muscles
    reserves_nm: np.ndarray        # (F, 3) per coordinate
    activation: np.ndarray         # (F, n)
    failed_frames: int
    failed_times_s: np.ndarray      # times at which OpenSim's optimiser found no solution
    messages: list
    seconds: float
    reaction_n: np.ndarray | None = None   # (F, 3) force on the humerus, ground frame


def _sto_table(path: Path):
    from msk_pipeline.io.sto import read_sto

    return read_sto(path).data


def _prepared_model(model_path, out_dir: Path, iso_force_n, reserve_optimal_force_nm, locked) -> Path:
    """The exported model with the comparison's max isometric forces, reserves and locks, as a file."""
    osim = import_opensim()
    model = osim.Model(str(model_path))
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        muscles.get(i).setMaxIsometricForce(float(iso_force_n[i]))
    for c in COORDINATES:
        act = osim.CoordinateActuator(c)
        act.setName(reserve_name(c))
        act.setOptimalForce(float(reserve_optimal_force_nm))
        act.setMinControl(-np.inf)
        act.setMaxControl(np.inf)
        model.addForce(act)
    cs = model.getCoordinateSet()
    for c in locked:
        cs.get(c).setDefaultLocked(True)
    model.finalizeConnections()
    path = out_dir / "comparison_model.osim"
    model.printToXML(str(path))
    return path


def _analyze(name: str, model_file: Path, mot_path, out_dir: Path, analysis, t0: float, t1: float):
    """Run an AnalyzeTool from a setup file (as the OpenSim GUI and command line do)."""
    osim = import_opensim()
    tool = osim.AnalyzeTool()
    tool.setName(name)
    tool.setModelFilename(str(model_file))
    tool.setCoordinatesFileName(str(mot_path))
    tool.setLowpassCutoffFrequency(-1)
    tool.setInitialTime(t0)
    tool.setFinalTime(t1)
    tool.setResultsDir(str(out_dir))
    tool.getAnalysisSet().cloneAndAppend(analysis)
    setup = out_dir / f"{name}_setup.xml"
    tool.printToXML(str(setup))
    osim.AnalyzeTool(str(setup)).run()


def static_optimisation(model_path: str | Path, mot_path: str | Path, out_dir: str | Path, *,
                        iso_force_n: np.ndarray, reserve_optimal_force_nm: float, locked=(),
                        activation_exponent: float = 3.0, joint_reaction: bool = True) -> StaticOptimisationRun:
    """OpenSim's StaticOptimization on the exported model and movement, then JointReaction.

    Matched to the project's optimisation (docs/interpretation.md, "OpenSim round trip"): ideal
    force generators (``use_muscle_physiology = false``: force = activation x max isometric force,
    no force-length-velocity, no passive force), max isometric forces ``iso_force_n`` (PCSA x
    sigma, so that sum activation^3 is the project's sum (F / PCSA)^3 up to a constant),
    activation exponent 3, one coordinate actuator per coordinate as reserve, coordinates
    ``locked`` at their values (the project's ``enforce: movement_axis``), no filtering of the
    coordinates.
    """
    osim = import_opensim()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model_file = _prepared_model(model_path, out_dir, iso_force_n, reserve_optimal_force_nm, locked)
    motion = osim.Storage(str(mot_path))
    t0, t1 = motion.getFirstTime(), motion.getLastTime()
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setUseModelForceSet(True)
    so.setActivationExponent(float(activation_exponent))
    so.setUseMusclePhysiology(False)
    so.setConvergenceCriterion(1e-10)
    so.setMaxIterations(1000)
    so.setStartTime(t0)
    so.setEndTime(t1)
    with opensim_messages("Warn") as messages:
        start = time.perf_counter()
        _analyze("so", model_file, mot_path, out_dir, so, t0, t1)
        seconds = time.perf_counter() - start
    force_path = out_dir / "so_StaticOptimization_force.sto"
    forces = _sto_table(force_path)
    act = _sto_table(out_dir / "so_StaticOptimization_activation.sto")
    model = osim.Model(str(model_file))
    names = muscle_names(model)
    failed_times = np.array([float(m.rsplit("=", 1)[1].strip().rstrip("."))
                             for m in messages if "could not find a solution at time" in m])
    failed = len(failed_times)
    reaction = None
    if joint_reaction:
        jr = osim.JointReaction()
        jr.setName("JointReaction")
        jr.setForcesFileName(str(force_path))
        jr.setStartTime(t0)
        jr.setEndTime(t1)
        for setter, value in ((jr.setJointNames, JOINT), (jr.setOnBody, "child"), (jr.setInFrame, "ground")):
            arr = osim.ArrayStr()
            arr.append(value)
            setter(arr)
        _analyze("jr", model_file, mot_path, out_dir, jr, t0, t1)
        table = _sto_table(out_dir / "jr_JointReaction_ReactionLoads.sto")
        pre = f"{JOINT}_on_humerus_in_ground_f"
        reaction = table[[pre + ax for ax in "xyz"]].to_numpy()
    return StaticOptimisationRun(
        time_s=forces["time"].to_numpy(), forces_n=forces[names].to_numpy(),
        reserves_nm=forces[[reserve_name(c) for c in COORDINATES]].to_numpy(),
        activation=act[names].to_numpy(), failed_frames=failed, failed_times_s=failed_times,
        messages=list(messages), seconds=seconds, reaction_n=reaction)
