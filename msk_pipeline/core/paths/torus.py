"""The ``torus`` path model: the torus-obstacle method (Eq. 7.11, Section 7.1).

Optional bulging (Eqs. 7.13-7.17) and bone-ellipse correction (Case A,
Section 7.2); the torus radius follows the pose by one of the rules of
:func:`radius_rule`.  The force acts at the origin-side tangent point, towards
the origin.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.bulging import any_inside_bone, bone_correction, bulged_centres, part_midpoints
from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.core.paths.base import PathResult, humerus_result, lines_to_global
from msk_pipeline.core.wrap.torus import WrapSide, _Arc, _arc, _geometry, _spread, wrap_lengths, wrap_side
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
        # the per-line constants h0^2 and 2 h0 spread over the frames first: numpy then runs each
        # call on operands of one shape (a broadcast operand costs several calls)
        shape = np.broadcast(h, h0).shape
        den = _spread(h0 * h0, shape)
        den += h * h
        num = _spread(2.0 * h0, shape)
        num *= h
        num *= h
        positive = den > 0
        if np.count_nonzero(positive) == den.size:
            return num / den
        return np.divide(num, den, out=np.zeros(shape), where=positive)
    if rule == "current":
        return np.abs(h) + 0.0 * h0
    if rule == "rest":
        return np.broadcast_to(h0, np.broadcast(h, h0).shape).copy()
    raise InputError(f"torus_radius must be one of {TORUS_RADIUS_RULES}, not {rule!r}")


def pose_radius(model: ShoulderModel, origin_h: np.ndarray, rule: str = "smooth") -> np.ndarray:
    """Torus radius (F, n) of every line at the poses of ``origin_h`` (F, n, 3), humerus frame.

    The rule acts on the origin's height over the torus plane; the result is
    scaled by the model's radius over Step II at rest (1 unless a radius was
    given explicitly), so an explicit radius keeps its effect.
    """
    if rule == "rest":
        return np.broadcast_to(model.torus_radius, origin_h.shape[:2])
    tz = model.torus_h[:, 2]
    return _rule_radius(model, origin_h[..., 2] - tz, model.origin_rest_h[:, 2] - tz, rule)


def _rule_radius(model: ShoulderModel, height: np.ndarray, rest_h: np.ndarray, rule: str) -> np.ndarray:
    """:func:`pose_radius` from the heights (F, n) over the torus plane (or their absolute values:
    the rules depend on ``|h|`` alone) and those at rest (n,)."""
    rest_dz = np.abs(rest_h)
    positive = rest_dz > 0
    if np.count_nonzero(positive) == positive.size:
        scale = model.torus_radius / rest_dz
    else:
        scale = np.divide(model.torus_radius, rest_dz, out=np.ones_like(rest_dz), where=positive)
    radius = radius_rule(height, rest_h, rule)
    radius *= _spread(scale, radius.shape)
    return radius


#: Line-frames per block of :meth:`TorusPaths.compute` (larger problems run in blocks of frames).
BLOCK_LINE_FRAMES = 16384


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
        # Each frame is computed alone (element by element, one matrix product row per frame), so a
        # long movement of many lines runs in blocks of frames that stay in the cache.  The one step
        # that couples frames, the bone-ellipse correction (its products span the frames it moves),
        # runs on all frames at once, so the values do not depend on the blocks.
        step = max(1, BLOCK_LINE_FRAMES // max(model.n_lines, 1))
        blocks = [rotation] if len(rotation) <= step else [rotation[i:i + step] for i in range(0, len(rotation), step)]
        stages = [_bulged(model, r, options) for r in blocks]
        c = stages[0].c if len(stages) == 1 else np.concatenate([st.c for st in stages], axis=1)
        moved = None
        if options.bulging and options.bone_correction_on and any_inside_bone(c[0], c[1], model.bone_ellipse):
            centres, moved = bone_correction(np.ascontiguousarray(c.transpose(1, 2, 0)), model.part_index,
                                             part_midpoints(model.torus_h, model.part_index, len(model.part_ids)),
                                             model.bone_ellipse)
            c = np.ascontiguousarray(centres.transpose(2, 0, 1))
        parts, start = [], 0
        for r, st in zip(blocks, stages, strict=True):
            stop = start + len(r)
            parts.append(self._lines(model, r, st, c[:, start:stop], None if moved is None else moved[start:stop],
                                     with_points=with_points, arc_points=arc_points))
            start = stop
        if len(parts) == 1:
            return parts[0]
        return PathResult(model=self.name, **{f.name: np.concatenate([getattr(r, f.name) for r in parts])
                                              for f in fields(PathResult) if f.name != "model"})

    def _lines(self, model: ShoulderModel, rotation: np.ndarray, st: _Bulged, c: np.ndarray,
               moved: np.ndarray | None, *, with_points: bool, arc_points: int) -> PathResult:
        """The paths of one block of frames from its torus centres ``c`` (3, F, n) and the lines
        that the bone-ellipse correction ``moved`` (F, n) (None: none)."""
        o = st.o_all[:, 1:]
        n_frames, n = o.shape[1:]
        flags = np.zeros((n_frames, n), dtype=np.int64)
        if moved is not None:
            flags |= moved * PathFlag.BONE_SHIFT
        tori_h = np.ascontiguousarray(c.transpose(1, 2, 0))       # (F, n, 3)
        if with_points:
            origin_h = np.ascontiguousarray(o.transpose(1, 2, 0))
            insertion_h = np.broadcast_to(model.insertion_h, origin_h.shape)
            side_o, side_i, lengths = _torus_sides(origin_h, insertion_h, tori_h, st.radius_all[0, 1:])
            flags |= side_o.flags | side_i.flags
            arc_o = side_o.arc_points(arc_points) + tori_h[:, :, None, :]
            arc_i = side_i.arc_points(arc_points)[:, :, ::-1] + tori_h[:, :, None, :]
            points_h = np.concatenate([origin_h[:, :, None], arc_o, arc_i[:, :, 1:],
                                       insertion_h[:, :, None]], axis=2)
            return humerus_result(self.name, model, rotation, lengths=lengths,
                                  point_h=side_o.tangent_point + tori_h, dir_h=side_o.direction,
                                  points_h=points_h, tori_h=tori_h, k_bulge=st.k_bulge, flags=flags)
        # both sides in one call; the insertion side gives only its length and flags
        rel = np.empty((3, 2, n_frames, n))                        # (x, y, z) x (origin, insertion side)
        np.subtract(o, c, out=rel[:, 0])
        np.subtract(model.insertion_h.T[:, None, :], c, out=rel[:, 1])
        d = np.hypot(rel[0], rel[1])
        a = _arc(d, rel[2], np.ascontiguousarray(st.radius_all[:, 1:]))
        arc = a.arc
        lengths = (a.straight[0] + a.straight[1]) + (arc[0] + arc[1])
        if np.count_nonzero(a.inside) or np.count_nonzero(a.on_axis):
            both = a.flags
            flags |= both[0] | both[1]
        a_o = _Arc._make([v[0] for v in a])
        _, _, q_t, direction = _geometry(rel[0, 0], rel[1, 0], rel[2, 0], d[0], a_o)
        lines_cf = np.empty((3, n_frames, 2 * n))                  # the action points, then the directions
        np.add(q_t, c, out=lines_cf[:, :, :n])                     # humerus frame
        for i in range(3):
            lines_cf[i, :, :n] -= model.gh_h[i]                    # about the GH centre
        lines_cf[:, :, n:] = direction
        action_point, action_dir = lines_to_global(rotation, lines_cf)
        return PathResult(model=self.name, lengths=lengths, action_point=action_point, action_dir=action_dir,
                          points=np.empty((n_frames, n, 0, 3)), tori_h=tori_h, k_bulge=st.k_bulge, flags=flags)


class _Bulged(NamedTuple):
    """One block of frames up to its torus centres (before the bone-ellipse correction)."""

    o_all: np.ndarray       # (3, F + 1, n) origins in the humerus frame, the rest pose first
    radius_all: np.ndarray  # (2, F + 1, n) torus radius (twice: both sides), the model's at rest first
    k_bulge: np.ndarray     # (F, n) K of Eq. 7.13
    c: np.ndarray           # (3, F, n) torus centres after bulging, humerus frame


def _bulged(model: ShoulderModel, rotation: np.ndarray, options: TorusOptions) -> _Bulged:
    """Origins, radii and bulged torus centres of the frames ``rotation``.

    Component first ((3, F, n) or (F, n) per component), all operands of one numpy call of one
    shape where it matters: the arrays are small, so the cost is the number of numpy calls, and a
    broadcast or strided operand costs several.  The values are those of the vector (F, n, 3) form.
    """
    # (3, F + 1, n): rest, then frames, p_h = A^T p_g + gh_h as model.origin_rest_h and to_humerus (one
    # product per frame: one product for all frames rounds differently where the BLAS takes another kernel)
    o_all = np.ascontiguousarray((model.origin_g @ np.concatenate([A_REST[None], rotation])).transpose(2, 0, 1))
    for i in range(3):
        o_all[i] += model.gh_h[i]
    n_frames, n = len(rotation), o_all.shape[2]
    t = model.torus_h.T[:, None, :]                               # (3, 1, n)
    o_rel = o_all - t                                              # origins about the torus centres
    # |height| over the torus plane (all the radius rules and the lengths need), and the radius
    # (F + 1, n): the model's at rest (L_orig of Step III), the rule's at every frame
    lines = np.empty((2, 2, n_frames + 1, n))                      # (d, |py|) x (origin, insertion side)
    height = np.abs(o_rel[2], out=lines[1, 0])
    radius_all = np.empty((2, n_frames + 1, n))
    radius_all[0, 0] = model.torus_radius
    if options.torus_radius == "rest":
        radius_all[0, 1:] = model.torus_radius
    else:
        radius_all[0, 1:] = _rule_radius(model, height[1:], o_rel[2, 0], options.torus_radius)
    radius_all[1] = radius_all[0]                                 # both sides
    if not options.bulging:
        return _Bulged(o_all, radius_all, np.ones((n_frames, n)), np.broadcast_to(t, (3, n_frames, n)))
    # K = L_orig / L (Eq. 7.13).  The lengths depend on |py| alone (P's mirror image in the
    # torus plane has the same path), which spares the sign of Eq. 7.7
    i_rel = np.ascontiguousarray((model.insertion_h - model.torus_h).T)
    np.hypot(o_rel[0], o_rel[1], out=lines[0, 0])
    lines[0, 1] = np.hypot(i_rel[0], i_rel[1])                     # the same at every frame
    lines[1, 1] = np.abs(i_rel[2])
    a = _arc(lines[0], lines[1], radius_all, axis=False)
    arc = a.arc
    l_all = (a.straight[0] + a.straight[1]) + (arc[0] + arc[1])
    k_bulge = l_all[0] / l_all[1:]
    c = bulged_centres(model.torus_h, model.part_index, k_bulge, len(model.part_ids), component_first=True)
    return _Bulged(o_all, radius_all, k_bulge, c)


def torus_rest_lengths(model: ShoulderModel) -> np.ndarray:
    """Torus lengths (n,) at rest with the rest radius (L_orig of Step III, Section 7.2)."""
    return _torus_lengths(model.origin_rest_h, model.insertion_h, model.torus_h, model.torus_radius)
