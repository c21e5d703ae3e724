"""Loading YAML configs into typed models, with one-line errors.

>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "bad.yaml"
>>> _ = p.write_text("name: x\\nsubjet: s.yaml\\n")
>>> try:
...     load_yaml(p, RunConfig)
... except ConfigError as e:
...     print(str(e).split(": ", 1)[1])
subjet: unknown key (did you mean 'subject'?)
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from msk_pipeline.config.run import RunConfig
from msk_pipeline.config.subject import SubjectConfig
from msk_pipeline.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


def _read_mapping(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=str(path)) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, expected a YAML file", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read file ({exc.__class__.__name__}: {exc})", file=str(path)) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{where}YAML does not parse ({problem})", file=str(path)) from None
    if data is None:
        raise ConfigError("file is empty, expected a YAML mapping", file=str(path))
    if not isinstance(data, dict):
        raise ConfigError(f"top level is a {type(data).__name__}, expected a mapping of keys",
                          file=str(path))
    return data


def _known_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """Field names of the sub-model reached by ``loc`` (for 'did you mean')."""
    current: type | None = model
    for key in loc[:-1]:
        if current is None or not (isinstance(current, type) and issubclass(current, BaseModel)):
            return []
        if isinstance(key, int):
            continue
        field = current.model_fields.get(key)
        if field is None:
            return []
        current = _model_in(field.annotation)
    if current is not None and isinstance(current, type) and issubclass(current, BaseModel):
        return list(current.model_fields)
    return []


def _model_in(annotation) -> type | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def format_validation_error(exc: ValidationError, model: type[BaseModel]) -> tuple[str, str]:
    """(field path, message) of the first error, in plain words."""
    err = exc.errors()[0]
    loc = tuple(err.get("loc", ()))
    field = ".".join(str(x) for x in loc) or "(top level)"
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        known = _known_keys(model, loc)
        close = difflib.get_close_matches(str(loc[-1]), known, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else (f" (expected one of: {', '.join(known)})" if known else "")
        return field, f"unknown key{hint}"
    if kind == "missing":
        return field, "required key is missing"
    msg = err.get("msg", "invalid value")
    msg = msg.replace("Value error, ", "")
    got = err.get("input")
    if kind not in ("model_type",) and not isinstance(got, (dict, list)):
        msg = f"{msg} (got {got!r})"
    return field, msg


def load_yaml(path: str | Path, model: type[M]) -> M:
    """Parse and validate a YAML file; raise :class:`ConfigError` with one line."""
    path = Path(path)
    data = _read_mapping(path)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        field, message = format_validation_error(exc, model)
        raise ConfigError(message, file=str(path), field=field) from None


def load_subject(path: str | Path) -> SubjectConfig:
    return load_yaml(path, SubjectConfig)


@dataclass(frozen=True)
class Run:
    """A validated run config with its paths resolved relative to the config file."""

    config: RunConfig
    config_path: Path
    subject: SubjectConfig
    subject_path: Path

    @property
    def output_root(self) -> Path:
        return (self.config_path.parent / self.config.output.root).resolve()

    @property
    def folder(self) -> Path:
        """``<output root>/<run name>``: never outside the output root (names have no '/')."""
        folder = (self.output_root / self.config.name).resolve()
        if self.output_root not in folder.parents:
            raise ConfigError("run folder would land outside output.root", file=str(self.config_path),
                              field="name")
        return folder

    @property
    def report_folder(self) -> Path:
        return (self.config_path.parent / self.config.output.reports).resolve() / self.config.name

    def subject_file(self, relative: str) -> Path:
        """A path named in the subject file, resolved relative to it."""
        return (self.subject_path.parent / relative).resolve()

    def with_config(self, config: RunConfig, subject: SubjectConfig | None = None) -> "Run":
        return Run(config, self.config_path, subject or self.subject, self.subject_path)


def load_run_config(path: str | Path) -> Run:
    """Load a run config and the subject it names."""
    path = Path(path).resolve()
    config = load_yaml(path, RunConfig)
    subject_path = (path.parent / config.subject).resolve()
    if not subject_path.exists():
        raise ConfigError(f"subject file {subject_path} not found", file=str(path), field="subject")
    subject = load_subject(subject_path)
    return Run(config, path, subject, subject_path)
