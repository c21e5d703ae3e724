"""Atomic, deterministic artefact writes.

Every artefact is written to a temporary file in the destination folder,
flushed and fsynced, then renamed over the destination, so a killed stage
leaves the previous artefact or none, never a truncated one.  CSV and NPZ
writers are deterministic: same data, same bytes.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import stat
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.errors import MskError

CSV_FLOAT_FORMAT = "%.6f"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (the new directory entry reaches the disk)."""
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file + fsync + rename + directory fsync).

    The file gets the mode a plain ``open`` would give it (0666 less the umask),
    not the 0600 of a temporary file.  A write that fails (disk full, read-only
    media, no permission) is an :class:`MskError` naming the file.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        tmp = None
        _fsync_dir(path.parent)
    except OSError as exc:
        raise MskError(f"cannot write the file ({exc.strerror or exc})", file=str(path)) from exc
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return path


#: Names of the temporary files of :func:`atomic_write_bytes`: ``.<name>.<random>.tmp``.
TEMP_PATTERN = re.compile(r"^\.[^/]+\.[a-z0-9_]+\.tmp$")
#: Folders of a run folder that hold artefacts (and so may hold temporary files), besides itself.
ARTEFACT_SUBFOLDERS = ("meshes",)


def remove_stale_temporaries(root: str | Path) -> list[Path]:
    """Delete temporary files that a killed writer left in ``root`` and ``root/meshes``; returns them.

    Only regular files whose name has the exact pattern of :data:`TEMP_PATTERN`
    are deleted, in those two folders only (not below them, never through a
    symbolic link).  Call only while holding the folder's lock
    (:func:`msk_pipeline.io.lock.folder_lock`), when no other writer can be using them.
    """
    removed = []
    root = Path(root)
    for folder in (root, *(root / sub for sub in ARTEFACT_SUBFOLDERS)):
        if folder.is_symlink() or not folder.is_dir():
            continue
        for tmp in sorted(folder.iterdir()):
            if TEMP_PATTERN.match(tmp.name) and stat.S_ISREG(tmp.lstat().st_mode):
                try:
                    tmp.unlink()
                    removed.append(tmp)
                except FileNotFoundError:
                    pass
    return removed


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def csv_bytes(df: pd.DataFrame, float_format: str = CSV_FLOAT_FORMAT) -> bytes:
    """Deterministic CSV bytes: fixed float format, ``\\n`` line ends, no index."""
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format=float_format, lineterminator="\n")
    return buf.getvalue().encode("utf-8")


def write_csv(path: str | Path, df: pd.DataFrame, float_format: str = CSV_FLOAT_FORMAT) -> Path:
    """Write a data frame as CSV atomically and deterministically."""
    return atomic_write_bytes(path, csv_bytes(df, float_format))


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """Deterministic NPZ bytes (fixed member order and timestamps, no compression)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            arr = np.asarray(arrays[name])
            if arr.dtype == object:
                raise TypeError(f"array {name!r} has dtype object; store strings as unicode arrays")
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arr), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write arrays as an NPZ file atomically and deterministically."""
    return atomic_write_bytes(path, npz_bytes(arrays))


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
