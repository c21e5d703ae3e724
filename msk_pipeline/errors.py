"""Errors and warnings that reach the user.

Every error raised for bad input is an :class:`MskError` whose ``str`` is one
line naming the file, the field (or mesh) and what was expected.  The CLI
prints it and exits non-zero; no traceback is shown unless ``--debug``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


class MskError(Exception):
    """A user-facing error: bad input, or a result that cannot be produced.

    >>> str(MskError("bad value", file="run.yaml", field="movement.step_deg"))
    'run.yaml: movement.step_deg: bad value'
    """

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.field = field
        super().__init__(self.__str__())

    def __str__(self) -> str:  # one line, always
        parts = [p for p in (self.file, self.field) if p]
        text = ": ".join(parts + [self.message]) if parts else self.message
        return " ".join(text.split())


class InputError(MskError, ValueError):
    """A bad argument to a library function (a shape, a non-finite value, an out-of-range number).

    Both the project's error (the CLI prints it in one line) and a ``ValueError``, so that
    library callers can catch the standard type:

    >>> issubclass(InputError, ValueError) and issubclass(InputError, MskError)
    True
    """


class ConfigError(MskError):
    """A configuration file that does not parse or does not validate."""


class ArtefactError(MskError):
    """An artefact that is missing, stale, from another version or corrupt."""


class MeshError(MskError):
    """A mesh that cannot be read or repaired."""


class DegenerateError(MskError):
    """Degenerate numerics turned into an error by ``--strict``."""


@dataclass
class Diagnostics:
    """Degenerate numerics found while computing, kept alongside the results.

    Stages keep going when they meet a degenerate case (a reserve torque, an
    attachment inside its torus circle, an undefined tangent) and list it here;
    the CLI shows them as warnings and ``--strict`` turns them into an error.
    """

    items: list[dict] = field(default_factory=list)

    def add(self, kind: str, message: str, **where) -> None:
        self.items.append({"kind": kind, "message": message, **where})

    def extend(self, other: Diagnostics) -> None:
        self.items.extend(other.items)

    def __bool__(self) -> bool:
        return bool(self.items)

    def summary(self) -> list[str]:
        """One line per kind of problem, with the count."""
        by_kind: dict[str, list[dict]] = {}
        for item in self.items:
            by_kind.setdefault(item["kind"], []).append(item)
        return [f"{kind}: {len(v)} case(s); first: {v[0]['message']}" for kind, v in by_kind.items()]
