"""Muscle paths of all lines over all frames: the path models and their registry.

Each path model is one module here with one object implementing
:class:`~msk_pipeline.core.paths.base.PathModel` (a ``name``, the dataclass of
its ``options`` and ``compute``), registered in :data:`PATH_MODELS`:

* ``torus`` (:mod:`.torus`): the torus-obstacle method (Eq. 7.11) with optional
  bulging and bone-ellipse correction (Section 7.2);
* ``via_point`` (:mod:`.via_point`): straight segments origin -> torus centre ->
  insertion, the centre fixed on the humerus (no bulging);
* ``straight`` (:mod:`.straight`): origin -> insertion;
* ``obstacle_set`` (:mod:`.obstacle_set`): the obstacle-set method of Garner and
  Pandy (2000), obstacles fixed to the humerus.

Each returns a :class:`PathResult` with the lengths and the line of action on
the humerus: the point where the line leaves the humerus-fixed part of its path
and the unit direction of the force on the humerus (towards the origin).
:func:`compute_paths` is the one entry point.  A new path model is a module
with its class and one line in the registration below (or a call of
:func:`register`); the config (``paths.model``) and the validation's list of
other path models read :func:`path_model_names`.
"""

from __future__ import annotations

import functools
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.core.paths.base import NoOptions, PathModel, PathResult
from msk_pipeline.core.paths.obstacle_set import ObstacleSetPaths
from msk_pipeline.core.paths.straight import StraightPaths
from msk_pipeline.core.paths.torus import (
    TORUS_RADIUS_RULES,
    TorusPaths,
    _torus_lengths,
    _torus_sides,
    pose_radius,
    radius_rule,
    torus_rest_lengths,
)
from msk_pipeline.core.paths.via_point import ViaPointPaths
from msk_pipeline.errors import InputError

__all__ = ["PATH_MODELS", "TORUS_RADIUS_RULES", "NoOptions", "PathModel", "PathResult", "_torus_lengths",
           "_torus_sides", "compute_paths", "path_model_names", "pose_radius", "radius_rule", "register",
           "rest_lengths"]

#: The registered path models by name, in registration order.
PATH_MODELS: dict[str, PathModel] = {}


def register(path_model: PathModel) -> PathModel:
    """Add ``path_model`` to :data:`PATH_MODELS` under its ``name``; returns it.

    Its ``options`` must be a dataclass whose fields all have defaults.
    """
    name = getattr(path_model, "name", None)
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError(f"a path model needs a name that is an identifier, got {name!r}")
    if name in PATH_MODELS:
        raise InputError(f"path model {name!r} is already registered")
    options = getattr(path_model, "options", None)
    if not (isinstance(options, type) and is_dataclass(options)):
        raise InputError(f"path model {name!r}: options must be a dataclass, got {options!r}")
    try:
        options()
    except TypeError as exc:
        raise InputError(f"path model {name!r}: every option needs a default ({exc})") from None
    PATH_MODELS[name] = path_model
    return path_model


for _path_model in (TorusPaths(), ViaPointPaths(), StraightPaths(), ObstacleSetPaths()):
    register(_path_model)


def path_model_names() -> tuple[str, ...]:
    """Names of the registered path models, in registration order.

    >>> path_model_names()[:4]
    ('torus', 'via_point', 'straight', 'obstacle_set')
    """
    return tuple(PATH_MODELS)


def _options(path_model: PathModel, options: dict[str, Any]) -> Any:
    """The options dataclass of ``path_model`` from keyword ``options``.

    Options of the other registered models are ignored (callers pass one set of
    options whatever the model); names no registered model knows are refused.
    """
    own = _option_names(path_model.options)
    if not own.issuperset(options):
        known = frozenset().union(*(_option_names(m.options) for m in PATH_MODELS.values()))
        unknown = sorted(set(options) - known)
        if unknown:
            raise InputError(f"unknown path option(s) {', '.join(unknown)}; "
                             f"expected some of {', '.join(sorted(known))}")
    return path_model.options(**{k: v for k, v in options.items() if k in own})


@functools.cache
def _option_names(options: type) -> frozenset[str]:
    return frozenset(f.name for f in fields(options))


def compute_paths(model: ShoulderModel, rotation: np.ndarray, *, path_model: str = "torus", arc_points: int = 8,
                  with_points: bool = True, **options: Any) -> PathResult:
    """Paths for humerus orientations ``rotation`` (F, 3, 3) with the registered ``path_model``.

    ``options`` are the fields of the model's options dataclass: ``torus``
    ``bulging=True``, ``bone_correction_on=True``, ``torus_radius="smooth"``
    (a rule of :func:`radius_rule`: ``"smooth"``, ``"current"`` or ``"rest"``;
    see docs/interpretation.md); ``obstacle_set`` ``obstacles=None`` (one sphere on
    the humeral head), ``nodes=25``.  Options of the other models are ignored.
    ``with_points=False`` lets a model skip the polylines (``points`` is then
    empty), which the hot paths (moment-arm perturbations, sensitivity) do not need.

    >>> from msk_pipeline.core.model import A_REST
    >>> from msk_pipeline.testing.models import two_line_model
    >>> r = compute_paths(two_line_model(), A_REST[None], path_model="straight")
    >>> r.lengths.shape
    (1, 2)
    """
    impl = PATH_MODELS.get(path_model)
    if impl is None:
        raise InputError(f"unknown path model {path_model!r}; expected one of {path_model_names()}")
    rotation = np.asarray(rotation, dtype=float)
    return impl.compute(model, rotation, with_points=with_points, arc_points=arc_points,
                        options=_options(impl, options))


def rest_lengths(model: ShoulderModel, path_model: str = "torus") -> np.ndarray:
    """Lengths (n,) at the rest position (L_orig of Step III, Section 7.2)."""
    if path_model == "torus":
        return torus_rest_lengths(model)
    return compute_paths(model, A_REST[None], path_model=path_model, bulging=False,
                         with_points=False).lengths[0]
