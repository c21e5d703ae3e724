"""Argument checks in the core raise InputError: the project's one-line error and a ValueError."""

from __future__ import annotations

import numpy as np
import pytest

from msk_pipeline.core.dynamics import required_moment
from msk_pipeline.core.forces import line_velocities, muscle_forces
from msk_pipeline.core.kinematics import elevation_axis
from msk_pipeline.errors import InputError, MskError


def test_core_argument_errors_are_value_errors(thesis_model):
    with pytest.raises(ValueError) as info:
        required_moment(np.eye(3)[None], np.zeros((2, 3)), np.zeros((1, 3)), thesis_model.segment,
                        thesis_model.gh_h)
    assert isinstance(info.value, InputError) and isinstance(info.value, MskError)
    assert "\n" not in str(info.value) and "kinematics" in str(info.value)
    t = np.array([0.0, 1.0])
    with pytest.raises(InputError, match="lengths_m"):
        muscle_forces(thesis_model, t, np.stack([np.eye(3)] * 2), np.zeros((2, 3)), np.zeros((2, 3)),
                      np.ones((2, 3)), np.zeros((2, 12, 3)))
    with pytest.raises(InputError, match="plane_deg"):
        elevation_axis("elevation")
    assert line_velocities(t, np.ones((2, 1))).shape == (2, 1)
