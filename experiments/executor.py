"""Chunked, resumable sweeps: one small executor interface, one chunk store.

A sweep is a ``ChunkTask`` (picklable; ``setup()`` builds its heavy state once per
worker process, ``run_chunk(chunk)`` returns one tidy ``pandas.DataFrame`` that depends on
the chunk number only) run over a list of chunk numbers by an executor:

- ``kind: local`` (the default): ``workers`` processes of a ``concurrent.futures`` process
  pool (``workers: 1`` runs in-process).
- ``kind: dask``: a ``dask.distributed`` cluster. With a scheduler address from the command
  line (``--dask-address tcp://host:8786``) or the environment (``IMC_DASK_ADDRESS``),
  never from a YAML file, it connects to that running scheduler; without one it starts a
  ``LocalCluster`` of ``workers`` single-threaded worker processes. The task is scattered
  once to every worker, and each worker sets it up once (the task caches its own heavy
  state).

Pool workers ignore SIGINT (the parent stops the pool: Ctrl-C ends the run with the
finished chunks kept) and die with their parent (``die_with_parent``).

Each chunk runs with one OpenBLAS thread, so results do not depend on the executor, on the
number of workers or on how the sweep was split. ``make_executor`` is the one place that
maps ``kind`` to an executor; an executor needs only ``map_chunks(task, chunks)``, which
yields ``(chunk, ChunkResult)`` as chunks finish. A ``ChunkResult`` carries the worker-side
seconds, so ``SweepLog.overhead_fraction`` can say how much of the wall time went to
scheduling, process start-up, transfer and idle workers rather than to chunks.

The parent process writes every finished chunk through ``ChunkStore``: Parquet, written to
a temporary file and moved into place with ``os.replace``, with the chunk number, row count
and the sweep's fingerprint (a hash of everything that determines the results) in the
Parquet metadata, and the SHA-256 of the file's bytes beside it. With ``resume`` a chunk
file is reused only when it reads back with that chunk number, row count and fingerprint
and its bytes still have that checksum (a flipped bit that Parquet reads back without
complaint is caught); a corrupt or stale file is recomputed and reported. Opening a store
removes the temporaries of writers that were killed.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import hashlib
import json
import multiprocessing
import os
import re
import shutil
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ocp.native.blas import blas_threads
from ocp.native.fingerprint import code_fingerprint

_META_KEY = b"imc_chunk"


class ChunkTask(Protocol):
    """A sweep: build state once per process, then compute chunks by number."""

    def setup(self) -> None: ...

    def run_chunk(self, chunk: int) -> pd.DataFrame: ...


DASK_ADDRESS_ENV = "IMC_DASK_ADDRESS"


class ExecutorConfig(BaseModel):
    """How a sweep runs: ``{kind: local, workers: N}`` or ``{kind: dask}``.

    The address of an existing Dask scheduler is not part of the config: a client unpickles
    whatever that scheduler and its workers send, so it comes from the person running the
    command (``--dask-address`` or the environment variable ``IMC_DASK_ADDRESS``), never
    from a YAML file that may have been shared (docs/experiments.md, "Trust boundary").
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["local", "dask"] = "local"
    workers: int = Field(
        2, ge=1, le=256, description="processes of the local pool, or of the Dask LocalCluster"
    )
    start_method: Literal["spawn", "forkserver", "fork"] = Field(
        "spawn", description="local pool only"
    )

    @model_validator(mode="before")
    @classmethod
    def _no_address_in_a_file(cls, data: Any) -> Any:
        if isinstance(data, dict) and "address" in data:
            if data["address"] is None:  # as in config.yaml of folders written before
                return {k: v for k, v in data.items() if k != "address"}
            raise ValueError(
                "executor.address is not read from a config (a Dask scheduler can make this "
                f"process run any code); give it as --dask-address or {DASK_ADDRESS_ENV}"
            )
        return data


_DASK_ADDRESS: list[str | None] = [None]


@contextlib.contextmanager
def use_dask_address(address: str | None) -> Iterator[None]:
    """Within the block, ``make_executor`` connects a ``kind: dask`` sweep to the scheduler
    at ``address`` (``--dask-address``); ``None`` leaves ``IMC_DASK_ADDRESS``, else a
    LocalCluster.

    Raises
    ------
    ValueError
        ``address`` is not of the form ``protocol://host:port``.
    """
    if address is not None:
        check_dask_address(address, "--dask-address")
    previous, _DASK_ADDRESS[0] = _DASK_ADDRESS[0], address
    try:
        yield
    finally:
        _DASK_ADDRESS[0] = previous


def check_dask_address(address: str, source: str) -> str:
    """``address`` when it reads ``protocol://host[:port]`` (tcp, tls, ucx, inproc, ws, wss).

    Raises
    ------
    ValueError
        One line naming ``source`` and the allowed form.
    """
    protocol, sep, rest = address.partition("://")
    if not sep or protocol not in {"tcp", "tls", "ucx", "inproc", "ws", "wss"} or not rest:
        raise ValueError(
            f"{source}: {address!r} is not a Dask scheduler address "
            "(allowed: protocol://host:port, e.g. tcp://scheduler:8786 or tls://...)"
        )
    return address


