"""The obstacle-set method of Garner and Pandy (2000), beside the torus method.

Thesis Section 4.2.2: each line runs straight from its origin ``P`` to a
tangent point ``Q`` on a rigid obstacle, along the obstacle's surface to a
second tangent point ``T`` and straight on to its insertion ``S``.  The
obstacle is *active* when the straight line ``P -> S`` would enter it;
otherwise the path is the straight line.  Obstacles here are fixed to the
humerus (humerus frame, SI units); each line uses at most one obstacle.

* sphere: closed form, the path lies in the plane through the centre, ``P``
  and ``S`` (a great circle arc, "law of cosines" of the thesis);
* cylinder (Garner and Pandy's single cylinder): closed form by unrolling
  the surface; the arc is a helix, the whole path is straight in the
  development.  The sense of wrapping is either the shorter one (default)
  or fixed per line (Garner and Pandy's signed radius), in which case a
  chord that meets the cylinder on the other side gives a straight line;
* ellipsoid: no closed form.  The arc is a discrete geodesic of ``nodes``
  points on the surface, found by a Riemannian Newton method (tangent-plane
  steps, radial retraction onto the surface) started from the affine image
  of the sphere solution; see :func:`wrap_ellipsoid`.

Sense of wrapping (docs/notes/obstacle_set.md): by default the shorter way
round, like the torus core's branch rule, so the length is continuous over
any movement (where the two senses swap they have the same length).

Everything is vectorised over frames x lines.  The geometric core works on
points already expressed in the obstacle's own frame (:func:`wrap_sphere`,
:func:`wrap_cylinder`, :func:`wrap_ellipsoid`), so obstacles on other bodies
(the scapula ellipsoid of the thoracoscapular model, :func:`tsm_deltoid_lengths`)
use the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from msk_pipeline.core.kinematics import axis_angle_matrix
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.errors import MskError

#: Flags (bit mask, per frame and line); 1, 2 and 4 belong to core.torus / core.bulging.
FLAG_INACTIVE = 8          # the straight line misses the obstacle (or no obstacle): straight path
FLAG_INSIDE_OBSTACLE = 16  # an attachment lies inside the obstacle: straight path, degenerate
FLAG_WRONG_SIDE = 32       # fixed sense, the chord meets the obstacle on the other side: straight
FLAG_AMBIGUOUS = 64        # wrapping plane / sense undefined (chord through the centre or axis)
FLAG_NOT_CONVERGED = 128   # ellipsoid geodesic did not reach its tolerance

#: Soft tissue between the humeral-head cartilage and the deltoid's line of action [m]:
#: rotator-cuff tendon + subacromial bursa (about the acromiohumeral distance, 7-14 mm) plus
#: half the deltoid's thickness over the head (docs/notes/obstacle_set.md).
SOFT_TISSUE_MARGIN_M = 0.016

KINDS = ("sphere", "cylinder", "ellipsoid")
_TWO_PI = 2.0 * np.pi


# ---------------------------------------------------------------------------
# Obstacles
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Obstacles:
    """Obstacles fixed to the humerus and the obstacle of each line (humerus frame, SI).

    ``kind[k]`` is ``sphere`` (``centre_h``, ``radius``), ``cylinder`` (a point on
    the axis ``centre_h``, unit ``axis_h``, ``radius``) or ``ellipsoid``
    (``centre_h``, ``semi_axes`` along the columns of ``axes_h``).
    ``line_obstacle[i]`` is the obstacle of line ``i`` (-1: none, straight line);
    ``sense[i]`` is 0 for the shorter way round, +1 / -1 for a fixed right-handed /
    left-handed sense about a cylinder's axis (Garner and Pandy's signed radius;
    ignored by spheres and ellipsoids).

    >>> import numpy as np
    >>> obs = Obstacles.sphere(centre_h=[0, 0, -0.135], radius=0.04, n_lines=3)
    >>> obs.kind, obs.line_obstacle.tolist()
    (('sphere',), [0, 0, 0])
    """

    kind: tuple[str, ...]
    centre_h: np.ndarray                  # (m, 3) m
    radius: np.ndarray                    # (m,) m (nan for ellipsoids)
    axis_h: np.ndarray                    # (m, 3) unit cylinder axis (nan otherwise)
    semi_axes: np.ndarray                 # (m, 3) m (nan unless ellipsoid)
    axes_h: np.ndarray                    # (m, 3, 3) columns: principal axes in the humerus frame
    line_obstacle: np.ndarray             # (n,) int
    sense: np.ndarray                     # (n,) int in {-1, 0, 1}
    names: tuple[str, ...] = field(default=())

    def __post_init__(self):
        m = len(self.kind)
        for k in self.kind:
            if k not in KINDS:
                raise MskError(f"unknown obstacle kind {k!r}; expected one of {KINDS}", field="obstacles.kind")
        shapes = {"centre_h": (m, 3), "radius": (m,), "axis_h": (m, 3), "semi_axes": (m, 3),
                  "axes_h": (m, 3, 3)}
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise MskError(f"expected shape {shape}, got {np.shape(getattr(self, name))}",
                               field=f"obstacles.{name}")
        lo = np.asarray(self.line_obstacle)
        if lo.ndim != 1 or np.any(lo < -1) or np.any(lo >= m):
            raise MskError(f"line_obstacle must index the {m} obstacles (or be -1)",
                           field="obstacles.line_obstacle")
        if np.shape(self.sense) != lo.shape or not np.all(np.isin(self.sense, (-1, 0, 1))):
            raise MskError("sense must be -1, 0 or 1 per line", field="obstacles.sense")
        for j, k in enumerate(self.kind):
            if k in ("sphere", "cylinder") and not (np.isfinite(self.radius[j]) and self.radius[j] > 0):
                raise MskError(f"obstacle {j} ({k}) needs a positive radius, got {self.radius[j]}",
                               field="obstacles.radius")
            if k == "cylinder" and not np.isclose(np.linalg.norm(self.axis_h[j]), 1.0):
                raise MskError(f"obstacle {j} (cylinder) needs a unit axis", field="obstacles.axis_h")
            if k == "ellipsoid" and not np.all(np.asarray(self.semi_axes[j]) > 0):
                raise MskError(f"obstacle {j} (ellipsoid) needs positive semi-axes", field="obstacles.semi_axes")
            if k == "ellipsoid" and not np.allclose(self.axes_h[j].T @ self.axes_h[j], np.eye(3), atol=1e-9):
                raise MskError(f"obstacle {j} (ellipsoid) needs orthonormal axes", field="obstacles.axes_h")

    @property
    def n_lines(self) -> int:
        return len(self.line_obstacle)

    @classmethod
    def build(cls, shapes: list[dict], line_obstacle, sense=None) -> "Obstacles":
        """From a list of dicts: ``{"kind": "sphere", "centre_h": ..., "radius": ...}``,
        ``{"kind": "cylinder", "centre_h", "axis_h", "radius"}``,
        ``{"kind": "ellipsoid", "centre_h", "semi_axes", "axes_h" (optional, default identity)}``."""
        m = len(shapes)
        centre = np.zeros((m, 3))
        radius = np.full(m, np.nan)
        axis = np.full((m, 3), np.nan)
        semi = np.full((m, 3), np.nan)
        axes = np.broadcast_to(np.eye(3), (m, 3, 3)).copy()
        kinds, names = [], []
        for j, sh in enumerate(shapes):
            kinds.append(sh["kind"])
            names.append(sh.get("name", f"{sh['kind']}{j}"))
            centre[j] = sh["centre_h"]
            if sh["kind"] in ("sphere", "cylinder"):
                radius[j] = sh["radius"]
            if sh["kind"] == "cylinder":
                a = np.asarray(sh["axis_h"], dtype=float)
                axis[j] = a / np.linalg.norm(a)
            if sh["kind"] == "ellipsoid":
                semi[j] = sh["semi_axes"]
                if sh.get("axes_h") is not None:
                    axes[j] = sh["axes_h"]
        lo = np.asarray(line_obstacle, dtype=int)
        se = np.zeros(len(lo), dtype=int) if sense is None else np.asarray(sense, dtype=int)
        return cls(kind=tuple(kinds), centre_h=centre, radius=radius, axis_h=axis, semi_axes=semi,
                   axes_h=axes, line_obstacle=lo, sense=se, names=tuple(names))

    @classmethod
    def sphere(cls, *, centre_h, radius: float, n_lines: int) -> "Obstacles":
        """One sphere for all ``n_lines`` lines."""
        return cls.build([{"kind": "sphere", "centre_h": centre_h, "radius": radius, "name": "head"}],
                         np.zeros(n_lines, dtype=int))


def default_obstacles(model: ShoulderModel, head_radius: float | None = None, *,
                      margin: float = SOFT_TISSUE_MARGIN_M, centre_h=None) -> Obstacles:
    """One sphere for all lines: the humeral head plus a soft-tissue margin.

    Centre: the GH centre (``model.gh_h``; for a mesh subject this is the centre of
    the sphere fitted to the humeral head).  Radius: ``head_radius + margin``;
    ``head_radius`` defaults to the mean semi-axis of the subject's humeral-head
    section through the GH centre (``model.bone_ellipse``; 23 mm for the thesis
    subject, so the sphere has 39 mm).  Pass the head-sphere radius of a mesh
    subject (``msk_pipeline.mesh.frames.fit_humeral_head``) as ``head_radius``.

    >>> from msk_pipeline.core.testing import two_line_model
    >>> obs = default_obstacles(two_line_model(), head_radius=0.024)
    >>> round(float(obs.radius[0]), 3)
    0.04
    """
    if head_radius is None:
        head_radius = 0.5 * (model.bone_ellipse.a + model.bone_ellipse.b)
    if not (np.isfinite(head_radius) and head_radius > 0):
        raise MskError(f"head radius must be positive, got {head_radius}", field="obstacles.head_radius")
    centre = model.gh_h if centre_h is None else np.asarray(centre_h, dtype=float)
    return Obstacles.sphere(centre_h=centre, radius=float(head_radius + margin), n_lines=model.n_lines)


# ---------------------------------------------------------------------------
# Geometric core (obstacle frame)
# ---------------------------------------------------------------------------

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


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt((v * v).sum(axis=-1))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross for many small vectors)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = _norm(v)[..., None]
    out = v / np.where(n > 0, n, 1.0)
    if fallback is not None:
        out = np.where(n > 1e-15, out, fallback)
    return out


def _chord_points(p, s, k):
    t = (np.arange(k) + 1.0) / (k + 1.0)
    return p[..., None, :] + (s - p)[..., None, :] * t[:, None]


def _finish(p, s, length, arc, q, t, arc_pts, active, flags, tan_q, tan_t) -> Wrap:
    """Common tail: inactive rows become the chord; directions at the tangent points."""
    a3 = active[..., None]
    off = ~active
    if off.any():
        length, arc, q, t, arc_pts = (np.array(v) for v in (length, arc, q, t, arc_pts))
        length[off] = _norm(s[off] - p[off])
        arc[off] = 0.0
        q[off] = s[off]
        t[off] = p[off]
        arc_pts[off] = _chord_points(p[off], s[off], arc_pts.shape[-2])
    # directions: along the straight parts; the arc tangent when a straight part has zero length
    dir_p = _unit(p - q, fallback=np.where(a3, tan_q, _unit(p - s)))
    dir_s = _unit(s - t, fallback=np.where(a3, tan_t, _unit(s - p)))
    flags = flags | np.where(active, 0, FLAG_INACTIVE)
    return Wrap(length=length, arc=arc, q=q, t=t, dir_p=dir_p, dir_s=dir_s, arc_points=arc_pts,
                active=active, flags=flags.astype(np.int64))


def _perpendicular(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each ``v`` (deterministic)."""
    a = np.abs(v)
    e = np.zeros_like(v)
    idx = np.argmin(a, axis=-1)
    np.put_along_axis(e, idx[..., None], 1.0, axis=-1)
    return _unit(_cross(v, e))


