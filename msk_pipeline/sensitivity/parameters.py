"""Perturbing config-level inputs: every value a run config or subject file sets can be swept.

A study input is a :class:`Variable`: a name, the concrete :class:`Target`
values it moves (found by expanding the dotted patterns of the
``sensitivity`` section) and how a sample value ``x`` moves them
(``relative_pct``: ``baseline * (1 + x / 100)``; ``absolute``: ``x``).
:class:`Perturbation` turns a sample vector into a perturbed, re-validated
:class:`~msk_pipeline.config.load.Run`; :class:`ModelFunction` evaluates it and
summarises the line forces (peak and mean over frames, per line and per part).

Pattern syntax (see :mod:`msk_pipeline.config.sensitivity`)::

    subject.muscles.*.parts.*.lines.*.insertion_mm.2   every insertion's z
    subject.muscles.*.parts.AC.pcsa_cm2                the part with id AC
    run.dynamics.cost_exponent

>>> data = {"parts": [{"id": "AC", "x": [1.0, 2.0]}, {"id": "CL", "x": [3.0, 4.0]}]}
>>> expand_pattern(data, "parts.*.x.1")
[('parts', 0, 'x', 1), ('parts', 1, 'x', 1)]
>>> expand_pattern(data, "parts.CL.x.0")
[('parts', 1, 'x', 0)]
>>> set_path(data, ('parts', 1, 'x', 0), 9.0)["parts"][1]["x"], data["parts"][1]["x"]
([9.0, 4.0], [3.0, 4.0])
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from msk_pipeline.config.load import Run, format_validation_error
from msk_pipeline.config.run import RunConfig
from msk_pipeline.config.subject import SubjectConfig
from msk_pipeline.errors import ConfigError, MskError

Key = str | int
#: one sample: a value per variable
Sample = Sequence[float] | np.ndarray
#: forces stored per evaluation, in this order along the first output axis
FORCES = ("total", "active")
#: summaries stored per evaluation, in this order along the second output axis
SUMMARIES = ("peak", "mean")


# -- paths into nested dicts / lists ----------------------------------------------------------
def expand_pattern(data: Any, pattern: str) -> list[tuple[Key, ...]]:
    """Concrete key paths in ``data`` matching a dotted ``pattern`` (``*``, list index or id/name)."""
    out: list[tuple[Key, ...]] = []

    def walk(node, keys: list[str], path: tuple[Key, ...]):
        if not keys:
            out.append(path)
            return
        key, rest = keys[0], keys[1:]
        if isinstance(node, dict):
            if key == "*":
                for k in node:
                    walk(node[k], rest, path + (k,))
            elif key in node:
                walk(node[key], rest, path + (key,))
        elif isinstance(node, (list, tuple)):
            idx: Sequence[int]
            if key == "*":
                idx = range(len(node))
            elif key.lstrip("-").isdigit():
                i = int(key)
                idx = [i] if 0 <= i < len(node) else []
            else:
                idx = [i for i, el in enumerate(node)
                       if isinstance(el, dict) and key in (el.get("id"), el.get("name"))]
            for i in idx:
                walk(node[i], rest, path + (i,))

    walk(data, pattern.split("."), ())
    return out


def get_path(data: Any, path: Sequence[Key]) -> Any:
    for k in path:
        data = data[k]
    return data


def set_path(data: Any, path: Sequence[Key], value: Any) -> Any:
    """A copy of ``data`` with ``path`` set to ``value`` (copies only along the path)."""
    if not path:
        return value
    k, rest = path[0], path[1:]
    new: Any = list(data) if isinstance(data, (list, tuple)) else dict(data)
    new[k] = set_path(data[k], rest, value)
    return new


def dotted(root: str, path: Sequence[Key]) -> str:
    return ".".join([root, *map(str, path)])


# -- targets and variables --------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    """One concrete value of the run config (``root='run'``) or subject (``root='subject'``)."""

    root: str
    path: tuple[Key, ...]
    baseline: float            # the value in the base run (derived when the file leaves it empty)
    derived: bool = False      # the file leaves it empty; the model derives it (mass, torus radius)
    integer: bool = False

    @property
    def name(self) -> str:
        return dotted(self.root, self.path)


@dataclass(frozen=True)
class Variable:
    """A study input: its targets move together by one sample value."""

    name: str
    targets: tuple[Target, ...]
    mode: str = "relative_pct"          # or "absolute"

    def values(self, x: float) -> list[float]:
        """Target values for sample value ``x``."""
        if self.mode == "absolute":
            return [float(x)] * len(self.targets)
        return [t.baseline * (1.0 + float(x) / 100.0) for t in self.targets]


def _dumps(run: Run) -> dict[str, dict]:
    return {"run": run.config.model_dump(), "subject": run.subject.model_dump()}


def derived_values(run: Run, *, mass: bool = True, radii: bool = True) -> dict[str, float]:
    """Values the model derives when the subject leaves them empty, by dotted target name.

    ``subject.segment.mass_kg`` (mass of the nested cylinders, Eq. 5.33) and each
    line's ``torus_radius_mm`` (Step II of Section 7.2, subjects given as tables);
    ``mass`` / ``radii`` false skip what is not needed (building the model costs time).
    """
    from msk_pipeline.model.build import model_from_tables, segment_of

    subject = run.subject
    out: dict[str, float] = {}
    mass = mass and subject.segment.mass_kg is None
    radii = radii and all(p.lines is not None for p in subject.parts) and any(
        line.torus_radius_mm is None for p in subject.parts for line in p.lines or [])
    model = model_from_tables(subject) if radii else None
    if mass:
        seg = model.segment if model is not None else segment_of(subject)[0]
        out["subject.segment.mass_kg"] = float(seg.mass)
    if model is not None:                  # radii to derive
        radius_mm = dict(zip(model.line_ids, np.asarray(model.torus_radius) * 1e3, strict=True))
        for m_i, muscle in enumerate(subject.muscles):
            for p_i, part in enumerate(muscle.parts):
                for l_i, line in enumerate(part.lines or []):
                    if line.torus_radius_mm is None:
                        key = dotted("subject", ("muscles", m_i, "parts", p_i, "lines", l_i, "torus_radius_mm"))
                        out[key] = float(radius_mm[line.id])
    return out


def resolve_targets(run: Run, patterns: Sequence[str], *, field: str,
                    derived: dict[str, float] | None = None) -> tuple[Target, ...]:
    """Expand target patterns against ``run``; a :class:`ConfigError` names the pattern that fails."""
    dumps = _dumps(run)
    if derived is None:
        derived = derived_values(run)
    found: dict[str, Target] = {}
    for j, pattern in enumerate(patterns):
        root, _, rest = pattern.partition(".")
        where = f"{field}.targets.{j}"
        paths = expand_pattern(dumps[root], rest)
        hits = 0
        for path in paths:
            value = get_path(dumps[root], path)
            name = dotted(root, path)
            if value is None:
                if name not in derived:
                    continue
                target = Target(root, path, derived[name], derived=True)
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            else:
                target = Target(root, path, float(value), integer=isinstance(value, int))
            hits += 1
            found.setdefault(name, target)
        if hits == 0:
            raise ConfigError(f"target {pattern!r} matches no numeric value of the "
                              f"{'run config' if root == 'run' else 'subject'}", file=str(run.config_path),
                              field=where)
    return tuple(found[k] for k in sorted(found, key=lambda n: _sort_key(n)))


def _sort_key(name: str):
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in name.split("."))


def _validate(model_type, data: dict, label: str, run: Run):
    try:
        return model_type.model_validate(data)
    except ValidationError as exc:
        fld, message = format_validation_error(exc, model_type)
        path = run.config_path if label == "run" else run.subject_path
        raise ConfigError(f"perturbed value is invalid: {message}", file=str(path), field=fld) from None


@dataclass(frozen=True)
class Perturbation:
    """Map a sample vector (one value per variable) to a perturbed, validated run.

    A relative change of a *derived* target (mass, Step-II torus radius) scales the
    value derived from the otherwise perturbed inputs, so the radius still follows a
    moved torus and the mass still follows resized cylinders.  A zero relative change
    leaves the target as it is in the files.
    """

    base: Run
    variables: tuple[Variable, ...]
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    def assignments(self, sample: Sample) -> list[tuple[Target, float, float]]:
        """(target, value, relative change %) for every target moved by ``sample``."""
        x = np.asarray(sample, dtype=float)
        if x.shape != (len(self.variables),):
            raise MskError(f"expected {len(self.variables)} sample values, got shape {x.shape}")
        out = []
        for var, xi in zip(self.variables, x, strict=True):
            if var.mode == "relative_pct" and xi == 0.0:
                continue
            for t, v in zip(var.targets, var.values(xi), strict=True):
                out.append((t, v, float(xi) if var.mode == "relative_pct" else np.nan))
        return out

    def __call__(self, x: Sample) -> Run:
        todo = self.assignments(x)
        if not todo:
            return self.base
        try:
            return self._revalidated(todo)
        except Exception:   # noqa: BLE001 - the whole-file validation names the file and field of the error
            return self._from_dumps(todo)

    def _from_dumps(self, todo: list[tuple[Target, float, float]]) -> Run:
        """The perturbed run validated from whole dumps of the config and subject."""
        dumps = _dumps(self.base)
        later = []
        for t, value, pct in todo:
            if t.derived and not np.isnan(pct):
                later.append((t, pct))
                continue
            dumps[t.root] = set_path(dumps[t.root], t.path, _typed(t, value))
        run = self._validated(dumps)
        if later:
            now = derived_values(run, mass=any("mass_kg" in t.path for t, _ in later),
                                 radii=any("torus_radius_mm" in t.path for t, _ in later))
            dumps = _dumps(run)
            for t, pct in later:
                value = now.get(t.name, t.baseline) * (1.0 + pct / 100.0)
                dumps[t.root] = set_path(dumps[t.root], t.path, _typed(t, value))
            run = self._validated(dumps)
        return run

    def _revalidated(self, todo: list[tuple[Target, float, float]]) -> Run:
        """The same run as :meth:`_from_dumps`, validating only the models along the changed paths.

        The derived values (a relative change of a mass or Step-II radius) are read from the
        subject with the other changes made but not yet validated; then every change is made
        at once and validated: a config model whose values do not change is the base's own
        (already validated) instance, which pydantic keeps, and every model on a changed path
        runs its validators on its new values.  The result equals the whole-file validation's
        (tests/test_sensitivity_parameters.py); any error falls back to :meth:`_from_dumps`,
        which names the file and field.  Models met again with the same changes (a Saltelli
        design repeats each value many times) come from a cache.
        """
        now: dict[str, list] = {}
        later = []
        for t, value, pct in todo:
            if t.derived and not np.isnan(pct):
                later.append((t, pct))
            else:
                now.setdefault(t.root, []).append((t.path, _typed(t, value)))
        if later:
            draft = _changed(self.base.subject, now.get("subject", []), None)
            derived = derived_values(self.base.with_config(self.base.config, draft),
                                     mass=any("mass_kg" in t.path for t, _ in later),
                                     radii=any("torus_radius_mm" in t.path for t, _ in later))
            for t, pct in later:
                now.setdefault(t.root, []).append(
                    (t.path, _typed(t, derived.get(t.name, t.baseline) * (1.0 + pct / 100.0))))
        config = _changed(self.base.config, now.get("run", []), self._cache)
        subject = _changed(self.base.subject, now.get("subject", []), self._cache)
        return self.base.with_config(config, subject)

    def _validated(self, dumps: dict) -> Run:
        config = _validate(RunConfig, dumps["run"], "run", self.base)
        subject = _validate(SubjectConfig, dumps["subject"], "subject", self.base)
        return self.base.with_config(config, subject)


#: models kept by :meth:`Perturbation._revalidated` (the cache is cleared when it is full)
CACHE_SIZE = 20000


def _changed(obj: Any, changes: list[tuple[tuple[Key, ...], Any]], cache: dict | None) -> Any:
    """``obj`` (a config model, list, tuple or value) with the values at ``changes`` replaced.

    Models on the changed paths are validated again (pydantic keeps the unchanged child
    instances as they are); ``cache`` None: built without validation (a draft).  Changed
    models are cached by the object they came from and their changes.
    """
    if not changes:
        return obj
    if not changes[-1][0]:
        return changes[-1][1]
    is_model = isinstance(obj, BaseModel)
    key = (id(obj), tuple(changes))
    if is_model and cache is not None:
        hit = cache.get(key)
        if hit is not None and hit[0] is obj:
            return hit[1]
    groups: dict[Key, list] = {}
    for path, value in changes:
        groups.setdefault(path[0], []).append((path[1:], value))
    new: Any
    if is_model:
        data = dict(obj)
        for k, sub in groups.items():
            data[str(k)] = _changed(data[str(k)], sub, cache)
        new = type(obj).model_validate(data) if cache is not None else type(obj).model_construct(**data)
    elif isinstance(obj, (list, tuple, dict)):
        items = dict(obj) if isinstance(obj, dict) else list(obj)
        for k, sub in groups.items():
            items[k] = _changed(obj[k], sub, cache)          # type: ignore[index]
        new = tuple(items) if isinstance(obj, tuple) else items
    else:
        raise MskError(f"cannot set {list(groups)} in a value of type {type(obj).__name__}")
    if is_model and cache is not None:
        if len(cache) >= CACHE_SIZE:
            cache.clear()
        cache[key] = (obj, new)
    return new


def _typed(t: Target, value: float):
    return int(round(value)) if t.integer else float(value)


def with_movement(run: Run, kind: str | None) -> Run:
    """The run with ``movement.kind`` replaced (``None``: unchanged)."""
    if kind is None or kind == run.config.movement.kind:
        return run
    return run.with_config(run.config.set_params(**{"movement.kind": kind, "movement.plane_deg": None}))


# -- the function a study evaluates ----------------------------------------------------------
def force_summaries(forces: np.ndarray, part_index: np.ndarray, n_parts: int) -> np.ndarray:
    """Peak and mean over frames of each line's force and each part's total force.

    ``forces`` is (F, n) in N; returns (2, n + n_parts): row 0 the peak, row 1 the mean
    (or (B, F, n) -> (B, 2, n + n_parts): the same for each of B evaluations, bit for bit).

    >>> f = np.array([[1.0, 2.0, 0.0], [3.0, 0.0, 1.0]])
    >>> force_summaries(f, np.array([0, 0, 1]), 2).tolist()
    [[3.0, 2.0, 1.0, 3.0, 1.0], [2.0, 1.0, 0.5, 3.0, 0.5]]
    """
    f = np.asarray(forces, dtype=float)
    onehot = np.zeros((f.shape[-1], n_parts))
    onehot[np.arange(f.shape[-1]), part_index] = 1.0
    parts = f @ onehot
    both = np.concatenate([f, parts], axis=-1)
    return np.stack([both.max(axis=-2), both.mean(axis=-2)], axis=-2)


def forces_of(result, kind: str = "total") -> np.ndarray:
    """Line forces (F, n) in N of a simulation result.

    ``total``: ``result.forces.total_n`` (or ``result.forces`` when it is an array);
    ``active``: ``result.forces.active_n`` (or ``result.active``).
    """
    f = result.forces
    if kind == "total":
        return np.asarray(getattr(f, "total_n", f), dtype=float)
    if hasattr(f, "active_n"):
        return np.asarray(f.active_n, dtype=float)
    if hasattr(result, "active"):
        return np.asarray(result.active, dtype=float)
    raise MskError("the evaluation result has no active forces (.forces.active_n or .active)")


def default_evaluator(run: Run):
    """The project's evaluation: build the model of ``run`` and simulate its movement."""
    from msk_pipeline.model import build_model, simulate_model

    return simulate_model(run, build_model(run), with_points=False)


