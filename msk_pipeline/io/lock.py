"""One writer per output folder at a time."""

from __future__ import annotations

import contextlib
from pathlib import Path

from filelock import FileLock, Timeout

from msk_pipeline.errors import MskError

LOCK_NAME = ".msk.lock"


@contextlib.contextmanager
def folder_lock(root: str | Path, timeout_s: float = 0.0):
    """Hold the lock of an output folder; fail with a clear message if it is taken.

    ``timeout_s`` > 0 waits that long for the other run to finish.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(root / LOCK_NAME))
    try:
        lock.acquire(timeout=timeout_s)
    except Timeout as exc:
        raise MskError(
            "another msk run is writing into this folder; wait for it to finish "
            "(or pass --wait SECONDS)", file=str(root)) from exc
    try:
        yield
    finally:
        lock.release()
