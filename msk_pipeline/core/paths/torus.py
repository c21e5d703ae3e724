"""The ``torus`` path model: the torus-obstacle method (Eq. 7.11, Section 7.1).

Optional bulging (Eqs. 7.13-7.17) and bone-ellipse correction (Case A,
Section 7.2); the torus radius follows the pose by one of the rules of
:func:`radius_rule`.  The force acts at the origin-side tangent point, towards
the origin.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.bulging import bone_correction, bulged_centres, part_midpoints
from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.paths.base import PathResult, humerus_result
from msk_pipeline.core.wrap.torus import WrapSide, _Arc, _arc, _geometry, wrap_lengths, wrap_side
from msk_pipeline.errors import InputError


def _torus_sides(origin_h: np.ndarray, insertion_h: np.ndarray, centres: np.ndarray,
                 radius: np.ndarray) -> tuple[WrapSide, WrapSide, np.ndarray]:
    """Both sides of every torus path in one vectorised call; (origin side, insertion side, lengths)."""
    rel = np.stack(np.broadcast_arrays(origin_h - centres, insertion_h - centres))
    both = wrap_side(rel, np.broadcast_to(radius, rel.shape[:-1]))
    sides = [WrapSide(**{f.name: getattr(both, f.name)[i] for f in fields(WrapSide)}) for i in (0, 1)]
    return sides[0], sides[1], both.straight.sum(axis=0) + both.arc.sum(axis=0)


def _torus_lengths(origin_h: np.ndarray, insertion_h: np.ndarray, centres: np.ndarray,
                   radius: np.ndarray) -> np.ndarray:
    """The lengths of :func:`_torus_sides` alone (the same values)."""
    rel = np.stack(np.broadcast_arrays(origin_h - centres, insertion_h - centres))
    straight, arc = wrap_lengths(rel, np.broadcast_to(radius, rel.shape[:-1]))
    return straight.sum(axis=0) + arc.sum(axis=0)


def _two_sides(o_rel: np.ndarray, i_rel: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, _Arc]:
    """Both sides of the paths in one :func:`_arc` call, the values of :func:`_torus_lengths`.

    ``o_rel`` (F, n, 3) and ``i_rel`` (F, n, 3) or (n, 3), the origins and insertions
    relative to their torus centres; returns the distances ``d`` (2, F, n) of both from
    the torus axis (origin side first), the lengths (F, n) and the arcs of both sides.
    An ``i_rel`` (n, 3) is the same at every frame: its ``d`` is computed once.
    """
    d = np.empty((2,) + o_rel.shape[:-1])
    py = np.empty_like(d)
    np.hypot(o_rel[..., 0], o_rel[..., 1], out=d[0])
    d[1] = np.hypot(i_rel[..., 0], i_rel[..., 1])
    py[0] = o_rel[..., 2]
    py[1] = i_rel[..., 2]
    a = _arc(d, py, radius)
    arc = a.arc
    return d, (a.straight[0] + a.straight[1]) + (arc[0] + arc[1]), a


TORUS_RADIUS_RULES = ("smooth", "current", "rest")


def radius_rule(height: ArrayLike, rest_height: ArrayLike, rule: str = "smooth") -> np.ndarray:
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
    raise InputError(f"torus_radius must be one of {TORUS_RADIUS_RULES}, not {rule!r}")


def pose_radius(model: ShoulderModel, origin_h: np.ndarray, rule: str = "smooth",
                rest_origin_h: np.ndarray | None = None) -> np.ndarray:
    """Torus radius (F, n) of every line at the poses of ``origin_h`` (F, n, 3), humerus frame.

    The rule acts on the origin's height over the torus plane; the result is
    scaled by the model's radius over Step II at rest (1 unless a radius was
    given explicitly), so an explicit radius keeps its effect.  ``rest_origin_h``:
    ``model.origin_rest_h`` if the caller has it.
    """
    if rule == "rest":
        return np.broadcast_to(model.torus_radius, origin_h.shape[:2])
    if rest_origin_h is None:
        rest_origin_h = model.origin_rest_h
    rest_h = rest_origin_h[:, 2] - model.torus_h[:, 2]
    rest_dz = np.abs(rest_h)
    scale = np.divide(model.torus_radius, rest_dz, out=np.ones_like(rest_dz), where=rest_dz > 0)
    return radius_rule(origin_h[..., 2] - model.torus_h[:, 2], rest_h, rule) * scale


@dataclass(frozen=True)
class TorusOptions:
    bulging: bool = True
    bone_correction_on: bool = True
    torus_radius: str = "smooth"     # a rule of radius_rule


class TorusPaths:
    """The torus-obstacle method; options :class:`TorusOptions`."""

    name = "torus"
    options = TorusOptions

    def compute(self, model: ShoulderModel, rotation: np.ndarray, *, with_points: bool, arc_points: int,
                options: TorusOptions) -> PathResult:
        origin_h = model.to_humerus(model.origin_g, rotation)
        n_frames, n = origin_h.shape[:2]
        flags = np.zeros((n_frames, n), dtype=np.int64)
        rest_h = model.origin_rest_h
        radius = pose_radius(model, origin_h, options.torus_radius, rest_h)
        if options.bulging:
            # L_orig (the rest pose with the rest radius), then L at every frame: K = L_orig / L
            o_rel = np.empty((n_frames + 1, n, 3))
            np.subtract(rest_h, model.torus_h, out=o_rel[0])
            np.subtract(origin_h, model.torus_h, out=o_rel[1:])
            l_all = _two_sides(o_rel, model.insertion_h - model.torus_h,
                               np.concatenate([model.torus_radius[None], radius]))[1]
            k_bulge = l_all[0] / l_all[1:]
            n_parts = len(model.part_ids)
            mids = part_midpoints(model.torus_h, model.part_index, n_parts)
            centres = bulged_centres(model.torus_h, model.part_index, k_bulge, n_parts, mids)
            if options.bone_correction_on:
                centres, moved = bone_correction(centres, model.part_index, mids, model.bone_ellipse)
                if moved.any():
                    flags |= moved * PathFlag.BONE_SHIFT
        else:
            k_bulge = np.ones((n_frames, n))
            centres = np.broadcast_to(model.torus_h, origin_h.shape)
        points_h = None
        if not with_points:
            # both sides in one call; the insertion side gives only its length and flags
            p_o = origin_h - centres
            d, lengths, a = _two_sides(p_o, model.insertion_h - centres, radius)
            if a.inside.any() or a.on_axis.any():
                both = a.flags
                flags |= both[0] | both[1]
            a_o = _Arc(*(v[0] if v.ndim == 3 else v for v in a))     # R is (F, n) unless shrunk
            _, _, q_t, dir_h = _geometry(p_o, d[0], a_o)
            point_h = q_t + centres
        else:
            insertion_h = np.broadcast_to(model.insertion_h, origin_h.shape)
            side_o, side_i, lengths = _torus_sides(origin_h, insertion_h, centres, radius)
            flags |= side_o.flags | side_i.flags
            arc_o = side_o.arc_points(arc_points) + centres[:, :, None, :]
            arc_i = side_i.arc_points(arc_points)[:, :, ::-1] + centres[:, :, None, :]
            points_h = np.concatenate([origin_h[:, :, None], arc_o, arc_i[:, :, 1:],
                                       insertion_h[:, :, None]], axis=2)
            point_h, dir_h = side_o.tangent_point + centres, side_o.direction
        return humerus_result(self.name, model, rotation, lengths=lengths, point_h=point_h,
                              dir_h=dir_h, points_h=points_h, tori_h=np.array(centres),
                              k_bulge=k_bulge, flags=flags)


def torus_rest_lengths(model: ShoulderModel) -> np.ndarray:
    """Torus lengths (n,) at rest with the rest radius (L_orig of Step III, Section 7.2)."""
    return _torus_lengths(model.origin_rest_h, model.insertion_h, model.torus_h, model.torus_radius)
