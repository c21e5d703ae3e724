"""Batched simulation (issue 16): B models in one pass equal B one-at-a-time runs, bit for bit.

Every quantity below is compared with ``np.array_equal`` (bitwise): the batch adds a leading
axis, the path core sees B x n lines and the static optimisation B x F frames, and no
operation mixes values of different lines (paths, Hill model) or frames (optimisation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msk_pipeline.config.load import load_run_config
from msk_pipeline.config.sensitivity import SensitivityConfig
from msk_pipeline.core.batch import batch_axis, stack_models
from msk_pipeline.core.optimisation import static_optimisation
from msk_pipeline.errors import InputError
from msk_pipeline.model import build_model, simulate_model
from msk_pipeline.sensitivity.batch import NotBatchable, simulate_forces_batch
from msk_pipeline.sensitivity.execution import evaluate_chunk
from msk_pipeline.sensitivity.studies import plan_studies

ROOT = Path(__file__).resolve().parents[1]
FORCES = ("velocity_m_s", "capacity_n", "active_force_n", "passive_force_n", "damping_force_n", "total_force_n",
          "required_moment_nm", "reserve_nm", "needs_reserve", "converged")


def _studies(config: str, **sensitivity):
    run = load_run_config(ROOT / "configs" / config)
    cfg = SensitivityConfig.model_validate({"movements": ["abduction", "flexion"], **sensitivity})
    return run, plan_studies(run, cfg)


@pytest.mark.parametrize("config", ["thesis_abduction.yaml", "thesis_abduction_axis.yaml"])
def test_batch_of_perturbed_models_equals_one_at_a_time(config):
    run, studies = _studies(config, oat={"enabled": False}, morris={"enabled": False},
                            parameters=[p.model_dump(exclude_none=True) for p in SensitivityConfig().parameters
                                        if p.name not in ("cost_exponent", "duration")],
                            sobol={"n": 2, "second_order": True})
    for study in studies:                    # abduction and flexion
        runs = [study.fn.perturbation(x) for x in study.X]
        models = [build_model(r) for r in runs]
        assert len({m.segment.mass for m in models}) > 1 and len({m.hill.f_max[0] for m in models}) > 1
        batch = simulate_forces_batch(runs[0], models)
        for b, (r, m) in enumerate(zip(runs, models, strict=True)):
            one = simulate_model(r, m, with_points=False).forces
            for name in FORCES:
                got, want = getattr(batch, name)[b], getattr(one, name)
                assert np.array_equal(got, want), (study.label, b, name, np.max(np.abs(got - want)))


def test_chunk_evaluation_equals_row_by_row_with_failures_and_run_options():
    # the default study also varies run options (cost exponent, duration): rows are grouped by
    # run config; a row whose perturbation is invalid fails alone with the row-by-row message
    run, studies = _studies("thesis_abduction.yaml", sobol={"n": 2}, morris={"trajectories": 2},
                            oat={"draws": 2})
    for study in studies:
        X = study.X.copy()
        if study.kind == "sobol":
            X[3, 0] = -150.0                     # mass -150 %: refused by the subject's validation
        _, y, errors = evaluate_chunk(study.fn, 0, X, study.fn.output_shape)
        for i, x in enumerate(X):
            try:
                want, err = study.fn(x), ""
            except Exception as exc:
                want, err = np.full(study.fn.output_shape, np.nan), f"{type(exc).__name__}: {exc}"
            assert np.array_equal(y[i], want, equal_nan=True), (study.label, i)
            assert errors[i] == " ".join(err.split())[:500], (study.label, i)
        if study.kind == "sobol":
            assert errors[3] and "mass" in errors[3] and sum(map(bool, errors)) == 1


def test_perturbed_runs_equal_whole_file_validation():
    run, studies = _studies("thesis_abduction.yaml", sobol={"n": 4}, morris={"trajectories": 2},
                            oat={"draws": 3})
    for study in studies:
        p = study.fn.perturbation
        for x in study.X:
            todo = p.assignments(x)
            if not todo:
                continue
            fast, slow = p._revalidated(todo), p._from_dumps(todo)
            assert fast.config == slow.config and fast.subject == slow.subject
            assert fast.subject.model_dump_json() == slow.subject.model_dump_json()


def test_stack_models_refuses_different_lines(thesis_model):
    from msk_pipeline.testing.models import two_line_model

    with pytest.raises(InputError):
        stack_models([thesis_model, two_line_model()])
    both = stack_models([thesis_model, thesis_model])
    assert both.n_lines == 2 * thesis_model.n_lines
    a = np.arange(2.0 * 3 * 2 * thesis_model.n_lines).reshape(3, 2 * thesis_model.n_lines, 2)
    assert np.array_equal(batch_axis(a, 2)[1, :, 0], a[:, thesis_model.n_lines, :])


def _problem(frames=40, n=12, seed=3):
    rng = np.random.default_rng(seed)
    arms = rng.normal(scale=0.02, size=(frames, n, 3))
    required = rng.normal(scale=4.0, size=(frames, 3))
    cap = rng.uniform(50.0, 400.0, size=(frames, n))
    pcsa = rng.uniform(1e-4, 4e-4, size=n)
    return arms, required, cap, pcsa


def test_a_frame_solves_the_same_whatever_frames_beside_it():
    # the interior point drops converged frames from its working arrays: a frame's result must
    # not depend on which other frames are solved with it (or converge before it)
    arms, required, cap, pcsa = _problem()
    full = static_optimisation(arms, required, cap, pcsa)
    rng = np.random.default_rng(0)
    for _ in range(4):
        pick = np.sort(rng.choice(arms.shape[0], size=7, replace=False))
        part = static_optimisation(arms[pick], required[pick], cap[pick], pcsa)
        for name in ("active_n", "reserve_nm", "multipliers", "iterations", "converged", "kkt_stationarity"):
            assert np.array_equal(getattr(part, name), getattr(full, name)[pick]), name


def test_pcsa_per_frame_equals_pcsa_per_line():
    arms, required, cap, pcsa = _problem(frames=10)
    a = static_optimisation(arms, required, cap, pcsa)
    b = static_optimisation(arms, required, cap, np.broadcast_to(pcsa, cap.shape))
    assert np.array_equal(a.active_n, b.active_n) and np.array_equal(a.reserve_nm, b.reserve_nm)
    with pytest.raises(InputError):
        static_optimisation(arms, required, cap, np.ones((3, 12)))


def test_cost_exponent_per_frame_equals_each_exponent_alone():
    # a batch whose runs differ in the cost exponent: every frame equals its own exponent's solution
    arms, required, cap, pcsa = _problem(frames=12)
    p = np.array([3.0, 2.0, 2.5, 3.0, 4.0, 2.0, 3.7, 3.0, 1.0, 2.5, 3.7, 4.0])
    both = static_optimisation(arms, required, cap, pcsa, cost_exponent=p)
    for value in np.unique(p):
        sel = np.flatnonzero(p == value)
        alone = static_optimisation(arms[sel], required[sel], cap[sel], pcsa, cost_exponent=float(value))
        for name in ("active_n", "reserve_nm", "multipliers", "objective", "iterations", "converged",
                     "kkt_stationarity", "kkt_complementarity"):
            assert np.array_equal(getattr(both, name)[sel], getattr(alone, name)), (value, name)
    with pytest.raises(InputError):
        static_optimisation(arms, required, cap, pcsa, cost_exponent=p[:3])


def test_batch_of_runs_with_other_durations_and_exponents_equals_one_at_a_time():
    # one pass for runs that differ in the movement's duration (speeds, accelerations, time grid) and
    # the cost exponent: each entry equals its own run simulated alone, bit for bit
    run = load_run_config(ROOT / "configs" / "thesis_abduction.yaml")
    model = build_model(run)
    runs = [run.with_config(run.config.set_params(**{"movement.duration_s": d, "dynamics.cost_exponent": p}))
            for d, p in ((2.0, 3.0), (1.0, 3.0), (3.5, 2.2), (1.0, 3.0), (0.7, 4.0))]
    models = [model, model.replace(pcsa=model.pcsa * 1.1), model, model, model.replace(pcsa=model.pcsa * 0.9)]
    batch = simulate_forces_batch(runs[0], models, runs)
    for b, (r, m) in enumerate(zip(runs, models, strict=True)):
        one = simulate_model(r, m, with_points=False).forces
        for name in FORCES:
            assert np.array_equal(getattr(batch, name)[b], getattr(one, name)), (b, name)
    other = run.with_config(run.config.set_params(**{"dynamics.reserve_weight": 10.0}))
    with pytest.raises(NotBatchable):
        simulate_forces_batch(run, [model, model], [run, other])


def test_reused_kinematics_and_rest_lengths_follow_the_model():
    # simulate_model keeps the kinematics and the rest-pose slack lengths of recent models: a model with
    # other geometry must get its own slack lengths, and the shared kinematics cannot be written to
    from msk_pipeline.core.kinematics import movement_kinematics
    from msk_pipeline.model.simulation import rest_lengths

    run = load_run_config(ROOT / "configs" / "thesis_abduction.yaml")
    model = build_model(run)
    first = simulate_model(run, model, with_points=False).forces
    moved = model.replace(insertion_h=model.insertion_h * 1.05)
    slack_moved = rest_lengths(run, moved, "torus")
    assert not np.array_equal(slack_moved, rest_lengths(run, model, "torus"))
    assert np.array_equal(slack_moved, rest_lengths(run, model.replace(insertion_h=model.insertion_h * 1.05), "torus"))
    again = simulate_model(run, model, with_points=False).forces
    for name in FORCES:
        assert np.array_equal(getattr(first, name), getattr(again, name)), name
    kin = movement_kinematics("abduction", stop_deg=90, step_deg=1)
    assert kin is movement_kinematics("abduction", stop_deg=90.0, step_deg=1.0)
    with pytest.raises(ValueError):
        kin.omega[0, 0] = 1.0


def test_required_moment_batch_equals_each_segment_alone():
    """Segments with other masses, inertias and GH centres, shared or own speeds, gravity as a number
    or one vector per frame: every entry is the single-segment moment, bit for bit; and it is not the
    moment of the first segment (the batch index reaches every factor)."""
    from scipy.spatial.transform import Rotation

    from msk_pipeline.core.dynamics import required_moment, required_moment_batch
    from msk_pipeline.core.model import Segment

    rng = np.random.default_rng(4)
    n_batch, frames = 5, 37
    rot = Rotation.random(frames, random_state=5).as_matrix()
    segments = [Segment(mass=2.5 + rng.random(), inertia_cog=np.diag(rng.uniform(0.005, 0.03, 3)))
                for _ in range(n_batch)]
    gh = rng.normal(scale=0.05, size=(n_batch, 3))
    own = rng.normal(size=(2, n_batch, frames, 3))
    per_frame_g = rng.normal(size=(frames, 3)) * 9.81
    for omega, alpha in ((own[0], own[1]), (own[0, 0], own[1, 0])):
        for g in (9.81, per_frame_g):
            got = required_moment_batch(rot, omega, alpha, segments, gh, g)
            assert got.shape == (n_batch, frames, 3)
            for b in range(n_batch):
                one = required_moment(rot, omega[b] if omega.ndim == 3 else omega,
                                      alpha[b] if alpha.ndim == 3 else alpha, segments[b], gh[b], g)
                assert got[b].tobytes() == one.tobytes()
            assert not np.allclose(got[1], got[0])
    with pytest.raises(InputError):
        required_moment_batch(rot, own[0], own[1], segments, gh[:2])
