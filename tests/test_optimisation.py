"""Static optimisation (Eq. 8.1) and the muscle-forces pipeline (core.forces).

Checks: KKT conditions of the returned solution, agreement with SLSQP, closed-form
solutions for p = 1, 2, 3, infeasible frames that need reserves, the movement-axis
mode, and the force pipeline on a synthetic model."""

import numpy as np
import pytest
from scipy.optimize import minimize

from msk_pipeline.core import hill
from msk_pipeline.core.forces import derived_parameters, line_velocities, muscle_forces
from msk_pipeline.core.kinematics import axis_angle_matrix
from msk_pipeline.core.model import A_REST, BoneEllipse, HillParameters, Segment, ShoulderModel
from msk_pipeline.core.optimisation import SIGMA_0_PA, static_optimisation
from msk_pipeline.errors import MskError


def _random_problem(F=12, n=12, seed=0, m_scale=2.0):
    rng = np.random.default_rng(seed)
    arms = rng.normal(0.0, 0.02, (F, n, 3))
    pcsa = rng.uniform(0.5e-4, 1.5e-4, n)
    cap = rng.uniform(100.0, 200.0, (F, n))
    M = rng.normal(0.0, m_scale, (F, 3))
    return arms, M, cap, pcsa


def _check_kkt(res, arms, M, cap, pcsa, p, known=None, tol_stat=1e-6):
    """Independent KKT check in physical units from the forces and multipliers."""
    known = np.zeros_like(cap) if known is None else known
    Fce = res.active_n
    assert np.all(Fce >= 0) and np.all(Fce <= cap + 1e-9)
    scale = pcsa * SIGMA_0_PA
    dcost = p * (Fce / scale) ** (p - 1) / scale                     # d cost / dF, per N
    s = np.einsum("fni,fi->fn", arms, res.multipliers)             # a_i . lambda, per N
    r = dcost - s
    norm = (1.0 + np.max(np.abs(s) * scale, axis=1))[:, None] / scale
    rel = r / norm
    live = cap > 0                                                 # zero-capacity lines: fixed
    interior = live & (Fce > 1e-6 * cap) & (Fce < cap * (1 - 1e-6))
    assert np.all(np.abs(rel[interior]) < tol_stat)                # stationarity
    assert np.all(rel[live & (Fce <= 1e-6 * cap)] > -tol_stat)     # at zero: cost rises
    assert np.all(rel[live & (Fce >= cap * (1 - 1e-6))] < tol_stat)  # at capacity: wants more
    # primal: muscles + known + reserve = required (enforced components)
    total = np.einsum("fni,fn->fi", arms, Fce + known) + res.reserve_nm
    d = res.enforced
    np.testing.assert_allclose(np.einsum("fi,fki->fk", total, d), np.einsum("fi,fki->fk", M, d),
                               atol=1e-8)
    np.testing.assert_allclose(res.residual_nm, M - total, atol=1e-12)


@pytest.mark.parametrize("p", [2.0, 3.0, 1.5])
def test_kkt_on_random_frames(p):
    arms, M, cap, pcsa = _random_problem(F=40, seed=1)
    res = static_optimisation(arms, M, cap, pcsa, cost_exponent=p)
    assert res.converged.all()
    _check_kkt(res, arms, M, cap, pcsa, p)
    feasible = ~res.needs_reserve
    assert feasible.sum() > 20                                     # most frames need no reserve
    # where feasible, the muscles alone satisfy the moment equations to 1e-6 N m
    muscles = np.einsum("fni,fn->fi", arms, res.active_n)
    assert np.max(np.abs(muscles - M)[feasible]) < 1e-6
    assert np.max(res.kkt_primal_nm) < 1e-8


