"""What every path model returns (:class:`PathResult`) and the protocol it implements (:class:`PathModel`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from msk_pipeline.core.model import ShoulderModel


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
    flags: np.ndarray           # (F, n) int bit mask of msk_pipeline.core.flags.PathFlag

    @property
    def arms(self) -> np.ndarray:
        """Moment about the GH centre per newton of tension, r x u, (F, n, 3) m."""
        return np.cross(self.action_point, self.action_dir)


@dataclass(frozen=True)
class NoOptions:
    """Options of a path model that has none."""


class PathModel(Protocol):
    """A path model: a name, the dataclass of its options and ``compute``.

    ``options`` is a frozen dataclass whose fields all have defaults; the
    facade :func:`msk_pipeline.core.paths.compute_paths` builds it from the
    keyword options that it names.  ``compute`` gets the humerus orientations
    ``rotation`` (F, 3, 3, float) and returns a :class:`PathResult` for every
    line of ``model``; with ``with_points=False`` it may leave ``points`` empty
    (F, n, 0, 3); ``arc_points`` is the number of points per wrapped arc in the
    polylines.  It is pure (no files) and sets the
    :class:`~msk_pipeline.core.flags.PathFlag` bits that apply.
    """

    @property
    def name(self) -> str: ...

    @property
    def options(self) -> type: ...

    def compute(self, model: ShoulderModel, rotation: np.ndarray, *, with_points: bool, arc_points: int,
                options: Any) -> PathResult: ...


def attachments_h(model: ShoulderModel, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origins (moved by ``rotation``) and insertions in the humerus frame, both (F, n, 3)."""
    origin_h = model.to_humerus(model.origin_g, rotation)
    return origin_h, np.broadcast_to(model.insertion_h, origin_h.shape)


def humerus_result(name: str, model: ShoulderModel, rotation: np.ndarray, *, lengths: np.ndarray,
                   point_h: np.ndarray, dir_h: np.ndarray, points_h: np.ndarray | None, tori_h: np.ndarray,
                   k_bulge: np.ndarray | None = None, flags: np.ndarray | None = None) -> PathResult:
    """A :class:`PathResult` from the line of action and polylines in the humerus frame.

    ``points_h`` None: no polylines (``points`` (F, n, 0, 3)).  ``k_bulge``
    defaults to ones, ``flags`` to zeros.
    """
    n_frames, n = lengths.shape
    if points_h is not None:
        points_g = (points_h - model.gh_h).reshape(n_frames, -1, 3) @ np.swapaxes(rotation, 1, 2)
        points_g = points_g.reshape(points_h.shape)
    else:
        points_g = np.empty((n_frames, n, 0, 3))
    lines = np.empty((3, n_frames, 2 * n))                         # the arms, then the directions
    np.subtract(point_h, model.gh_h, out=lines[:, :, :n].transpose(1, 2, 0))
    lines[:, :, n:].transpose(1, 2, 0)[...] = dir_h
    action_point, action_dir = lines_to_global(rotation, lines)
    return PathResult(model=name, lengths=lengths, action_point=action_point, action_dir=action_dir,
                      points=points_g, tori_h=tori_h,
                      k_bulge=np.ones((n_frames, n)) if k_bulge is None else k_bulge,
                      flags=np.zeros((n_frames, n), dtype=np.int64) if flags is None else flags)


def lines_to_global(rotation: np.ndarray, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The action points (about the GH centre) and directions (F, n, 3) in the global frame from
    ``lines`` (3, F, 2n), component first, the points then the directions, in the humerus frame,
    for the orientations ``rotation`` (F, 3, 3): ``v A^T`` per frame.

    Both halves go through one matrix product per frame, which gives the values of one product
    per half from contiguous (F, n, 3) arrays (the BLAS computes each element alone:
    tests/test_paths.py checks it), except with a single line, where numpy takes its vector
    route: there each half alone, as a contiguous array.
    """
    n = lines.shape[2] // 2
    rot_t = np.swapaxes(rotation, 1, 2)
    rows = lines.transpose(1, 2, 0)
    if n < 2:
        return np.ascontiguousarray(rows[:, :n]) @ rot_t, np.ascontiguousarray(rows[:, n:]) @ rot_t
    both = rows @ rot_t
    return both[:, :n], both[:, n:]