def wrap_sphere(p, s, radius, *, arc_points: int = 8) -> Wrap:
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
    pn = _norm(p)
    sn = _norm(s)
    inside = (pn <= r * (1 + 1e-12)) | (sn <= r * (1 + 1e-12))
    e1 = _unit(p, fallback=np.array([1.0, 0.0, 0.0]))
    n = _cross(p, s)
    nn = _norm(n)
    degenerate = nn <= 1e-12 * np.maximum(pn * sn, 1e-300)
    nh = n / np.where(nn > 0, nn, 1.0)[..., None]
    if degenerate.any():
        nh = np.where(degenerate[..., None], _perpendicular(e1), nh)
    e2 = _cross(nh, e1)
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
    flags = (np.where(inside, FLAG_INSIDE_OBSTACLE, 0)
             | np.where(degenerate & ~inside & (phi_s > 0.5 * np.pi), FLAG_AMBIGUOUS, 0))
    return _finish(p, s, length, r * ang, q, t, arc_pts, active, flags, tan_q, tan_t)


def wrap_cylinder(p, s, radius, sense=0, *, arc_points: int = 8) -> Wrap:
    """Path from ``p`` to ``s`` around an infinite cylinder (axis = local Z through the origin).

    Closed form by unrolling: in the cross-section the path is tangent - arc -
    tangent (planar lengths ``d_p``, ``r phi``, ``d_s``); developing the cylinder
    and its tangent planes into a plane makes the whole path one straight line,
    ``L = sqrt((d_p + r phi + d_s)^2 + dz^2)``, with the helix climbing in
    proportion.  ``sense`` 0 takes the shorter way round; +1 (-1) wraps
    counter-clockwise (clockwise) about +Z and gives a straight line, flagged
    :data:`FLAG_WRONG_SIDE`, when the chord meets the cylinder on the other side.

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
    flags = (np.where(inside, FLAG_INSIDE_OBSTACLE, 0) | np.where(wrong, FLAG_WRONG_SIDE, 0)
             | np.where(meets & (np.abs(delta - np.pi) < 1e-12), FLAG_AMBIGUOUS, 0))
    return _finish(p, s, length, np.hypot(r * ang, z_t - z_q), q, t, arc_pts, active, flags,
                   -_unit(travel), _unit(travel_t))


# ---------------------------------------------------------------------------
# Ellipsoid: discrete geodesic by Riemannian Newton
# ---------------------------------------------------------------------------

def _path_laplacian(k: int) -> np.ndarray:
    lap = 2.0 * np.eye(k) - np.eye(k, k=1) - np.eye(k, k=-1)
    lap[0, 0] = lap[-1, -1] = 1.0
    return lap


def _ellipsoid_objective(x, p, s, m):
    """F = |x0 - p| + |x_last - s| + sqrt(m sum |dx|^2) for nodes x (A, K, 3)."""
    d = np.diff(x, axis=1)
    e = np.einsum("akc,akc->a", d, d)
    return (np.linalg.norm(x[:, 0] - p, axis=-1) + np.linalg.norm(x[:, -1] - s, axis=-1)
            + np.sqrt(m * e))


def _retract(x, inv_a2):
    """Radial projection of points (..., 3) onto the ellipsoid sum(x^2 / a^2) = 1."""
    qv = np.einsum("...c,...c->...", x * x, inv_a2)
    return x / np.sqrt(qv)[..., None]


def wrap_ellipsoid(p, s, semi_axes, *, arc_points: int = 8, nodes: int = 25, tol: float = 1e-11,
                   max_iter: int = 150) -> Wrap:
    """Shortest path from ``p`` to ``s`` (S + (3,), ellipsoid principal frame) over an ellipsoid.

    The wrap is active when the chord enters the ellipsoid (an affine map to
    the unit sphere decides it exactly).  The surface part is a polyline of
    ``nodes`` points on the surface minimising
    ``F = |x_1 - P| + sqrt((K-1) sum |x_{j+1} - x_j|^2) + |x_K - S|``
    (the square-root energy equals the polyline length at equal spacing and
    forces it, so nodes cannot bunch).  Start: the sphere solution of the
    affine image, mapped back (tangent lines map to tangent lines).  Steps:
    Newton on the tangent planes of the nodes with the Lagrange multipliers
    of ``sum(x^2/a^2) = 1`` in the Hessian, radial retraction onto the
    surface, backtracking on ``F``.  The end nodes are held on the tangent
    ellipses of ``P`` and ``S`` (the polar planes ``x . M P = 1``), so the
    straight parts are tangent and ``dL/dP = unit(P - x_1)`` (virtual work)
    holds up to the discretisation (the polar plane moves with ``P``; its
    multiplier is of order ``(arc angle / (K-1))^2``; measured < 2e-5 m on moment
    arms with 25 nodes).  Nearly opposite attachments (in the sphere image,
    > 150 deg apart) have competing geodesics: four more starts, the shortest
    kept, flagged :data:`FLAG_AMBIGUOUS`; a longer geodesic can still be picked
    there (length jumps < 0.5 mm seen over the pole of an ellipsoid centred at the
    GH centre).  Converged when the reduced gradient
    (dimensionless) is below ``tol``; else :data:`FLAG_NOT_CONVERGED`.  The
    discretisation shortens the arc by about ``arc * (arc_angle/(K-1))^2 / 24``
    (chords of a curve); 25 nodes give < 20 um on a 50 mm arc.

    >>> import numpy as np
    >>> w = wrap_ellipsoid(np.array([0.0, 2.0, 0.0]), np.array([0.5, -2.0, 0.0]), np.ones(3), nodes=41)
    >>> ws = wrap_sphere(np.array([0.0, 2.0, 0.0]), np.array([0.5, -2.0, 0.0]), 1.0)
    >>> bool(abs(w.length - ws.length) < 1e-3)
    True
    """
    p = np.asarray(p, dtype=float)
    s = np.asarray(s, dtype=float)
    shape = np.broadcast_shapes(p.shape, s.shape)
    lead = shape[:-1]
    a = np.broadcast_to(np.asarray(semi_axes, dtype=float), shape)
    p, s = np.broadcast_to(p, shape).reshape(-1, 3), np.broadcast_to(s, shape).reshape(-1, 3)
    a = a.reshape(-1, 3)
    # affine image: unit sphere
    sph = wrap_sphere(p / a, s / a, 1.0, arc_points=nodes)
    active = sph.active.copy()
    flags = sph.flags & ~FLAG_INACTIVE
    # tiny arcs (chord grazing the surface, image arc < 1e-3 rad): straight; the length differs
    # by O(r theta^3) < 1e-10 r, and Newton would fight round-off amplified by (K-1)/G
    tiny = active & (sph.arc < 1e-3)
    active &= ~tiny
    n_all = p.shape[0]
    length = np.linalg.norm(s - p, axis=-1)
    arc = np.zeros(n_all)
    q = np.array(s)
    t = np.array(p)
    arc_pts = _chord_points(p, s, arc_points)
    tan_q = np.zeros((n_all, 3))
    tan_t = np.zeros((n_all, 3))
    idx = np.flatnonzero(active)
    if idx.size:
        m = nodes - 1
        x, conv = _ellipsoid_newton(p[idx], s[idx], a[idx], sph.arc_points[idx] * a[idx, None, :],
                                    tol=tol, max_iter=max_iter)
        # attachments nearly opposite (in the sphere image): several geodesics compete; start
        # also from the wraps around unit spheres shifted across the P-S line, keep the shortest
        pu, su = p[idx] / a[idx], s[idx] / a[idx]
        cosang = (pu * su).sum(-1) / (_norm(pu) * _norm(su))
        near = np.flatnonzero(cosang < np.cos(np.radians(150.0)))
        if near.size:
            f_best = _ellipsoid_objective(x[near], p[idx][near], s[idx][near], m)
            f_best = np.where(conv[near], f_best, np.inf)
            axis_ps = _unit(su[near] - pu[near])
            e1 = _perpendicular(axis_ps)
            e2 = _cross(axis_ps, e1)
            for off in (0.35 * e1, -0.35 * e1, 0.35 * e2, -0.35 * e2):
                alt = wrap_sphere(pu[near] - off, su[near] - off, 1.0, arc_points=nodes)
                ok = alt.active
                if not ok.any():
                    continue
                sel = near[ok]
                x0 = (alt.arc_points[ok] + off[ok][:, None, :]) * a[idx][sel][:, None, :]
                xk, ck = _ellipsoid_newton(p[idx][sel], s[idx][sel], a[idx][sel], x0, tol=tol,
                                           max_iter=max_iter)
                fk = np.where(ck, _ellipsoid_objective(xk, p[idx][sel], s[idx][sel], m), np.inf)
                better = fk < f_best[ok] - 1e-15
                if better.any():
                    x[sel[better]] = xk[better]
                    conv[sel[better]] = True
                    tmp = f_best[ok]
                    tmp[better] = fk[better]
                    f_best[ok] = tmp
            flags[idx[near]] |= FLAG_AMBIGUOUS
        d = np.diff(x, axis=1)
        g_len = np.sqrt(m * np.einsum("akc,akc->a", d, d))
        length[idx] = (np.linalg.norm(x[:, 0] - p[idx], axis=-1) + np.linalg.norm(x[:, -1] - s[idx], axis=-1)
                       + g_len)
        arc[idx] = g_len
        q[idx] = x[:, 0]
        t[idx] = x[:, -1]
        tan_q[idx] = -_unit(d[:, 0])
        tan_t[idx] = _unit(d[:, -1])
        # resample the nodes to arc_points (equal spacing), back on the surface
        u = np.linspace(0.0, nodes - 1.0, arc_points)
        j0 = np.minimum(np.floor(u).astype(int), nodes - 2)
        w = (u - j0)[:, None]
        res = x[:, j0] * (1 - w) + x[:, j0 + 1] * w
        arc_pts[idx] = _retract(res, 1.0 / (a[idx, None, :] ** 2))
        flags[idx] |= np.where(conv, 0, FLAG_NOT_CONVERGED)
    out = _finish(p, s, length, arc, q, t, arc_pts, active, flags, tan_q, tan_t)
    return Wrap(**{f.name: getattr(out, f.name).reshape(lead + getattr(out, f.name).shape[1:])
                   for f in fields(Wrap)})


def _tangent_basis(nrm: np.ndarray) -> np.ndarray:
    """(..., 3, 2) orthonormal tangent vectors for unit normals (..., 3)."""
    t1 = _perpendicular(nrm)
    t2 = np.cross(nrm, t1)
    return np.stack([t1, t2], axis=-1)


def _spd_solve(h: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Newton step ``x = h^-1 g`` for symmetric (A, N, N), kept a descent direction.

    Where ``x . g <= 0`` (``h`` indefinite, e.g. near a saddle between two
    geodesics) the step uses ``|h|`` (eigenvalues replaced by their absolute
    values, floored), which moves down along negative curvature.  Only those
    few matrices are decomposed (eigh is slow with threaded BLAS).
    """
    x = np.linalg.solve(h, g[..., None])[..., 0]
    bad = ~((x * g).sum(axis=-1) > 0)
    if bad.any():
        w, v = np.linalg.eigh(h[bad])
        aw = np.abs(w)
        aw = np.maximum(aw, 1e-8 * aw.max(axis=1, keepdims=True) + 1e-300)
        coef = np.einsum("anm,an->am", v, g[bad]) / aw
        x[bad] = np.einsum("anm,am->an", v, coef)
    return x