@pytest.mark.parametrize("p", [2.0, 3.0])
def test_agrees_with_slsqp(p):
    arms, M, cap, pcsa = _random_problem(F=30, seed=2, m_scale=1.0)
    res = static_optimisation(arms, M, cap, pcsa, cost_exponent=p)
    frames = np.flatnonzero(~res.needs_reserve)[:4]
    assert frames.size == 4
    scale = pcsa * SIGMA_0_PA
    def obj(F_):
        return np.sum((F_ / scale) ** p)

    def jac(F_):
        return p * (F_ / scale) ** (p - 1) / scale

    for f in frames:
        a_f, m_f = arms[f], M[f]
        cons = {"type": "eq", "fun": lambda F_, a_f=a_f, m_f=m_f: a_f.T @ F_ - m_f, "jac": lambda F_, a_f=a_f: a_f.T}
        ref = minimize(obj, 0.3 * cap[f], jac=jac, method="SLSQP", bounds=list(zip(0 * cap[f], cap[f], strict=True)),
                       constraints=[cons], options={"ftol": 1e-15, "maxiter": 1000})
        assert ref.success
        assert res.objective[f] == pytest.approx(ref.fun, rel=1e-6)
        np.testing.assert_allclose(res.active_n[f], ref.x, atol=1e-2 * cap[f].max() * 1e-2)


def test_closed_form_single_axis_p2_p3():
    """One enforced axis, no bound active: F_i = PCSA_i^(p/(p-1)) (lam a_i / p)^(1/(p-1))."""
    n = 6
    rng = np.random.default_rng(5)
    a = np.array([0.02, 0.015, 0.01, 0.03, -0.01, -0.02])
    pcsa = rng.uniform(0.5e-4, 1.5e-4, n)
    arms = np.zeros((1, n, 3))
    arms[0, :, 2] = a
    arms[0, :, 0] = rng.normal(0, 0.01, n)                  # off-axis components: free
    M = np.array([[5.0, -3.0, 2.0]])
    cap = np.full((1, n), 1e4)
    for p in (2.0, 3.0):
        res = static_optimisation(arms, M, cap, pcsa, cost_exponent=p, enforce="movement_axis",
                                  axis=[0, 0, 1])
        x = pcsa * SIGMA_0_PA
        shape = np.where(a > 0, x * (np.maximum(a, 0) * x) ** (1 / (p - 1)), 0.0)
        want = shape * 2.0 / np.sum(shape * a)              # scale to satisfy sum F a = 2 N m
        np.testing.assert_allclose(res.active_n[0], want, rtol=1e-7, atol=1e-9)
        assert not res.needs_reserve[0]


def test_linear_cost_p1_picks_cheapest_line():
    """p = 1: the cost per N m of line i is 1 / (PCSA_i a_i); the cheapest fills up first."""
    arms = np.zeros((1, 3, 3))
    arms[0, :, 2] = [0.02, 0.03, 0.01]
    pcsa = np.array([1e-4, 1e-4, 1e-4])                     # line 1 is the cheapest, then 0
    cap = np.array([[100.0, 50.0, 100.0]])                  # line 1 gives at most 1.5 N m
    res = static_optimisation(arms, np.array([[0.0, 0.0, 2.5]]), cap, pcsa, cost_exponent=1.0,
                              enforce="movement_axis", axis=[0, 0, 1])
    np.testing.assert_allclose(res.active_n[0], [50.0, 50.0, 0.0], atol=1e-6)
    assert not res.needs_reserve[0] and res.converged[0]


