"""Kinematics of the humerus on a spherical gleno-humeral joint (thesis Section 5.1).

Orientation by Z-X-Z Euler angles (Eqs. 5.5-5.9), angular velocity
``omega = G theta_dot`` (Eqs. 5.18-5.20) and its local form ``G_bar``
(Eq. 5.24).  Angles in radians, times in seconds.
"""

from __future__ import annotations

import numpy as np


def euler_zxz_matrix(phi, theta, psi) -> np.ndarray:
    """Rotation matrix A = A1(phi) A2(theta) A3(psi) of Eq. 5.9, shape (..., 3, 3).

    >>> import numpy as np
    >>> A = euler_zxz_matrix(0.3, 1.1, -0.4)
    >>> bool(np.allclose(A @ A.T, np.eye(3)))
    True
    """
    phi, theta, psi = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (phi, theta, psi)))
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    A = np.empty(phi.shape + (3, 3))
    A[..., 0, 0] = cp * cf - ct * sf * sp
    A[..., 0, 1] = -sp * cf - ct * sf * cp
    A[..., 0, 2] = st * sf
    A[..., 1, 0] = cp * sf + ct * cf * sp
    A[..., 1, 1] = -sp * sf + ct * cf * cp
    A[..., 1, 2] = -st * cf
    A[..., 2, 0] = st * sp
    A[..., 2, 1] = st * cp
    A[..., 2, 2] = ct
    return A


def g_matrix(phi, theta) -> np.ndarray:
    """G of Eq. 5.20 (global angular velocity per Euler-angle rate), shape (..., 3, 3)."""
    phi, theta = np.broadcast_arrays(np.asarray(phi, float), np.asarray(theta, float))
    G = np.zeros(phi.shape + (3, 3))
    G[..., 0, 1] = np.cos(phi)
    G[..., 1, 1] = np.sin(phi)
    G[..., 2, 0] = 1.0
    G[..., 0, 2] = np.sin(theta) * np.sin(phi)
    G[..., 1, 2] = -np.sin(theta) * np.cos(phi)
    G[..., 2, 2] = np.cos(theta)
    return G


def g_dot_matrix(phi, theta, phi_dot, theta_dot) -> np.ndarray:
    """Time derivative of G (Eq. 5.20), shape (..., 3, 3)."""
    phi, theta, phi_dot, theta_dot = np.broadcast_arrays(
        *(np.asarray(x, float) for x in (phi, theta, phi_dot, theta_dot)))
    Gd = np.zeros(phi.shape + (3, 3))
    Gd[..., 0, 1] = -np.sin(phi) * phi_dot
    Gd[..., 1, 1] = np.cos(phi) * phi_dot
    Gd[..., 0, 2] = np.cos(theta) * theta_dot * np.sin(phi) + np.sin(theta) * np.cos(phi) * phi_dot
    Gd[..., 1, 2] = -np.cos(theta) * theta_dot * np.cos(phi) + np.sin(theta) * np.sin(phi) * phi_dot
    Gd[..., 2, 2] = -np.sin(theta) * theta_dot
    return Gd


def g_bar_matrix(theta, psi) -> np.ndarray:
    """G_bar = A^T G of Eq. 5.24 (local angular velocity per Euler-angle rate)."""
    theta, psi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(psi, float))
    Gb = np.zeros(theta.shape + (3, 3))
    Gb[..., 0, 0] = np.sin(theta) * np.sin(psi)
    Gb[..., 0, 1] = np.cos(psi)
    Gb[..., 1, 0] = np.sin(theta) * np.cos(psi)
    Gb[..., 1, 1] = -np.sin(psi)
    Gb[..., 2, 0] = np.cos(theta)
    Gb[..., 2, 2] = 1.0
    return Gb