def dask_address() -> str | None:
    """The scheduler address for ``kind: dask``: ``--dask-address``, else
    ``IMC_DASK_ADDRESS``, else None (a LocalCluster)."""
    if _DASK_ADDRESS[0] is not None:
        return _DASK_ADDRESS[0]
    env = os.environ.get(DASK_ADDRESS_ENV, "").strip()
    return check_dask_address(env, DASK_ADDRESS_ENV) if env else None


@dataclass
class ChunkResult:
    """One finished chunk: its table and the seconds the worker spent on it (set-up included
    for the first chunk a worker runs)."""

    table: pd.DataFrame
    seconds: float
    worker: str


class LocalExecutor:
    """A process pool of ``workers`` processes (in-process when ``workers == 1``)."""

    kind = "local"

    def __init__(self, workers: int = 2, start_method: str = "spawn") -> None:
        if workers < 1:
            raise ValueError(f"workers: must be >= 1, got {workers}")
        self.workers, self.start_method = workers, start_method

    def map_chunks(
        self, task: ChunkTask, chunks: Iterable[int]
    ) -> Iterator[tuple[int, ChunkResult]]:
        """Yield (chunk, ChunkResult) as chunks finish (in any order)."""
        chunks = list(chunks)
        if not chunks:
            return
        if self.workers == 1 or len(chunks) == 1:
            for c in chunks:
                yield c, _run_in_process(task, c)
            return
        ctx = multiprocessing.get_context(self.start_method)
        with cf.ProcessPoolExecutor(
            max_workers=min(self.workers, len(chunks)),
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(task, os.getpid()),
        ) as pool:
            futures = {pool.submit(_worker_run, c): c for c in chunks}
            try:
                for fut in cf.as_completed(futures):
                    yield futures[fut], fut.result()
            except Exception:  # a failed chunk stops the sweep: queued chunks never start
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            except BaseException:  # Ctrl-C, SystemExit: stop the running chunks too
                _terminate_workers(pool)
                raise


def _terminate_workers(pool: cf.ProcessPoolExecutor) -> None:
    """End the pool's worker processes now (an interrupt should not wait for running
    chunks; finished chunks are already written) and shut the pool down."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Chunks on a ``dask.distributed`` cluster: the one at ``address``, or a LocalCluster."""

    kind = "dask"

    def __init__(self, workers: int = 2, address: str | None = None) -> None:
        self.workers, self.address = workers, address

    def map_chunks(
        self, task: ChunkTask, chunks: Iterable[int]
    ) -> Iterator[tuple[int, ChunkResult]]:
        """Yield (chunk, ChunkResult) as chunks finish (in any order)."""
        from dask.distributed import Client, LocalCluster, as_completed

        chunks = list(chunks)
        if not chunks:
            return
        with contextlib.ExitStack() as stack:
            if self.address is None:
                cluster = stack.enter_context(
                    LocalCluster(
                        n_workers=self.workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                    )
                )
                client = stack.enter_context(Client(cluster))
            else:
                try:
                    client = stack.enter_context(Client(self.address, timeout=30))
                except OSError as exc:
                    raise ValueError(
                        f"--dask-address: cannot reach Dask scheduler {self.address} ({exc})"
                    ) from None
                self.workers = max(1, len(client.scheduler_info()["workers"]))
            shared = client.scatter(task, broadcast=True)
            futures = client.map(_run_in_process, [shared] * len(chunks), chunks, pure=False)
            chunk_of = {f.key: c for f, c in zip(futures, chunks, strict=True)}
            for future in as_completed(futures):
                yield chunk_of[future.key], future.result()


def make_executor(config: ExecutorConfig) -> LocalExecutor | DaskExecutor:
    """The executor of a config (the one place a new ``kind`` is added)."""
    if config.kind == "local":
        return LocalExecutor(config.workers, config.start_method)
    if config.kind == "dask":
        return DaskExecutor(config.workers, dask_address())
    raise ValueError(f"executor.kind: unknown executor {config.kind!r}; allowed: local, dask")


# Process-local state of a pool worker: the task handed over by the pool initializer; it is
# set up by the first chunk the worker runs.
_WORKER_TASK: dict[str, ChunkTask] = {}