def _retract_end(y, e, inv_a2):
    """Project points y (A, 3) onto the tangent ellipse of the external points e (A, 3).

    For the ellipsoid ``x^T M x = 1`` the tangent points seen from ``e`` lie on the
    polar plane ``x . (M e) = 1``; the section is an ellipse with centre
    ``c = M^-1 w / (w^T M^-1 w)``, ``w = M e``.  ``y`` goes to the plane, then is
    scaled about ``c`` onto the ellipsoid.
    """
    w = e * inv_a2
    yp = y + ((1.0 - (y * w).sum(-1)) / (w * w).sum(-1))[:, None] * w
    minv_w = w / inv_a2
    c = minv_w / (w * minv_w).sum(-1)[:, None]
    d = yp - c
    # (c + t d)^T M (c + t d) = 1 with c^T M d = 0 (d lies in the plane)
    cmc = (c * c * inv_a2).sum(-1)
    dmd = (d * d * inv_a2).sum(-1)
    tt = np.sqrt(np.maximum(1.0 - cmc, 0.0) / np.where(dmd > 0, dmd, 1.0))
    return c + tt[:, None] * d


def _retract_all(x, p, s, inv_a2):
    out = _retract(x, inv_a2[:, None, :])
    out[:, 0] = _retract_end(x[:, 0], p, inv_a2)
    out[:, -1] = _retract_end(x[:, -1], s, inv_a2)
    return out


