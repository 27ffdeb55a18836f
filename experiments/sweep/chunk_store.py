"""The chunk files of a sweep: ``ChunkStore``, ``TableSetStore``, their checksums, the
removal of killed writers' temporaries, and the sweep's fingerprint.

The parent process writes every finished chunk through ``ChunkStore``: Parquet, written to
a temporary file and moved into place with ``os.replace``, with the chunk number, row count
and the sweep's fingerprint (a hash of everything that determines the results,
``config_fingerprint``) in the Parquet metadata, and the SHA-256 of the file's bytes beside
it. With ``resume`` a chunk file is reused only when it reads back with that chunk number,
row count and fingerprint and its bytes still have that checksum (a flipped bit that
Parquet reads back without complaint is caught); a corrupt or stale file is recomputed and
reported. Opening a store removes the temporaries of writers that were killed;
``remove`` deletes a store's chunks once its run's result folder is written.

A run owns its chunk folder (``sweep.ownership.owned_store``): it holds the folder's lock
(``ocp.native.folder_lock``) from before its first chunk until it has read them all back,
and ``remove`` as well as ``experiments cache clear`` leave a folder alone while another
process holds it. A second run of the same config, started while the first one holds the
default folder, computes its cases in a private folder ``<folder>.run-<pid>`` of its own
(removed at its end; not resumable); an explicit ``chunk_dir`` in use is refused. A chunk
that is missing when it is read (removed by hand) is ``IncompleteResult`` (exit 3), never
an empty table.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel

from experiments.sweep.processes import process_alive
from ocp.native.cache import cache_key
from ocp.native.folder_lock import LOCK_FILE, FolderLock, try_lock
from solvers.result import SolveError

_META_KEY = b"imc_chunk"


@dataclass
class ChunkStore:
    """Chunk files ``chunk_<n>.parquet`` in ``folder``, stamped with ``fingerprint``, each
    with a sidecar ``chunk_<n>.sha256`` holding the SHA-256 of the Parquet file's bytes.

    Opening a store removes the temporaries (``.chunk_*.tmp-<pid>``) of writers whose process
    is gone (a killed run cannot remove its own).
    """

    folder: Path
    fingerprint: str
    #: this process's lock on ``folder`` while it owns it (``claim``), else None
    lock: FolderLock | None = field(default=None, init=False, repr=False, compare=False)
    #: a run's own folder beside a default folder in use (``owned_store``)
    private: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)
        remove_dead_temporaries(self.folder)

    def claim(self) -> bool:
        """Lock the folder for this process (creating it); False when another process
        holds it."""
        if self.lock is None or self.lock.fd is None:
            self.lock = try_lock(self.folder)
        return self.lock is not None

    def release(self) -> None:
        """Drop this process's lock (the chunks stay)."""
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def present(self, chunk: int) -> bool:
        """Whether the chunk's files are there (``check`` also reads them)."""
        return self.path(chunk).is_file() and self.checksum_path(chunk).is_file()

    def _missing(self, chunk: int) -> IncompleteResult:
        return IncompleteResult(
            f"chunk {chunk} is missing from {self.folder} (removed while the run used it); "
            "nothing was written"
        )

    def path(self, chunk: int) -> Path:
        return self.folder / f"chunk_{chunk:06d}.parquet"

    def checksum_path(self, chunk: int) -> Path:
        """The sidecar with the SHA-256 of the chunk's Parquet bytes."""
        return self.folder / f"chunk_{chunk:06d}.sha256"

    def write(self, chunk: int, table: pd.DataFrame) -> None:
        """Write atomically: temporary files in the same folder, then ``os.replace`` of the
        Parquet file and of its checksum (a kill between the two leaves a mismatch, which
        is recomputed, never a chunk taken for intact)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        final, final_sum = self.path(chunk), self.checksum_path(chunk)
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        tmp_sum = final_sum.with_name(f".{final_sum.name}.tmp-{os.getpid()}")
        try:
            _write_stamped(tmp, table, chunk, self.fingerprint)
            tmp_sum.write_text(f"{file_sha256(tmp)}  {final.name}\n")
            os.replace(tmp, final)
            os.replace(tmp_sum, final_sum)
        finally:
            tmp.unlink(missing_ok=True)
            tmp_sum.unlink(missing_ok=True)

    def check(self, chunk: int) -> str:
        """ "ok", "missing", or why the file cannot be reused."""
        path = self.path(chunk)
        if not path.is_file():
            return "missing"
        state = _check_stamped(path, chunk, self.fingerprint)
        if state != "ok":
            return state
        return _check_sums(path.parent, {path.name: _read_sum(self.checksum_path(chunk))})

    def read(self, chunk: int) -> pd.DataFrame:
        """The chunk's table.

        Raises
        ------
        IncompleteResult
            The chunk is missing.
        """
        try:
            return pq.read_table(self.path(chunk)).to_pandas()
        except FileNotFoundError:
            raise self._missing(chunk) from None

    def remove(self) -> list[Path]:
        """Remove the store's chunk files (and the dead writers' temporaries), then its
        folder when that is left empty; return what was removed. Nothing else in the folder
        is touched (a ``chunk_dir`` may hold the user's own files), links are not followed.
        A folder that another process holds (a run of the same config that started
        meanwhile and now owns the chunks) is left alone: nothing is removed.
        """
        lock = self.lock if self.lock is not None else try_lock(self.folder, create=False)
        if lock is None:
            return []
        try:
            removed = remove_dead_temporaries(self.folder)
            try:
                entries = sorted(self.folder.iterdir())
            except OSError:
                return removed
            for entry in entries:
                if not self._is_chunk(entry):
                    continue
                _remove_entry(entry)
                removed.append(entry)
            (self.folder / LOCK_FILE).unlink(missing_ok=True)  # ours: we hold it
            with contextlib.suppress(OSError):
                self.folder.rmdir()  # only when empty
            return removed
        finally:
            lock.release()
            self.lock = None

    def _is_chunk(self, entry: Path) -> bool:
        """Whether ``entry`` is one of this store's files (``chunk_<n>.parquet|.sha256``)."""
        name = re.fullmatch(r"chunk_[0-9]{6}\.(parquet|sha256)", entry.name)
        return name is not None and not entry.is_dir()


SUMS_FILE = "SHA256SUMS"


class TableSetStore(ChunkStore):
    """Chunks that are several named tables: folder ``chunk_<n>/`` in ``folder`` holding
    ``<name>.parquet`` per table, each stamped like a ``ChunkStore`` file, and ``SHA256SUMS``
    (``sha256sum`` format: the SHA-256 of each Parquet file's bytes). A chunk is written
    into a temporary folder that is renamed into place when complete, so a killed run
    leaves whole chunks or none."""

    def path(self, chunk: int) -> Path:
        return self.folder / f"chunk_{chunk:06d}"

    def write(self, chunk: int, tables: dict[str, pd.DataFrame]) -> None:  # type: ignore[override]
        final = self.path(chunk)
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        try:
            sums = []
            for name, table in tables.items():
                _write_stamped(tmp / f"{name}.parquet", table, chunk, self.fingerprint)
                sums.append(f"{file_sha256(tmp / f'{name}.parquet')}  {name}.parquet\n")
            (tmp / SUMS_FILE).write_text("".join(sums))
            shutil.rmtree(final, ignore_errors=True)  # a stale or corrupt chunk
            os.replace(tmp, final)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def check(self, chunk: int) -> str:
        """ "ok", "missing", or why the chunk cannot be reused (its first bad table)."""
        path = self.path(chunk)
        files = sorted(path.glob("*.parquet")) if path.is_dir() else []
        if not files:
            return "missing"
        for file in files:
            state = _check_stamped(file, chunk, self.fingerprint)
            if state != "ok":
                return f"{state} in {file.name}"
        try:
            listed = _parse_sums((path / SUMS_FILE).read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            return f"corrupt (no readable {SUMS_FILE})"
        if set(listed) != {f.name for f in files}:
            return f"corrupt ({SUMS_FILE} does not list the chunk's tables)"
        return _check_sums(path, listed)

    def _is_chunk(self, entry: Path) -> bool:
        """Whether ``entry`` is one of this store's case folders (``chunk_<n>/``)."""
        return entry.is_dir() and re.fullmatch(r"chunk_[0-9]{6}", entry.name) is not None

    def present(self, chunk: int) -> bool:
        """Whether the chunk's folder is there with its checksums."""
        return (self.path(chunk) / SUMS_FILE).is_file()

    def read(self, chunk: int) -> dict[str, pd.DataFrame]:  # type: ignore[override]
        """The chunk's tables by name.

        Raises
        ------
        IncompleteResult
            The chunk is missing (never an empty dict: that would drop the case).
        """
        try:
            listed = _parse_sums((self.path(chunk) / SUMS_FILE).read_text())
            return {
                Path(name).stem: pq.read_table(self.path(chunk) / name).to_pandas()
                for name in sorted(listed)
            }
        except (FileNotFoundError, ValueError):
            raise self._missing(chunk) from None


class IncompleteResult(SolveError):
    """A planned case or chunk is missing after its sweep: the run fails (exit 3) and names
    it, rather than write a result without it."""

    def __init__(self, message: str) -> None:
        RuntimeError.__init__(self, message)
        self.result, self.context = None, message

    def __reduce__(self):
        return type(self), (self.context,)


def file_sha256(path: Path) -> str:
    """The SHA-256 hex digest of the bytes of the file at ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _read_sum(path: Path) -> str | None:
    """The digest in a one-line sidecar, None when it is missing or unreadable."""
    try:
        return next(iter(_parse_sums(path.read_text()).values()), None)
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def _parse_sums(text: str) -> dict[str, str]:
    """``sha256sum`` lines (``<64 hex>  <file name>``) as {file name: digest}."""
    sums = {}
    for line in text.splitlines():
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise ValueError(f"not a sha256sum line: {line!r}")
        sums[name] = digest
    return sums


def _check_sums(folder: Path, sums: dict[str, str | None]) -> str:
    """ "ok" when each ``folder/<name>`` has the SHA-256 ``sums[name]``, else the reason."""
    for name, expected in sums.items():
        if expected is None:
            return f"corrupt (no checksum for {name})"
        if file_sha256(folder / name) != expected:
            return f"corrupt (checksum mismatch in {name})"
    return "ok"


_TEMPORARY = re.compile(r"\.chunk_[0-9]+(\.parquet|\.sha256)?\.tmp-([0-9]+)")


def remove_dead_temporaries(folder: Path) -> list[Path]:
    """Remove the ``.chunk_*.tmp-<pid>`` files and folders in ``folder`` whose writer
    process is gone; return what was removed. Live writers' temporaries are left alone.

    Parameters
    ----------
    folder
        A chunk folder (need not exist).
    """
    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _TEMPORARY.fullmatch(entry.name)
        if not match or process_alive(int(match.group(2))):
            continue
        _remove_entry(entry)
        removed.append(entry)
    return removed


def _write_stamped(path: Path, table: pd.DataFrame, chunk: int, fingerprint: str) -> None:
    """One Parquet file with the chunk number, row count and fingerprint in its metadata."""
    arrow = pa.Table.from_pandas(table.reset_index(drop=True), preserve_index=False)
    meta = dict(arrow.schema.metadata or {})
    meta[_META_KEY] = json.dumps(
        {"chunk": chunk, "rows": len(table), "fingerprint": fingerprint}
    ).encode()
    pq.write_table(arrow.replace_schema_metadata(meta), path)


def _check_stamped(path: Path, chunk: int, fingerprint: str) -> str:
    """ "ok", or why the stamped file at ``path`` cannot be reused."""
    try:
        meta = json.loads(pq.read_schema(path).metadata[_META_KEY])
        rows = pq.read_metadata(path).num_rows
        pq.read_table(path)  # reads every page: catches truncation and bad pages
    except Exception as exc:  # noqa: BLE001 - any read failure means corrupt
        return f"corrupt ({type(exc).__name__})"
    if meta.get("chunk") != chunk or meta.get("rows") != rows:
        return "corrupt (chunk number or row count does not match)"
    if meta.get("fingerprint") != fingerprint:
        return "stale (written by another configuration)"
    return "ok"


#: the fields of a sweep's config that say how or where it runs, not what it computes
HOW_AND_WHERE = frozenset({"name", "description", "executor", "resume", "chunk_dir", "keep_chunks"})


def config_fingerprint(
    config: BaseModel, exclude: set[str], module: str, extra: dict | None = None
) -> str:
    """``ocp.native.cache.cache_key`` of what determines a sweep's chunks: the config less
    the fields in ``exclude`` (those that only say how or where to run: ``HOW_AND_WHERE``
    and the kind's own), ``extra`` values,
    and the source of ``module`` and of every toolkit module it imports."""
    keep = config.model_dump(mode="json", exclude=exclude)
    keep.update(extra or {})
    return cache_key(keep, code=(module,))


def read_sweep(store: ChunkStore, chunks: Iterable[int]) -> pd.DataFrame:
    """All chunks, concatenated in chunk order."""
    return pd.concat([store.read(c) for c in chunks], ignore_index=True)


def _remove_entry(entry: Path) -> None:
    """Remove a file, a symlink (not what it points to) or a whole folder, ignoring what
    is already gone."""
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry, ignore_errors=True)
    else:
        entry.unlink(missing_ok=True)
