"""Euler-angle kinematics (Eqs. 5.5-5.24) against axis-angle rotations and finite differences."""

import numpy as np
import pytest

from msk_pipeline.core.kinematics import (
    axis_angle_matrix,
    euler_zxz_from_matrix,
    euler_zxz_matrix,
    g_bar_matrix,
    g_matrix,
    movement_kinematics,
)
from msk_pipeline.core.model import A_REST


def test_eq_5_9_is_the_product_of_the_three_elementary_rotations():
    rng = np.random.default_rng(0)
    for phi, theta, psi in rng.uniform(-3, 3, (20, 3)):
        a1 = axis_angle_matrix(np.array([0, 0, 1.0]), phi)
        a2 = axis_angle_matrix(np.array([1.0, 0, 0]), theta)
        a3 = axis_angle_matrix(np.array([0, 0, 1.0]), psi)
        assert np.allclose(euler_zxz_matrix(phi, theta, psi), a1 @ a2 @ a3)


def test_g_bar_is_a_transpose_g():
    rng = np.random.default_rng(1)
    e = rng.uniform(-3, 3, (50, 3))
    A = euler_zxz_matrix(*e.T)
    assert np.allclose(np.swapaxes(A, -1, -2) @ g_matrix(e[:, 0], e[:, 1]), g_bar_matrix(e[:, 1], e[:, 2]))


def test_omega_equals_g_theta_dot_by_finite_differences():
    rng = np.random.default_rng(2)
    e0, rate = rng.uniform(0.3, 2.5, 3), rng.normal(0, 1, 3)
    h = 1e-6
    A_p, A_m = euler_zxz_matrix(*(e0 + h * rate)), euler_zxz_matrix(*(e0 - h * rate))
    A = euler_zxz_matrix(*e0)
    W = (A_p - A_m) / (2 * h) @ A.T                    # skew(omega), Eq. 5.11
    omega_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
    assert np.allclose(g_matrix(e0[0], e0[1]) @ rate, omega_fd, atol=1e-7)


@pytest.mark.parametrize("kind", ["abduction", "flexion", "extension"])
def test_movement_rates_match_finite_differences_in_time(kind):
    k = movement_kinematics(kind, stop_deg=80, step_deg=0.01, duration_s=1.5)
    el = np.radians(k.angles_deg)
    assert np.allclose(np.gradient(el, k.time_s)[5:-5], k.elevation_rate[5:-5], rtol=1e-3, atol=1e-3)
    # Euler angles reproduce the orientation, and G theta_dot reproduces omega (Eq. 5.18)
    assert np.allclose(euler_zxz_matrix(*k.euler.T), k.rotation, atol=1e-12)
    ok = np.isfinite(k.euler_rate).all(axis=1)
    G = g_matrix(k.euler[ok, 0], k.euler[ok, 1])
    assert np.allclose(np.einsum("fij,fj->fi", G, k.euler_rate[ok]), k.omega[ok], atol=1e-9)
    rate_fd = np.gradient(np.unwrap(k.euler, axis=0), k.time_s, axis=0)
    sel = ok & (np.arange(k.n_frames) > 5) & (np.arange(k.n_frames) < k.n_frames - 6)
    assert np.allclose(rate_fd[sel], k.euler_rate[sel], atol=2e-3)
    # rest and end orientation
    assert np.allclose(k.rotation[0], A_REST)
    assert k.elevation_rate[0] == pytest.approx(0, abs=1e-12) and k.elevation_rate[-1] == pytest.approx(0, abs=1e-12)


def test_movement_directions_are_anatomical():
    down = np.array([0, 0, 1.0])  # humerus Z is distal
    abd = movement_kinematics("abduction", stop_deg=90)
    flx = movement_kinematics("flexion", stop_deg=90)
    ext = movement_kinematics("extension", stop_deg=45)
    assert np.allclose(abd.rotation[-1] @ down, [1, 0, 0], atol=1e-12)      # lateral
    assert np.allclose(flx.rotation[-1] @ down, [0, 0, -1], atol=1e-12)     # anterior (Z posterior)
    assert (ext.rotation[-1] @ down)[2] > 0                                  # posterior
    assert np.allclose(euler_zxz_matrix(*euler_zxz_from_matrix(flx.rotation).T), flx.rotation, atol=1e-12)
