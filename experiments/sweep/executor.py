"""Chunked, resumable sweeps: one small executor interface, and ``run_sweep``.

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
finished chunks kept) and die with their parent (``experiments.sweep.processes.die_with_parent``).

Each chunk runs with one OpenBLAS thread, so results do not depend on the executor, on the
number of workers or on how the sweep was split. ``make_executor`` is the one place that
maps ``kind`` to an executor; an executor needs only ``map_chunks(task, chunks)``, which
yields ``(chunk, ChunkResult)`` as chunks finish. A ``ChunkResult`` carries the worker-side
seconds, so ``SweepLog.overhead_fraction`` can say how much of the wall time went to
scheduling, process start-up, transfer and idle workers rather than to chunks.

``run_sweep`` writes every finished chunk, in the parent process, through a chunk store
(``experiments.sweep.chunk_store``: atomic, checksummed, reused with ``resume`` when intact).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import signal
import socket
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, model_validator

from experiments.core.config import ConfigError
from experiments.sweep.chunk_store import ChunkStore, IncompleteResult
from experiments.sweep.processes import die_with_parent, terminate_pool
from ocp.native.blas import blas_threads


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
        raise ConfigError(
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
                terminate_pool(pool)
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
                    raise ConfigError(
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
    describe: Callable[[int], str] = lambda chunk: f"chunk {chunk}",
) -> SweepLog:
    """Compute every chunk not already finished in ``store`` (when ``resume``) and write it.

    ``on_chunk(chunk, done, total)`` is called after each chunk is written. Once every
    chunk ran, each one is checked to be on disk: a chunk that went missing meanwhile (a
    folder removed by hand) is computed once more (``recomputed`` says so), and one still
    missing then ends the sweep.

    Raises
    ------
    IncompleteResult
        A chunk is missing after its recomputation (exit 3; ``describe(chunk)`` names it).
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
    lost = [c for c in chunks if not store.present(c)]
    for chunk, result in executor.map_chunks(task, lost):
        store.write(chunk, result.table)
        log.recomputed[chunk] = "missing after the sweep (removed while the run used it)"
        log.chunk_seconds += result.seconds
    still = [c for c in chunks if not store.present(c)]
    if still:
        raise IncompleteResult(
            f"{describe(still[0])} is missing from {store.folder} after it was computed "
            f"twice ({len(still)} of {len(chunks)} missing); nothing was written"
        )
    log.computed.sort()
    log.seconds = time.perf_counter() - t0
    log.executor, log.workers = executor.kind, executor.workers
    return log
