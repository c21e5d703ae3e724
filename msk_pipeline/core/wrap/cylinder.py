"""Path around an infinite cylinder (Garner and Pandy's single cylinder), closed form by unrolling.

The arc is a helix and the whole path is straight in the development.  The
sense of wrapping is either the shorter one (default) or fixed per line
(Garner and Pandy's signed radius), in which case a chord that meets the
cylinder on the other side gives a straight line.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.vectors import unit
from msk_pipeline.core.wrap.base import Wrap, finish

_TWO_PI = 2.0 * np.pi


def wrap_cylinder(p: ArrayLike, s: ArrayLike, radius: ArrayLike, sense: ArrayLike = 0, *,
                  arc_points: int = 8) -> Wrap:
    """Path from ``p`` to ``s`` around an infinite cylinder (axis = local Z through the origin).

    Closed form by unrolling: in the cross-section the path is tangent - arc -
    tangent (planar lengths ``d_p``, ``r phi``, ``d_s``); developing the cylinder
    and its tangent planes into a plane makes the whole path one straight line,
    ``L = sqrt((d_p + r phi + d_s)^2 + dz^2)``, with the helix climbing in
    proportion.  ``sense`` 0 takes the shorter way round; +1 (-1) wraps
    counter-clockwise (clockwise) about +Z and gives a straight line, flagged
    :data:`PathFlag.WRONG_SIDE`, when the chord meets the cylinder on the other side.

    >>> import numpy as np
    >>> w = wrap_cylinder(np.array([-2.0, 0.5, 0.0]), np.array([2.0, 0.5, 0.0]), 1.0)
    >>> bool(w.active), bool(w.q[1] > 0)     # over the top (+Y side), where the chord passes
    (True, True)
    """
    p = np.asarray(p, dtype=float)
    s = np.asarray(s, dtype=float)
    shape = np.broadcast_shapes(p.shape, s.shape)
    p, s = np.broadcast_to(p, shape), np.broadcast_to(s, shape)
    r = np.broadcast_to(np.asarray(radius, dtype=float), shape[:-1])
    sense = np.broadcast_to(np.asarray(sense, dtype=int), shape[:-1])
    pr = np.hypot(p[..., 0], p[..., 1])
    sr = np.hypot(s[..., 0], s[..., 1])
    inside = (pr <= r * (1 + 1e-12)) | (sr <= r * (1 + 1e-12))
    th_p = np.arctan2(p[..., 1], p[..., 0])
    th_s = np.arctan2(s[..., 1], s[..., 0])
    delta = np.mod(th_s - th_p, _TWO_PI)                      # ccw angle from P to S
    a_p = np.arccos(np.clip(r / np.where(pr > 0, pr, 1.0), -1.0, 1.0))
    a_s = np.arccos(np.clip(r / np.where(sr > 0, sr, 1.0), -1.0, 1.0))
    short_sense = np.where(delta <= np.pi, 1, -1)
    short_ang = np.minimum(delta, _TWO_PI - delta)
    meets = (short_ang - a_p - a_s > 0) & ~inside
    sig = np.where(sense == 0, short_sense, sense)
    wrong = meets & (sense != 0) & (sig != short_sense)
    active = meets & ~wrong
    ang = np.where(sig > 0, delta, _TWO_PI - delta) - a_p - a_s
    d_p = np.sqrt(np.maximum(pr * pr - r * r, 0))
    d_s = np.sqrt(np.maximum(sr * sr - r * r, 0))
    h = d_p + r * ang + d_s
    dz = s[..., 2] - p[..., 2]
    length = np.sqrt(h * h + dz * dz)
    safe_h = np.where(h > 0, h, 1.0)
    z_q = p[..., 2] + dz * d_p / safe_h
    z_t = p[..., 2] + dz * (d_p + r * ang) / safe_h
    u = np.linspace(0.0, 1.0, arc_points)
    th = (th_p + sig * a_p)[..., None] + (sig * ang)[..., None] * u
    z = z_q[..., None] + (z_t - z_q)[..., None] * u
    rr = r[..., None]
    arc_pts = np.stack([rr * np.cos(th), rr * np.sin(th), z], axis=-1)
    q = arc_pts[..., 0, :]
    t = arc_pts[..., -1, :]
    # unit tangent of the helix (direction of travel P -> S), for zero-length straight parts
    travel = np.stack([-sig * r * np.sin(th[..., 0]), sig * r * np.cos(th[..., 0]),
                       (z_t - z_q) / np.where(ang > 0, ang, 1.0)], axis=-1)
    travel_t = np.stack([-sig * r * np.sin(th[..., -1]), sig * r * np.cos(th[..., -1]),
                         (z_t - z_q) / np.where(ang > 0, ang, 1.0)], axis=-1)
    flags = (np.where(inside, PathFlag.INSIDE_OBSTACLE, 0) | np.where(wrong, PathFlag.WRONG_SIDE, 0)
             | np.where(meets & (np.abs(delta - np.pi) < 1e-12), PathFlag.AMBIGUOUS, 0))
    return finish(p, s, length, np.hypot(r * ang, z_t - z_q), q, t, arc_pts, active, flags,
                   -unit(travel), unit(travel_t))

