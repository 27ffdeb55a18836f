"""Chunked sweeps (experiments/sweep/executor.py and chunk_store.py): atomic chunks, resume,
worker/chunk invariance."""

import gc
import multiprocessing.queues
import os
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError

from experiments.sweep.chunk_store import ChunkStore, read_sweep
from experiments.sweep.executor import ExecutorConfig, LocalExecutor, make_executor, run_sweep


@dataclass
class ToyTask:
    """Deterministic chunks; ``fail_at`` simulates a kill while that chunk runs."""

    fail_at: int | None = None

    def setup(self) -> None:
        pass

    def run_chunk(self, chunk: int) -> pd.DataFrame:
        if chunk == self.fail_at:
            raise KeyboardInterrupt("simulated kill")
        rng = np.random.default_rng(chunk)
        return pd.DataFrame({"chunk": chunk, "value": rng.random(5)})


@dataclass
class HalfSentTask:
    """Chunk 0 returns; chunk 1 leaves half a result message in the pool's result pipe and
    hangs, as a worker killed while it sends its result does."""

    marker: str

    def setup(self) -> None:
        pass

    def run_chunk(self, chunk: int) -> pd.DataFrame:
        if chunk == 0:
            return pd.DataFrame({"chunk": [0]})
        (result_queue,) = [
            o for o in gc.get_objects() if isinstance(o, multiprocessing.queues.SimpleQueue)
        ]
        os.write(result_queue._writer.fileno(), struct.pack("!i", 1 << 20) + b"half")
        Path(self.marker).touch()
        time.sleep(3600)
        raise AssertionError("not reached")


def test_an_interrupt_ends_a_pool_whose_result_pipe_holds_half_a_message(tmp_path):
    marker = tmp_path / "half_sent"
    chunks = LocalExecutor(workers=2).map_chunks(HalfSentTask(str(marker)), [0, 1])
    assert next(chunks)[0] == 0  # suspended inside the pool, chunk 1 still running
    deadline = time.monotonic() + 120
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    ended: list[BaseException] = []

    def interrupt() -> None:
        try:
            chunks.throw(KeyboardInterrupt)
        except BaseException as exc:  # noqa: BLE001 - the interrupt is what should come back
            ended.append(exc)

    thread = threading.Thread(target=interrupt, daemon=True)
    thread.start()
    thread.join(timeout=60)  # a bound on a hang, not a timing assertion
    assert not thread.is_alive(), "the pool's shutdown hung on the half-sent result"
    assert len(ended) == 1 and isinstance(ended[0], KeyboardInterrupt)


def test_resume_after_kill_and_corrupt_chunk(tmp_path):
    store = ChunkStore(tmp_path / "chunks", "fp1")
    ex = LocalExecutor(workers=1)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(ToyTask(fail_at=2), range(4), store, ex)
    assert [store.check(c) for c in range(4)] == ["ok", "ok", "missing", "missing"]
    assert not list((tmp_path / "chunks").glob(".*tmp*"))  # no half-written file left
    store.path(1).write_bytes(store.path(1).read_bytes()[:50])  # truncated by the kill
    log = run_sweep(ToyTask(), range(4), store, ex)
    assert log.reused == [0] and log.computed == [1, 2, 3]
    assert log.recomputed[1].startswith("corrupt")
    fresh = ChunkStore(tmp_path / "fresh", "fp1")
    run_sweep(ToyTask(), range(4), fresh, ex, resume=False)
    pd.testing.assert_frame_equal(read_sweep(store, range(4)), read_sweep(fresh, range(4)))


def test_stale_fingerprint_is_recomputed(tmp_path):
    run_sweep(ToyTask(), range(2), ChunkStore(tmp_path, "old"), LocalExecutor(1))
    log = run_sweep(ToyTask(), range(2), ChunkStore(tmp_path, "new"), LocalExecutor(1))
    assert log.computed == [0, 1] and all(v.startswith("stale") for v in log.recomputed.values())
    again = run_sweep(ToyTask(), range(2), ChunkStore(tmp_path, "new"), LocalExecutor(1))
    assert again.reused == [0, 1] and again.computed == []


def test_executor_config():
    assert isinstance(make_executor(ExecutorConfig()), LocalExecutor)
    with pytest.raises(ValidationError):
        ExecutorConfig(kind="spark")
    with pytest.raises(ValidationError):
        ExecutorConfig(workers=0)
    with pytest.raises(ValidationError):
        ExecutorConfig(threads=2)


def _config(polynomial_file, chunk_dir, chunk_size, workers):
    from experiments.kinds.static_postures.run import Config

    return Config(
        name="t",
        kind="static_postures",
        polynomial_file=polynomial_file,
        n_postures=120,
        chunk_size=chunk_size,
        stiffness_levels=["any", 1],
        executor={"workers": workers},
        chunk_dir=str(chunk_dir),
    )


def _results(table: pd.DataFrame) -> pd.DataFrame:
    keep = [c for c in table.columns if not c.startswith("seconds_")]
    return table[keep].sort_values(["posture", "stiffness"]).reset_index(drop=True)


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_chunks_and_workers_do_not_change_results(polynomial_file, tmp_path):
    from experiments.kinds.static_postures.sweep import sweep

    one, log1, _ = sweep(_config(polynomial_file, tmp_path / "a", 120, 1))
    many, log2, _ = sweep(_config(polynomial_file, tmp_path / "b", 25, 2))
    assert len(log1.computed) == 1 and len(log2.computed) == 5
    assert len(one) == 240 and one["success"].all()
    pd.testing.assert_frame_equal(_results(one), _results(many), check_exact=True)