def test_infeasible_frame_uses_reserve_as_last_resort():
    n = 4
    arms = np.zeros((2, n, 3))
    arms[:, :, 2] = [0.02, 0.01, 0.015, 0.005]
    cap = np.full((2, n), 100.0)
    max_moment = float(np.sum(cap[0] * arms[0, :, 2]))      # 5 N m
    M = np.array([[0.0, 0.0, 0.5 * max_moment], [0.0, 0.0, max_moment + 1.5]])
    for p in (2.0, 3.0, 1.0):
        res = static_optimisation(arms, M, cap, np.full(n, 1e-4), cost_exponent=p,
                                  enforce="movement_axis", axis=[0, 0, 1])
        assert res.converged.all()
        assert res.needs_reserve.tolist() == [False, True]
        np.testing.assert_allclose(res.active_n[1], cap[1], rtol=1e-6)          # all at capacity
        np.testing.assert_allclose(res.reserve_nm[1], [0.0, 0.0, 1.5], atol=1e-5)
        np.testing.assert_allclose(res.activation[1], 1.0, rtol=1e-6)
        assert np.abs(res.reserve_nm[0]).max() < 1e-6


def test_enforce_all_needs_reserve_off_axis_but_movement_axis_does_not():
    """All lines push the off-axis (X) moment the same way; the required X moment is opposite."""
    n = 5
    rng = np.random.default_rng(7)
    arms = np.zeros((1, n, 3))
    arms[0, :, 2] = rng.uniform(0.01, 0.03, n)
    arms[0, :, 0] = rng.uniform(0.002, 0.01, n)
    arms[0, :, 1] = rng.normal(0, 0.005, n)
    M = np.array([[-1.0, 0.0, 2.0]])
    cap = np.full((1, n), 150.0)
    pcsa = np.full(n, 1e-4)
    res_all = static_optimisation(arms, M, cap, pcsa, enforce="all")
    assert res_all.needs_reserve[0]
    assert res_all.reserve_nm[0, 0] < -0.5                 # the X shortfall is carried by reserve
    res_ax = static_optimisation(arms, M, cap, pcsa, enforce="movement_axis", axis=[0, 0, 2.0])
    assert not res_ax.needs_reserve[0]
    muscles = np.einsum("fni,fn->fi", arms, res_ax.active_n)
    assert muscles[0, 2] == pytest.approx(2.0, abs=1e-8)
    assert abs(res_ax.residual_nm[0, 0]) > 0.5             # off-axis components are free
    assert res_ax.residual_nm[0, 2] == pytest.approx(0.0, abs=1e-9)
    _check_kkt(res_ax, arms, M, cap, pcsa, 3.0)


def test_known_forces_and_zero_capacity_lines():
    arms, M, cap, pcsa = _random_problem(F=10, seed=3, m_scale=1.0)
    cap[:, 3] = 0.0
    known = np.abs(np.random.default_rng(9).normal(0, 5, cap.shape))
    res = static_optimisation(arms, M, cap, pcsa, known_forces=known)
    assert np.all(res.active_n[:, 3] == 0.0) and np.all(res.activation[:, 3] == 0.0)
    _check_kkt(res, arms, M, cap, pcsa, 3.0, known=known)


def test_many_lines_uses_dual_newton_and_agrees_with_interior_point():
    arms, M, cap, pcsa = _random_problem(F=8, n=80, seed=4, m_scale=1.0)
    a = static_optimisation(arms, M, cap, pcsa)                       # n > 50: Newton phase
    b = static_optimisation(arms, M, cap, pcsa, newton_iter=0)        # interior point only
    np.testing.assert_allclose(a.active_n, b.active_n, atol=1e-5)
    _check_kkt(a, arms, M, cap, pcsa, 3.0)


def test_deterministic():
    arms, M, cap, pcsa = _random_problem(F=20, seed=6)
    r1 = static_optimisation(arms, M, cap, pcsa)
    r2 = static_optimisation(arms, M, cap, pcsa)
    assert r1.active_n.tobytes() == r2.active_n.tobytes()
    assert r1.reserve_nm.tobytes() == r2.reserve_nm.tobytes()


@pytest.mark.parametrize("change, field", [
    (dict(cost_exponent=0.5), "cost_exponent"),
    (dict(enforce="some"), "enforce"),
    (dict(enforce="movement_axis"), "axis"),
    (dict(enforce="movement_axis", axis=[0, 0, 0]), "axis"),
    (dict(reserve_weight=-1.0), "reserve_weight"),
])
def test_bad_options(change, field):
    arms, M, cap, pcsa = _random_problem(F=2)
    with pytest.raises(MskError, match=field):
        static_optimisation(arms, M, cap, pcsa, **change)