def _ellipsoid_newton(p, s, a, x0, *, tol, max_iter):
    """Riemannian Newton for the discrete geodesic; returns nodes (A, K, 3) and converged (A,).

    Interior nodes move on the ellipsoid (2 degrees of freedom each); the end
    nodes move on the tangent ellipses of ``p`` and ``s`` (1 each), so the
    straight parts stay tangent and never cut into the obstacle (with the end
    nodes free on the surface the tangent point would be a degenerate,
    third-order stationary point and Newton could slide into the obstacle).
    """
    n_prob, k, _ = x0.shape
    m = k - 1
    inv_a2 = 1.0 / (a * a)                                     # (A, 3), M = diag(inv_a2)
    lap = _path_laplacian(k)
    eye3 = np.eye(3)
    x = _retract_all(x0, p, s, inv_a2)
    f = _ellipsoid_objective(x, p, s, m)
    conv = np.zeros(n_prob, dtype=bool)
    gave_up = np.zeros(n_prob, dtype=bool)
    diag = np.arange(k)
    for _ in range(max_iter):
        live = np.flatnonzero(~conv & ~gave_up)
        if live.size == 0:
            break
        xl, pl, sl, ia = x[live], p[live], s[live], inv_a2[live]
        A = live.size
        lx = np.einsum("ij,ajc->aic", lap, xl)
        dd = np.diff(xl, axis=1)
        G = np.maximum(np.sqrt(m * np.einsum("akc,akc->a", dd, dd)), 1e-300)
        va = xl[:, 0] - pl
        la = _norm(va)
        ua = va / la[:, None]
        vb = xl[:, -1] - sl
        lb = _norm(vb)
        ub = vb / lb[:, None]
        grad = (m / G)[:, None, None] * lx
        grad[:, 0] += ua
        grad[:, -1] += ub
        nrm = 2.0 * xl * ia[:, None, :]                        # gradients of the surface constraint
        nn2 = (nrm * nrm).sum(-1)
        lam = (grad * nrm).sum(-1) / nn2                       # least-squares multipliers
        nhat = nrm / np.sqrt(nn2)[..., None]
        tb = _tangent_basis(nhat)                              # (A, K, 3, 2)
        for j, e in ((0, pl), (k - 1, sl)):                    # end nodes: surface + polar plane
            w = e * ia
            n_ = nrm[:, j]
            g_ = grad[:, j]
            a11, a12, a22 = (n_ * n_).sum(-1), (n_ * w).sum(-1), (w * w).sum(-1)
            b1, b2 = (g_ * n_).sum(-1), (g_ * w).sum(-1)
            det = a11 * a22 - a12 * a12
            lam[:, j] = (a22 * b1 - a12 * b2) / det
            tb[:, j, :, 0] = _unit(_cross(n_, w))
            tb[:, j, :, 1] = 0.0
        rg = np.einsum("akcb,akc->akb", tb, grad)              # reduced gradient (A, K, 2)
        res = np.abs(rg).reshape(A, -1).max(axis=1)
        done = res < tol * (1.0 + (1.0 / np.sqrt(ia)).max(axis=1) / G)   # round-off grows as 1/G
        conv[live[done]] = True
        keep = ~done
        if not keep.any():
            break
        live = live[keep]
        xl, pl, sl, ia, A = xl[keep], pl[keep], sl[keep], ia[keep], int(keep.sum())
        lx, G, ua, la, ub, lb = lx[keep], G[keep], ua[keep], la[keep], ub[keep], lb[keep]
        lam, tb, rg = lam[keep], tb[keep], rg[keep]
        # Hessian of F (A, K, 3, K, 3) and of the Lagrangian
        H = (m / G)[:, None, None, None, None] * np.einsum("ij,cd->icjd", lap, eye3)[None]
        H = H - (m * m / G**3)[:, None, None, None, None] * np.einsum("aic,ajd->aicjd", lx, lx, optimize=True)
        H[:, 0, :, 0, :] += (eye3 - ua[:, :, None] * ua[:, None, :]) / la[:, None, None]
        H[:, -1, :, -1, :] += (eye3 - ub[:, :, None] * ub[:, None, :]) / lb[:, None, None]
        H[:, diag, :, diag, :] -= np.einsum("ak,ac,cd->kacd", 2.0 * lam, ia, eye3)
        Hr = np.einsum("aicb,aicjd,ajde->aibje", tb, H, tb, optimize=True)
        Hr[:, 0, 1, 0, 1] = 1.0                                # unused end-node directions
        Hr[:, -1, 1, -1, 1] = 1.0
        Hr = Hr.reshape(A, 2 * k, 2 * k)
        Hr = 0.5 * (Hr + np.swapaxes(Hr, 1, 2))
        step = -_spd_solve(Hr, rg.reshape(A, 2 * k)).reshape(A, k, 2)
        dx = np.einsum("akcb,akb->akc", tb, step)
        # limit steps to a fraction of the ellipsoid's smallest semi-axis
        big = np.abs(dx).max(axis=(1, 2)) / (0.25 * (1.0 / np.sqrt(ia)).min(axis=1))
        dx = dx / np.maximum(big, 1.0)[:, None, None]
        f_old = f[live]
        alpha = np.ones(A)
        accepted = np.zeros(A, dtype=bool)
        x_new = xl.copy()
        f_new = f_old.copy()
        for _bt in range(30):
            trial = _retract_all(xl + alpha[:, None, None] * dx, pl, sl, ia)
            ft = _ellipsoid_objective(trial, pl, sl, m)
            ok = ~accepted & (ft < f_old)
            x_new[ok] = trial[ok]
            f_new[ok] = ft[ok]
            accepted |= ok
            if accepted.all():
                break
            alpha = np.where(accepted, alpha, 0.5 * alpha)
        # no decrease possible at machine precision (tiny arcs: the energy term amplifies
        # round-off by (K-1)/G): stop; converged if the residual is small
        stuck = ~accepted
        if stuck.any():
            conv[live[stuck]] = np.abs(rg[stuck]).reshape(int(stuck.sum()), -1).max(axis=1) < 1e-6
            gave_up[live[stuck]] = True
        x[live] = x_new
        f[live] = f_new
    return x, conv