def _worker_init(task: ChunkTask, parent: int) -> None:
    """Pool worker start-up: keep the task, ignore Ctrl-C (the parent stops the pool, so a
    terminal's SIGINT to the whole process group prints nothing here), and die with the
    parent (``PR_SET_PDEATHSIG`` on Linux, else a thread polling ``os.getppid()``), so a
    killed run leaves no idle workers behind."""
    _WORKER_TASK["task"] = task
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def die_with_parent(parent: int) -> None:
    """Make this process end when its parent process ends.

    On Linux the kernel sends SIGKILL when the parent exits (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a daemon thread checks ``os.getppid()`` every second and exits the process
    when it changed. A parent that is already gone ends the process at once.

    Parameters
    ----------
    parent
        The pid of the process that started this one (``os.getpid()`` in the parent).
    """
    ppid = os.getppid()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            if libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0) == 0:
                if not process_alive(parent) or os.getppid() != ppid:
                    os._exit(1)  # the parent died before the prctl call took effect
                return

    def watch() -> None:
        while True:
            if os.getppid() != ppid or not process_alive(parent):
                os._exit(1)
            time.sleep(1.0)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def process_alive(pid: int) -> bool:
    """Whether a process with this pid exists (signal 0; one owned by another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def _worker_run(chunk: int) -> ChunkResult:
    return _run_in_process(_WORKER_TASK["task"], chunk)


def _run_in_process(task: ChunkTask, chunk: int) -> ChunkResult:
    """Set the task up (a no-op after the first call) and run one chunk, timed."""
    t0 = time.perf_counter()
    with blas_threads(1):
        task.setup()
        table = task.run_chunk(chunk)
    return ChunkResult(table, time.perf_counter() - t0, f"{socket.gethostname()}:{os.getpid()}")


@dataclass
class ChunkStore:
    """Chunk files ``chunk_<n>.parquet`` in ``folder``, stamped with ``fingerprint``, each
    with a sidecar ``chunk_<n>.sha256`` holding the SHA-256 of the Parquet file's bytes.

    Opening a store removes the temporaries (``.chunk_*.tmp-<pid>``) of writers whose process
    is gone (a killed run cannot remove its own).
    """

    folder: Path
    fingerprint: str

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)
        remove_dead_temporaries(self.folder)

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
        return pq.read_table(self.path(chunk)).to_pandas()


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

    def read(self, chunk: int) -> dict[str, pd.DataFrame]:  # type: ignore[override]
        return {
            f.stem: pq.read_table(f).to_pandas() for f in sorted(self.path(chunk).glob("*.parquet"))
        }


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
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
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


def config_fingerprint(
    config: BaseModel, exclude: set[str], module: str, extra: dict | None = None
) -> str:
    """Hash of what determines a sweep's chunks: the config less the fields in ``exclude``
    (those that only say how or where to run), ``extra`` values, and the source of
    ``module`` and of every toolkit module it imports (``ocp.native.fingerprint``)."""
    keep = config.model_dump(mode="json", exclude=exclude)
    keep.update(extra or {})
    keep["code"] = code_fingerprint(module)
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class SweepLog:
    """What a sweep did: chunks computed, reused (resume) and recomputed with the reason,
    and where the wall time went."""

    computed: list[int] = field(default_factory=list)
    reused: list[int] = field(default_factory=list)
    recomputed: dict[int, str] = field(default_factory=dict)
    seconds: float = 0.0
    chunk_seconds: float = 0.0
    executor: str = "local"
    workers: int = 1

    @property
    def overhead_fraction(self) -> float:
        """Share of ``workers x wall`` not spent inside chunks: scheduling, process start-up,
        transfer, writing and idle workers at the tail. 0 when nothing was computed."""
        if not self.computed or self.seconds <= 0:
            return 0.0
        busy = min(self.workers, len(self.computed))
        return max(0.0, 1.0 - self.chunk_seconds / (busy * self.seconds))

    def as_dict(self) -> dict[str, Any]:
        """The manifest entry of the sweep."""
        return {
            "executor": self.executor,
            "workers": self.workers,
            "chunks_computed": len(self.computed),
            "chunks_reused": len(self.reused),
            "chunks_recomputed": {str(k): v for k, v in self.recomputed.items()},
            "wall_seconds": round(self.seconds, 3),
            "chunk_seconds": round(self.chunk_seconds, 3),
            "scheduling_overhead_fraction": round(self.overhead_fraction, 4),
        }


def run_sweep(
    task: ChunkTask,
    chunks: Iterable[int],
    store: ChunkStore,
    executor: LocalExecutor | DaskExecutor,
    resume: bool = True,
    on_chunk: Callable[[int, int, int], None] | None = None,
) -> SweepLog:
    """Compute every chunk not already finished in ``store`` (when ``resume``) and write it.

    ``on_chunk(chunk, done, total)`` is called after each chunk is written.
    """
    t0 = time.perf_counter()
    chunks = list(chunks)
    log = SweepLog()
    todo = []
    for c in chunks:
        state = store.check(c) if resume else "missing"
        if state == "ok":
            log.reused.append(c)
        else:
            if state != "missing":
                log.recomputed[c] = state
            todo.append(c)
    done = len(log.reused)
    for chunk, result in executor.map_chunks(task, todo):
        store.write(chunk, result.table)
        log.computed.append(chunk)
        log.chunk_seconds += result.seconds
        done += 1
        if on_chunk is not None:
            on_chunk(chunk, done, len(chunks))
    log.computed.sort()
    log.seconds = time.perf_counter() - t0
    log.executor, log.workers = executor.kind, executor.workers
    return log


def read_sweep(store: ChunkStore, chunks: Iterable[int]) -> pd.DataFrame:
    """All chunks, concatenated in chunk order."""
    return pd.concat([store.read(c) for c in chunks], ignore_index=True)
