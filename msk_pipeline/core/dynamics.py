"""Inverse dynamics of the humerus on the fixed gleno-humeral centre (thesis Section 5.2).

The humerus is one rigid body on a spherical joint whose centre is the global
origin.  Its centre of gravity (COG) is the origin of the humerus frame, the
GH centre sits at ``gh_h`` in that frame, so the COG is at ``r = -A gh_h`` from
the GH centre in global coordinates.  Taking moments about the fixed joint
centre removes the joint reaction (the Lagrange multipliers of Eqs. 5.53-5.60)
and Eq. 5.63 becomes Euler's equation about a fixed point::

    sum_r u_r x F_r = I_GH alpha + omega x (I_GH omega) - r x (m g)

with ``I_GH = A (I_COG + m (|d|^2 E - d d^T)) A^T``, ``d = -gh_h`` (parallel
axis theorem).  ``omega`` and ``alpha`` are the global angular velocity and
acceleration of the humerus.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.model import Segment
from msk_pipeline.errors import InputError


def gravity_vector(gravity_m_s2: ArrayLike) -> np.ndarray:
    """Global gravity acceleration in m/s^2: a magnitude along -Y (3,), or a 3-vector (3,) or one per
    frame (F, 3) as given (a recorded movement: the thorax's vertical turns in the scapula-fixed frame)."""
    g = np.asarray(gravity_m_s2, dtype=float)
    if g.shape == ():
        return np.array([0.0, -float(g), 0.0])
    if g.shape[-1:] != (3,) or g.ndim > 2 or not np.all(np.isfinite(g)):
        raise InputError(f"expected a number, a 3-vector or (F, 3) vectors, got shape {g.shape}",
                         field="gravity_m_s2")
    return g


def inertia_about_gh(segment: Segment, gh_h: ArrayLike) -> np.ndarray:
    """Inertia tensor (3, 3) about the GH centre in the humerus frame, kg m^2 (parallel axis).

    >>> import numpy as np
    >>> seg = Segment(mass=2.0, inertia_cog=np.zeros((3, 3)))
    >>> inertia_about_gh(seg, np.array([0.0, 0.0, -0.1])).diagonal().round(6).tolist()
    [0.02, 0.02, 0.0]
    """
    d = -np.asarray(gh_h, dtype=float)
    return np.asarray(segment.inertia_cog, dtype=float) + segment.mass * (d @ d * np.eye(3) - np.outer(d, d))


def required_moment(rotation: ArrayLike, omega: ArrayLike, alpha: ArrayLike, segment: Segment, gh_h: ArrayLike,
                    gravity_m_s2: ArrayLike = 9.81) -> np.ndarray:
    """Global moment (F, 3) in N m that the muscles must produce about the GH centre.

    Parameters
    ----------
    rotation : (F, 3, 3) humerus orientations (columns: humerus axes in the global frame).
    omega, alpha : (F, 3) global angular velocity (rad/s) and acceleration (rad/s^2).
    segment : mass (kg) and inertia about the COG in the humerus frame (kg m^2).
    gh_h : (3,) GH centre in the humerus frame, m.
    gravity_m_s2 : gravity magnitude along -Y global (or a global 3-vector, or (F, 3) per frame), m/s^2.

    A static arm held horizontal (abducted 90 deg, COG lateral) needs a moment
    ``+m g d`` about +Z:

    >>> import numpy as np
    >>> from msk_pipeline.core.kinematics import euler_zxz_matrix
    >>> seg = Segment(mass=3.0, inertia_cog=np.eye(3) * 0.01)
    >>> A = euler_zxz_matrix(np.pi / 2, np.pi / 2, 0.0)[None]   # humerus z axis -> global +X
    >>> M = required_moment(A, np.zeros((1, 3)), np.zeros((1, 3)), seg, np.array([0, 0, -0.1]), 9.81)
    >>> (M.round(4) + 0.0).tolist()
    [[0.0, 0.0, 2.943]]
    """
    A = np.asarray(rotation, dtype=float)
    w = np.asarray(omega, dtype=float)
    a = np.asarray(alpha, dtype=float)
    if A.ndim != 3 or A.shape[1:] != (3, 3) or w.shape != (A.shape[0], 3) or a.shape != w.shape:
        raise InputError(f"expected rotation (F,3,3), omega and alpha (F,3); got {A.shape}, "
                       f"{w.shape}, {a.shape}", field="kinematics")
    for name, arr in (("rotation", A), ("omega", w), ("alpha", a)):
        if not np.all(np.isfinite(arr)):
            raise InputError("contains non-finite values", field=f"kinematics.{name}")
    i_gh = np.einsum("fij,jk,flk->fil", A, inertia_about_gh(segment, gh_h), A)
    r_cog = -np.einsum("fij,j->fi", A, np.asarray(gh_h, dtype=float))
    weight = segment.mass * gravity_vector(gravity_m_s2)
    h_dot = np.einsum("fij,fj->fi", i_gh, a) + np.cross(w, np.einsum("fij,fj->fi", i_gh, w))
    return h_dot - np.cross(r_cog, weight)


def required_moment_batch(rotation: ArrayLike, omega: ArrayLike, alpha: ArrayLike, segments: Sequence[Segment],
                          gh_h: ArrayLike, gravity_m_s2: ArrayLike = 9.81) -> np.ndarray:
    """:func:`required_moment` of B segments on one set of orientations, (B, F, 3) in N m.

    ``rotation`` (F, 3, 3) is shared; ``omega`` and ``alpha`` are (F, 3) (shared) or (B, F, 3) (the
    same angles at other speeds), ``gh_h`` is (B, 3), one GH centre per segment.  The same einsum
    reductions with a batch index, so entry ``b`` equals ``required_moment(rotation, omega[b],
    alpha[b], segments[b], gh_h[b], gravity_m_s2)`` bit for bit (tests/test_batch.py).
    """
    A = np.asarray(rotation, dtype=float)
    gh = np.asarray(gh_h, dtype=float)
    n_batch = len(segments)
    w, a = (np.broadcast_to(np.asarray(x, dtype=float), (n_batch, A.shape[0], 3)) for x in (omega, alpha))
    if A.ndim != 3 or A.shape[1:] != (3, 3) or gh.shape != (n_batch, 3):
        raise InputError(f"expected rotation (F,3,3) and gh_h ({n_batch},3); got {A.shape}, {gh.shape}",
                         field="kinematics")
    for name, arr in (("rotation", A), ("omega", w), ("alpha", a)):
        if not np.all(np.isfinite(arr)):
            raise InputError("contains non-finite values", field=f"kinematics.{name}")
    inertia = np.stack([inertia_about_gh(s, g) for s, g in zip(segments, gh, strict=True)])
    i_gh = np.einsum("fij,bjk,flk->bfil", A, inertia, A)
    r_cog = -np.einsum("fij,bj->bfi", A, gh)
    weight = np.array([s.mass for s in segments])[:, None, None] * gravity_vector(gravity_m_s2)   # (B, 1 or F, 3)
    h_dot = np.einsum("bfij,bfj->bfi", i_gh, a) + np.cross(w, np.einsum("bfij,bfj->bfi", i_gh, w))
    return h_dot - np.cross(r_cog, weight)


def joint_reaction_force(rotation: ArrayLike, omega: ArrayLike, alpha: ArrayLike, segment: Segment, gh_h: ArrayLike,
                         line_forces_n: ArrayLike, line_dirs: ArrayLike, gravity_m_s2: ArrayLike = 9.81) -> np.ndarray:
    """Force (F, 3) in N that the scapula exerts on the humerus at the GH centre, global frame.

    Newton's equation of the humerus: ``m a_COG = sum_i T_i u_i + m g + F_joint`` with the
    line tensions ``T_i`` (F, n) acting along ``u_i`` (F, n, 3, the direction of each line's
    force on the humerus where it leaves the humerus-fixed part of its path) and
    ``a_COG = alpha x r + omega x (omega x r)``, ``r = -A gh_h``.  Reserve torques are pure
    moments and carry no force.  This is the load on the child body that OpenSim's
    ``JointReaction`` reports by default.

    A static arm hanging with no muscle force: the joint carries the weight upwards.

    >>> import numpy as np
    >>> seg = Segment(mass=3.0, inertia_cog=np.eye(3) * 0.01)
    >>> z = np.zeros((1, 3))
    >>> F = joint_reaction_force(np.eye(3)[None], z, z, seg, np.array([0, 0, -0.1]),
    ...                          np.zeros((1, 1)), np.zeros((1, 1, 3)))
    >>> (F.round(4) + 0.0).tolist()
    [[0.0, 29.43, 0.0]]
    """
    A = np.asarray(rotation, dtype=float)
    w = np.asarray(omega, dtype=float)
    a = np.asarray(alpha, dtype=float)
    r = -np.einsum("fij,j->fi", A, np.asarray(gh_h, dtype=float))
    acc = np.cross(a, r) + np.cross(w, np.cross(w, r))
    pull = np.einsum("fn,fni->fi", np.asarray(line_forces_n, dtype=float), np.asarray(line_dirs, dtype=float))
    return segment.mass * (acc - gravity_vector(gravity_m_s2)) - pull
