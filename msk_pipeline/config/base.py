"""Shared pieces of the config models."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict


class Model(BaseModel):
    """Base of every config model: unknown keys are refused, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)

    def get_params(self) -> dict:
        """All parameters as a nested dict (scikit-learn style)."""
        return self.model_dump()

    def set_params(self, **changes):
        """A copy with dotted-path parameters changed and re-validated.

        >>> from msk_pipeline.config.run import MovementConfig
        >>> MovementConfig(kind="abduction").set_params(stop_deg=60.0).stop_deg
        60.0
        """
        data = self.model_dump()
        for path, value in changes.items():
            node = data
            keys = path.split(".")
            for key in keys[:-1]:
                node = node[int(key)] if isinstance(node, list) else node[key]
            last = keys[-1]
            if isinstance(node, list):
                node[int(last)] = value
            else:
                node[last] = value
        return type(self).model_validate(data)


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError("must be a finite number")
    return v


def _finite_vec(v: tuple) -> tuple:
    for x in v:
        _finite(x)
    return v


Finite = Annotated[float, AfterValidator(_finite)]
Vec3 = Annotated[tuple[float, float, float], AfterValidator(_finite_vec)]
Vec2 = Annotated[tuple[float, float], AfterValidator(_finite_vec)]
