"""Per-folder manifest of artefacts, with provenance and hashes.

``manifest.json`` in each output folder records, per artefact: the stage that
wrote it, the hash of each input it read, the hash of the config section it
used, the package version and the hash of its own bytes.  Later stages read
artefacts through :meth:`RunFolder.read_bytes` (or the typed helpers), which
refuse a file whose hash does not match its entry, that another package
version wrote, or that has no entry at all.  ``msk run`` uses
:meth:`RunFolder.is_fresh` to rerun only stages whose inputs changed.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline import __version__
from msk_pipeline.errors import ArtefactError
from msk_pipeline.io.atomic import atomic_write_text, csv_bytes, npz_bytes, sha256_bytes, sha256_file, atomic_write_bytes

MANIFEST_NAME = "manifest.json"
MANIFEST_SCHEMA = 1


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
            raise ArtefactError(f"manifest is not valid JSON ({' '.join(str(exc).split())}); "
                                "rerun with --force", file=str(self.path)) from exc
        if not isinstance(data, dict) or data.get("schema") != MANIFEST_SCHEMA \
                or not isinstance(data.get("artefacts"), dict):
            raise ArtefactError(
                f"manifest schema {data.get('schema') if isinstance(data, dict) else '?'} is not "
                f"{MANIFEST_SCHEMA}; rerun with --force",
                file=str(self.path),
            )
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
        return self.write_bytes(name, csv_bytes(df), **kw)

    def write_npz(self, name: str, arrays: dict[str, np.ndarray], **kw) -> Path:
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
        return pd.read_csv(io.BytesIO(self.read_bytes(name, **kw)))

    def read_npz(self, name: str, **kw) -> dict[str, np.ndarray]:
        with np.load(io.BytesIO(self.read_bytes(name, **kw)), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def hash_of(self, name: str) -> str:
        entry = self.entry(name)
        if entry is None:
            raise ArtefactError("artefact has no entry in manifest.json", file=str(self.root / name))
        return entry["sha256"]

    # -- freshness (make-like reruns) ----------------------------------------
    def is_fresh(self, outputs: list[str], *, inputs: dict[str, str], config_sha256: str) -> bool:
        """True when every output exists, matches its hash and was made from these inputs."""
        manifest = self.load()["artefacts"]
        for name in outputs:
            entry = manifest.get(name)
            target = self.root / name
            if entry is None or not target.exists():
                return False
            if entry.get("package_version") != __version__ or entry.get("config_sha256") != config_sha256:
                return False
            if entry.get("inputs") != dict(sorted(inputs.items())):
                return False
            if sha256_file(target) != entry["sha256"]:
                return False
        return True
