"""Physiological cross-section area of a muscle part and its number of lines (Eq. 7.12, Table 8.1).

Non-pennate form of Eq. 7.12: ``PCSA = m / (rho L) = V / L`` with V the volume of
the cleaned muscle envelope and L its gross length.  L is measured along the
muscle's mid-line: from the centroid of the origin area through the centroid of
the part's cross-section in the horizontal plane through the GH centre (where
the torus centres lie, Section 7.2 Step I) to the centroid of the insertion
area.  For a straight muscle this is the origin-insertion distance; for the
deltoid, which wraps over the humeral head, the straight chord would cut
through the head and underestimate L.  One line per ``1 / lines_per_cm2`` cm2
(thesis: 1 cm2 per line), rounded half up, at least one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msk_pipeline.errors import MskError


@dataclass(frozen=True)
class PartPcsa:
    """PCSA result of one part (units in the names)."""

    part: str
    volume_cm3: float
    length_mm: float
    pcsa_cm2: float
    n_lines: int


def midline_length_mm(origin_mm, insertion_mm, via_mm=None) -> float:
    """Length of the polyline origin -> (via) -> insertion (mm).

    >>> midline_length_mm([0, 0, 0], [0, 0, 10], via_mm=[0, 5, 5]) == 2 * 50 ** 0.5
    True
    """
    pts = [np.asarray(origin_mm, float)]
    if via_mm is not None:
        pts.append(np.asarray(via_mm, float))
    pts.append(np.asarray(insertion_mm, float))
    return float(sum(np.linalg.norm(b - a) for a, b in zip(pts, pts[1:], strict=False)))


def lines_from_pcsa(pcsa_cm2: float, *, lines_per_cm2: float = 1.0) -> int:
    """Number of lines for a PCSA: ``round(pcsa * lines_per_cm2)`` half up, at least 1.

    >>> [lines_from_pcsa(x) for x in (6.78, 2.72, 1.85, 0.2, 2.5)]   # Table 8.1, then edge cases
    [7, 3, 2, 1, 3]
    """
    if not (math.isfinite(pcsa_cm2) and pcsa_cm2 > 0):
        raise MskError(f"PCSA {pcsa_cm2} cm2 is not a positive number")
    return max(1, int(math.floor(pcsa_cm2 * lines_per_cm2 + 0.5)))


def part_pcsa(part: str, *, volume_mm3: float, length_mm: float, lines_per_cm2: float = 1.0,
              n_lines: int | None = None, pcsa_for_lines_cm2: float | None = None) -> PartPcsa:
    """PCSA = V / L of a part and its number of lines.

    ``n_lines`` (the subject's explicit count) wins; otherwise the lines follow
    ``pcsa_for_lines_cm2`` (the subject's ``pcsa_cm2``) if given, else the
    measured PCSA.

    >>> r = part_pcsa("AC", volume_mm3=67800.0, length_mm=100.0)
    >>> r.pcsa_cm2, r.n_lines
    (6.78, 7)
    """
    if not (math.isfinite(volume_mm3) and volume_mm3 > 0):
        raise MskError(f"muscle part {part}: volume {volume_mm3:.6g} mm3 is not positive "
                       "(is the mesh closed and outward-facing?)")
    if not (math.isfinite(length_mm) and length_mm > 0):
        raise MskError(f"muscle part {part}: length {length_mm:.6g} mm is not positive")
    pcsa = volume_mm3 / length_mm / 100.0
    if n_lines is not None:
        if n_lines < 1:
            raise MskError(f"muscle part {part}: n_lines {n_lines}; a part needs at least one line")
        n = int(n_lines)
    else:
        n = lines_from_pcsa(pcsa if pcsa_for_lines_cm2 is None else pcsa_for_lines_cm2,
                            lines_per_cm2=lines_per_cm2)
    return PartPcsa(part=part, volume_cm3=volume_mm3 / 1000.0, length_mm=float(length_mm),
                    pcsa_cm2=float(pcsa), n_lines=n)
