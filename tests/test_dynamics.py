"""Required moment about the GH centre (Eq. 5.63) against three independent computations:
statics, the rate of change of angular momentum of a point-mass body (finite differences),
and the augmented Lagrange-multiplier formulation with the spherical joint (Eqs. 5.53-5.60)."""

import numpy as np
import pytest

from msk_pipeline.core.dynamics import inertia_about_gh, required_moment
from msk_pipeline.core.kinematics import euler_zxz_matrix, g_bar_matrix, g_dot_matrix, g_matrix
from msk_pipeline.core.model import A_REST, Segment
from msk_pipeline.errors import MskError

SEG = Segment(mass=3.05, inertia_cog=np.diag([0.0253, 0.0277, 0.0053]))
GH_H = np.array([0.0, 0.0, -0.13551])
G = 9.81


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _euler(t):
    """A smooth Z-X-Z trajectory away from sin(theta) = 0, and its first two derivatives."""
    q = np.array([0.3 + 0.8 * np.sin(1.3 * t), 1.2 + 0.5 * np.sin(0.9 * t + 0.2), -0.4 + 1.1 * t])
    qd = np.array([0.8 * 1.3 * np.cos(1.3 * t), 0.5 * 0.9 * np.cos(0.9 * t + 0.2), 1.1 + 0 * t])
    qdd = np.array([-0.8 * 1.69 * np.sin(1.3 * t), -0.5 * 0.81 * np.sin(0.9 * t + 0.2), 0 * t])
    return q, qd, qdd


def _kinematics(t):
    q, qd, qdd = _euler(np.asarray(t, float))
    A = euler_zxz_matrix(*q)
    Gm = g_matrix(q[0], q[1])
    Gd = g_dot_matrix(q[0], q[1], qd[0], qd[1])
    omega = np.einsum("...ij,j...->...i", Gm, qd)
    alpha = np.einsum("...ij,j...->...i", Gm, qdd) + np.einsum("...ij,j...->...i", Gd, qd)
    return A, omega, alpha


def test_static_horizontal_arm_textbook():
    # abducted 90 deg: humerus z (distal) along global +X; a static arm needs +m g d about +Z
    A = euler_zxz_matrix(np.pi / 2, np.pi / 2, 0.0)[None]
    M = required_moment(A, np.zeros((1, 3)), np.zeros((1, 3)), SEG, GH_H, G)
    np.testing.assert_allclose(M[0], [0.0, 0.0, SEG.mass * G * 0.13551], atol=1e-12)
    # hanging at rest: no moment
    M0 = required_moment(A_REST[None], np.zeros((1, 3)), np.zeros((1, 3)), SEG, GH_H, G)
    np.testing.assert_allclose(M0, 0.0, atol=1e-12)


def test_static_random_orientations_invariants():
    rng = np.random.default_rng(0)
    ang = rng.uniform(-3, 3, (50, 3))
    A = euler_zxz_matrix(ang[:, 0], ang[:, 1], ang[:, 2])
    M = required_moment(A, np.zeros((50, 3)), np.zeros((50, 3)), SEG, GH_H, G)
    arm_dir = A[:, :, 2]                                 # humerus +z (towards the COG) in global
    cos_vert = -arm_dir[:, 1]                            # angle to the downward vertical
    # |M| = m g d sin(angle), M horizontal and perpendicular to the arm
    np.testing.assert_allclose(np.linalg.norm(M, axis=1),
                               SEG.mass * G * 0.13551 * np.sqrt(1 - cos_vert**2), atol=1e-12)
    np.testing.assert_allclose(M[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("fi,fi->f", M, arm_dir), 0.0, atol=1e-12)


def _point_masses(segment, gh_h):
    """Six point masses at +-d along the principal axes reproducing mass, COG and inertia."""
    inertia = np.diag(segment.inertia_cog)
    J = 0.5 * (inertia.sum() - 2 * inertia)              # second moments sum m x^2 per axis
    d = np.sqrt(J / (2 * segment.mass / 6))
    pts = np.concatenate([np.diag(d), -np.diag(d)])      # humerus frame, about the COG (origin)
    return np.full(6, segment.mass / 6), pts - gh_h      # positions relative to the GH centre


def test_rate_of_angular_momentum_by_finite_differences():
    """sum M = dH_GH/dt - r x m g, with H_GH of point masses, all by central differences."""
    masses, rel_h = _point_masses(SEG, GH_H)
    h = 1e-4

    def positions(t):
        return np.einsum("ij,pj->pi", euler_zxz_matrix(*_euler(np.asarray(t))[0]), rel_h)

    def momentum(t):
        r = positions(t)
        v = (positions(t + h) - positions(t - h)) / (2 * h)
        return np.sum(masses[:, None] * np.cross(r, v), axis=0)

    ts = np.array([0.1, 0.7, 1.9, 2.6])
    A, omega, alpha = _kinematics(ts)
    M = required_moment(A, omega, alpha, SEG, GH_H, G)
    weight = np.array([0.0, -G, 0.0])
    for f, t in enumerate(ts):
        h_dot = (momentum(t + h) - momentum(t - h)) / (2 * h)
        grav = np.sum(masses[:, None] * np.cross(positions(t), weight), axis=0)
        np.testing.assert_allclose(M[f], h_dot - grav, rtol=1e-6, atol=1e-7)
    # the dynamic part is not negligible in this test
    M_static = required_moment(A, 0 * omega, 0 * alpha, SEG, GH_H, G)
    assert np.max(np.abs(M - M_static)) > 0.05


def _g_bar_dot(theta, psi, theta_d, psi_d):
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi)
    return np.array([[ct * theta_d * sp + st * cp * psi_d, -sp * psi_d, 0.0],
                     [ct * theta_d * cp - st * sp * psi_d, -cp * psi_d, 0.0],
                     [-st * theta_d, 0.0, 0.0]])


