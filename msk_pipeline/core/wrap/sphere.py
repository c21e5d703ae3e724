"""Shortest path around a sphere: closed form in the plane of the centre and the two attachments.

The path lies in the plane through the centre, ``P`` and ``S`` (a great circle
arc, the "law of cosines" of the thesis, Section 4.2.2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.vectors import cross, norm, perpendicular, unit
from msk_pipeline.core.wrap.base import Wrap, finish


def wrap_sphere(p: ArrayLike, s: ArrayLike, radius: ArrayLike, *, arc_points: int = 8) -> Wrap:
    """Shortest path from ``p`` to ``s`` (S + (3,), relative to the centre) around a sphere.

    Closed form: in the plane of the centre, ``p`` and ``s`` (unit vectors
    ``e1 = p/|p|``, ``e2`` towards ``s``), the tangent points lie at angles
    ``acos(r/|p|)`` and ``phi_s - acos(r/|s|)``; the wrap is active when the
    arc between them is positive (the chord enters the sphere).

    >>> import numpy as np
    >>> w = wrap_sphere(np.array([0.0, 2.0, 0.0]), np.array([0.0, -2.0, 0.0]) + [1e-9, 0, 0], 1.0)
    >>> bool(abs(float(w.length) - (2 * np.sqrt(3) + np.pi / 3)) < 1e-8)
    True
    """
    p = np.asarray(p, dtype=float)
    s = np.asarray(s, dtype=float)
    shape = np.broadcast_shapes(p.shape, s.shape)
    p, s = np.broadcast_to(p, shape), np.broadcast_to(s, shape)
    r = np.broadcast_to(np.asarray(radius, dtype=float), shape[:-1])
    pn = norm(p)
    sn = norm(s)
    inside = (pn <= r * (1 + 1e-12)) | (sn <= r * (1 + 1e-12))
    e1 = unit(p, fallback=np.array([1.0, 0.0, 0.0]))
    n = cross(p, s)
    nn = norm(n)
    degenerate = nn <= 1e-12 * np.maximum(pn * sn, 1e-300)
    nh = n / np.where(nn > 0, nn, 1.0)[..., None]
    if degenerate.any():
        nh = np.where(degenerate[..., None], perpendicular(e1), nh)
    e2 = cross(nh, e1)
    phi_s = np.arctan2((s * e2).sum(axis=-1), (s * e1).sum(axis=-1))
    a_p = np.arccos(np.clip(r / np.where(pn > 0, pn, 1.0), -1.0, 1.0))
    a_s = np.arccos(np.clip(r / np.where(sn > 0, sn, 1.0), -1.0, 1.0))
    ang = phi_s - a_p - a_s
    active = (ang > 0) & ~inside
    straight = np.sqrt(np.maximum(pn * pn - r * r, 0)) + np.sqrt(np.maximum(sn * sn - r * r, 0))
    length = straight + r * ang
    th = a_p[..., None] + ang[..., None] * np.linspace(0.0, 1.0, arc_points)
    basis = np.stack([e1, e2], axis=-2) * r[..., None, None]             # S + (2, 3)
    arc_pts = np.stack([np.cos(th), np.sin(th)], axis=-1) @ basis
    q = arc_pts[..., 0, :]
    t = arc_pts[..., -1, :]
    tan_q = -(-np.sin(a_p)[..., None] * e1 + np.cos(a_p)[..., None] * e2)
    th_t = phi_s - a_s
    tan_t = -np.sin(th_t)[..., None] * e1 + np.cos(th_t)[..., None] * e2
    flags = (np.where(inside, PathFlag.INSIDE_OBSTACLE, 0)
             | np.where(degenerate & ~inside & (phi_s > 0.5 * np.pi), PathFlag.AMBIGUOUS, 0))
    return finish(p, s, length, r * ang, q, t, arc_pts, active, flags, tan_q, tan_t)
