"""OpenSim ``.sto`` / ``.mot`` tables: write (strings) and read (files).

The layout OpenSim's tools write and its plotter reads::

    <name>
    version=1
    nRows=<rows>
    nColumns=<columns, time included>
    inDegrees=<yes|no>
    endheader
    time<TAB>col1<TAB>col2 ...
    0.0<TAB>...

Numbers are written in ``%.10g`` form (deterministic, no timestamps).
:func:`read_sto` also reads OpenSim's own files (extra header lines such as
``DataType=double``, comments before ``endheader``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.errors import MskError


def format_sto(name: str, time_s, columns: dict, *, in_degrees: bool = False, comment: str = "") -> str:
    r"""A ``.sto``/``.mot`` document: a ``time`` column then ``columns`` (name -> (F,) values).

    >>> format_sto("demo", [0.0, 0.5], {"a": [1.0, 2.0]}).splitlines()
    ['demo', 'version=1', 'nRows=2', 'nColumns=2', 'inDegrees=no', 'endheader', 'time\ta', '0\t1', '0.5\t2']
    """
    t = np.asarray(time_s, dtype=float)
    names = list(columns)
    data = np.column_stack([t] + [np.asarray(columns[c], dtype=float) for c in names]) if names else t[:, None]
    if data.shape[0] != t.size:
        raise ValueError("every column needs one value per time")
    lines = [name, "version=1", f"nRows={t.size}", f"nColumns={1 + len(names)}",
             f"inDegrees={'yes' if in_degrees else 'no'}"]
    if comment:
        lines += [c for c in comment.splitlines()]
    lines += ["endheader", "\t".join(["time"] + names)]
    for row in data:
        lines.append("\t".join("0" if v == 0 else f"{v:.10g}" for v in row))
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class StoTable:
    """A table read from a ``.sto``/``.mot`` file."""

    name: str
    in_degrees: bool
    data: pd.DataFrame          # with a ``time`` column
    header: dict


def read_sto(path: str | Path) -> StoTable:
    """Read an OpenSim ``.sto``/``.mot`` file; bad files raise :class:`MskError` naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise MskError("file not found, expected an OpenSim .sto/.mot file", file=str(path)) from None
    lines = text.splitlines()
    try:
        end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    except StopIteration:
        raise MskError("no 'endheader' line, expected an OpenSim .sto/.mot header", file=str(path),
                       field="header") from None
    header = {}
    for ln in lines[1:end]:
        if "=" in ln:
            k, v = ln.split("=", 1)
            header[k.strip()] = v.strip()
    if end + 1 >= len(lines):
        raise MskError("no column labels after 'endheader'", file=str(path), field="header")
    labels = lines[end + 1].split("\t") if "\t" in lines[end + 1] else lines[end + 1].split()
    labels = [s.strip() for s in labels]
    if not labels or labels[0].lower() != "time":
        raise MskError(f"first column is {labels[0]!r}, expected 'time'", file=str(path), field="time")
    rows = []
    for row, ln in enumerate(lines[end + 2:], start=end + 3):
        if not ln.strip():
            continue
        parts = ln.split()
        if len(parts) != len(labels):
            raise MskError(f"line {row} has {len(parts)} values, expected {len(labels)}", file=str(path),
                           field=f"line {row}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise MskError(f"line {row} holds a value that is not a number", file=str(path),
                           field=f"line {row}") from None
    data = pd.DataFrame(np.array(rows, dtype=float).reshape(-1, len(labels)), columns=labels)
    data = data.rename(columns={labels[0]: "time"})
    in_deg = header.get("inDegrees", "no").lower() == "yes"
    return StoTable(name=lines[0].strip() if lines else "", in_degrees=in_deg, data=data, header=header)
