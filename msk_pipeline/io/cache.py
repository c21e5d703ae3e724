"""A cache of the mesh stages' outputs, shared by every run folder under one output root.

Cleaned meshes, attachments and tori depend on the subject, not on the movement.  After a
mesh stage (``needs_meshes``) has run, the files it wrote and their manifest entries are
stored in ``<output root>/.msk_cache/<stage>/<key>/``; a run folder in which that stage is
stale with the same key gets them copied in instead of recomputing them.  The key
(:func:`msk_pipeline.pipeline.cache_key`) hashes the stage's name, the package version, the
stage's params (:func:`msk_pipeline.pipeline.params_digest`), the manifest hashes of its
declared inputs and the hashes of the subject's raw mesh files: a changed mesh, cleaning parameter, seed or
version gives another key.  An entry is written into a temporary folder and renamed into
place; one whose files do not have the hashes its ``entry.json`` lists is ignored (and
replaced by the next store).  Nothing outside ``.msk_cache`` is written, except the run
folder being restored.

The same folder holds content-keyed values (:class:`ValueCache`): what the ``validate`` stage
computes from a subject's meshes and rest pose alone (the inside grids of the meshes, the
rest-pose anatomical checks, figures drawn from the model only), stored under
``<output root>/.msk_cache/<kind>/<key>`` with the sha256 of their bytes, the key a
:func:`content_key` of everything the value is computed from (its inputs, parameters, the
source of the code that computes it and the versions of the libraries it calls).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Protocol

import numpy as np

from msk_pipeline.errors import MskError
from msk_pipeline.io.atomic import atomic_write_bytes, atomic_write_text, sha256_bytes
from msk_pipeline.io.manifest import RunFolder

CACHE_DIR = ".msk_cache"
ENTRY = "entry.json"


def _stage_dir(run, stage) -> Path | None:
    """``<output root>/.msk_cache/<stage>``, or None when a part of it is a symbolic link."""
    root = run.output_root / CACHE_DIR
    folder = root / stage.name
    if root.is_symlink() or folder.is_symlink():
        return None
    return folder


def _safe_name(name: str) -> bool:
    parts = Path(name).parts
    return bool(parts) and not Path(name).is_absolute() and ".." not in parts


def _load_entry(folder: Path) -> dict[str, tuple[bytes, dict | None]] | None:
    """name -> (bytes, manifest entry) of an intact cache entry; None if it is absent or broken."""
    if folder.is_symlink() or not folder.is_dir():
        return None
    try:
        files = json.loads((folder / ENTRY).read_text(encoding="utf-8"))["files"]
        out = {}
        for name, item in files.items():
            path = folder / "files" / name
            if not _safe_name(name) or path.is_symlink():
                return None
            data = path.read_bytes()
            entry = item.get("entry")
            if sha256_bytes(data) != item["sha256"] or (entry is not None and entry.get("sha256") != item["sha256"]):
                return None
            out[name] = (data, entry)
        return out or None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def restore(run, stage, key: str) -> bool:
    """Copy the cached outputs of ``stage`` under ``key`` into the run folder; False if there are none.

    The files are written atomically first, then the manifest gets their entries, so an
    interrupted restore leaves a stage that is stale (its files do not match their entries).
    """
    folder = _stage_dir(run, stage)
    cached = _load_entry(folder / key) if folder is not None else None
    if cached is None:
        return False
    run_folder, root = RunFolder(run.folder), run.folder.resolve()
    for name in cached:
        parent = (run.folder / name).parent.resolve()
        if parent != root and root not in parent.parents:
            return False                          # a symbolic link in the run folder: recompute
    for name, (data, _) in cached.items():
        atomic_write_bytes(run.folder / name, data)
    manifest = run_folder._load_for_write()
    for name, (_, entry) in cached.items():
        if entry is not None:
            manifest["artefacts"][name] = entry
    run_folder._save(manifest)
    return True


def store(run, stage, key: str, written: list) -> None:
    """Put the files ``stage`` wrote (and their manifest entries) into the cache under ``key``.

    Written into a temporary folder beside the entry, then renamed into place (replacing a
    broken entry).  A file whose bytes no longer match its manifest entry is not stored.
    """
    folder = _stage_dir(run, stage)
    if folder is None or not written:
        return
    manifest = RunFolder(run.folder).load()["artefacts"]
    files = {}
    tmp, placed = None, False
    try:
        for path in written:
            name = os.path.relpath(Path(path).resolve(), run.folder)
            data = Path(path).read_bytes()
            entry = manifest.get(name)
            if not _safe_name(name) or (entry is not None and entry.get("sha256") != sha256_bytes(data)):
                return
            files[name] = (data, entry)
        folder.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=folder))
        for name, (data, _) in files.items():
            atomic_write_bytes(tmp / "files" / name, data)
        listing = {name: {"sha256": sha256_bytes(data), "entry": entry} for name, (data, entry) in files.items()}
        atomic_write_text(tmp / ENTRY, json.dumps({"key": key, "files": listing}, indent=1, sort_keys=True) + "\n")
        final = folder / key
        if final.is_dir() and not final.is_symlink():
            shutil.rmtree(final)
        os.rename(tmp, final)
        placed = True
    except OSError as exc:
        raise MskError(f"cannot write the stage cache ({exc.strerror or exc})", file=str(folder / key)) from exc
    finally:
        if tmp is not None and not placed:
            shutil.rmtree(tmp, ignore_errors=True)


# --- content-keyed values ---------------------------------------------------------------------------


def _feed(h, value) -> None:
    """Hash ``value`` into ``h``, its type and structure included (so ``1`` and ``"1"`` differ)."""
    if isinstance(value, (np.ndarray, np.generic)):
        a = np.asarray(value)
        if a.dtype == object:
            h.update(b"O%d:" % a.ndim + repr(a.shape).encode())
            for item in a.ravel():
                _feed(h, item)
            return
        h.update(b"A" + a.dtype.str.encode() + repr(a.shape).encode() + b":")
        h.update(np.ascontiguousarray(a).tobytes())
    elif isinstance(value, bytes):
        h.update(b"B%d:" % len(value) + value)
    elif isinstance(value, str):
        data = value.encode("utf-8")
        h.update(b"S%d:" % len(data) + data)
    elif value is None or isinstance(value, (bool, int, float)):
        h.update(b"V" + repr(value).encode() + b";")
    elif isinstance(value, (list, tuple)):
        h.update(b"L%d:" % len(value))
        for item in value:
            _feed(h, item)
    elif isinstance(value, dict):
        h.update(b"D%d:" % len(value))
        for k in sorted(value, key=repr):
            _feed(h, k)
            _feed(h, value[k])
    else:
        raise TypeError(f"content_key cannot hash a {type(value).__name__}")


def content_key(*parts) -> str:
    """A sha256 of ``parts``: arrays (dtype, shape and bytes), bytes, strings, numbers, None and
    lists, tuples and dicts of them.  Equal parts give the same key in every process."""
    h = hashlib.sha256()
    _feed(h, list(parts))
    return h.hexdigest()


def code_key(*modules) -> str:
    """A key of the source of ``modules`` (their files' bytes) and the package version: a value
    computed by them is not reused once their code changed, even within one version."""
    from msk_pipeline import __version__

    return content_key(__version__, *[Path(m.__file__).read_bytes() for m in modules])


class BytesStore(Protocol):
    """Bytes kept under string keys (:class:`ValueCache`; a dict-backed one in tests)."""
    def get(self, key: str) -> bytes | None: ...
    def put(self, key: str, data: bytes) -> None: ...


class ValueCache:
    """Bytes under content keys in ``<output root>/.msk_cache/<kind>/`` (one file per key).

    A file holds the sha256 of its bytes, then the bytes; one that does not match is ignored (and
    replaced by the next :meth:`put`); a folder that is a symbolic link is neither read nor written.
    A failed write is left out (the value is recomputed next time), never an error.
    """

    def __init__(self, output_root, kind: str):
        self.root = Path(output_root) / CACHE_DIR
        self.folder = self.root / kind

    def _usable(self) -> bool:
        return not (self.root.is_symlink() or self.folder.is_symlink())

    def get(self, key: str) -> bytes | None:
        path = self.folder / key
        if not self._usable() or path.is_symlink() or not path.is_file():
            return None
        try:
            blob = path.read_bytes()
        except OSError:
            return None
        digest, _, data = blob.partition(b"\n")
        return data if digest.decode("ascii", "replace") == sha256_bytes(data) else None

    def put(self, key: str, data: bytes) -> None:
        if not self._usable() or not _safe_name(key) or len(Path(key).parts) != 1:
            return
        try:
            atomic_write_bytes(self.folder / key, sha256_bytes(data).encode("ascii") + b"\n" + data)
        except MskError:
            pass
