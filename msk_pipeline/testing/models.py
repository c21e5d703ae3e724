"""Small synthetic models for examples and tests (not a subject of any study)."""

from __future__ import annotations

import numpy as np

from msk_pipeline.core.model import BoneEllipse, HillParameters, Segment, ShoulderModel


def two_line_model(n_lines: int = 2, seed: int = 0) -> ShoulderModel:
    """A deltoid-like model with ``n_lines`` lines around a humerus of 0.3 m.

    Origins above and around the GH centre, insertions on the lateral shaft,
    torus centres in the GH plane outside the humeral head.
    """
    rng = np.random.default_rng(seed)
    az = np.linspace(-1.2, 1.2, n_lines) + rng.normal(0, 0.02, n_lines)   # around +X (lateral)
    gh_h = np.array([0.0, 0.0, -0.135])
    origin_g = np.stack([0.03 * np.cos(az), 0.04 + 0.005 * rng.standard_normal(n_lines),
                         0.03 * np.sin(az)], axis=1)
    insertion_h = np.stack([np.full(n_lines, 0.012), -0.005 + 0.004 * rng.standard_normal(n_lines),
                            rng.uniform(-0.02, 0.02, n_lines)], axis=1)
    torus_h = np.stack([0.042 * np.cos(az), 0.042 * np.sin(az), np.full(n_lines, gh_h[2])], axis=1)
    radius = np.abs(origin_g[:, 1])
    part_index = (np.arange(n_lines) * 3 // max(n_lines, 1)).astype(int)
    ones = np.ones(n_lines)
    hill = HillParameters(f_max=1142.6 / 7 * ones, c_fast=0.467 * ones, l_fib=0.108 * ones,
                          c_mvl=1.4 * ones, c_pe=5.0 * ones, c_sh=0.4 * ones, l_ofib=0.151 * ones,
                          l_opt=0.165 * ones, pe_max=0.6 * ones)
    return ShoulderModel(
        line_ids=tuple(f"L{i + 1}" for i in range(n_lines)), part_ids=("A", "B", "C"),
        part_index=part_index, origin_g=origin_g, insertion_h=insertion_h, torus_h=torus_h,
        torus_radius=radius, gh_h=gh_h, pcsa=1e-4 * ones, hill=hill,
        segment=Segment(mass=3.0, inertia_cog=np.diag([0.025, 0.027, 0.005])),
        bone_ellipse=BoneEllipse(center=np.zeros(2), a=0.024, b=0.022))
