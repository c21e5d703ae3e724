"""Torus geometry that follows the muscle: bulging and the bone-ellipse correction.

Thesis Section 7.2: the parameter ``K = L_orig / L`` (Eq. 7.13) of each line
moves its torus centre away from (``K > 1``, shortening) or towards
(``K < 1``) the midpoint of its part's torus centres in the torus plane
(Eqs. 7.14-7.17).  Case A (Eqs. 7.19-7.24) then shifts a part's whole group
of centres along the direction from the bone-section centre to the part's
midpoint until no centre lies inside the bone ellipse.  Vectorised over
frames; the loop runs over parts and correction passes only.
"""

from __future__ import annotations

import numpy as np

from msk_pipeline.core.model import BoneEllipse

MAX_CORRECTION_PASSES = 20


def part_midpoints(torus_h: np.ndarray, part_index: np.ndarray, n_parts: int) -> np.ndarray:
    """Midpoint ``M_b`` (Eq. 7.14) of each part's original torus centres, shape (P, 3)."""
    sums = np.zeros((n_parts, 3))
    np.add.at(sums, part_index, torus_h)
    counts = np.bincount(part_index, minlength=n_parts)[:, None]
    return sums / np.maximum(counts, 1)


def bulged_centres(torus_h: np.ndarray, part_index: np.ndarray, k: np.ndarray,
                   n_parts: int, *, component_first: bool = False) -> np.ndarray:
    """Torus centres after bulging (Eqs. 7.15-7.17), (F, n, 3); Z is unchanged.

    ``component_first``: the centres as (3, F, n) (the same values).

    >>> import numpy as np
    >>> t = np.array([[1.0, 0.0, 5.0], [-1.0, 0.0, 5.0]])
    >>> bulged_centres(t, np.array([0, 0]), np.array([[1.5, 1.5]]), 1)[0].tolist()
    [[1.5, 0.0, 5.0], [-1.5, 0.0, 5.0]]
    """
    v = torus_h - part_midpoints(torus_h, part_index, n_parts)[part_index]   # (n, 3)
    v[:, 2] = 0.0
    # component first: the per-line constants broadcast along the frames only (a trailing axis
    # of 3 would make numpy iterate in threes)
    centres = v.T[:, None, :] * (k - 1.0)
    centres += torus_h.T[:, None, :]
    return centres if component_first else np.moveaxis(centres, 0, -1)


def _level(x: np.ndarray, y: np.ndarray, ellipse: BoneEllipse) -> np.ndarray:
    dx = (x - ellipse.center[0]) / ellipse.a
    dy = (y - ellipse.center[1]) / ellipse.b
    return dx * dx + dy * dy - 1.0


def _inside(xy: np.ndarray, ellipse: BoneEllipse) -> np.ndarray:
    return _level(xy[..., 0], xy[..., 1], ellipse)


def any_inside_bone(x: np.ndarray, y: np.ndarray, ellipse: BoneEllipse) -> bool:
    """Whether any centre ``(x, y)`` (humerus frame) lies inside the bone ellipse (Eq. 7.20),
    i.e. whether :func:`bone_correction` moves anything."""
    return bool(np.count_nonzero(_level(x, y, ellipse) < -1e-12))


def bone_correction(centres: np.ndarray, part_index: np.ndarray, midpoints: np.ndarray,
                    ellipse: BoneEllipse) -> tuple[np.ndarray, np.ndarray]:
    """Case A of Section 7.2: move each part's group of centres out of the bone ellipse.

    ``centres`` (F, n, 3) in the humerus frame, ``midpoints`` (P, 3).  Returns the
    corrected centres and a (F, n) bool mask of the lines whose group moved.
    The ellipse test is Eq. 7.20, the farthest inside centre Eq. 7.21, the
    shift along ``u = M_b - C_b`` to the intersection closer to ``M_b``
    Eqs. 7.22-7.24; passes repeat until no centre is inside (Step 7).  When no
    centre is inside, ``centres`` itself is returned.
    """
    if not any_inside_bone(centres[..., 0], centres[..., 1], ellipse):
        return centres, np.zeros(centres.shape[:2], dtype=bool)
    out = centres.copy()
    moved = np.zeros(centres.shape[:2], dtype=bool)
    c = np.asarray(ellipse.center, dtype=float)
    for p in range(midpoints.shape[0]):
        cols = np.flatnonzero(part_index == p)
        if cols.size == 0:
            continue
        m_b = midpoints[p, :2]
        u = m_b - c
        norm = np.linalg.norm(u)
        u = u / norm if norm > 1e-12 else np.array([1.0, 0.0])
        for _ in range(MAX_CORRECTION_PASSES):
            xy = out[:, cols, :2]                                  # (F, m, 2)
            level = _inside(xy, ellipse)                          # (F, m)
            inside = level < -1e-12
            frames = np.flatnonzero(inside.any(axis=1))
            if frames.size == 0:
                break
            dist = np.linalg.norm(xy[frames] - m_b, axis=-1)
            dist = np.where(inside[frames], dist, -np.inf)
            far = np.argmax(dist, axis=1)
            t_f = xy[frames, far]                                  # (k, 2)
            # (t_f + u t - c) on the ellipse: quadratic in t
            w = (t_f - c) / [ellipse.a, ellipse.b]
            uu = u / [ellipse.a, ellipse.b]
            qa = uu @ uu
            qb = 2.0 * (w @ uu)
            qc = np.sum(w * w, axis=-1) - 1.0
            disc = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
            roots = np.stack([(-qb - disc) / (2 * qa), (-qb + disc) / (2 * qa)], axis=-1)
            pts = t_f[:, None, :] + roots[..., None] * u
            pick = np.argmin(np.linalg.norm(pts - m_b, axis=-1), axis=1)
            i_t = pts[np.arange(frames.size), pick]
            shift = i_t - t_f + u * (1e-9 * ellipse.a)
            out[frames[:, None], cols[None, :], :2] += shift[:, None, :]
            moved[frames[:, None], cols[None, :]] = True
    return out, moved
