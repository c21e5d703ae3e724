"""One writer per output folder at a time, in folders that are msk's own."""

from __future__ import annotations

import contextlib
import math
import os
import stat
from pathlib import Path

from filelock import FileLock, Timeout

from msk_pipeline.errors import MskError
from msk_pipeline.io.atomic import ARTEFACT_SUBFOLDERS, TEMP_PATTERN, remove_stale_temporaries

LOCK_NAME = ".msk.lock"
LOG_NAME = "msk.log"
MANIFEST_NAME = "manifest.json"
#: What a run folder may hold before its first artefact (a run killed before writing one).
_BEFORE_FIRST_ARTEFACT = {LOCK_NAME, LOG_NAME}


def is_read_only(root: str | Path) -> bool:
    """True when ``root`` exists and cannot be written (read-only media, no permission)."""
    root = Path(root)
    return root.is_dir() and not os.access(root, os.W_OK)


def claim_run_folder(root: str | Path) -> None:
    """Refuse a run folder that is not msk's, or that holds links msk would follow.

    A folder is msk's when it does not exist yet, holds nothing but what a run
    writes before its first artefact, or holds msk's ``manifest.json``; any
    other folder (a project tree, ``/etc``, a user's folder that happens to
    share the run's name) is refused, so that msk never replaces or deletes a
    file it did not write.  ``msk.log``, ``.msk.lock``, ``manifest.json`` and
    ``meshes/`` must not be symbolic links (they would lead writes outside the
    folder).
    """
    root = Path(root)
    if not root.exists():
        return
    if not root.is_dir():
        raise MskError("exists and is not a folder; expected a run folder (choose another name or "
                       "output.root)", file=str(root))
    for name in (LOG_NAME, LOCK_NAME, MANIFEST_NAME, *ARTEFACT_SUBFOLDERS):
        if (root / name).is_symlink():
            raise MskError(f"{name} is a symbolic link; msk does not follow links in a run folder "
                           "(remove it)", file=str(root))
    lock = root / LOCK_NAME
    if lock.exists() and not stat.S_ISREG(lock.lstat().st_mode):
        raise MskError(f"{LOCK_NAME} is not a regular file; expected msk's lock file (remove it)", file=str(root))
    manifest = root / MANIFEST_NAME
    if manifest.exists():
        if not manifest.is_file():
            raise MskError(f"{MANIFEST_NAME} is not a file; expected msk's manifest", file=str(root))
        return
    foreign = sorted(p.name for p in root.iterdir()
                     if p.name not in _BEFORE_FIRST_ARTEFACT and not TEMP_PATTERN.match(p.name))
    if foreign:
        raise MskError(f"folder exists and is not an msk run folder (no {MANIFEST_NAME}; it holds "
                       f"{', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); msk writes only into "
                       "a new folder or one of its own: choose another name or output.root", file=str(root))


def check_wait(timeout_s: float) -> float:
    """``--wait`` seconds: finite and not negative (filelock waits forever on a negative timeout)."""
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s >= 0):
        raise MskError(f"--wait must be a finite number of seconds >= 0, got {timeout_s!r}")
    return float(timeout_s)


@contextlib.contextmanager
def folder_lock(root: str | Path, timeout_s: float = 0.0):
    """Hold the lock of an output folder; fail with a clear message if it is taken.

    ``timeout_s`` > 0 waits that long for the other run to finish.  The lock is
    an OS file lock, so a killed holder releases it; once held, the temporary
    files a killed writer left behind are removed.  A folder on read-only
    media is not locked (nobody can write there): a run that finds every stage
    up to date can still say so, and one that must write fails naming the file.
    """
    root = Path(root)
    timeout_s = check_wait(timeout_s)
    if is_read_only(root):
        yield
        return
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MskError(f"cannot create the run folder ({exc.strerror or exc})", file=str(root)) from None
    lock = FileLock(str(root / LOCK_NAME))
    try:
        lock.acquire(timeout=timeout_s)
    except Timeout as exc:
        waited = f"waited {timeout_s:g} s; " if timeout_s > 0 else ""
        raise MskError(
            f"another msk run is writing into this folder; {waited}wait for it to finish "
            "(or pass --wait SECONDS)", file=str(root)) from exc
    except OSError as exc:
        raise MskError(f"cannot take the lock {LOCK_NAME} ({exc.strerror or exc})", file=str(root)) from None
    try:
        remove_stale_temporaries(root)
        yield
    finally:
        lock.release()