def test_bad_arrays():
    arms, M, cap, pcsa = _random_problem(F=2)
    M[1, 2] = np.nan
    with pytest.raises(MskError, match="required_moment"):
        static_optimisation(arms, M, cap, pcsa)
    M[1, 2] = 0.0
    with pytest.raises(MskError, match="capacity"):
        static_optimisation(arms, M, -cap, pcsa)
    with pytest.raises(MskError, match="pcsa"):
        static_optimisation(arms, M, cap, 0 * pcsa)


# --- the force pipeline --------------------------------------------------------------------

def _model(n_per_part=(3, 2)):
    n = sum(n_per_part)
    part_index = np.repeat(np.arange(len(n_per_part)), n_per_part)
    f_max_part = np.array([1142.6, 259.9])[part_index]
    counts = np.array(n_per_part)[part_index]
    hp = HillParameters(
        f_max=f_max_part / counts, c_fast=np.array([0.467, 0.39])[part_index],
        l_fib=np.array([0.108, 0.137])[part_index], c_mvl=np.full(n, 1.4), c_pe=np.full(n, 5.0),
        c_sh=np.full(n, 0.4), l_ofib=np.array([0.151, 0.173])[part_index],
        l_opt=np.array([0.165, 0.191])[part_index], pe_max=np.full(n, 0.6))
    return ShoulderModel(
        line_ids=tuple(f"L{i}" for i in range(n)), part_ids=("AC", "SC"), part_index=part_index,
        origin_g=np.zeros((n, 3)), insertion_h=np.zeros((n, 3)), torus_h=np.zeros((n, 3)),
        torus_radius=np.full(n, 0.02), gh_h=np.array([0.0, 0.0, -0.13551]),
        pcsa=(np.array([6.78e-4, 1.85e-4])[part_index] / counts), hill=hp,
        segment=Segment(mass=3.05, inertia_cog=np.diag([0.0253, 0.0277, 0.0053])),
        bone_ellipse=BoneEllipse(center=np.zeros(2), a=0.024, b=0.022))


def _abduction(F=25, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2.0, F - 2)]))
    ang = 0.25 * np.pi * (1 - np.cos(np.pi * t / 2.0))             # 0 -> 90 deg, smooth
    w = 0.25 * np.pi * np.pi / 2.0 * np.sin(np.pi * t / 2.0)
    a = 0.25 * np.pi * (np.pi / 2.0) ** 2 * np.cos(np.pi * t / 2.0)
    # rotation about +Z (abduction of the right arm) applied to the rest orientation
    rot = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), ang) @ A_REST
    omega = np.zeros((F, 3))
    omega[:, 2] = w
    alpha = np.zeros((F, 3))
    alpha[:, 2] = a
    return t, ang, rot, omega, alpha


def test_line_velocities_on_non_uniform_grid():
    t, *_ = _abduction(F=60)
    L = 0.2 + 0.01 * np.sin(1.7 * t)[:, None] * np.array([1.0, -2.0])
    v = line_velocities(t, L)
    np.testing.assert_allclose(v, 0.017 * np.cos(1.7 * t)[:, None] * np.array([1.0, -2.0]), atol=2e-4)