# ---------------------------------------------------------------------------
# Paths of a model
# ---------------------------------------------------------------------------

def wrap_obstacle(p_h, s_h, obstacles: Obstacles, j: int, sense, *, arc_points: int = 8,
                  nodes: int = 25) -> Wrap:
    """Wrap ``p_h -> s_h`` (S + (3,), humerus frame) over obstacle ``j``; result in the humerus frame."""
    kind = obstacles.kind[j]
    c = obstacles.centre_h[j]
    if kind == "sphere":      # no rotation needed
        w = wrap_sphere(p_h - c, s_h - c, obstacles.radius[j], arc_points=arc_points)
        return Wrap(length=w.length, arc=w.arc, q=w.q + c, t=w.t + c, dir_p=w.dir_p, dir_s=w.dir_s,
                    arc_points=w.arc_points + c, active=w.active, flags=w.flags)
    if kind == "cylinder":    # columns: the obstacle's local axes in the humerus frame (axis = local Z)
        ax = obstacles.axis_h[j]
        e1 = _perpendicular(ax[None])[0]
        rot = np.stack([e1, np.cross(ax, e1), ax], axis=1)
        w = wrap_cylinder((p_h - c) @ rot, (s_h - c) @ rot, obstacles.radius[j], sense, arc_points=arc_points)
    else:
        rot = obstacles.axes_h[j]
        w = wrap_ellipsoid((p_h - c) @ rot, (s_h - c) @ rot, obstacles.semi_axes[j], arc_points=arc_points,
                           nodes=nodes)
    back = lambda v: v @ rot.T  # noqa: E731
    return Wrap(length=w.length, arc=w.arc, q=back(w.q) + c, t=back(w.t) + c, dir_p=back(w.dir_p),
                dir_s=back(w.dir_s), arc_points=back(w.arc_points) + c, active=w.active, flags=w.flags)


