"""A folder in use: an advisory lock that a live run holds on its chunk folder.

A run that writes chunks into a cache folder holds an exclusive ``flock`` on the file
``LOCK_FILE`` inside it for as long as it uses those chunks (``try_lock``). The kernel
drops the lock when the process ends, however it ends (a kill included), so a lock is
never left behind by a dead run. ``experiments cache clear`` and a run's own removal of
its chunks take the same lock first and leave a folder alone when another process holds
it (``experiments.sweep.chunk_store``, ``ocp.native.cache.clear_cache``).

Removing a folder while holding its lock deletes the lock file with it; a process that
opened the old file meanwhile finds, after it got the lock, that the path no longer names
the file it locked, and starts over (``try_lock``), so two processes never both believe
they own one folder.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_FILE", "FolderLock", "lock_holder", "try_lock"]

#: the lock file inside a locked folder
LOCK_FILE = ".in-use.lock"


@dataclass
class FolderLock:
    """The exclusive lock of this process on ``folder`` (file descriptor ``fd``)."""

    folder: Path
    fd: int | None

    def release(self) -> None:
        """Drop the lock (closing the file); a second call does nothing."""
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _lock_fd(fd: int) -> bool:
    """Take the exclusive lock of ``fd`` without waiting; False when another holds it."""
    if fcntl is None:  # pragma: no cover - Windows: one byte locked by msvcrt
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def try_lock(folder: Path, create: bool = True) -> FolderLock | None:
    """Lock ``folder`` for this process, without waiting.

    Parameters
    ----------
    folder
        The folder to lock.
    create
        Create ``folder`` when missing (a run claiming its chunk folder). With False (a
        removal), a missing folder is returned "locked" with ``fd`` None: nothing to hold.
        The lock file is created in either case, so a run that claims the folder at the
        same moment as a removal either gets the lock first (and the folder is kept) or
        finds it taken.

    Returns
    -------
    FolderLock or None
        The lock (``release()`` it, or use it as a context manager), or None when another
        process holds it.

    Raises
    ------
    OSError
        The folder cannot be created or its lock file cannot be opened.
    """
    folder = Path(folder)
    path = folder / LOCK_FILE
    for _ in range(100):  # a folder removed and re-created under us, again and again
        if create:
            folder.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:  # no folder (removed between mkdir and open)
            if not create:
                return FolderLock(folder, None)
            continue
        if not _lock_fd(fd):
            os.close(fd)
            return None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the folder was removed while we waited: that file is gone
            os.close(fd)
            continue
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        return FolderLock(folder, fd)
    raise OSError(f"cannot lock {folder}: it keeps being removed and re-created")


def lock_holder(folder: Path) -> int | None:
    """The pid written in ``folder``'s lock file (the last process that locked it), or None."""
    try:
        text = (Path(folder) / LOCK_FILE).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None