def line_layout(run: Run) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
    """(line ids, part ids, part index of each line) of a subject given as tables."""
    parts = run.subject.parts
    if not all(p.lines is not None for p in parts):
        from msk_pipeline.model.build import build_model

        model = build_model(run)
        return tuple(model.line_ids), tuple(model.part_ids), np.asarray(model.part_index, dtype=int)
    ids, idx = [], []
    for i, p in enumerate(parts):
        for line in p.lines or []:
            ids.append(line.id)
            idx.append(i)
    return tuple(ids), tuple(p.id for p in parts), np.asarray(idx, dtype=int)


@dataclass(frozen=True)
class ModelFunction:
    """``x -> (2, 2, n_lines + n_parts)`` force summaries of the perturbed model (picklable).

    Axis 0: total and active force (:data:`FORCES`); axis 1: peak and mean over the
    frames (:data:`SUMMARIES`); axis 2: lines, then parts (sum of the part's lines).
    """

    perturbation: Perturbation
    line_ids: tuple[str, ...]
    part_ids: tuple[str, ...]
    part_index: np.ndarray
    evaluator: Callable[[Run], Any] = field(default=default_evaluator)
    #: the array route of the perturbation (:mod:`msk_pipeline.sensitivity.arrays`; None: configs only)
    arrays: Any = None

    @property
    def output_names(self) -> list[str]:
        return list(self.line_ids) + list(self.part_ids)

    @property
    def output_shape(self) -> tuple[int, int, int]:
        return (len(FORCES), len(SUMMARIES), len(self.line_ids) + len(self.part_ids))

    def __call__(self, x: Sample) -> np.ndarray:
        run = self.perturbation(x)
        result = self.evaluator(run)
        ids = tuple(getattr(result, "line_ids", self.line_ids))
        return self._summaries(ids, *(forces_of(result, kind) for kind in FORCES))

    def _summaries(self, ids: tuple[str, ...], *forces: np.ndarray) -> np.ndarray:
        """The output of one evaluation from its forces (F, n) of each kind of :data:`FORCES` (or of B
        evaluations from (B, F, n) forces: (B, ...), each as it would be alone)."""
        out = []
        for kind, f in zip(FORCES, forces, strict=True):
            if ids != self.line_ids or f.ndim not in (2, 3) or f.shape[-1] != len(self.line_ids):
                raise MskError(f"evaluation returned lines {ids} / {kind} forces {f.shape}, expected "
                               f"{len(self.line_ids)} lines {self.line_ids}")
            if not np.all(np.isfinite(f)):
                raise MskError(f"evaluation returned non-finite {kind} forces")
            out.append(force_summaries(f, self.part_index, len(self.part_ids)))
        return np.stack(out, axis=-3)

    def evaluate_batch(self, X: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """Outputs of every row of ``X`` (NaN where it failed) and the error of each ('' if none).

        Equal to calling the function row by row (tests/test_batch.py, test_sensitivity_arrays.py):
        the perturbed models (built as arrays where :attr:`arrays` maps the variables) of the rows
        whose run options are the same but for the cost exponent and the duration (and batchable)
        are simulated together by :func:`msk_pipeline.sensitivity.batch.simulate_forces_batch`;
        any other row, and every row of a batch that fails as a whole, is evaluated on its own
        (config route) so that its own error is recorded.
        """
        from msk_pipeline.sensitivity.batch import batch_key, simulate_forces_batch
        from msk_pipeline.sensitivity.execution import one_line

        X = np.asarray(X, dtype=float)
        y = np.full((len(X), *self.output_shape), np.nan)
        built, alone, errors = self._models(X)
        groups: dict[tuple, list[tuple[int, Run, Any]]] = {}
        configs: list[RunConfig] = []
        seen: dict[int, int] = {}                # id of a row's config -> its index in configs
        for i, run, model in sorted(built, key=lambda r: r[0]):
            c = seen.get(id(run.config))
            if c is None:
                same = batch_key(run.config)     # rows differing in cost exponent / duration share a batch
                c = next((k for k, cfg in enumerate(configs) if cfg == same), None)
                if c is None:
                    configs.append(same)
                    c = len(configs) - 1
                seen[id(run.config)] = c
            e = model.bone_ellipse
            key = (c, model.line_ids, model.gh_h.tobytes(), np.asarray(e.center).tobytes(), e.a, e.b)
            groups.setdefault(key, []).append((i, run, model))
        for members in groups.values():
            try:
                res = simulate_forces_batch(members[0][1], [m for _, _, m in members], [r for _, r, _ in members])
                y[[i for i, _, _ in members]] = self._summaries(members[0][2].line_ids, res.total_force_n,
                                                                 res.active_force_n)
            except Exception:   # noqa: BLE001 - evaluated row by row below, each with its own error
                alone += [i for i, _, _ in members]
        for i in sorted(alone):
            try:
                y[i] = np.asarray(self(X[i]), dtype=float)
            except Exception as exc:
                y[i] = np.nan
                errors[i] = one_line(exc)
        return y, errors

    def _models(self, X: np.ndarray) -> tuple[list[tuple[int, Run, Any]], list[int], list[str]]:
        """(row, run, model) of the batchable rows, the rows to evaluate alone, and the errors met."""
        from msk_pipeline.model.build import build_model
        from msk_pipeline.sensitivity.batch import batchable
        from msk_pipeline.sensitivity.execution import one_line

        errors = [""] * len(X)
        alone: list[int] = []
        built: list[tuple[int, Run, Any]] = []
        arrays = self.arrays if self.evaluator is default_evaluator else None
        # array route: rows by the subject their other variables make (the model depends on it alone)
        drafts: dict[int, tuple[Run, Any, list[tuple[int, Run]]]] = {}
        for i, x in enumerate(X):
            try:
                run = self.perturbation(x) if arrays is None else arrays.run_of(x)
                if self.evaluator is not default_evaluator or not batchable(run):
                    alone.append(i)
                elif arrays is None:
                    built.append((i, run, build_model(run)))
                else:
                    hit = drafts.get(id(run.subject))
                    if hit is None:
                        hit = drafts[id(run.subject)] = (run, build_model(run), [])
                    hit[2].append((i, run))
            except Exception as exc:   # recorded like the row-by-row evaluation's errors
                errors[i] = one_line(exc)
        for first, model, rows in drafts.values():
            assert arrays is not None
            for (i, run), m in zip(rows, arrays.models(first, model, X[[i for i, _ in rows]]), strict=True):
                if isinstance(m, Exception):
                    alone.append(i)            # a check failed: the config route names the error
                else:
                    built.append((i, run, m))
        return built, alone, errors
