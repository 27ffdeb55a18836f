"""The toolkit's one on-disk cache: where it lives, what each kind holds, one key rule.

Everything the toolkit keeps between runs lives below one folder,
``$XDG_CACHE_HOME/inverse-motor-control`` (``~/.cache/inverse-motor-control`` when the
variable is unset), one subfolder per kind (``CACHE_KINDS``). Every entry is named by
``cache_key``: the SHA-256 of its inputs (JSON, keys sorted) and of the source of the code
that made it (``ocp.native.fingerprint.code_fingerprint``), so a change of either makes a
new entry and nothing stale is ever reused. ``cache_usage`` measures the folder and
``clear_cache`` empties kinds of it (``experiments cache info`` / ``experiments cache
clear``).

Why not ``joblib.Memory``: it keys a call by the pickled arguments and the source of the
one decorated function (not of the modules it calls), stores results as pickles (loading
one runs whatever code it names), and has no room for the entries that are not a function's
return value: compiled libraries that are loaded by path, and sweep chunks written one by
one as they finish, checksummed and resumed. One small module with one key rule serves every
kind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocp.errors import InputError
from ocp.native.fingerprint import code_fingerprint

__all__ = [
    "CACHE_KINDS",
    "KEY_LENGTH",
    "CacheUsage",
    "cache_key",
    "cache_root",
    "cache_usage",
    "check_cache_kinds",
    "clear_cache",
    "stray_entries",
]

#: the kinds of entry, one subfolder each, and what an entry of that kind is
CACHE_KINDS: dict[str, str] = {
    "native": "compiled C libraries (.so): polynomial kinematics, static-CME active-set solver",
    "datasets": "sampled exact kinematics per spanned-DOF group (.npz)",
    "polynomial_sets": "fitted whole-model polynomial sets (.json)",
    "static_postures": "finished sweep chunks of static_postures runs (one folder per config)",
    "movement_cmes": "finished movement x stiffness cases of movement_cmes runs (one folder "
    "per config)",
    "opensim": "kinematics sampled by the OpenSim worker (ocp/opensim; the opensim extra)",
    "path_repairs": "repaired .osim models and their diff tables (ocp/opensim/repaired_model)",
}

#: hex digits of a ``cache_key``
KEY_LENGTH = 20


def cache_root(kind: str | None = None) -> Path:
    """The cache folder, or its subfolder for ``kind`` (one of ``CACHE_KINDS``, or a new
    kind a module keeps: lower-case letters, digits and ``_``).

    The folder is not created; writers create it when they first store something.

    Raises
    ------
    ValueError
        ``kind`` is not one plain lower-case name (so never a path).
    """
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    root = Path(base) / "inverse-motor-control"
    if kind is None:
        return root
    if not re.fullmatch(KIND_PATTERN, kind):
        raise InputError(f"kind: {kind!r} is not a cache kind name (lower-case letters, digits, _)")
    return root / kind


#: the name of a kind folder (``cache_root``)
KIND_PATTERN = r"[a-z0-9_]+"


def _kinds() -> list[str]:
    """``CACHE_KINDS``, then any other kind folder found in the cache (a module's own);
    anything else in the cache folder is not a kind (``stray_entries``)."""
    root = cache_root()
    found = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    found = [k for k in found if re.fullmatch(KIND_PATTERN, k)]
    return [*CACHE_KINDS, *(k for k in found if k not in CACHE_KINDS)]


def stray_entries() -> list[Path]:
    """What the cache folder holds besides kind folders (a user's ``My-Stuff``, a file):
    measured and removed by no kind, left in place by ``clear_cache``."""
    root = cache_root()
    if not root.is_dir():
        return []
    kinds = set(_kinds())
    return sorted(p for p in root.iterdir() if not (p.is_dir() and p.name in kinds))


def check_cache_kinds(kinds: Iterable[str]) -> list[str]:
    """``kinds`` as a list when each is one of ``CACHE_KINDS`` or a kind folder in the cache.

    Raises
    ------
    ValueError
        One line naming the first unknown kind and the allowed ones.
    """
    kinds = list(kinds)
    allowed = _kinds()
    for kind in kinds:
        if kind not in allowed:
            raise InputError(f"kind: unknown cache kind {kind!r}; allowed: {', '.join(allowed)}")
    return kinds


def cache_key(inputs: Any, code: Sequence[str] = ()) -> str:
    """The one key rule of every cache entry.

    Parameters
    ----------
    inputs
        Everything the entry's content depends on, as JSON-serialisable values (lists,
        dicts, numbers, strings; tuples are written as lists). Bulky inputs are passed as
        their own SHA-256 (a file's bytes, a C source).
    code
        Toolkit modules whose source (and that of every toolkit module they import) the
        content depends on; ``()`` when the inputs already hold the code (a C source).

    Returns
    -------
    str
        The first ``KEY_LENGTH`` hex digits of SHA-256(JSON(inputs) NUL code_fingerprint).

    Raises
    ------
    TypeError
        ``inputs`` is not JSON-serialisable.
    """
    payload = json.dumps(inputs, sort_keys=True).encode()
    fingerprint = code_fingerprint(*code) if code else ""
    return hashlib.sha256(payload + b"\0" + fingerprint.encode()).hexdigest()[:KEY_LENGTH]


@dataclass(frozen=True)
class CacheUsage:
    """The size of one kind of the cache.

    Attributes
    ----------
    kind : one of ``CACHE_KINDS``.
    path : its folder.
    entries : files and folders directly in it (one library, dataset, set, or sweep each).
    bytes : total size of every file below it.
    kept : for ``clear_cache``: the folders it left because a live run holds them (a
        sweep's chunks in use, ``ocp.native.folder_lock``), each with that run's pid.
    """

    kind: str
    path: Path
    entries: int
    bytes: int
    kept: tuple[tuple[Path, int | None], ...] = ()


def _size(path: Path) -> int:
    """Bytes of the files at or below ``path``; links are not followed."""
    if path.is_symlink() or path.is_file():
        return path.lstat().st_size
    total = 0
    for folder, _, files in os.walk(path):
        for name in files:
            try:
                total += (Path(folder) / name).lstat().st_size
            except OSError:  # removed meanwhile
                continue
    return total


def cache_usage(kinds: Iterable[str] | None = None) -> list[CacheUsage]:
    """Entries and bytes of each kind (every kind when ``kinds`` is None: ``CACHE_KINDS``
    in order, then any other kind folder found); a kind whose folder does not exist has 0
    of both.

    Raises
    ------
    ValueError
        An unknown kind (``check_cache_kinds``).
    """
    wanted = set(check_cache_kinds(kinds)) if kinds is not None else None
    usage = []
    for kind in _kinds():
        if wanted is not None and kind not in wanted:
            continue
        folder = cache_root(kind)
        children = list(folder.iterdir()) if folder.is_dir() else []
        usage.append(CacheUsage(kind, folder, len(children), sum(_size(c) for c in children)))
    return usage


def clear_cache(kinds: Iterable[str] | None = None) -> list[CacheUsage]:
    """Remove the folder of each kind (every kind when ``kinds`` is None); return what each
    held before, less what was kept. Nothing outside the cache root is touched: a kind
    folder that is a link is unlinked, not followed. A folder that a live run holds (the
    chunks of a sweep in progress: ``ocp.native.folder_lock``) is kept, with its kind
    folder, and listed in ``kept``: clearing never takes the cases of a running run.

    Raises
    ------
    ValueError
        An unknown kind (``check_cache_kinds``), before anything is removed.
    """
    from ocp.native.folder_lock import lock_holder, try_lock

    removed = []
    for usage in cache_usage(kinds):
        if usage.path.is_symlink():
            usage.path.unlink()
            removed.append(usage)
            continue
        if not usage.path.is_dir():
            removed.append(usage)
            continue
        kept: list[tuple[Path, int | None]] = []
        kept_bytes = 0
        for entry in sorted(usage.path.iterdir()):
            if entry.is_dir() and not entry.is_symlink():
                lock = try_lock(entry, create=False)
                if lock is None:
                    kept.append((entry, lock_holder(entry)))
                    kept_bytes += _size(entry)
                    continue
                with lock:
                    shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
        if not kept:
            with contextlib.suppress(OSError):
                usage.path.rmdir()
        removed.append(
            CacheUsage(
                usage.kind,
                usage.path,
                usage.entries - len(kept),
                usage.bytes - kept_bytes,
                tuple(kept),
            )
        )
    return removed
