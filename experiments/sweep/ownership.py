"""A run owns its chunk folder: ``owned_store`` takes the folder's lock (a second run of the
same config computes in a private ``<folder>.run-<pid>``, removed when it ends), so neither a
concurrent run nor ``cache clear`` deletes a live run's chunks."""

from __future__ import annotations

import os
import re
from pathlib import Path

from experiments.core.config import ConfigError
from experiments.sweep.chunk_store import ChunkStore, _remove_entry
from ocp.native.folder_lock import lock_holder, try_lock

PRIVATE = re.compile(r"(?P<base>.+)\.run-(?P<pid>[0-9]+)")


def owned_store(
    cls: type[ChunkStore],
    folder: Path,
    fingerprint: str,
    default: bool,
    log=lambda message: None,
) -> ChunkStore:
    """A chunk store whose folder this run owns (locked: ``release()`` it once its chunks
    are read; ``remove()`` releases it too).

    Parameters
    ----------
    cls
        ``ChunkStore`` or ``TableSetStore``.
    folder
        The chunk folder.
    fingerprint
        The sweep's fingerprint.
    default
        ``folder`` is the default one in the cache (no ``chunk_dir``): when another live
        run holds it, this run takes a private folder ``<folder>.run-<pid>`` beside it
        (logged through ``log``). Private folders of dead runs are removed.

    Raises
    ------
    ConfigError
        An explicit ``chunk_dir`` that another live run holds.
    """
    folder = Path(folder)
    if default:
        _remove_dead_private(folder)
    store = cls(folder, fingerprint)
    if store.claim():
        return store
    pid = lock_holder(folder)
    holder = f"the run with pid {pid}" if pid else "another running run"
    if not default:
        raise ConfigError(
            f"field 'chunk_dir': {folder} is in use by {holder}; give another chunk_dir, or "
            "wait until that run ends"
        )
    private = cls(folder.with_name(f"{folder.name}.run-{os.getpid()}"), fingerprint)
    private.private = True
    if not private.claim():  # pragma: no cover - our own pid: nobody else takes it
        raise OSError(f"cannot lock {private.folder}")
    log(
        f"  chunk folder {folder} is in use by {holder}: this run computes its cases in "
        f"its own folder {private.folder} (removed at its end; --resume reuses nothing)"
    )
    return private


def _remove_dead_private(folder: Path) -> None:
    """Remove the private folders ``<folder>.run-<pid>`` that no live process holds."""
    try:
        siblings = list(folder.parent.iterdir())
    except OSError:
        return
    for entry in siblings:
        match = PRIVATE.fullmatch(entry.name)
        if not match or match["base"] != folder.name or entry.is_symlink() or not entry.is_dir():
            continue
        lock = try_lock(entry, create=False)
        if lock is None:
            continue
        with lock:
            _remove_entry(entry)