def obstacle_set_paths(model: ShoulderModel, rotation: np.ndarray, *, obstacles: Obstacles | None = None,
                       arc_points: int = 8, nodes: int = 25):
    """Obstacle-set paths of all lines for humerus orientations ``rotation`` (F, 3, 3).

    Returns a :class:`~msk_pipeline.core.paths.PathResult` (global frame):
    ``action_point`` is the origin-side tangent point (the insertion when the
    line does not touch its obstacle) and ``action_dir`` the unit direction
    from it towards the origin; ``points`` run origin, ``arc_points`` points
    of the arc (of the chord when inactive), insertion; ``tori_h`` is nan,
    ``k_bulge`` 1; ``flags`` carry the ``FLAG_*`` of this module.

    >>> import numpy as np
    >>> from msk_pipeline.core.model import A_REST
    >>> from msk_pipeline.core.testing import two_line_model
    >>> r = obstacle_set_paths(two_line_model(), A_REST[None])
    >>> r.lengths.shape, r.points.shape
    ((1, 2), (1, 2, 10, 3))
    """
    from msk_pipeline.core.paths import PathResult

    rotation = np.asarray(rotation, dtype=float)
    if rotation.ndim != 3 or rotation.shape[1:] != (3, 3):
        raise MskError(f"rotation must have shape (F, 3, 3), got {rotation.shape}")
    if obstacles is None:
        obstacles = default_obstacles(model)
    if obstacles.n_lines != model.n_lines:
        raise MskError(f"obstacles are given for {obstacles.n_lines} lines, the model has {model.n_lines}",
                       field="obstacles.line_obstacle")
    n_frames, n = rotation.shape[0], model.n_lines
    origin_h = model.to_humerus(model.origin_g, rotation)                 # (F, n, 3)
    insertion_h = np.broadcast_to(model.insertion_h, origin_h.shape)
    if np.all(obstacles.line_obstacle == obstacles.line_obstacle[0]) and obstacles.line_obstacle[0] >= 0:
        w = wrap_obstacle(origin_h, insertion_h, obstacles, int(obstacles.line_obstacle[0]),
                          obstacles.sense, arc_points=arc_points, nodes=nodes)
        lengths, point_h, dir_h, arcs, flags = w.length, w.q, w.dir_p, w.arc_points, w.flags
    else:
        lengths, point_h, dir_h, arcs, flags = _per_obstacle(origin_h, insertion_h, obstacles,
                                                             arc_points=arc_points, nodes=nodes)
    points_h = np.concatenate([origin_h[:, :, None], arcs, insertion_h[:, :, None]], axis=2)
    points_g = np.einsum("fnkj,fij->fnki", points_h - model.gh_h, rotation, optimize=True)
    action_point = np.einsum("fnj,fij->fni", point_h - model.gh_h, rotation, optimize=True)
    action_dir = np.einsum("fnj,fij->fni", dir_h, rotation, optimize=True)
    return PathResult(model="obstacle_set", lengths=lengths, action_point=action_point,
                      action_dir=action_dir, points=points_g, tori_h=np.full((n_frames, n, 3), np.nan),
                      k_bulge=np.ones((n_frames, n)), flags=flags)


