"""Process lifetime: whether a process still exists, a child that dies with its parent,
and a pool ended at once.

``process_alive`` tells the leftovers of killed runs (result-folder partials, chunk
temporaries) from those of live ones; ``die_with_parent`` ties a pool worker to the run
that started it, so a killed run leaves no idle workers behind; ``terminate_pool`` ends a
process pool's workers at once (an interrupt) without its shutdown hanging on a half-sent
result.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import multiprocessing.connection
import os
import signal
import sys
import threading
import time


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


def terminate_pool(pool: cf.ProcessPoolExecutor, grace: float = 10.0) -> None:
    """End the pool's worker processes now (an interrupt should not wait for running
    chunks; finished chunks are already written) and shut the pool down.

    Workers get SIGTERM, then SIGKILL after ``grace`` seconds. A worker ended while it was
    sending a result leaves half a message in the pool's result pipe. The pool's manager
    thread then waits for the rest forever, because this process holds a write end of that
    pipe too, so no end-of-file comes (Python 3.11-3.13; 3.14 adds
    ``ProcessPoolExecutor.terminate_workers``). Once every worker is gone, closing that
    end turns the wait into end-of-file, which the pool handles as a broken pool, and
    ``shutdown`` returns.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in _still_running(processes, grace):
        with contextlib.suppress(Exception):
            process.kill()
    _still_running(processes, grace)
    result_queue = getattr(pool, "_result_queue", None)
    with contextlib.suppress(Exception):
        result_queue._writer.close()
    pool.shutdown(wait=True, cancel_futures=True)


def _still_running(processes: list, seconds: float) -> list:
    """Those of ``processes`` still running after waiting up to ``seconds`` for them."""
    deadline = time.monotonic() + seconds
    alive = [p for p in processes if p.exitcode is None]
    while alive and time.monotonic() < deadline:
        multiprocessing.connection.wait([p.sentinel for p in alive], deadline - time.monotonic())
        alive = [p for p in alive if p.exitcode is None]
    return alive