def test_augmented_formulation_with_spherical_joint():
    """Eq. 5.53 with q = [R, theta] and the spherical-joint constraint R + A u_P = 0 (5.59-5.60).

    In inverse dynamics q'' is known: the translational rows give the joint reaction
    (the multipliers), the rotational rows the muscle moment M (generalised force G^T M).
    """
    m = SEG.mass
    I_bar = SEG.inertia_cog
    u_P = GH_H                                         # joint point in the body frame (from COG)
    g_vec = np.array([0.0, -G, 0.0])
    h = 1e-4
    for t in (0.3, 1.1, 2.2):
        q, qd, qdd = _euler(np.asarray(t))
        phi, theta, psi = q
        A = euler_zxz_matrix(phi, theta, psi)
        Gm = g_matrix(phi, theta)
        Gb = g_bar_matrix(theta, psi)
        Gbd = _g_bar_dot(theta, psi, qd[1], qd[2])
        w_bar = Gb @ qd
        # R(t) = -A u_P: its second derivative by central differences
        def R(s, u_P=u_P):
            return -euler_zxz_matrix(*_euler(np.asarray(s))[0]) @ u_P

        R_dd = (R(t + h) - 2 * R(t) + R(t - h)) / h**2
        m_tt = Gb.T @ I_bar @ Gb                                        # Eq. 5.30
        Qv_t = -Gb.T @ (np.cross(w_bar, I_bar @ w_bar) + I_bar @ Gbd @ qd)   # Eq. 5.37
        Cq_R = np.eye(3)
        Cq_t = A @ _skew(u_P).T @ Gb                                     # Eq. 5.60
        # rows R: m R'' - Cq_R^T lam = m g   ->  lam
        lam = np.linalg.solve(Cq_R.T, m * R_dd - m * g_vec)
        # rows theta: m_tt theta'' - Cq_t^T lam = G^T M + Qv_t
        M_aug = np.linalg.solve(Gm.T, m_tt @ qdd - Cq_t.T @ lam - Qv_t)
        A1, w1, a1 = _kinematics(np.array([t]))
        M = required_moment(A1, w1, a1, SEG, GH_H, G)[0]
        np.testing.assert_allclose(M, M_aug, rtol=1e-5, atol=1e-6)


def test_inertia_about_gh_parallel_axis_by_point_masses():
    masses, rel = _point_masses(SEG, GH_H)
    I_pts = sum(mi * (r @ r * np.eye(3) - np.outer(r, r)) for mi, r in zip(masses, rel, strict=True))
    np.testing.assert_allclose(inertia_about_gh(SEG, GH_H), I_pts, rtol=1e-12, atol=1e-15)


def test_gravity_vector_and_bad_shapes():
    A = euler_zxz_matrix(np.pi / 2, np.pi / 2, 0.0)[None]
    z = np.zeros((1, 3))
    np.testing.assert_allclose(required_moment(A, z, z, SEG, GH_H, [0.0, -G, 0.0]),
                               required_moment(A, z, z, SEG, GH_H, G))
    with pytest.raises(MskError, match="kinematics"):
        required_moment(A, np.zeros((2, 3)), z, SEG, GH_H, G)
    with pytest.raises(MskError, match="omega"):
        required_moment(A, np.full((1, 3), np.nan), z, SEG, GH_H, G)
