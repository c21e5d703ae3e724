"""The ``via_point`` path model: straight segments origin -> torus centre -> insertion.

The torus centre is a via point fixed on the humerus (no bulging, no radius).
"""

from __future__ import annotations

import numpy as np

from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.paths.base import NoOptions, PathResult, attachments_h, humerus_result
from msk_pipeline.core.vectors import unit


class ViaPointPaths:
    """Origin -> torus centre -> insertion; the force acts at the via point, towards the origin."""

    name = "via_point"
    options = NoOptions

    def compute(self, model: ShoulderModel, rotation: np.ndarray, *, with_points: bool, arc_points: int,
                options: NoOptions) -> PathResult:
        origin_h, insertion_h = attachments_h(model, rotation)
        c = np.broadcast_to(model.torus_h, origin_h.shape)
        lengths = np.linalg.norm(origin_h - c, axis=-1) + np.linalg.norm(c - insertion_h, axis=-1)
        return humerus_result(self.name, model, rotation, lengths=lengths, point_h=c, dir_h=unit(origin_h - c),
                              points_h=np.stack([origin_h, c, insertion_h], axis=2) if with_points else None,
                              tori_h=np.array(c))
