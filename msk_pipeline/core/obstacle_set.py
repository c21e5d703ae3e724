"""Obstacles of the obstacle-set method of Garner and Pandy (2000), beside the torus method.

Thesis Section 4.2.2: each line runs straight from its origin ``P`` to a
tangent point ``Q`` on a rigid obstacle, along the obstacle's surface to a
second tangent point ``T`` and straight on to its insertion ``S``.  The
obstacle is *active* when the straight line ``P -> S`` would enter it;
otherwise the path is the straight line.  Obstacles here are fixed to the
humerus (humerus frame, SI units); each line uses at most one obstacle.

This module holds the obstacle data (:class:`Obstacles`, :func:`default_obstacles`)
and :func:`wrap_obstacle`, which expresses a segment in an obstacle's frame and
calls its shape's wrap (:mod:`msk_pipeline.core.wrap`: sphere, cylinder,
ellipsoid).  The paths of a model are the ``obstacle_set`` path model
(:mod:`msk_pipeline.core.paths.obstacle_set`); the thoracoscapular model's
deltoid, which uses the same ellipsoid wrap, is :mod:`msk_pipeline.validation.tsm`.

Sense of wrapping (docs/notes/obstacle_set.md): by default the shorter way
round, like the torus core's branch rule, so the length is continuous over
any movement (where the two senses swap they have the same length).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.vectors import perpendicular
from msk_pipeline.core.wrap.base import Wrap
from msk_pipeline.core.wrap.cylinder import wrap_cylinder
from msk_pipeline.core.wrap.ellipsoid import wrap_ellipsoid
from msk_pipeline.core.wrap.sphere import wrap_sphere
from msk_pipeline.errors import MskError

#: Soft tissue between the humeral-head cartilage and the deltoid's line of action [m]:
#: rotator-cuff tendon + subacromial bursa (about the acromiohumeral distance, 7-14 mm) plus
#: half the deltoid's thickness over the head (docs/notes/obstacle_set.md).
SOFT_TISSUE_MARGIN_M = 0.016

KINDS = ("sphere", "cylinder", "ellipsoid")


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

    def __post_init__(self) -> None:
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
    def build(cls, shapes: list[dict], line_obstacle: ArrayLike, sense: ArrayLike | None = None) -> Obstacles:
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
    def sphere(cls, *, centre_h: ArrayLike, radius: float, n_lines: int) -> Obstacles:
        """One sphere for all ``n_lines`` lines."""
        return cls.build([{"kind": "sphere", "centre_h": centre_h, "radius": radius, "name": "head"}],
                         np.zeros(n_lines, dtype=int))


def default_obstacles(model: ShoulderModel, head_radius: float | None = None, *,
                      margin: float = SOFT_TISSUE_MARGIN_M, centre_h: ArrayLike | None = None) -> Obstacles:
    """One sphere for all lines: the humeral head plus a soft-tissue margin.

    Centre: the GH centre (``model.gh_h``; for a mesh subject this is the centre of
    the sphere fitted to the humeral head).  Radius: ``head_radius + margin``;
    ``head_radius`` defaults to the mean semi-axis of the subject's humeral-head
    section through the GH centre (``model.bone_ellipse``; 23 mm for the thesis
    subject, so the sphere has 39 mm).  Pass the head-sphere radius of a mesh
    subject (``msk_pipeline.mesh.frames.fit_humeral_head``) as ``head_radius``.

    >>> from msk_pipeline.testing.models import two_line_model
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



def wrap_obstacle(p_h: np.ndarray, s_h: np.ndarray, obstacles: Obstacles, j: int, sense: ArrayLike, *,
                  arc_points: int = 8,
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
        e1 = perpendicular(ax[None])[0]
        rot = np.stack([e1, np.cross(ax, e1), ax], axis=1)
        w = wrap_cylinder((p_h - c) @ rot, (s_h - c) @ rot, obstacles.radius[j], sense, arc_points=arc_points)
    else:
        rot = obstacles.axes_h[j]
        w = wrap_ellipsoid((p_h - c) @ rot, (s_h - c) @ rot, obstacles.semi_axes[j], arc_points=arc_points,
                           nodes=nodes)
    back = lambda v: v @ rot.T  # noqa: E731
    return Wrap(length=w.length, arc=w.arc, q=back(w.q) + c, t=back(w.t) + c, dir_p=back(w.dir_p),
                dir_s=back(w.dir_s), arc_points=back(w.arc_points) + c, active=w.active, flags=w.flags)

