"""Chunked, resumable sweeps: one small executor interface, one chunk store.

A sweep is a ``ChunkTask`` (picklable; ``setup()`` builds its heavy state once per
worker process, ``run_chunk(chunk)`` returns one tidy ``pandas.DataFrame`` that depends on
the chunk number only) run over a list of chunk numbers by an executor:

- ``kind: local`` (the default): ``workers`` processes of a ``concurrent.futures`` process
  pool (``workers: 1`` runs in-process).
- ``kind: dask``: a ``dask.distributed`` cluster. With ``address: tcp://host:8786`` it
  connects to a running scheduler; without one it starts a ``LocalCluster`` of ``workers``
  single-threaded worker processes. The task is scattered once to every worker, and each
  worker sets it up once (the task caches its own heavy state).

Each chunk runs with one OpenBLAS thread, so results do not depend on the executor, on the
number of workers or on how the sweep was split. ``make_executor`` is the one place that
maps ``kind`` to an executor; an executor needs only ``map_chunks(task, chunks)``, which
yields ``(chunk, ChunkResult)`` as chunks finish. A ``ChunkResult`` carries the worker-side
seconds, so ``SweepLog.overhead_fraction`` can say how much of the wall time went to
scheduling, process start-up, transfer and idle workers rather than to chunks.

The parent process writes every finished chunk through ``ChunkStore``: Parquet, written to
a temporary file and moved into place with ``os.replace``, with the chunk number, row count
and the sweep's fingerprint (a hash of everything that determines the results) in the
Parquet metadata. With ``resume`` a chunk file is reused only when it reads back with that
chunk number, row count and fingerprint; a corrupt or stale file is recomputed and
reported.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import json
import multiprocessing
import os
import shutil
import socket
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


class ExecutorConfig(BaseModel):
    """How a sweep runs: ``{kind: local, workers: N}`` or ``{kind: dask, address: ...}``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["local", "dask"] = "local"
    workers: int = Field(
        2, ge=1, le=256, description="processes of the local pool, or of the Dask LocalCluster"
    )
    start_method: Literal["spawn", "forkserver", "fork"] = Field(
        "spawn", description="local pool only"
    )
    address: str | None = Field(
        None,
        description="kind dask: scheduler address (tcp://host:8786); none starts a LocalCluster",
    )

    @model_validator(mode="after")
    def _address_only_for_dask(self) -> ExecutorConfig:
        if self.address is not None and self.kind != "dask":
            raise ValueError("executor.address: only allowed with kind 'dask'")
        return self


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
            initargs=(task,),
        ) as pool:
            futures = {pool.submit(_worker_run, c): c for c in chunks}
            try:
                for fut in cf.as_completed(futures):
                    yield futures[fut], fut.result()
            except BaseException:  # a failed chunk stops the sweep: queued chunks never start
                pool.shutdown(wait=True, cancel_futures=True)
                raise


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
                        f"executor.address: cannot reach Dask scheduler {self.address} ({exc})"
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
        return DaskExecutor(config.workers, config.address)
    raise ValueError(f"executor.kind: unknown executor {config.kind!r}; allowed: local, dask")


# Process-local state of a pool worker: the task handed over by the pool initializer; it is
# set up by the first chunk the worker runs.
_WORKER_TASK: dict[str, ChunkTask] = {}


def _worker_init(task: ChunkTask) -> None:
    _WORKER_TASK["task"] = task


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
    """Chunk files ``chunk_<n>.parquet`` in ``folder``, stamped with ``fingerprint``."""

    folder: Path
    fingerprint: str

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)

    def path(self, chunk: int) -> Path:
        return self.folder / f"chunk_{chunk:06d}.parquet"

    def write(self, chunk: int, table: pd.DataFrame) -> None:
        """Write atomically: temporary file in the same folder, then ``os.replace``."""
        self.folder.mkdir(parents=True, exist_ok=True)
        final = self.path(chunk)
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        try:
            _write_stamped(tmp, table, chunk, self.fingerprint)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)

    def check(self, chunk: int) -> str:
        """ "ok", "missing", or why the file cannot be reused."""
        path = self.path(chunk)
        if not path.is_file():
            return "missing"
        return _check_stamped(path, chunk, self.fingerprint)

    def read(self, chunk: int) -> pd.DataFrame:
        return pq.read_table(self.path(chunk)).to_pandas()


class TableSetStore(ChunkStore):
    """Chunks that are several named tables: folder ``chunk_<n>/`` in ``folder`` holding
    ``<name>.parquet`` per table, each stamped like a ``ChunkStore`` file. A chunk is
    written into a temporary folder that is renamed into place when complete, so a killed
    run leaves whole chunks or none."""

    def path(self, chunk: int) -> Path:
        return self.folder / f"chunk_{chunk:06d}"

    def write(self, chunk: int, tables: dict[str, pd.DataFrame]) -> None:  # type: ignore[override]
        final = self.path(chunk)
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        try:
            for name, table in tables.items():
                _write_stamped(tmp / f"{name}.parquet", table, chunk, self.fingerprint)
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
        return "ok"

    def read(self, chunk: int) -> dict[str, pd.DataFrame]:  # type: ignore[override]
        return {
            f.stem: pq.read_table(f).to_pandas() for f in sorted(self.path(chunk).glob("*.parquet"))
        }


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
