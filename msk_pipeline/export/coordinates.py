"""Gleno-humeral coordinates of the exported OpenSim model (pure).

The exported joint is a ``CustomJoint`` whose three rotations are applied as
a body-fixed (intrinsic) Z-Y-X sequence about the axes of the scapula (the
thesis's global frame: X lateral, Y superior, Z posterior), starting from the
rest orientation ``A_REST`` of the humerus::

    A(q) = Rz(q_abduction) Ry(q_axial_rotation) Rx(q_flexion) A_REST

* ``gh_abduction``: about +Z (posterior): the project's abduction angle;
* ``gh_axial_rotation``: about +Y (superior, the humerus long axis at rest):
  positive turns the anterior face of a right arm medially (internal rotation);
* ``gh_flexion``: about +X (lateral): the project's flexion angle (extension < 0).

An abduction of the project is ``(e, 0, 0)``, a flexion ``(0, 0, e)``, so the
elevation angle is one coordinate and OpenSim's ``computeMomentArm`` about it
is the project's moment arm about the movement axis.  The sequence is singular
only at ``q_axial_rotation = +-90 deg`` (gimbal lock of the Z and X axes),
far outside every exported movement (0 for abduction, flexion and extension;
at most 30 deg for an elevation of 90 deg in the 45 deg plane).  The thesis's
own Z-X-Z angles (Eq. 5.9) are singular at flexion 90 deg and are not used.
"""

from __future__ import annotations

import numpy as np

COORDINATES = ("gh_abduction", "gh_axial_rotation", "gh_flexion")
AXES = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
#: |q_axial_rotation| above this is refused (distance to the gimbal lock at 90 deg)
MAX_AXIAL_DEG = 75.0


def _rot(axis: int, angle) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def joint_rotation(q) -> np.ndarray:
    """Rotation of the joint (..., 3, 3) for coordinates ``q`` (..., 3) in radians."""
    q = np.asarray(q, dtype=float)
    return _rot(2, q[..., 0]) @ _rot(1, q[..., 1]) @ _rot(0, q[..., 2])


def humerus_rotation(q) -> np.ndarray:
    """Humerus orientations (..., 3, 3) (columns: humerus axes in the global frame) at ``q`` (rad).

    >>> import numpy as np
    >>> from msk_pipeline.core.kinematics import axis_angle_matrix
    >>> from msk_pipeline.core.model import A_REST
    >>> bool(np.allclose(humerus_rotation([0.4, 0, 0]), axis_angle_matrix([0, 0, 1], 0.4) @ A_REST))
    True
    """
    from msk_pipeline.core.model import A_REST

    return joint_rotation(q) @ A_REST


def coordinates_of(rotation) -> np.ndarray:
    """Coordinates (..., 3) in radians of humerus orientations ``rotation`` (..., 3, 3).

    >>> import numpy as np
    >>> q = np.array([0.3, -0.2, 0.9])
    >>> bool(np.allclose(coordinates_of(humerus_rotation(q)), q))
    True
    """
    from msk_pipeline.core.model import A_REST

    R = np.asarray(rotation, dtype=float) @ A_REST.T
    q2 = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    q1 = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    q3 = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return np.stack([q1, q2, q3], axis=-1)


def axis_jacobian(q) -> np.ndarray:
    """Global angular velocity per coordinate rate, (..., 3, 3): columns are the joint axes at ``q``.

    ``omega = J(q) q_dot``: column 0 is Z, column 1 is Rz(q1) Y, column 2 is Rz(q1) Ry(q2) X.
    A moment ``M`` (global) does the generalised forces ``J^T M`` (N m per coordinate).
    """
    q = np.asarray(q, dtype=float)
    r1 = _rot(2, q[..., 0])
    r12 = r1 @ _rot(1, q[..., 1])
    cols = [np.broadcast_to(np.array(AXES[0]), q.shape[:-1] + (3,)),
            r1 @ np.array(AXES[1]), r12 @ np.array(AXES[2])]
    return np.stack(cols, axis=-1)
