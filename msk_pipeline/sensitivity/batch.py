"""Batched evaluation: B perturbed models of one run through the movement in one pass.

A sensitivity study evaluates many models that differ only in the subject's numbers.
:func:`simulate_forces_batch` stacks them (:func:`msk_pipeline.core.batch.stack_models`)
so that the paths, the Hill model and the static optimisation run once for all of them,
and returns what :func:`msk_pipeline.model.simulation.simulate_model` would give each
model (the line forces; tests/test_batch.py checks every value against one-at-a-time runs).
Runs whose options the batch does not cover (obstacle-set paths, virtual-work moments, recorded
movements: their per-frame gravity, distal segments and time-derivative velocities)
raise :class:`NotBatchable`; the caller then evaluates them one at a time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from msk_pipeline.config.load import Run
from msk_pipeline.config.run import RunConfig
from msk_pipeline.core.batch import batch_axis, stack_models
from msk_pipeline.core.forces import BatchForceResult, chain_rule_velocities, muscle_forces_batch
from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.errors import MskError
from msk_pipeline.model.simulation import kinematics_of, paths_of


class NotBatchable(MskError):
    """The run's options are not covered by the batched simulation."""


def batchable(run: Run) -> bool:
    """Whether :func:`simulate_forces_batch` covers the run's path model and dynamics options."""
    return (run.config.paths.model != "obstacle_set" and run.config.dynamics.line_moments == "line_of_action"
            and run.config.movement.kind != "recorded")


def simulate_forces_batch(run: Run, models: Sequence[ShoulderModel],
                          runs: Sequence[Run] | None = None) -> BatchForceResult:
    """Forces of every model of ``models`` through the movement of ``run``, (B, F, n) arrays.

    Entry ``b`` is ``simulate_model(run, models[b]).forces`` (same lengths, slack lengths,
    velocities, Hill forces, required moment and static optimisation).  ``runs`` (one per model)
    may differ from ``run`` in the cost exponent and the movement's duration (:func:`batch_key`):
    entry ``b`` is then ``simulate_model(runs[b], models[b]).forces``.
    """
    if not batchable(run):
        raise NotBatchable(f"paths.model {run.config.paths.model!r} / dynamics.line_moments "
                           f"{run.config.dynamics.line_moments!r} are evaluated one model at a time")
    d = run.config.dynamics
    n_batch = len(models)
    runs = [run] * n_batch if runs is None else list(runs)
    key = batch_key(run.config)
    if len(runs) != n_batch or any(r.config is not run.config and batch_key(r.config) != key for r in runs):
        raise NotBatchable("the runs of a batch may differ in the cost exponent and the duration only")
    kin = kinematics_of(run)
    kins = [kinematics_of(r) for r in runs]
    big = stack_models(models)
    paths = paths_of(run, big, kin.rotation, with_points=False)
    if d.passive_slack == "rest_length":
        slack = paths_of(run, big, A_REST[None], path_model=paths.model, with_points=False).lengths[0]
        slack = slack.reshape(n_batch, -1)
        models = [m.replace(hill=dataclasses.replace(m.hill, l_ofib=s)) for m, s in zip(models, slack, strict=True)]
    lengths = batch_axis(paths.lengths, n_batch)
    if all(k is kin for k in kins):
        velocities = batch_axis(chain_rule_velocities(kin.angles_deg, paths.lengths, kin.elevation_rate), n_batch)
        time_s, omega, alpha = kin.time_s, kin.omega, kin.alpha
        p: float | list[float] = d.cost_exponent
    else:       # the same angles (and so paths) at the speed of each run
        velocities = np.stack([chain_rule_velocities(k.angles_deg, Lb, k.elevation_rate)
                               for k, Lb in zip(kins, lengths, strict=True)])
        time_s, omega, alpha = (np.stack([getattr(k, f) for k in kins]) for f in ("time_s", "omega", "alpha"))
        p = [r.config.dynamics.cost_exponent for r in runs]
    return muscle_forces_batch(models, time_s, kin.rotation, omega, alpha, lengths, batch_axis(paths.arms, n_batch),
                               gravity_m_s2=d.gravity_m_s2, cost_exponent=p, enforce=d.enforce,
                               axis=kin.axis, reserve_weight=d.reserve_weight, include_passive=d.include_passive,
                               velocities_m_s=velocities)


def batch_key(config: RunConfig) -> RunConfig:
    """``config`` with the options a batch may vary (cost exponent, movement duration) set to one value.

    Runs whose keys are equal simulate the same angles and paths: one batch.
    """
    return config.model_copy(update={
        "dynamics": config.dynamics.model_copy(update={"cost_exponent": 3.0}),
        "movement": config.movement.model_copy(update={"duration_s": 1.0})})