def test_muscle_forces_pipeline_equilibrium():
    model = _model()
    t, ang, rot, omega, alpha = _abduction()
    F, n = t.size, model.n_lines
    base = np.array([0.02, 0.025, 0.015, -0.005, 0.01])
    arms = np.zeros((F, n, 3))
    arms[:, :, 2] = base
    # shortening lines elevate; below L_ofib except the antagonist (line 3), which is stretched
    L = 0.15 - np.outer(ang, base * 0.5)
    L[:, 3] = 0.19 + 0.005 * ang
    res = muscle_forces(model, t, rot, omega, alpha, L, arms, enforce="movement_axis", axis=[0, 0, 1])
    assert res.converged.all() and not res.needs_reserve.any()
    # Eq. 8.2: total = F_CE + F_PE + F_DE, the passive and damping parts evaluated here by the Hill model
    hp = model.hill
    f_pe = hill.passive_force(L, hp.f_max, hp.c_pe, hp.l_ofib, hp.pe_max)
    f_de = hill.damping_force(line_velocities(t, L), hill.derive(hp).k_de)
    # ... the damping of a shortening line bounded by the passive force, so that no line pushes
    assert (f_de < -f_pe).any()
    f_de = np.maximum(f_de, -f_pe)
    np.testing.assert_allclose(res.total_force_n, res.active_force_n + f_pe + f_de, rtol=1e-12, atol=1e-12)
    # equilibrium about the movement axis with all Hill forces
    m_lines = np.einsum("fn,fn->f", res.total_force_n, arms[:, :, 2])
    np.testing.assert_allclose(m_lines, res.required_moment_nm[:, 2], atol=1e-7)
    # gravity-dominated: required moment ~ m g d sin(angle) (plus the small inertial part)
    static = 3.05 * 9.81 * 0.13551 * np.sin(ang)
    assert np.max(np.abs(res.required_moment_nm[:, 2] - static)) < 0.05 * static.max()
    assert np.all(res.passive_force_n[L <= model.hill.l_ofib] == 0.0)
    assert np.all(res.passive_force_n[:, 3] > 0.5)              # the stretched antagonist
    # damping k_DE dL/dt against the exact rate of the stretched line (0.005 m/rad * omega)
    np.testing.assert_allclose(res.damping_force_n[:, 3], 0.005 * omega[:, 2] *
                               hill.k_de(model.hill.f_max[3], model.hill.l_opt[3]), rtol=0.05, atol=2e-3)
    # lengthening line (negative arm) does no active work here
    assert np.all(res.active_force_n[:, 3] < 1e-6)
    # without the passive elements, the active forces carry the whole moment
    res0 = muscle_forces(model, t, rot, omega, alpha, L, arms, enforce="movement_axis",
                         axis=[0, 0, 1], include_passive=False)
    assert np.all(res0.passive_force_n == 0.0) and np.all(res0.damping_force_n == 0.0)
    np.testing.assert_allclose(np.einsum("fn,fn->f", res0.active_force_n, arms[:, :, 2]),
                               res0.required_moment_nm[:, 2], atol=1e-7)


def test_derived_parameters_table_matches_table_8_7():
    df = derived_parameters(_model()).set_index(["name", "part"])
    assert df.loc[("C_short", "AC"), "value"] == pytest.approx(0.287, abs=5e-4)
    assert df.loc[("v_max", "AC"), "value"] == pytest.approx(0.619, rel=5e-3)
    assert df.loc[("k_DE", "AC"), "value"] == pytest.approx(230.98, rel=5e-3)   # part F_max, not a share
    assert df.loc[("v_max", "SC"), "unit"] == "m/s" and df.loc[("k_DE", "SC"), "unit"] == "N s/m"
    assert len(df) == 8


def test_muscle_forces_bad_input():
    model = _model()
    t, ang, rot, omega, alpha = _abduction(F=5)
    arms = np.zeros((5, model.n_lines, 3))
    L = np.full((5, model.n_lines), 0.2)
    with pytest.raises(MskError, match="time_s"):
        muscle_forces(model, t[::-1], rot, omega, alpha, L, arms)
    with pytest.raises(MskError, match="lengths_m"):
        muscle_forces(model, t, rot, omega, alpha, -L, arms)
    with pytest.raises(MskError, match="moment_arms"):
        muscle_forces(model, t, rot, omega, alpha, L, arms[:, :2])
