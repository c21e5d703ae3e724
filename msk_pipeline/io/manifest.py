"""Per-folder manifest of artefacts, with provenance and hashes.

``manifest.json`` in each output folder records, per artefact: the stage that
wrote it, the hash of each input it read, the hash of the config section it
used, the package version and the hash of its own bytes.  Later stages read
artefacts through :meth:`RunFolder.read_bytes` (or the typed helpers), which
refuse a file whose hash does not match its entry, that another package
version wrote, or that has no entry at all.  ``msk run`` uses
:func:`msk_pipeline.pipeline.is_fresh` to rerun only stages whose inputs changed.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline import __version__
from msk_pipeline.errors import ArtefactError
from msk_pipeline.io.atomic import (
    atomic_write_bytes,
    atomic_write_text,
    csv_bytes,
    npz_bytes,
    sha256_bytes,
    sha256_file,
)

MANIFEST_NAME = "manifest.json"
MANIFEST_SCHEMA = 1


def _is_record(record) -> bool:
    """True for a manifest entry of the expected shape (hash a string, inputs a mapping of strings)."""
    if not isinstance(record, dict):
        return False
    inputs = record.get("inputs") or {}
    return isinstance(record.get("sha256", ""), str) and isinstance(inputs, dict) \
        and all(isinstance(v, str) for v in inputs.values()) and isinstance(record.get("written") or {}, dict)


def _shape_problem(data) -> str | None:
    """Why parsed JSON is not a manifest of schema :data:`MANIFEST_SCHEMA` (a message), or None."""
    if not isinstance(data, dict):
        return f"manifest is not msk's (its top level is a {type(data).__name__}, expected a mapping)"
    if data.get("schema") != MANIFEST_SCHEMA:
        return f"manifest schema {str(data.get('schema'))[:20]} is not {MANIFEST_SCHEMA}"
    artefacts = data.get("artefacts")
    if not isinstance(artefacts, dict):
        return f"manifest is not msk's ('artefacts' is a {type(artefacts).__name__}, expected a mapping)"
    for name, entry in artefacts.items():
        if not _is_record(entry) or ("pending" in entry and not _is_record(entry["pending"])):
            return f"manifest is not msk's (entry {name[:60]!r} is not an artefact record)"
    return None


def check_finite(name: str, arrays: dict, *, allow_nan: bool) -> None:
    """Refuse to write an artefact with infinite values, or with NaN unless ``allow_nan``.

    ``arrays``: column or array name -> values; non-numeric ones are skipped.  NaN
    marks a value that does not apply (a reference without that quantity); an
    infinite value is never a result.
    """
    for key, values in arrays.items():
        a = np.asarray(values)
        if a.dtype.kind not in "fc":
            continue
        bad = np.isinf(a) if allow_nan else ~np.isfinite(a)
        if bad.any():
            first = np.argwhere(bad)[0].tolist()
            raise ArtefactError(f"{key} has {int(bad.sum())} non-finite value(s) (first at index {first}); "
                                "not written: a parameter is out of range (check the dynamics and muscle "
                                "parameters)", field=name)


#: Tables that may hold no NaN either (elsewhere NaN marks a value that does not apply).
FINITE_TABLES = ("lengths.csv", "simulation.csv", "moment_arms.csv")


def check_artefact(name: str, data) -> None:
    """:func:`check_finite` on a table (its numeric columns) or a dict of arrays about to be written
    as artefact ``name``: no infinite value anywhere, no NaN in :data:`FINITE_TABLES`."""
    if isinstance(data, pd.DataFrame):
        data = {c: data[c].to_numpy() for c in data.select_dtypes("number")}
    check_finite(name, data, allow_nan=name not in FINITE_TABLES)


def config_hash(section) -> str:
    """Stable hash of a config section (a pydantic model, dict or list)."""
    if hasattr(section, "model_dump"):
        section = section.model_dump(mode="json")
    text = json.dumps(section, sort_keys=True, separators=(",", ":"), default=str)
    return sha256_bytes(text.encode("utf-8"))


class RunFolder:
    """An output folder with its manifest.

    Writes are atomic; the manifest is rewritten (atomically) after every
    artefact, so it always describes the files that exist.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.path = self.root / MANIFEST_NAME

    # -- manifest --------------------------------------------------------
    def load(self) -> dict:
        """The manifest, with the entries of an interrupted write resolved.

        An artefact is written in three steps: the manifest records the new
        entry as ``pending``, the file is renamed into place, the manifest
        makes the pending entry current.  A process killed between the steps
        leaves a pending entry; it is taken when the file on disk has its hash
        (the rename happened) and dropped otherwise, so every entry matches its
        file.
        """
        if not self.path.exists():
            return {"schema": MANIFEST_SCHEMA, "artefacts": {}}
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ArtefactError(f"manifest is not valid JSON ({' '.join(str(exc).split())[:200]}); "
                                "rerun with --force", file=str(self.path)) from exc
        except RecursionError:
            raise ArtefactError("manifest is nested too deeply to be msk's; rerun with --force",
                                file=str(self.path)) from None
        problem = _shape_problem(data)
        if problem:
            raise ArtefactError(f"{problem}; rerun with --force", file=str(self.path))
        artefacts = data["artefacts"]
        for name in [n for n, e in artefacts.items() if isinstance(e, dict) and "pending" in e]:
            entry = artefacts[name]
            pending = entry.pop("pending")
            target = self.root / name
            if target.is_file() and sha256_file(target) == pending.get("sha256"):
                artefacts[name] = pending
            elif "sha256" not in entry:
                del artefacts[name]
        return data

    def _load_for_write(self) -> dict:
        """The manifest, or a new one if it is unreadable (a rerun replaces what it lists)."""
        try:
            return self.load()
        except ArtefactError:
            return {"schema": MANIFEST_SCHEMA, "artefacts": {}}

    def _save(self, data: dict) -> None:
        atomic_write_text(self.path, json.dumps(data, indent=2, sort_keys=True) + "\n")

    def entry(self, name: str) -> dict | None:
        return self.load()["artefacts"].get(name)

    # -- writing ---------------------------------------------------------
    def write_bytes(self, name: str, data: bytes, *, stage: str, inputs: dict[str, str] | None = None,
                    config_sha256: str | None = None) -> Path:
        """Write artefact ``name`` (a path relative to the folder) and record it."""
        target = self.root / name
        root, parent = self.root.resolve(), target.parent.resolve()
        if parent != root and root not in parent.parents:
            raise ArtefactError("would be written outside the run folder (a symbolic link in it?); "
                                "remove the link", file=str(target))
        entry = {
            "stage": stage,
            "sha256": sha256_bytes(data),
            "inputs": dict(sorted((inputs or {}).items())),
            "config_sha256": config_sha256,
            "package_version": __version__,
        }
        manifest = self._load_for_write()
        previous = manifest["artefacts"].get(name)
        manifest["artefacts"][name] = {**(previous or {}), "pending": entry}
        self._save(manifest)                      # 1: announce the new content
        atomic_write_bytes(target, data)          # 2: rename it into place
        manifest["artefacts"][name] = entry
        self._save(manifest)                      # 3: make it current
        return target

    def write_csv(self, name: str, df: pd.DataFrame, **kw) -> Path:
        """Write a table (refused with non-finite values: :func:`check_artefact`)."""
        check_artefact(name, df)
        return self.write_bytes(name, csv_bytes(df), **kw)

    def write_npz(self, name: str, arrays: dict[str, np.ndarray], **kw) -> Path:
        """Write arrays (refused with infinite values: :func:`check_artefact`)."""
        check_artefact(name, arrays)
        return self.write_bytes(name, npz_bytes(arrays), **kw)

    def write_text(self, name: str, text: str, **kw) -> Path:
        return self.write_bytes(name, text.encode("utf-8"), **kw)

    # -- reading ---------------------------------------------------------
    def read_bytes(self, name: str, *, expect_stage: str | None = None) -> bytes:
        """Read an artefact after checking it against its manifest entry."""
        target = self.root / name
        if not target.exists():
            hint = f" (run `msk {expect_stage}` first)" if expect_stage else ""
            raise ArtefactError(f"artefact is missing{hint}", file=str(target))
        entry = self.entry(name)
        if entry is None:
            raise ArtefactError("artefact has no entry in manifest.json (written by another run?)",
                                file=str(target))
        if entry.get("package_version") != __version__:
            raise ArtefactError(
                f"artefact was written by msk-pipeline {entry.get('package_version')}, this is "
                f"{__version__}; rerun the stage", file=str(target))
        if expect_stage and entry.get("stage") != expect_stage:
            raise ArtefactError(f"artefact was written by stage {entry.get('stage')!r}, "
                                f"expected {expect_stage!r}", file=str(target))
        if not target.is_file():
            raise ArtefactError("is not a file, expected an artefact", file=str(target))
        data = target.read_bytes()
        if sha256_bytes(data) != entry.get("sha256"):
            raise ArtefactError("artefact content does not match its manifest hash "
                                f"(changed by hand, copied from another run or truncated); rerun "
                                f"`msk {entry.get('stage') or expect_stage}`", file=str(target))
        artefacts = self.load()["artefacts"]
        for key, digest in (entry.get("inputs") or {}).items():
            current = artefacts.get(key)
            if current is not None and current.get("sha256") != digest:
                raise ArtefactError(f"artefact is stale: it was made from another version of {key}; "
                                    f"rerun `msk {entry.get('stage') or expect_stage}`", file=str(target))
        return data

    def read_csv(self, name: str, **kw) -> pd.DataFrame:
        data = self.read_bytes(name, **kw)
        try:
            return pd.read_csv(io.BytesIO(data))
        except (ValueError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            raise ArtefactError(f"is not a readable CSV artefact ({' '.join(str(exc).split())[:120]}); rerun "
                                "the stage that writes it", file=str(self.root / name)) from None

    def read_npz(self, name: str, **kw) -> dict[str, np.ndarray]:
        data = self.read_bytes(name, **kw)
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, AttributeError) as exc:
            # e.g. a pickled object array, which is never loaded (it could run code)
            raise ArtefactError(f"is not a plain NPZ artefact ({' '.join(str(exc).split())[:120]}); rerun the "
                                "stage that writes it", file=str(self.root / name)) from None

    def hash_of(self, name: str) -> str:
        entry = self.entry(name)
        if entry is None:
            raise ArtefactError("artefact has no entry in manifest.json", file=str(self.root / name))
        return entry["sha256"]

