"""The ``obstacle_set`` path model: Garner and Pandy's obstacle-set method (thesis Section 4.2.2).

Each line wraps over at most one obstacle fixed to the humerus
(:class:`~msk_pipeline.core.obstacle_set.Obstacles`; default: one sphere on the
humeral head, :func:`~msk_pipeline.core.obstacle_set.default_obstacles`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.obstacle_set import Obstacles, default_obstacles, wrap_obstacle
from msk_pipeline.core.paths.base import PathResult, attachments_h
from msk_pipeline.core.vectors import unit
from msk_pipeline.core.wrap.base import chord_points
from msk_pipeline.errors import MskError


def obstacle_set_paths(model: ShoulderModel, rotation: np.ndarray, *, obstacles: Obstacles | None = None,
                       arc_points: int = 8, nodes: int = 25) -> PathResult:
    """Obstacle-set paths of all lines for humerus orientations ``rotation`` (F, 3, 3).

    Returns a :class:`~msk_pipeline.core.paths.PathResult` (global frame):
    ``action_point`` is the origin-side tangent point (the insertion when the
    line does not touch its obstacle) and ``action_dir`` the unit direction
    from it towards the origin; ``points`` run origin, ``arc_points`` points
    of the arc (of the chord when inactive), insertion; ``tori_h`` is nan,
    ``k_bulge`` 1; ``flags`` carry the obstacle-set members of
    :class:`~msk_pipeline.core.flags.PathFlag`.

    >>> import numpy as np
    >>> from msk_pipeline.core.model import A_REST
    >>> from msk_pipeline.testing.models import two_line_model
    >>> r = obstacle_set_paths(two_line_model(), A_REST[None])
    >>> r.lengths.shape, r.points.shape
    ((1, 2), (1, 2, 10, 3))
    """
    rotation = np.asarray(rotation, dtype=float)
    if rotation.ndim != 3 or rotation.shape[1:] != (3, 3):
        raise MskError(f"rotation must have shape (F, 3, 3), got {rotation.shape}")
    if obstacles is None:
        obstacles = default_obstacles(model)
    if obstacles.n_lines != model.n_lines:
        raise MskError(f"obstacles are given for {obstacles.n_lines} lines, the model has {model.n_lines}",
                       field="obstacles.line_obstacle")
    n_frames, n = rotation.shape[0], model.n_lines
    origin_h, insertion_h = attachments_h(model, rotation)                # (F, n, 3)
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


def _per_obstacle(origin_h: np.ndarray, insertion_h: np.ndarray, obstacles: Obstacles, *, arc_points: int,
                  nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lines grouped by obstacle; lines without one stay straight."""
    n_frames, n = origin_h.shape[:2]
    lengths = np.linalg.norm(origin_h - insertion_h, axis=-1)
    point_h = np.array(insertion_h)
    dir_h = unit(origin_h - insertion_h)
    arcs = chord_points(origin_h, insertion_h, arc_points)
    flags = np.full((n_frames, n), PathFlag.LIFT_OFF, dtype=np.int64)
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



@dataclass(frozen=True)
class ObstacleSetOptions:
    obstacles: Obstacles | None = None   # None: default_obstacles(model)
    nodes: int = 25                      # nodes of an ellipsoid geodesic


class ObstacleSetPaths:
    """The obstacle-set method; options :class:`ObstacleSetOptions`.  Always returns the polylines."""

    name = "obstacle_set"
    options = ObstacleSetOptions

    def compute(self, model: ShoulderModel, rotation: np.ndarray, *, with_points: bool, arc_points: int,
                options: ObstacleSetOptions) -> PathResult:
        return obstacle_set_paths(model, rotation, obstacles=options.obstacles, arc_points=arc_points,
                                  nodes=options.nodes)
