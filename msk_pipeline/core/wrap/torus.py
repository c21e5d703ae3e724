"""The torus-obstacle wrapping of one side of a line (thesis Section 7.1, Steps I-V).

For an attachment ``P`` given in the torus frame (origin at the torus centre
``C``, axes parallel to the bone frame, torus in the local X-Y plane) and a
torus of radius ``R`` (major radius = minor radius), the path from ``P`` to
``C`` is a straight segment tangent to the sphere of radius ``R`` centred on
the tube's centre circle in the direction of ``P`` (Step I), then an arc of
that sphere's great circle through ``C`` (Steps II-IV).  Everything is
vectorised over any leading shape.

Decisions on the damaged equations (docs/interpretation.md):

* Eq. 7.7 offers two tangent points; the one taken is the one whose
  tangent-plus-arc path is shortest, which is the shortest path from ``P`` to
  ``C`` that does not enter the circle.  It coincides with the case split by
  the sign of ``P_cY`` and stays continuous when ``P`` crosses the torus plane.
* Eq. 7.9: the arc is ``R * acos(1 - c^2 / (2 R^2))`` for the chord ``c``;
  here the arc angle comes from ``atan2`` of the tangent point, which is the
  same for arcs up to pi and stays accurate near 0 and pi.
* Eq. 7.10: ``Q_s = [Q_cX (-u_X), Q_cX (-u_Y), Q_cY]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.flags import PathFlag


@dataclass(frozen=True)
class WrapSide:
    """One side of a wrapped line, arrays of the leading shape ``S``."""

    straight: np.ndarray   # S, length of the straight segment P -> Q [m]
    arc: np.ndarray        # S, length of the arc Q -> C [m]
    tangent_point: np.ndarray  # S + (3,), Q in the torus frame
    direction: np.ndarray  # S + (3,), unit vector at Q pointing back along the path to P
    arc_start: np.ndarray  # S, angle of Q in the circle plane [rad]
    arc_sweep: np.ndarray  # S, signed angle swept from Q to C [rad]
    sphere_center: np.ndarray  # S + (3,), O_s in the torus frame
    e1: np.ndarray         # S + (3,), circle-plane axis (towards C from O_s)
    flags: np.ndarray      # S, int (PathFlag.INSIDE_SPHERE, PathFlag.ON_AXIS)

    @property
    def length(self) -> np.ndarray:
        return self.straight + self.arc

    def arc_points(self, n: int) -> np.ndarray:
        """Points of the arc from Q to C, shape S + (n, 3), in the torus frame."""
        t = np.linspace(0.0, 1.0, n)
        ang = self.arc_start[..., None] + self.arc_sweep[..., None] * t       # S + (n,)
        r = np.linalg.norm(self.tangent_point - self.sphere_center, axis=-1)[..., None, None]
        e2 = np.array([0.0, 0.0, 1.0])
        return (self.sphere_center[..., None, :]
                + r * (np.cos(ang)[..., None] * self.e1[..., None, :] + np.sin(ang)[..., None] * e2))


class _Arc(NamedTuple):
    """Steps I-IV for a batch of attachments: what the lengths and the geometry share."""

    on_axis: np.ndarray   # P on the torus axis (its direction in the torus plane is undefined)
    R: np.ndarray         # circle radius, shrunk where P is inside the sphere
    qx: np.ndarray        # the tangent point in circle coordinates (centre O_s, C at (R, 0))
    qy: np.ndarray
    theta_q: np.ndarray   # angle of Q in the circle plane; the arc sweeps -theta_q to C
    straight: np.ndarray  # length of the straight segment P -> Q
    inside: np.ndarray    # P inside the sphere

    @property
    def arc(self) -> np.ndarray:
        return self.R * np.abs(self.theta_q)

    @property
    def flags(self) -> np.ndarray:
        return _flags(self.inside, self.on_axis)


def _arc(d: np.ndarray, py: np.ndarray, R: np.ndarray, *, axis: bool = True) -> _Arc:
    """Steps I-IV from the distance ``d`` of P from the torus axis, its height ``py`` and ``R``.

    The three have one shape (the callers stack both sides of many lines into
    contiguous arrays: on these small arrays the cost is the number of numpy calls,
    and a broadcast or strided operand costs several of them).  The lengths
    (``straight``, ``arc``) are those of P's mirror image in the torus plane, so a
    caller that needs only them may pass ``|py|``, and ``axis=False`` (``on_axis``
    is then all False: neither the lengths nor ``inside`` depend on it).
    """
    on_axis = d <= 1e-12 * np.maximum(R, 1e-300) if axis else np.zeros(np.shape(d), dtype=bool)
    # Step II: circle coordinates, centre O_s at the origin, C at (R, 0)
    px = R - d
    r2 = px * px + py * py
    rr = R * R
    inside = r2 < rr * (1.0 - 1e-12)
    s = np.sqrt(np.maximum(r2 - rr, 0.0))
    safe_r2 = r2 if np.count_nonzero(r2 > 0) == r2.size else np.where(r2 > 0, r2, 1.0)
    # Step III: the tangent point (Eq. 7.7 without the lost brackets).  Of the two tangents the
    # one on P's side of the torus plane gives the shortest path to C (C lies on the plane's
    # trace, so the two wraps are mirror images): sign = -sign(P_cY), as Eq. 7.7's case split.
    below = py < 0
    sign_r = np.where(below, 1.0, -1.0) * R if np.count_nonzero(below) else -R
    qx = (px * R * R - sign_r * py * s) / safe_r2
    qy = (py * R * R + sign_r * px * s) / safe_r2
    # Step IV: the arc from Q to C (at angle 0) over P's side, |sweep| <= pi
    theta_q = np.arctan2(qy, qx)
    straight = s
    if np.count_nonzero(inside):
        # Degenerate: P inside the sphere.  The wrapping circle is shrunk to the circle through
        # C, centred on the same ray, that passes through P: radius R' = (d^2 + z^2) / (2 d) < R,
        # so the band lies on it from P to C (no straight part).  Continuous with the regular
        # case at |P_c| = R; flagged (docs/interpretation.md).
        safe_d = np.where(d <= 1e-12 * np.maximum(R, 1e-300), 1.0, d)     # on the axis: 1
        R = np.where(inside, (d * d + py * py) / (2.0 * safe_d), R)
        px_in = R - d                      # circle coordinates of P about the shrunk centre
        qx = np.where(inside, px_in, qx)
        qy = np.where(inside, py, qy)
        theta_q = np.where(inside, np.arctan2(py, px_in), theta_q)
        straight = np.where(inside, 0.0, s)
    return _Arc(on_axis, R, qx, qy, theta_q, straight, inside)


def _geometry(x: np.ndarray, y: np.ndarray, z: np.ndarray, d: np.ndarray,
              a: _Arc) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Step V for the attachments ``(x, y, z)`` with ``d`` and ``a`` from :func:`_arc` (one shape S):
    ``(e1, sphere centre, tangent point, direction)``, each (3,) + S (component first), torus frame."""
    if np.count_nonzero(a.on_axis):
        safe_d = np.where(a.on_axis, 1.0, d)
        ux = np.where(a.on_axis, 1.0, x / safe_d)
        uy = np.where(a.on_axis, 0.0, y / safe_d)
    else:
        ux, uy = x / d, y / d
    # e1 = -u points from O_s towards C, e2 = Z
    e1 = np.empty((3,) + np.shape(ux))
    np.negative(ux, out=e1[0, ...])
    np.negative(uy, out=e1[1, ...])
    e1[2, ...] = 0.0
    centre = _times(-a.R, e1)
    q_t = centre + _times(a.qx, e1)
    q_t[2, ...] += a.qy
    # direction at Q back towards P: the circle tangent against the sense of travel (the arc
    # sweeps -theta_q); for a tangent segment this is (P - Q)/|P - Q|, and it stays defined
    # when the segment vanishes
    travel = np.where(a.theta_q > 0, -1.0, 1.0)
    direction = _times(travel * np.sin(a.theta_q), e1)
    direction[2, ...] -= travel * np.cos(a.theta_q)
    flat = a.R <= 0.0
    if np.count_nonzero(flat):
        # a radius of zero (the origin in the torus plane under the smooth radius rule): the wrap is
        # the straight segment to C, whose direction back to P is P's own
        p_t = np.stack(np.broadcast_arrays(x, y, z), axis=-1)
        norm = np.linalg.norm(p_t, axis=-1)
        flat = flat & (norm > 0.0)
        direction = np.where(flat, np.moveaxis(p_t, -1, 0) / np.where(norm > 0, norm, 1.0), direction)
    return e1, centre, q_t, direction