def _per_obstacle(origin_h, insertion_h, obstacles: Obstacles, *, arc_points, nodes):
    """Lines grouped by obstacle; lines without one stay straight."""
    n_frames, n = origin_h.shape[:2]
    lengths = np.linalg.norm(origin_h - insertion_h, axis=-1)
    point_h = np.array(insertion_h)
    dir_h = _unit(origin_h - insertion_h)
    arcs = _chord_points(origin_h, insertion_h, arc_points)
    flags = np.full((n_frames, n), FLAG_INACTIVE, dtype=np.int64)
    for j in range(len(obstacles.kind)):
        lines = np.flatnonzero(obstacles.line_obstacle == j)
        if lines.size == 0:
            continue
        w = wrap_obstacle(origin_h[:, lines], insertion_h[:, lines], obstacles, j,
                          obstacles.sense[lines][None, :], arc_points=arc_points, nodes=nodes)
        lengths[:, lines] = w.length
        point_h[:, lines] = w.q
        dir_h[:, lines] = w.dir_p
        arcs[:, lines] = w.arc_points
        flags[:, lines] = w.flags
    return lengths, point_h, dir_h, arcs, flags


# ---------------------------------------------------------------------------
# The thoracoscapular model's deltoid (Seth et al. 2019), a second comparison
# ---------------------------------------------------------------------------

def _axis_rotation(axis, angle) -> np.ndarray:
    """Rotations (F, 3, 3) about a fixed axis (normalised here) by angles (F,)."""
    k = np.asarray(axis, dtype=float)
    return axis_angle_matrix(k / np.linalg.norm(k), np.asarray(angle, dtype=float))


def _xyz_body_rotation(angles) -> np.ndarray:
    """OpenSim ``xyz_body_rotation``: R = Rx(a) Ry(b) Rz(c) (body-fixed X, then Y, then Z)."""
    a, b, c = (float(x) for x in angles)
    x, y, z = np.eye(3)
    return axis_angle_matrix(x, a) @ axis_angle_matrix(y, b) @ axis_angle_matrix(z, c)


