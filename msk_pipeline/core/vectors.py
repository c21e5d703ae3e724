"""Small vector helpers over the last axis, shared by the path models and the wraps."""

from __future__ import annotations

import numpy as np


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis."""
    return np.sqrt((v * v).sum(axis=-1))


def unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    """``v`` scaled to unit length over the last axis; zero vectors stay zero.

    With ``fallback``, vectors shorter than 1e-15 are replaced by it.

    >>> unit(np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0]])).tolist()
    [[0.6, 0.0, 0.8], [0.0, 0.0, 0.0]]
    """
    n = norm(v)[..., None]
    out = v / np.where(n > 0, n, 1.0)
    if fallback is not None:
        out = np.where(n > 1e-15, out, fallback)
    return out


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross for many small vectors)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def perpendicular(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each ``v`` (deterministic)."""
    a = np.abs(v)
    e = np.zeros_like(v)
    idx = np.argmin(a, axis=-1)
    np.put_along_axis(e, idx[..., None], 1.0, axis=-1)
    return unit(cross(v, e))
