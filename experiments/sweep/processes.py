"""Process lifetime: whether a process still exists, and a child that dies with its parent.

``process_alive`` tells the leftovers of killed runs (result-folder partials, chunk
temporaries) from those of live ones; ``die_with_parent`` ties a pool worker to the run
that started it, so a killed run leaves no idle workers behind.
"""

from __future__ import annotations

import contextlib
import ctypes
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
