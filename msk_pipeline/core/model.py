"""The musculoskeletal model as arrays (SI units), independent of any file format.

Frames (docs/interpretation.md): global frame G with origin at the
gleno-humeral (GH) centre, X lateral, Y superior, Z posterior; humerus frame H
with origin at the humerus centre of gravity, X lateral, Y posterior, Z distal.
At rest the humerus orientation is ``A_REST`` (columns: H axes in G).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

#: Orientation of the humerus frame in the global frame at rest (columns = H axes in G):
#: H.x = G.x (lateral), H.y = G.z (posterior), H.z = -G.y (distal).  A rotation of +90 deg about X.
A_REST = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class HillParameters:
    """Per-line Hill parameters (arrays of shape (n_lines,)), Table 8.7 names, SI units."""

    f_max: np.ndarray      # N, the line's share of the part's F_max
    c_fast: np.ndarray
    l_fib: np.ndarray      # m
    c_mvl: np.ndarray
    c_pe: np.ndarray
    c_sh: np.ndarray
    l_ofib: np.ndarray     # m
    l_opt: np.ndarray      # m
    pe_max: np.ndarray


@dataclass(frozen=True)
class Segment:
    """Rigid upper-arm segment: mass and inertia about its centre of gravity (humerus frame)."""

    mass: float                # kg
    inertia_cog: np.ndarray    # (3, 3) kg m^2, humerus frame, about the COG


@dataclass(frozen=True)
class BoneEllipse:
    """Humerus section in the torus plane (humerus frame x, y), for Case A of Section 7.2."""

    center: np.ndarray   # (2,) m
    a: float             # m, semi-axis along humerus X
    b: float             # m, semi-axis along humerus Y


@dataclass(frozen=True)
class ShoulderModel:
    """Geometry and parameters of all lines of action (n lines, P parts).

    Nothing here is specific to the deltoid or to 12 lines.
    """

    line_ids: tuple[str, ...]
    part_ids: tuple[str, ...]          # one per part
    part_index: np.ndarray             # (n,) int, index into part_ids
    origin_g: np.ndarray               # (n, 3) m, origins in the global frame
    insertion_h: np.ndarray            # (n, 3) m, insertions in the humerus frame
    torus_h: np.ndarray                # (n, 3) m, original torus centres in the humerus frame
    torus_radius: np.ndarray           # (n,) m
    gh_h: np.ndarray                   # (3,) m, GH centre in the humerus frame
    pcsa: np.ndarray                   # (n,) m^2, the line's share of its part's PCSA
    hill: HillParameters
    segment: Segment
    bone_ellipse: BoneEllipse
    extras: dict = field(default_factory=dict)

    @property
    def n_lines(self) -> int:
        return len(self.line_ids)

    @property
    def line_parts(self) -> tuple[str, ...]:
        return tuple(self.part_ids[i] for i in self.part_index)

    def replace(self, **changes: Any) -> ShoulderModel:
        return replace(self, **changes)

    def to_humerus(self, points_g: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Global points (..., 3) to humerus-frame points, for orientations (F, 3, 3).

        Returns (F, ..., 3).  ``p_h = A^T p_g + gh_h`` (the GH centre is the global origin).
        """
        points_g = np.asarray(points_g)
        if points_g.ndim == 2:                       # (n, 3) @ (F, 3, 3) -> (F, n, 3)
            return points_g @ rotation + self.gh_h
        return np.einsum("fji,...j->f...i", rotation, points_g) + self.gh_h

    @property
    def origin_rest_h(self) -> np.ndarray:
        """Origins in the humerus frame at the rest pose, (n, 3) m."""
        return self.origin_g @ A_REST + self.gh_h
