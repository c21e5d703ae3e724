"""The result of one wrapped segment over an obstacle, shared by the sphere, cylinder and ellipsoid wraps.

An obstacle is *active* when the straight line ``P -> S`` would enter it;
otherwise the path is the straight line (:attr:`PathFlag.LIFT_OFF`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.vectors import norm, unit


@dataclass(frozen=True)
class Wrap:
    """One wrapped segment ``P -> S`` over one obstacle, arrays of leading shape ``S``.

    All points in the obstacle's frame.  ``q`` / ``t`` are the tangent points on
    the ``P`` / ``S`` side; inactive rows have ``q = S`` and ``t = P``, so that the
    directions ``P - q`` and ``S - t`` are the chord's.
    """

    length: np.ndarray      # S, m
    arc: np.ndarray         # S, m, length over the surface (0 when inactive)
    q: np.ndarray           # S + (3,)
    t: np.ndarray           # S + (3,)
    dir_p: np.ndarray       # S + (3,), unit, from q towards P (force on the obstacle side)
    dir_s: np.ndarray       # S + (3,), unit, from t towards S
    arc_points: np.ndarray  # S + (k, 3), from q to t (points on the chord when inactive)
    active: np.ndarray      # S bool
    flags: np.ndarray       # S int



def chord_points(p: np.ndarray, s: np.ndarray, k: int) -> np.ndarray:
    """``k`` points evenly inside the chord ``p -> s``, S + (k, 3)."""
    t = (np.arange(k) + 1.0) / (k + 1.0)
    return p[..., None, :] + (s - p)[..., None, :] * t[:, None]


def finish(p: np.ndarray, s: np.ndarray, length: np.ndarray, arc: np.ndarray, q: np.ndarray, t: np.ndarray,
           arc_pts: np.ndarray, active: np.ndarray, flags: np.ndarray, tan_q: np.ndarray,
           tan_t: np.ndarray) -> Wrap:
    """Common tail: inactive rows become the chord; directions at the tangent points."""
    a3 = active[..., None]
    off = ~active
    if off.any():
        length, arc, q, t, arc_pts = (np.array(v) for v in (length, arc, q, t, arc_pts))
        length[off] = norm(s[off] - p[off])
        arc[off] = 0.0
        q[off] = s[off]
        t[off] = p[off]
        arc_pts[off] = chord_points(p[off], s[off], arc_pts.shape[-2])
    # directions: along the straight parts; the arc tangent when a straight part has zero length
    dir_p = unit(p - q, fallback=np.where(a3, tan_q, unit(p - s)))
    dir_s = unit(s - t, fallback=np.where(a3, tan_t, unit(s - p)))
    flags = flags | np.where(active, 0, PathFlag.LIFT_OFF)
    return Wrap(length=length, arc=arc, q=q, t=t, dir_p=dir_p, dir_s=dir_s, arc_points=arc_pts,
                active=active, flags=flags.astype(np.int64))

