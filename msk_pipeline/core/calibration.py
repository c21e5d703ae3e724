"""Fitting the vertical offset of the thesis's Table 8.2 origins (docs/interpretation.md).

Read literally, the origins of Table 8.2 lie at the height of the torus
centres.  One vertical offset ``dy`` (global Y, superior) of all origins is
fitted so that the mean rest length of each part (torus paths at rest)
matches Table 9.2 (197.6, 211.15, 221.2 mm) in the least-squares sense.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.paths import rest_lengths

#: Table 9.2, "presented study": mean rest length per part [m]
TABLE_9_2_MEAN_M = {"AC": 0.1976, "CL": 0.21115, "SC": 0.2212}
TABLE_9_2_SD_M = {"AC": 0.0269, "CL": 0.01855, "SC": 0.0001}


@dataclass(frozen=True)
class OffsetFit:
    offset_m: float
    part_means_m: dict
    residual_m: dict


def part_means(model: ShoulderModel, lengths: np.ndarray) -> dict:
    parts = np.array(model.line_parts)
    return {p: float(lengths[parts == p].mean()) for p in model.part_ids}


def with_origin_offset(model: ShoulderModel, dy_m: float) -> ShoulderModel:
    """The model with every origin raised by ``dy_m`` and its torus radius re-derived (Step II)."""
    moved = model.replace(origin_g=model.origin_g + np.array([0.0, dy_m, 0.0]))
    return moved.replace(torus_radius=np.abs(model.torus_h[:, 2] - moved.origin_rest_h[:, 2]))


def fit_origin_offset(model_literal: ShoulderModel, targets_m: dict[str, float] = TABLE_9_2_MEAN_M,
                      bounds_m: tuple[float, float] = (0.0, 0.1)) -> OffsetFit:
    """Least-squares vertical offset of all origins against the part means of Table 9.2.

    ``model_literal`` is the model with the literal Table 8.2 origins; the
    torus radius follows the offset (Step II: R = origin height above the torus plane).
    """
    parts = [p for p in model_literal.part_ids if p in targets_m]

    def cost(dy: float) -> float:
        m = with_origin_offset(model_literal, dy)
        means = part_means(m, rest_lengths(m))
        return sum((means[p] - targets_m[p]) ** 2 for p in parts)

    res = minimize_scalar(cost, bounds=bounds_m, method="bounded", options={"xatol": 1e-7})
    m = with_origin_offset(model_literal, float(res.x))
    means = part_means(m, rest_lengths(m))
    return OffsetFit(offset_m=float(res.x), part_means_m=means,
                     residual_m={p: means[p] - targets_m[p] for p in parts})
