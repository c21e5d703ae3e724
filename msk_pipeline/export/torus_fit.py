"""The torus path as a polynomial of the exported joint's coordinates (OpenSim FunctionBasedPath).

The run's path model is sampled along the movement and in a box of +-``MARGIN_DEG`` around it
(:func:`fit_samples`); lengths and their gradients are fitted by :func:`fit_torus`
(:mod:`msk_pipeline.export.polyfit`).  No file access.
"""

from __future__ import annotations

import numpy as np

from msk_pipeline.config.load import Run
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.export.coordinates import humerus_rotation
from msk_pipeline.export.polyfit import PolynomialFit, fit_lengths

STAGE = "export-osim"
#: margin of the exported coordinate range (and of the torus fit) around the movement, deg
MARGIN_DEG = 2.0
#: samples of the torus fit: along the movement every FIT_STEP_DEG, each with a 3 x 3 x 3 box of +-MARGIN_DEG
FIT_STEP_DEG = 1.0
#: largest sum of the powers of the coordinates other than the movement's main one (see polyfit.fit_lengths)
OFF_ORDER = 2
#: polynomial orders tried for the torus function, lowest first; the first whose largest length error
#: over the samples is below FIT_TARGET_M is used, else the most accurate
FIT_ORDERS = (18, 22, 26, 30)
FIT_TARGET_M = 0.05e-3
#: weight of the gradient rows (1 rad counts as GRADIENT_WEIGHT m)
GRADIENT_WEIGHT = 0.1
FD_STEP_RAD = 1.0e-6


def lengths_function(run: Run, model: ShoulderModel, path_model: str):
    """L(q): the run's path lengths (S, n) at exported coordinates q (S, 3), rad."""
    from msk_pipeline.model.simulation import paths_of

    def lengths(q):
        return paths_of(run, model, humerus_rotation(q), path_model=path_model, with_points=False).lengths
    return lengths


def coordinate_gradients(lengths, q: np.ndarray, h: float = FD_STEP_RAD) -> np.ndarray:
    """dL/dq (S, n, 3) by central differences of ``lengths`` (a function of (S, 3) coordinates)."""
    return np.stack([(lengths(q + h * e) - lengths(q - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)


def fit_samples(q_move: np.ndarray, margin_rad: float, step_rad: float) -> np.ndarray:
    """Fit samples (S, 3): the movement resampled every ``step_rad`` (extended by ``margin_rad`` at both
    ends), each point with the 26 neighbours of a 3 x 3 x 3 box of +-``margin_rad``."""
    span = np.linalg.norm(np.diff(q_move, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(span)])
    n = max(int(np.ceil(s[-1] / step_rad)) + 1, 2)
    grid = np.linspace(0.0, s[-1], n)
    line = np.column_stack([np.interp(grid, s, q_move[:, k]) for k in range(3)]) if s[-1] > 0 else q_move[:1]
    # extend the ends by the margin along the movement
    if s[-1] > 0:
        d0 = (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
        d1 = (line[-1] - line[-2]) / np.linalg.norm(line[-1] - line[-2])
        ext = int(np.ceil(margin_rad / step_rad))
        pre = line[0] - d0 * step_rad * np.arange(ext, 0, -1)[:, None]
        post = line[-1] + d1 * step_rad * np.arange(1, ext + 1)[:, None]
        line = np.vstack([pre, line, post])
    stencil = np.stack(np.meshgrid(*([np.array([-1.0, 0.0, 1.0])] * 3), indexing="ij"), -1).reshape(-1, 3)
    return (line[:, None, :] + margin_rad * stencil[None]).reshape(-1, 3)


def fit_torus(lengths, q_move: np.ndarray, *, margin_deg: float = MARGIN_DEG, orders=FIT_ORDERS,
              target_m: float = FIT_TARGET_M) -> tuple[PolynomialFit, np.ndarray]:
    """The torus lengths as polynomials of the coordinates; returns the fit and its samples."""
    x = fit_samples(q_move, np.radians(margin_deg), np.radians(FIT_STEP_DEG))
    L = lengths(x)
    G = coordinate_gradients(lengths, x)
    main = int(np.argmax(np.ptp(q_move, axis=0)))
    best: PolynomialFit | None = None
    for order in orders:
        fit = fit_lengths(x, L, G, order, gradient_weight=GRADIENT_WEIGHT, main=main, off_order=OFF_ORDER)
        if best is None or fit.max_length_m.max() < best.max_length_m.max():
            best = fit
        if fit.max_length_m.max() <= target_m:
            best = fit
            break
    assert best is not None
    return best, x
