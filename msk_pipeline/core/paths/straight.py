"""The ``straight`` path model: each line runs straight from its origin to its insertion."""

from __future__ import annotations

import numpy as np

from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.paths.base import NoOptions, PathResult, attachments_h, humerus_result
from msk_pipeline.core.vectors import unit


class StraightPaths:
    """Origin -> insertion; the force acts at the insertion, towards the origin."""

    name = "straight"
    options = NoOptions

    def compute(self, model: ShoulderModel, rotation: np.ndarray, *, with_points: bool, arc_points: int,
                options: NoOptions) -> PathResult:
        origin_h, insertion_h = attachments_h(model, rotation)
        n_frames, n = origin_h.shape[:2]
        return humerus_result(
            self.name, model, rotation, lengths=np.linalg.norm(origin_h - insertion_h, axis=-1),
            point_h=insertion_h, dir_h=unit(origin_h - insertion_h),
            points_h=np.stack([origin_h, insertion_h], axis=2) if with_points else None,
            tori_h=np.full((n_frames, n, 3), np.nan))
