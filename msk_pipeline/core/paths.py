"""Muscle paths of all lines over all frames, for the three path models.

* ``torus``: the torus-obstacle method (Eq. 7.11) with optional bulging and
  bone-ellipse correction (Section 7.2);
* ``via_point``: straight segments origin -> torus centre -> insertion, the
  centre fixed on the humerus (no bulging);
* ``straight``: origin -> insertion.

Each returns a :class:`PathResult` with the lengths and the line of action
on the humerus: the point where the line leaves the humerus-fixed part of its
path and the unit direction of the force on the humerus (towards the origin).
For the ``obstacle_set`` model see :mod:`msk_pipeline.core.obstacle_set`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from msk_pipeline.core.bulging import FLAG_BONE_SHIFT, bone_correction, bulged_centres, part_midpoints
from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.core.torus import WrapSide, wrap_side

PATH_MODELS = ("torus", "via_point", "straight", "obstacle_set")


@dataclass(frozen=True)
class PathResult:
    """Paths of n lines over F frames (SI units, global frame unless named ``_h``)."""

    model: str
    lengths: np.ndarray         # (F, n) m
    action_point: np.ndarray    # (F, n, 3) m, where the line's force acts on the humerus
    action_dir: np.ndarray      # (F, n, 3) unit, direction of that force (towards the origin)
    points: np.ndarray          # (F, n, K, 3) m, polyline of each path, origin first
    tori_h: np.ndarray          # (F, n, 3) m, torus centres used (humerus frame); nan if none
    k_bulge: np.ndarray         # (F, n) K of Eq. 7.13 (1 where bulging is off)
    flags: np.ndarray           # (F, n) int bit flags (core.torus / core.bulging FLAG_*)

    @property
    def arms(self) -> np.ndarray:
        """Moment about the GH centre per newton of tension, r x u, (F, n, 3) m."""
        return np.cross(self.action_point, self.action_dir)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _torus_sides(origin_h: np.ndarray, insertion_h: np.ndarray, centres: np.ndarray,
                 radius: np.ndarray):
    """Both sides of every torus path in one vectorised call; (origin side, insertion side, lengths)."""
    rel = np.stack(np.broadcast_arrays(origin_h - centres, insertion_h - centres))
    both = wrap_side(rel, np.broadcast_to(radius, rel.shape[:-1]))
    sides = [WrapSide(**{f.name: getattr(both, f.name)[i] for f in fields(WrapSide)}) for i in (0, 1)]
    return sides[0], sides[1], both.straight.sum(axis=0) + both.arc.sum(axis=0)


def _torus_lengths(origin_h, insertion_h, centres, radius) -> np.ndarray:
    return _torus_sides(origin_h, insertion_h, centres, radius)[2]


TORUS_RADIUS_RULES = ("smooth", "current", "rest")


def radius_rule(height, rest_height, rule: str = "smooth") -> np.ndarray:
    """Torus radius as a function of the origin's height ``h`` over the torus plane.

    ``rest_height`` is ``h0``, the height at rest (Step II of Section 7.2 gives
    ``R = |h0|`` there).  Rules (docs/interpretation.md, "Torus radius through
    the torus-plane crossing"):

    * ``smooth`` (default): ``R = 2 |h0| h^2 / (h0^2 + h^2)``, equal to Step II
      at rest in value and slope, never above ``|h|`` (no origin inside its
      wrapping sphere) and flat at ``h = 0``, so that length and moment arm
      stay continuous when the origin crosses the torus plane;
    * ``current``: ``R = |h|``, Step II at every pose (kinks the length at the
      crossing);
    * ``rest``: ``R = |h0|`` at every pose.

    >>> import numpy as np
    >>> radius_rule(np.array([0.02, 0.0, -0.01]), 0.02).round(6).tolist()
    [0.02, 0.0, 0.008]
    """
    h = np.asarray(height, dtype=float)
    h0 = np.abs(np.asarray(rest_height, dtype=float))
    if rule == "smooth":
        den = h0 * h0 + h * h
        return np.divide(2.0 * h0 * h * h, den, out=np.zeros(np.broadcast(h, h0).shape), where=den > 0)
    if rule == "current":
        return np.abs(h) + 0.0 * h0
    if rule == "rest":
        return np.broadcast_to(h0, np.broadcast(h, h0).shape).copy()
    raise ValueError(f"torus_radius must be one of {TORUS_RADIUS_RULES}, not {rule!r}")


def pose_radius(model: ShoulderModel, origin_h: np.ndarray, rule: str = "smooth") -> np.ndarray:
    """Torus radius (F, n) of every line at the poses of ``origin_h`` (F, n, 3), humerus frame.

    The rule acts on the origin's height over the torus plane; the result is
    scaled by the model's radius over Step II at rest (1 unless a radius was
    given explicitly), so an explicit radius keeps its effect.
    """
    if rule == "rest":
        return np.broadcast_to(model.torus_radius, origin_h.shape[:2])
    rest_h = model.origin_rest_h[:, 2] - model.torus_h[:, 2]
    rest_dz = np.abs(rest_h)
    scale = np.divide(model.torus_radius, rest_dz, out=np.ones_like(rest_dz), where=rest_dz > 0)
    return radius_rule(origin_h[..., 2] - model.torus_h[:, 2], rest_h, rule) * scale


def rest_lengths(model: ShoulderModel, path_model: str = "torus") -> np.ndarray:
    """Lengths (n,) at the rest position (L_orig of Step III, Section 7.2)."""
    if path_model == "torus":
        origin_h = model.origin_rest_h
        return _torus_lengths(origin_h, model.insertion_h, model.torus_h, model.torus_radius)
    return compute_paths(model, A_REST[None], path_model=path_model, bulging=False,
                         with_points=False).lengths[0]


def compute_paths(model: ShoulderModel, rotation: np.ndarray, *, path_model: str = "torus",
                  bulging: bool = True, bone_correction_on: bool = True, arc_points: int = 8,
                  obstacles=None, with_points: bool = True, torus_radius: str = "smooth") -> PathResult:
    """Paths for humerus orientations ``rotation`` (F, 3, 3).

    ``with_points=False`` skips the polylines (``points`` is then empty), which
    the hot paths (moment-arm perturbations, sensitivity) do not need.
    ``torus_radius`` is the rule of :func:`radius_rule` (``"smooth"``,
    ``"current"`` or ``"rest"``); see docs/interpretation.md.

    >>> from msk_pipeline.core.model import A_REST
    >>> import numpy as np
    >>> from msk_pipeline.core.testing import two_line_model
    >>> r = compute_paths(two_line_model(), A_REST[None], path_model="straight")
    >>> r.lengths.shape
    (1, 2)
    """
    rotation = np.asarray(rotation, dtype=float)
    n_frames, n = rotation.shape[0], model.n_lines
    origin_h = model.to_humerus(model.origin_g, rotation)              # (F, n, 3)
    insertion_h = np.broadcast_to(model.insertion_h, origin_h.shape)
    flags = np.zeros((n_frames, n), dtype=np.int64)
    k_bulge = np.ones((n_frames, n))
    if path_model == "obstacle_set":
        from msk_pipeline.core.obstacle_set import obstacle_set_paths
        return obstacle_set_paths(model, rotation, obstacles=obstacles, arc_points=arc_points)
    rot_t = np.swapaxes(rotation, 1, 2)
    if path_model == "straight":
        lengths = np.linalg.norm(origin_h - insertion_h, axis=-1)
        point_h = insertion_h
        dir_h = _unit(origin_h - insertion_h)
        points_h = np.stack([origin_h, insertion_h], axis=2)
        tori = np.full((n_frames, n, 3), np.nan)
    elif path_model == "via_point":
        c = np.broadcast_to(model.torus_h, origin_h.shape)
        lengths = np.linalg.norm(origin_h - c, axis=-1) + np.linalg.norm(c - insertion_h, axis=-1)
        point_h = c
        dir_h = _unit(origin_h - c)
        points_h = np.stack([origin_h, c, insertion_h], axis=2)
        tori = np.array(c)
    elif path_model == "torus":
        centres = np.broadcast_to(model.torus_h, origin_h.shape)
        radius = pose_radius(model, origin_h, torus_radius)
        if bulging:
            l_all = _torus_lengths(np.concatenate([model.origin_rest_h[None], origin_h]), model.insertion_h, model.torus_h,
                                   np.concatenate([model.torus_radius[None], radius]))   # L_orig, then L
            k_bulge = l_all[0] / l_all[1:]
            n_parts = len(model.part_ids)
            centres = bulged_centres(model.torus_h, model.part_index, k_bulge, n_parts)
            if bone_correction_on:
                mids = part_midpoints(model.torus_h, model.part_index, n_parts)
                centres, moved = bone_correction(centres, model.part_index, mids, model.bone_ellipse)
                flags |= moved * FLAG_BONE_SHIFT
        side_o, side_i, lengths = _torus_sides(origin_h, insertion_h, centres, radius)
        flags |= side_o.flags | side_i.flags
        point_h = side_o.tangent_point + centres
        dir_h = side_o.direction
        if with_points:
            arc_o = side_o.arc_points(arc_points) + centres[:, :, None, :]
            arc_i = side_i.arc_points(arc_points)[:, :, ::-1] + centres[:, :, None, :]
            points_h = np.concatenate([origin_h[:, :, None], arc_o, arc_i[:, :, 1:],
                                       insertion_h[:, :, None]], axis=2)
        tori = np.array(centres)
    else:
        raise ValueError(f"unknown path model {path_model!r}; expected one of {PATH_MODELS}")
    if with_points:
        points_g = (points_h - model.gh_h).reshape(n_frames, -1, 3) @ rot_t
        points_g = points_g.reshape(points_h.shape)
    else:
        points_g = np.empty((n_frames, n, 0, 3))
    action_point = (point_h - model.gh_h) @ rot_t
    action_dir = dir_h @ rot_t
    return PathResult(model=path_model, lengths=lengths, action_point=action_point,
                      action_dir=action_dir, points=points_g, tori_h=tori, k_bulge=k_bulge,
                      flags=flags)
