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
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

CSV_FLOAT_FORMAT = "%.6f"


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file + fsync + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


#: Names of the temporary files of :func:`atomic_write_bytes` (``.<name>.<random>.tmp``).
TEMP_GLOB = ".*.tmp"


def remove_stale_temporaries(root: str | Path) -> list[Path]:
    """Delete temporary files that a killed writer left under ``root``; returns them.

    Call only while holding the folder's lock (:func:`msk_pipeline.io.lock.folder_lock`),
    when no other writer can be using them.
    """
    removed = []
    root = Path(root)
    if not root.is_dir():
        return removed
    for tmp in sorted(root.rglob(TEMP_GLOB)):
        if tmp.is_file() and not tmp.is_symlink():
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
