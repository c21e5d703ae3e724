"""Files shipped inside the package, found through :mod:`importlib.resources` (so an installed wheel has them).

* ``reference/``: the vendored references (corridor CSVs, OpenSim curves, processed EMG) with
  their README (the corridor schema) and PROVENANCE;
* ``reproduction.md``: the results set beside the thesis's tables (written by
  ``scripts/make_reproduction.py``; the report of a run shows it when it is present).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def resource_path(*parts: str) -> Path:
    """The shipped file or folder ``parts`` (e.g. ``"reference", "emg"``) as a path on disk.

    >>> (resource_path("reference") / "README.md").is_file()
    True
    """
    path = files(__name__).joinpath(*parts)
    if not isinstance(path, Path):        # e.g. a zipped install: the readers need files on disk
        raise RuntimeError(f"msk_pipeline resources are not on disk ({path!r}); install the package unzipped")
    return path
