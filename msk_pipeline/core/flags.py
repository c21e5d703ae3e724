"""Flags of degenerate path geometry, one bit mask per line and frame, and their diagnostics.

Every path model sets the members of :class:`PathFlag` that apply to its lines
(``PathResult.flags``, ``paths.npz`` ``flags``).  The bit values are those of
the former per-module ``FLAG_*`` constants, so the artefacts are unchanged.

Each member has one ``kind`` (the ``kind`` column of ``diagnostics.csv``) and
one message.  Degenerate members are reported by :func:`flag_diagnostics`
(warnings; ``--strict`` makes them errors).  :attr:`PathFlag.LIFT_OFF` is
informational: an obstacle-set line whose straight line misses its obstacle
follows the straight line, which is the method working as designed, so it is
not reported unless asked for (``include=``).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from msk_pipeline.errors import Diagnostics, InputError


class PathFlag(enum.IntFlag):
    """Degenerate (or noteworthy) geometry of one line at one frame."""

    INSIDE_SPHERE = 1     # torus: the attachment lies inside the wrapping sphere
    ON_AXIS = 2           # torus: the attachment lies on the torus axis
    BONE_SHIFT = 4        # torus: the line's torus group was shifted out of the bone ellipse
    LIFT_OFF = 8          # obstacle set: the straight line misses the obstacle (informational)
    INSIDE_OBSTACLE = 16  # obstacle set: an attachment lies inside the obstacle
    WRONG_SIDE = 32       # obstacle set: fixed sense, the chord meets the obstacle on the other side
    AMBIGUOUS = 64        # obstacle set: wrapping plane or sense undefined, or competing geodesics
    NOT_CONVERGED = 128   # obstacle set: the ellipsoid geodesic did not reach its tolerance

    @property
    def kind(self) -> str:
        return _INFO[self].kind

    @property
    def message(self) -> str:
        return _INFO[self].message

    @property
    def degenerate(self) -> bool:
        return _INFO[self].degenerate


@dataclass(frozen=True)
class _Info:
    kind: str
    message: str
    degenerate: bool = True


_INFO = {
    PathFlag.INSIDE_SPHERE: _Info("attachment_inside_torus",
                                  "attachment inside its torus circle: wrapped on the circle through it"),
    PathFlag.ON_AXIS: _Info("attachment_on_torus_axis", "attachment on the torus axis: wrapping plane undefined"),
    PathFlag.BONE_SHIFT: _Info("torus_shifted_out_of_bone",
                               "torus centre inside the bone ellipse: its part's group of tori was shifted out "
                               "of the bone (Case A of Section 7.2)"),
    PathFlag.LIFT_OFF: _Info("obstacle_lift_off", "the straight line misses its obstacle: straight path",
                             degenerate=False),
    PathFlag.INSIDE_OBSTACLE: _Info("attachment_inside_obstacle",
                                    "attachment inside the obstacle: fell back to a straight line"),
    PathFlag.WRONG_SIDE: _Info("obstacle_wrong_side",
                               "the chord meets the cylinder on the side against the fixed sense: straight path"),
    PathFlag.AMBIGUOUS: _Info("obstacle_wrap_ambiguous",
                              "wrapping plane or sense undefined (chord through the obstacle's centre or axis, or "
                              "competing geodesics): the shortest candidate was taken"),
    PathFlag.NOT_CONVERGED: _Info("geodesic_not_converged",
                                  "the geodesic over the ellipsoid did not reach its tolerance"),
}

#: the members that :func:`flag_diagnostics` reports by default
DEGENERATE = PathFlag(sum(int(f) for f in PathFlag if f.degenerate))


def add_frame_range(diag: Diagnostics, kind: str, hit: np.ndarray, angles_deg: np.ndarray, movement: str,
                    template: str, line_id: str = "") -> None:
    """One diagnostic for the frames where ``hit`` (F,) is true; ``template`` may use {n}, {first}, {last}."""
    frames = np.flatnonzero(hit)
    first, last = float(angles_deg[frames[0]]), float(angles_deg[frames[-1]])
    diag.add(kind, template.format(n=frames.size, first=f"{first:g}", last=f"{last:g}"), movement=movement,
             line_id=line_id, n_frames=int(frames.size), first_angle_deg=first, last_angle_deg=last)


def flag_diagnostics(flags: np.ndarray, angles_deg: np.ndarray, line_ids: Sequence[str], movement: str, *,
                     include: PathFlag = DEGENERATE) -> Diagnostics:
    """One diagnostic per flag member in ``include`` and line that has it, with its frame range.

    ``flags`` (F, n) as in ``PathResult.flags``; ``angles_deg`` (F,); ``line_ids`` (n,).
    Members in bit order, lines in their order.

    >>> import numpy as np
    >>> flags = np.array([[0, 16], [0, 24]])
    >>> d = flag_diagnostics(flags, np.array([0.0, 1.0]), ["A", "B"], "abduction")
    >>> [(i["kind"], i["line_id"], i["n_frames"]) for i in d.items]
    [('attachment_inside_obstacle', 'B', 2)]
    >>> d.items[0]["message"]
    'B: attachment inside the obstacle: fell back to a straight line at 2 frame(s), 0-1 deg'
    """
    flags = np.asarray(flags)
    if flags.ndim != 2 or flags.shape[1] != len(line_ids) or flags.shape[0] != len(angles_deg):
        raise InputError(f"flags must have shape (frames, lines) = ({len(angles_deg)}, {len(line_ids)}), "
                         f"got {flags.shape}")
    diag = Diagnostics()
    for member in PathFlag:
        if not member & include:
            continue
        hit = (flags & member) != 0
        for j in np.flatnonzero(hit.any(axis=0)):
            add_frame_range(diag, member.kind, hit[:, j], angles_deg, movement,
                            f"{line_ids[int(j)]}: {member.message} at {{n}} frame(s), {{first}}-{{last}} deg",
                            line_ids[int(j)])
    return diag
