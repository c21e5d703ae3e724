"""Muscle forces along a movement: Hill model + inverse dynamics + static optimisation.

One pure function, :func:`muscle_forces`, ties the dynamics core together for a
sampled movement (F frames, n lines):

1. line velocities ``dL/dt`` from the lengths on the (possibly non-uniform)
   time grid (``numpy.gradient``, second order inside and at the ends);
2. Hill model (Section 6.2): active capacity ``F_max F_L(L) F_v(v)``, passive
   ``F_PE(L)`` and damping ``F_DE(v)`` per line;
3. required moment about the GH centre (Eq. 5.63, :mod:`.dynamics`);
4. static optimisation of Eq. 8.1 (:mod:`.optimisation`) in which the passive
   and damping forces act along their lines as *known* forces and only the
   contractile forces are optimised, ``0 <= F_CE <= F_max F_L F_v``.

The model's per-line arrays are consumed as they are: ``model.hill.f_max`` and
``model.pcsa`` are each line's share of its part (the model builder shares
Table 8.6 and Table 8.1 equally among a part's lines; see docs/notes/dynamics.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from msk_pipeline.core import hill as hill_model
from msk_pipeline.core.dynamics import joint_reaction_force, required_moment, required_moment_batch
from msk_pipeline.core.model import HillParameters, ShoulderModel
from msk_pipeline.core.optimisation import OptimisationResult, static_optimisation
from msk_pipeline.core.segments import DistalLoads
from msk_pipeline.errors import InputError


@dataclass(frozen=True)
class ForceResult:
    """Forces of every line at every frame (SI units; shapes (F, n) unless noted)."""

    time_s: np.ndarray                 # (F,)
    velocity_m_s: np.ndarray           # dL/dt, > 0 lengthening
    force_length_n: np.ndarray         # F_L (Eq. 6.8, includes F_max)
    force_velocity: np.ndarray         # F_v (Eq. 6.9), -
    capacity_n: np.ndarray             # F_L F_v: upper bound of F_CE
    active_force_n: np.ndarray         # F_CE from the optimisation
    passive_force_n: np.ndarray        # F_PE (0 when include_passive is False)
    damping_force_n: np.ndarray        # F_DE bounded below by -F_PE (0 when include_passive is False)
    total_force_n: np.ndarray          # F_CE + F_PE + F_DE (Eq. 8.2), >= 0
    activation: np.ndarray             # N_a = F_CE / capacity (Eq. 6.7), 0 where capacity is 0
    required_moment_nm: np.ndarray     # (F, 3) global, about the GH centre
    reserve_nm: np.ndarray             # (F, 3) reserve torques
    residual_nm: np.ndarray            # (F, 3) required - muscles - reserve
    muscle_moment_nm: np.ndarray       # (F, 3) sum of the line tensions' moments about the GH centre
    needs_reserve: np.ndarray          # (F,) bool
    converged: np.ndarray              # (F,) bool
    optimisation: OptimisationResult
    derived_parameters: pd.DataFrame   # name, part, value, unit (Table 8.7 derived rows)
    enforce: str = "all"               # which moment components were imposed
    joint_reaction_n: np.ndarray | None = None   # (F, 3) force of the scapula on the humerus, global

    @property
    def reserve_share(self) -> np.ndarray:
        """|reserve| / |required moment| per frame (F,); 0 where nothing is required."""
        return _share(self.reserve_nm, self.required_moment_nm)

    @property
    def residual_share(self) -> np.ndarray:
        """|residual| / |required moment| per frame (F,): the part carried by other structures."""
        return _share(self.residual_nm, self.required_moment_nm)

    # short names read by msk_pipeline.sensitivity.parameters.forces_of
    @property
    def total_n(self) -> np.ndarray:
        return self.total_force_n

    @property
    def active_n(self) -> np.ndarray:
        return self.active_force_n


def _share(part_nm: np.ndarray, whole_nm: np.ndarray) -> np.ndarray:
    whole = np.linalg.norm(whole_nm, axis=-1)
    return np.divide(np.linalg.norm(part_nm, axis=-1), whole, out=np.zeros_like(whole), where=whole > 0)


def line_velocities(time_s: ArrayLike, lengths_m: ArrayLike) -> np.ndarray:
    """``dL/dt`` (F, n) in m/s on a possibly non-uniform, strictly increasing time grid.

    Second-order finite differences (``numpy.gradient``); zero for a single frame.

    >>> import numpy as np
    >>> t = np.array([0.0, 0.1, 0.3, 0.6])
    >>> line_velocities(t, (2.0 * t + 1.0)[:, None]).ravel().round(12).tolist()
    [2.0, 2.0, 2.0, 2.0]
    """
    t = np.asarray(time_s, dtype=float)
    L = np.asarray(lengths_m, dtype=float)
    if t.shape[0] == 1:
        return np.zeros_like(L)
    return np.gradient(L, t, axis=0, edge_order=2 if t.shape[0] >= 3 else 1)


def chain_rule_velocities(angles_deg: ArrayLike, lengths_m: ArrayLike, elevation_rate_rad_s: ArrayLike) -> np.ndarray:
    """``dL/dt = dL/dtheta * dtheta/dt`` (F, n) for a movement sampled in its elevation angle.

    ``dL/dtheta`` by second-order differences on the angle grid, the rate from the
    kinematics: exact zeros where the movement starts and stops at rest (minimum jerk),
    where differences in time would leave one-sided errors.

    >>> import numpy as np
    >>> a = np.linspace(0.0, 90.0, 7); L = (0.2 + 0.01 * np.radians(a))[:, None]
    >>> chain_rule_velocities(a, L, np.full(7, 2.0)).ravel().round(12).tolist()
    [0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
    """
    th = np.radians(np.asarray(angles_deg, dtype=float))
    L = np.asarray(lengths_m, dtype=float)
    if th.size < 2:
        return np.zeros_like(L)
    d_l = np.gradient(L, th, axis=0, edge_order=2 if th.size >= 3 else 1)
    return d_l * np.asarray(elevation_rate_rad_s, dtype=float)[:, None]


#: tables of :func:`derived_parameters` by the model values they depend on (a few recent models)
_DERIVED: dict[tuple, pd.DataFrame] = {}


def derived_parameters(model: ShoulderModel) -> pd.DataFrame:
    """Derived Hill parameters per part (Table 8.7): ``C_short, C_leng, v_max, k_DE``.

    Columns ``name, part, value, unit``.  ``C_short, C_leng, v_max`` are part
    properties (taken from the part's first line); ``k_DE`` uses the part's
    whole ``F_max`` (the sum of its lines' shares) so that it compares with the table.
    (Kept for the last few models: a model simulated again gets a copy of its table.)
    """
    key = (model.part_ids, np.asarray(model.part_index).tobytes(),
           *(np.asarray(getattr(model.hill, f.name), dtype=float).tobytes() for f in fields(HillParameters)))
    table = _DERIVED.get(key)
    if table is None:
        table = _derived_parameters(model)
        if len(_DERIVED) >= 16:
            _DERIVED.pop(next(iter(_DERIVED)))
        _DERIVED[key] = table
    return table.copy()


def _derived_parameters(model: ShoulderModel) -> pd.DataFrame:
    h = model.hill
    d = hill_model.derive(h)
    rows = []
    for p_idx, part in enumerate(model.part_ids):
        lines = np.flatnonzero(np.asarray(model.part_index) == p_idx)
        if lines.size == 0:
            continue
        i = lines[0]
        f_max_part = float(np.sum(h.f_max[lines]))
        rows += [
            {"name": "C_short", "part": part, "value": float(d.c_short[i]), "unit": "-"},
            {"name": "C_leng", "part": part, "value": float(d.c_leng[i]), "unit": "-"},
            {"name": "v_max", "part": part, "value": float(d.v_max[i]), "unit": "m/s"},
            {"name": "k_DE", "part": part,
             "value": float(hill_model.k_de(f_max_part, h.l_opt[i])), "unit": "N s/m"},
        ]
    return pd.DataFrame(rows, columns=["name", "part", "value", "unit"])


def _check(time_s: ArrayLike, rotation: ArrayLike, omega: ArrayLike, alpha: ArrayLike, lengths: ArrayLike,
           arms: ArrayLike, n: int) -> tuple[np.ndarray, ...]:
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise InputError(f"expected a non-empty 1-D time grid, got shape {t.shape}", field="time_s")
    F = t.size
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError("the time grid must be finite and strictly increasing", field="time_s")
    L = np.asarray(lengths, dtype=float)
    a = np.asarray(arms, dtype=float)
    for name, got, shape in (("lengths_m", L.shape, (F, n)), ("moment_arms", a.shape, (F, n, 3)),
                             ("rotation", np.shape(rotation), (F, 3, 3)),
                             ("omega", np.shape(omega), (F, 3)), ("alpha", np.shape(alpha), (F, 3))):
        if got != shape:
            raise InputError(f"expected shape {shape}, got {got}", field=name)
    if not np.all(np.isfinite(L)) or np.any(L <= 0):
        bad = np.argwhere(~np.isfinite(L) | (L <= 0))[0].tolist()
        raise InputError(f"line lengths must be positive and finite; bad (frame, line) {bad}",
                       field="lengths_m")
    return t, L, a


def muscle_forces(model: ShoulderModel, time_s: ArrayLike, rotation: ArrayLike, omega: ArrayLike,
                  alpha: ArrayLike, lengths_m: ArrayLike, arms: ArrayLike, *,
                  gravity_m_s2: ArrayLike = 9.81, cost_exponent: float = 3.0, enforce: str = "all",
                  axis: ArrayLike | None = None, reserve_weight: float = 1.0e6, reserve_tol_nm: float = 1.0e-3,
                  include_passive: bool = True, action_dir: ArrayLike | None = None,
                  velocities_m_s: ArrayLike | None = None, distal: DistalLoads | None = None) -> ForceResult:
    """Hill forces, required moment and optimal active forces for a movement.

    Parameters
    ----------
    model : the shoulder model (per-line Hill parameters and PCSA, segment, ``gh_h``).
    time_s : (F,) strictly increasing time grid, s (may be non-uniform).
    rotation : (F, 3, 3) humerus orientations; ``omega``, ``alpha`` : (F, 3) global, rad/s, rad/s^2.
    lengths_m : (F, n) line lengths, m.
    arms : (F, n, 3) moment about the GH centre per newton of line tension (r x u, global), m.
    gravity_m_s2 : magnitude along -Y global (or a global 3-vector, or (F, 3) per frame).
    cost_exponent, enforce, axis, reserve_weight, reserve_tol_nm :
        see :func:`msk_pipeline.core.optimisation.static_optimisation`.
    include_passive : when False, the passive and damping forces are zero (the
        equilibrium is carried by the contractile forces alone).
    action_dir : (F, n, 3) direction of each line's force on the humerus (global); when given,
        the joint reaction force is computed (:func:`.dynamics.joint_reaction_force`).
    velocities_m_s : (F, n) line velocities; default :func:`line_velocities` on the time grid.
    distal : forearm, hand and hand load (:func:`.segments.distal_loads`): their moment is added to the
        required moment and their force to the joint reaction (None: the upper arm alone, as in the thesis).

    A line only pulls: the damping force (negative while the line shortens, Eq. 6.13) is
    bounded below by ``-F_PE``, so the passive branch (PE and DE in parallel) never pushes
    and the total ``F_CE + F_PE + F_DE`` is never negative (docs/interpretation.md).
    """
    n = model.n_lines
    t, L, a = _check(time_s, rotation, omega, alpha, lengths_m, arms, n)
    v = line_velocities(t, L) if velocities_m_s is None else np.asarray(velocities_m_s, dtype=float)
    hf = hill_model.hill_forces(L, v, model.hill)
    if include_passive:
        passive, damping = hf.passive_n, np.maximum(hf.damping_n, -hf.passive_n)
    else:
        passive = np.zeros_like(L)
        damping = np.zeros_like(L)
    m_req = required_moment(rotation, omega, alpha, model.segment, model.gh_h, gravity_m_s2)
    if distal is not None:
        m_req = m_req + distal.moment_nm
    opt = static_optimisation(a, m_req, hf.capacity_n, model.pcsa, known_forces=passive + damping,
                              cost_exponent=cost_exponent, enforce=enforce, axis=axis,
                              reserve_weight=reserve_weight, reserve_tol_nm=reserve_tol_nm)
    total = opt.active_n + passive + damping
    reaction = None
    if action_dir is not None:
        reaction = joint_reaction_force(rotation, omega, alpha, model.segment, model.gh_h, total, action_dir,
                                        gravity_m_s2)
        if distal is not None:
            reaction = reaction + distal.force_n
    return ForceResult(
        time_s=t, velocity_m_s=v, force_length_n=hf.force_length_n,
        force_velocity=hf.force_velocity, capacity_n=hf.capacity_n,
        active_force_n=opt.active_n, passive_force_n=passive, damping_force_n=damping,
        total_force_n=total, activation=opt.activation,
        required_moment_nm=m_req, reserve_nm=opt.reserve_nm, residual_nm=opt.residual_nm,
        muscle_moment_nm=np.einsum("fn,fni->fi", total, a),
        needs_reserve=opt.needs_reserve, converged=opt.converged, optimisation=opt,
        derived_parameters=derived_parameters(model), enforce=str(enforce), joint_reaction_n=reaction)


@dataclass(frozen=True)
class BatchForceResult:
    """Forces of B models over the same movement, shapes (B, F, n) unless noted (SI units)."""

    velocity_m_s: np.ndarray
    capacity_n: np.ndarray
    active_force_n: np.ndarray
    passive_force_n: np.ndarray
    damping_force_n: np.ndarray
    total_force_n: np.ndarray
    required_moment_nm: np.ndarray     # (B, F, 3)
    reserve_nm: np.ndarray             # (B, F, 3)
    needs_reserve: np.ndarray          # (B, F) bool
    converged: np.ndarray              # (B, F) bool


def muscle_forces_batch(models: Sequence[ShoulderModel], time_s: ArrayLike, rotation: ArrayLike, omega: ArrayLike,
                        alpha: ArrayLike, lengths_m: ArrayLike, arms: ArrayLike, *, gravity_m_s2: float = 9.81,
                        cost_exponent: float | ArrayLike = 3.0, enforce: str = "all", axis: ArrayLike | None = None,
                        reserve_weight: float = 1.0e6, reserve_tol_nm: float = 1.0e-3, include_passive: bool = True,
                        velocities_m_s: ArrayLike | None = None) -> BatchForceResult:
    """:func:`muscle_forces` of B models (same lines) over one movement, in one pass.

    ``lengths_m`` (B, F, n), ``arms`` (B, F, n, 3) and ``velocities_m_s`` (B, F, n) carry a
    leading batch axis, one entry per model of ``models``; the orientations ``rotation`` and the
    ``axis`` are shared.  ``time_s`` (F,), ``omega`` and ``alpha`` (F, 3) are shared too, or carry
    the batch axis ((B, F) and (B, F, 3): the same angles at other speeds, e.g. other durations),
    and ``cost_exponent`` is one number or one per model (B,).  The Hill model runs on all
    B x F x n values at once and the static optimisation on all B x F frames at once
    (frames are independent problems), so entry ``b`` equals ``muscle_forces(models[b], ...)``
    (tests/test_batch.py).
    """
    n_batch = len(models)
    L = np.asarray(lengths_m, dtype=float)
    a = np.asarray(arms, dtype=float)
    if n_batch == 0 or L.ndim != 3 or L.shape[0] != n_batch:
        raise InputError(f"expected lengths of shape ({n_batch}, F, n), got {L.shape}", field="lengths_m")
    n_frames, n = L.shape[1:]
    if a.shape != (n_batch, n_frames, n, 3):
        raise InputError(f"expected shape {(n_batch, n_frames, n, 3)}, got {a.shape}", field="moment_arms")
    t, om, al = (np.asarray(x, dtype=float) for x in (time_s, omega, alpha))
    ts = t if t.ndim == 2 else np.broadcast_to(t, (n_batch, *t.shape))
    oms = om if om.ndim == 3 else np.broadcast_to(om, (n_batch, *om.shape))
    als = al if al.ndim == 3 else np.broadcast_to(al, (n_batch, *al.shape))
    for name, arr in (("time_s", ts), ("omega", oms), ("alpha", als)):
        if arr.shape[0] != n_batch:
            raise InputError(f"expected one entry per model ({n_batch}), got shape {arr.shape}", field=name)
    _check(ts[0], rotation, oms[0], als[0], L[0], a[0], n)          # shapes, the first model's grid and lengths
    if any(m.n_lines != n for m in models):
        raise InputError(f"expected models of {n} lines, got {[m.n_lines for m in models]}", field="models")
    if not np.all(np.isfinite(ts)) or np.any(np.diff(ts, axis=-1) <= 0):
        raise InputError("the time grids must be finite and strictly increasing", field="time_s")
    if not np.all(np.isfinite(L)) or np.any(L <= 0):
        bad = np.argwhere(~np.isfinite(L) | (L <= 0))[0].tolist()
        raise InputError(f"line lengths must be positive and finite; bad (model, frame, line) {bad}",
                         field="lengths_m")
    if velocities_m_s is None:
        v = np.stack([line_velocities(tb, Lb) for tb, Lb in zip(ts, L, strict=True)])
    else:
        v = np.asarray(velocities_m_s, dtype=float)
    p = np.asarray(cost_exponent, dtype=float)
    if p.ndim:
        if p.shape != (n_batch,):
            raise InputError(f"expected a number or shape ({n_batch},), got {p.shape}", field="cost_exponent")
        p = np.repeat(p, n_frames)                                                # one per frame of the batch
    hill = HillParameters(**{f.name: np.stack([getattr(m.hill, f.name) for m in models])[:, None, :]
                             for f in fields(HillParameters)})
    hf = hill_model.hill_forces(L, v, hill)
    if include_passive:
        passive, damping = hf.passive_n, np.maximum(hf.damping_n, -hf.passive_n)
    else:
        passive = np.zeros_like(L)
        damping = np.zeros_like(L)
    m_req = required_moment_batch(rotation, oms, als, [m.segment for m in models], np.stack([m.gh_h for m in models]),
                                  gravity_m_s2)
    pcsa = np.repeat(np.stack([m.pcsa for m in models]), n_frames, axis=0)      # (B F, n)
    frames = n_batch * n_frames
    ax = None if axis is None else np.broadcast_to(np.asarray(axis, dtype=float), (n_batch, n_frames, 3)
                                                   ).reshape(frames, 3)
    opt = static_optimisation(a.reshape(frames, n, 3), m_req.reshape(frames, 3), hf.capacity_n.reshape(frames, n),
                              pcsa, known_forces=(passive + damping).reshape(frames, n),
                              cost_exponent=p if p.ndim else float(p), enforce=enforce, axis=ax,
                              reserve_weight=reserve_weight, reserve_tol_nm=reserve_tol_nm)
    active = opt.active_n.reshape(n_batch, n_frames, n)
    return BatchForceResult(
        velocity_m_s=v, capacity_n=hf.capacity_n, active_force_n=active, passive_force_n=passive,
        damping_force_n=damping, total_force_n=active + passive + damping, required_moment_nm=m_req,
        reserve_nm=opt.reserve_nm.reshape(n_batch, n_frames, 3),
        needs_reserve=opt.needs_reserve.reshape(n_batch, n_frames),
        converged=opt.converged.reshape(n_batch, n_frames))