@dataclass(frozen=True)
class TsmDeltoid:
    """Deltoid geometry of the thoracoscapular model in the scapula frame (m).

    ``origin`` and ``via`` are fixed to the girdle (``origin_body`` says on which
    bone the origin sits: for a clavicle origin the origin-via segment is
    constant but unknown here, the clavicle-scapula pose needing the
    scapulothoracic joint's ellipsoid); ``insertion_hum`` is in the humerus
    frame, whose origin is the GH centre ``gh``.  The wrap over the ``deltsca``
    ellipsoid (``ell_centre``, ``ell_axes`` columns, ``ell_semi``) applies to the
    via -> insertion segment.
    """

    names: tuple[str, ...]
    parts: tuple[str, ...]
    origin_body: tuple[str, ...]
    origin: np.ndarray          # (3, 3)
    via: np.ndarray             # (3, 3)
    insertion_hum: np.ndarray   # (3, 3)
    gh: np.ndarray              # (3,)
    gh_axes: tuple              # three unit axes of the GH SpatialTransform
    ell_centre: np.ndarray      # (3,)
    ell_axes: np.ndarray        # (3, 3)
    ell_semi: np.ndarray        # (3,)


def tsm_geometry_from_tables(path_points, frames_and_wrap) -> TsmDeltoid:
    """Build :class:`TsmDeltoid` from the two reference tables (pandas DataFrames) of
    ``reference/tsm_deltoid_geometry`` (``tsm_deltoid_path_points.csv``,
    ``tsm_frames_and_wrap.csv``); the caller reads the files."""
    pp = path_points
    part_code = {"anterior (clavicular)": "CL", "middle (acromial)": "AC", "posterior (scapular spine)": "SC"}
    names = tuple(dict.fromkeys(pp["muscle"]))
    xyz = ["x_m", "y_m", "z_m"]
    get = lambda mus, role: pp[(pp["muscle"] == mus) & (pp["role"] == role)].iloc[0]  # noqa: E731
    origin = np.array([get(mu, "origin")[xyz].to_numpy(float) for mu in names])
    via = np.array([get(mu, "via")[xyz].to_numpy(float) for mu in names])
    ins = np.array([get(mu, "insertion")[xyz].to_numpy(float) for mu in names])
    for mu in names:
        if get(mu, "via")["body"] != "scapula" or get(mu, "insertion")["body"] != "humerus":
            raise MskError(f"{mu}: expected the via point on the scapula and the insertion on the humerus",
                           file="tsm_deltoid_path_points.csv", field="body")
    fw = frames_and_wrap.set_index("item")
    vec = lambda s: np.array([float(v) for v in str(s).split()])  # noqa: E731
    ell = fw.loc["wrap_ellipsoid deltsca"]
    gh = vec(fw.loc["joint GlenoHumeral (CustomJoint) frame scapula_offset", "translation_m"])
    gh_rot = vec(fw.loc["joint GlenoHumeral (CustomJoint) frame scapula_offset", "xyz_body_rotation_rad"])
    if np.any(gh_rot != 0):
        raise MskError("expected an unrotated GH frame in the scapula", file="tsm_frames_and_wrap.csv",
                       field="xyz_body_rotation_rad")
    axes = []
    for i in (1, 2, 3):
        txt = fw.loc[f"joint GlenoHumeral SpatialTransform rotation{i}", "xyz_body_rotation_rad"]
        ax = [t for t in str(txt).split(";") if t.strip().startswith("axis=")][0]
        axes.append(np.array([float(v) for v in ax.split("=")[1].split()]))
    return TsmDeltoid(
        names=names, parts=tuple(part_code.get(get(mu, "origin")["part"], "?") for mu in names),
        origin_body=tuple(get(mu, "origin")["body"] for mu in names), origin=origin, via=via,
        insertion_hum=ins, gh=gh, gh_axes=tuple(axes), ell_centre=vec(ell["translation_m"]),
        ell_axes=_xyz_body_rotation(vec(ell["xyz_body_rotation_rad"])), ell_semi=vec(ell["dimensions_m"]))


def tsm_humerus_rotation(geom: TsmDeltoid, coords_rad: np.ndarray) -> np.ndarray:
    """Humerus orientation in the scapula frame (F, 3, 3) for GH coordinates (F, 3):
    plane_elv, shoulder_elv, axial_rot, each about its axis in the frame left by the previous."""
    q = np.asarray(coords_rad, dtype=float)
    r = _axis_rotation(geom.gh_axes[0], q[:, 0])
    r = r @ _axis_rotation(geom.gh_axes[1], q[:, 1])
    return r @ _axis_rotation(geom.gh_axes[2], q[:, 2])


def tsm_deltoid_lengths(geom: TsmDeltoid, coords_rad: np.ndarray, *, nodes: int = 25):
    """Deltoid path lengths of the thoracoscapular model with this module's ellipsoid wrap.

    ``coords_rad`` (F, 3) are the GH coordinates of each pose (e.g. from
    ``reference/opensim/kinematics.csv``).  Returns ``(total (F, 3), wrapped (F, 3), wrap)``:
    ``wrapped`` is the via -> insertion part over the ``deltsca`` ellipsoid,
    ``total`` adds the constant origin -> via segment for origins on the scapula
    (nan for the clavicle origin, whose segment needs the clavicle pose).
    """
    rot = tsm_humerus_rotation(geom, coords_rad)
    ins = geom.gh + np.einsum("fij,nj->fni", rot, geom.insertion_hum)      # (F, 3, 3) scapula frame
    via = np.broadcast_to(geom.via, ins.shape)
    to_l = lambda v: (v - geom.ell_centre) @ geom.ell_axes  # noqa: E731
    w = wrap_ellipsoid(to_l(via), to_l(ins), geom.ell_semi, nodes=nodes)
    fixed = np.where(np.array(geom.origin_body) == "scapula",
                     np.linalg.norm(geom.origin - geom.via, axis=-1), np.nan)
    return w.length + fixed, w.length, w