def _spread(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``a`` broadcast to ``shape``, as a new contiguous array (numpy iterates a broadcast
    operand slowly)."""
    out = np.empty(shape)
    out[...] = a
    return out


def _times(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``s * v`` for ``s`` of shape S and ``v`` (3,) + S, with ``s`` spread to the shape of ``v`` first."""
    out = _spread(s, v.shape)
    out *= v
    return out


def _components(p_t: np.ndarray, radius: ArrayLike) -> tuple[np.ndarray, np.ndarray, _Arc]:
    """``(d, R, arc)`` of attachments ``p_t`` (S + (3,)): the distance from the torus axis,
    the radius broadcast to S and :func:`_arc`."""
    R = np.broadcast_to(np.asarray(radius, dtype=float), p_t.shape[:-1]).copy()
    d = np.hypot(p_t[..., 0], p_t[..., 1])
    return d, R, _arc(d, p_t[..., 2].copy(), R)


def wrap_lengths(p_t: ArrayLike, radius: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(straight, arc) of :func:`wrap_side` alone, the same values at a fraction of the work.

    >>> import numpy as np
    >>> p, r = np.array([0.03, 0.01, 0.04]), np.array(0.02)
    >>> side = wrap_side(p, r)
    >>> [float(v) for v in wrap_lengths(p, r)] == [float(side.straight), float(side.arc)]
    True
    """
    _, _, a = _components(np.asarray(p_t, dtype=float), radius)
    return a.straight, a.arc


def _flags(inside: np.ndarray, on_axis: np.ndarray) -> np.ndarray:
    return inside.astype(np.int64) * PathFlag.INSIDE_SPHERE + on_axis.astype(np.int64) * PathFlag.ON_AXIS


def wrap_side(p_t: ArrayLike, radius: ArrayLike) -> WrapSide:
    """Wrap from attachment ``p_t`` (S + (3,), torus frame) to the torus centre.

    >>> import numpy as np
    >>> side = wrap_side(np.array([0.0, 0.0, 0.0]) + [0.05, 0.0, 0.05], np.array(0.05))
    >>> round(float(side.length), 6) == round(np.pi * 0.05 / 2, 6)   # P on the sphere's top
    True
    """
    p_t = np.asarray(p_t, dtype=float)
    d, _, a = _components(p_t, radius)
    e1, centre, q_t, direction = (np.ascontiguousarray(np.moveaxis(v, 0, -1))
                                  for v in _geometry(p_t[..., 0], p_t[..., 1], p_t[..., 2], d, a))
    return WrapSide(straight=a.straight, arc=a.arc, tangent_point=q_t, direction=direction,
                    arc_start=a.theta_q, arc_sweep=-a.theta_q, sphere_center=centre, e1=e1, flags=a.flags)


def arc_length_law_of_cosines(q_t: ArrayLike, c_t: ArrayLike, radius: ArrayLike) -> np.ndarray:
    """Arc length from the chord (Eq. 7.9 as restored): ``R acos(1 - c^2 / (2 R^2))``."""
    c2 = np.sum((np.asarray(q_t) - np.asarray(c_t)) ** 2, axis=-1)
    R = np.asarray(radius, dtype=float)
    return R * np.arccos(np.clip(1.0 - c2 / (2.0 * R * R), -1.0, 1.0))