def test_static_sweep_resumes_to_identical_tables(polynomial_file, tmp_path):
    from experiments.kinds.static_postures.sweep import StaticSweepTask, sweep
    from experiments.sweep.chunk_store import ChunkStore as Store

    cfg = _config(polynomial_file, tmp_path / "c", 40, 1)
    store = Store(tmp_path / "c", cfg.fingerprint())
    run_sweep(StaticSweepTask(cfg), [0], store, LocalExecutor(1))  # killed after chunk 0
    store.path(2).write_bytes(b"PAR1 not a parquet file")  # a chunk torn by the kill
    resumed, log, _ = sweep(cfg)
    assert log.reused == [0] and log.computed == [1, 2] and 2 in log.recomputed
    fresh, _, _ = sweep(_config(polynomial_file, tmp_path / "d", 40, 1))
    pd.testing.assert_frame_equal(_results(resumed), _results(fresh), check_exact=True)


def test_dask_local_cluster_equals_the_local_pool(tmp_path):
    pytest.importorskip("dask.distributed")
    from experiments.sweep.executor import DaskExecutor

    local = ChunkStore(tmp_path / "local", "fp")
    dask = ChunkStore(tmp_path / "dask", "fp")
    run_sweep(ToyTask(), range(6), local, LocalExecutor(workers=2))
    log = run_sweep(ToyTask(), range(6), dask, make_executor(ExecutorConfig(kind="dask")))
    assert isinstance(make_executor(ExecutorConfig(kind="dask")), DaskExecutor)
    assert log.executor == "dask" and log.workers == 2 and log.computed == list(range(6))
    assert log.chunk_seconds > 0 and log.seconds > 0  # the workers' chunk times came back
    assert log.overhead_fraction < 1.0  # so part of the wall time is counted inside chunks
    pd.testing.assert_frame_equal(read_sweep(local, range(6)), read_sweep(dask, range(6)))
    for c in range(6):  # the chunk files themselves are byte-identical
        assert local.path(c).read_bytes() == dask.path(c).read_bytes()


def test_sweep_log_overhead():
    from experiments.sweep.executor import SweepLog

    log = SweepLog(computed=[0, 1, 2, 3], seconds=10.0, chunk_seconds=18.0, workers=2)
    assert log.overhead_fraction == pytest.approx(0.1)
    assert log.as_dict()["scheduling_overhead_fraction"] == pytest.approx(0.1)
    assert SweepLog().overhead_fraction == 0.0
    # one chunk keeps one worker busy, whatever the pool: 1 - 5 / (1 x 10)
    assert SweepLog(computed=[0], seconds=10.0, chunk_seconds=5.0, workers=4).overhead_fraction == (
        pytest.approx(0.5)
    )
    # chunk time above busy x wall (clock skew between processes) clips to 0, never negative
    skewed = SweepLog(computed=[0, 1], seconds=1.0, chunk_seconds=3.0, workers=2)
    assert skewed.overhead_fraction == 0


def test_executor_address_is_never_read_from_a_config(monkeypatch):
    """A shared YAML must not be able to point this process at a Dask scheduler (which can
    make it unpickle anything): the address comes from --dask-address or the environment."""
    from experiments.sweep.executor import DASK_ADDRESS_ENV, use_dask_address

    for kind in ("local", "dask"):
        with pytest.raises(ValidationError, match="give it as --dask-address or IMC_DASK"):
            ExecutorConfig(kind=kind, address="tcp://localhost:8786")
    monkeypatch.delenv(DASK_ADDRESS_ENV, raising=False)
    dask = ExecutorConfig(kind="dask")
    assert make_executor(dask).address is None  # a LocalCluster
    monkeypatch.setenv(DASK_ADDRESS_ENV, "tcp://from-env:8786")
    assert make_executor(dask).address == "tcp://from-env:8786"
    with use_dask_address("tls://from-cli:8786"):
        assert make_executor(dask).address == "tls://from-cli:8786"
    assert make_executor(dask).address == "tcp://from-env:8786"
    monkeypatch.setenv(DASK_ADDRESS_ENV, "scheduler:8786")
    with pytest.raises(ValueError, match="IMC_DASK_ADDRESS: 'scheduler:8786' is not a Dask"):
        make_executor(dask)


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_static_sweep_on_dask_equals_the_local_run(polynomial_file, tmp_path):
    pytest.importorskip("dask.distributed")
    from experiments.kinds.static_postures.sweep import sweep

    local, _, _ = sweep(_config(polynomial_file, tmp_path / "local", 40, 1))
    config = _config(polynomial_file, tmp_path / "dask", 40, 2)
    config = config.model_copy(update={"executor": ExecutorConfig(kind="dask", workers=2)})
    on_dask, log, _ = sweep(config)
    assert log.executor == "dask" and log.computed == [0, 1, 2]
    pd.testing.assert_frame_equal(_results(local), _results(on_dask), check_exact=True)
