"""One writer per output folder at a time."""

from __future__ import annotations

import contextlib
from pathlib import Path

from filelock import FileLock, Timeout

from msk_pipeline.errors import MskError
from msk_pipeline.io.atomic import remove_stale_temporaries

LOCK_NAME = ".msk.lock"


@contextlib.contextmanager
def folder_lock(root: str | Path, timeout_s: float = 0.0):
    """Hold the lock of an output folder; fail with a clear message if it is taken.

    ``timeout_s`` > 0 waits that long for the other run to finish.  The lock is
    an OS file lock, so a killed holder releases it; once held, the temporary
    files a killed writer left behind are removed.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(root / LOCK_NAME))
    try:
        lock.acquire(timeout=timeout_s)
    except Timeout as exc:
        waited = f"waited {timeout_s:g} s; " if timeout_s > 0 else ""
        raise MskError(
            f"another msk run is writing into this folder; {waited}wait for it to finish "
            "(or pass --wait SECONDS)", file=str(root)) from exc
    try:
        remove_stale_temporaries(root)
        yield
    finally:
        lock.release()
