"""The toolkit's end of the OpenSim worker process (``ocp/opensim/worker.py``).

OpenSim is never imported into the toolkit's process (its bundled libcasadi clashes with
the ``casadi`` package). ``OpenSimWorker`` starts ``python worker.py`` once, sends one JSON
request per line and reads one JSON reply per line; arrays pass through ``.npz`` files
in a private temporary folder. The interpreter is the current one, or the one named by
the environment variable ``IMC_OPENSIM_PYTHON`` (a Python where ``opensim`` 4.6 is
installed, numpy too).
"""

from __future__ import annotations

import atexit
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ocp.errors import InputError

__all__ = [
    "OpenSimError",
    "OpenSimInputError",
    "OpenSimWorker",
    "opensim_available",
    "opensim_python",
    "worker",
]

WORKER = Path(__file__).with_name("worker.py")


class OpenSimError(RuntimeError):
    """OpenSim is not installed, or the worker process failed a request."""


class OpenSimInputError(OpenSimError, InputError):
    """Bad input on the OpenSim side: opensim is not installed for an ``.osim`` model the
    user asked for, or OpenSim cannot load the user's file (the worker's
    ``ModelFileError``). Exit 2, not an internal error."""


def opensim_python() -> str:
    """The interpreter that runs the worker: ``IMC_OPENSIM_PYTHON`` or this one."""
    return os.environ.get("IMC_OPENSIM_PYTHON") or sys.executable


def opensim_available() -> bool:
    """True when the worker's interpreter can import ``opensim`` (checked without
    importing it here: a spec lookup for this interpreter, a subprocess for another)."""
    python = opensim_python()
    if python == sys.executable:
        return importlib.util.find_spec("opensim") is not None
    done = subprocess.run(
        [python, "-c", "import opensim"], capture_output=True, timeout=120, check=False
    )
    return done.returncode == 0


class OpenSimWorker:
    """One OpenSim worker process, kept for the lifetime of this object.

    ``request(command, **args)`` returns the worker's result; ``arrays`` puts numpy
    arrays into a file the worker reads (``save``) and ``load`` reads the file it wrote.
    """

    def __init__(self) -> None:
        if not opensim_available():
            raise OpenSimInputError(
                "opensim is not installed in "
                f"{opensim_python()}; pip install 'inverse-motor-control[opensim]' "
                "(or point IMC_OPENSIM_PYTHON at a Python with opensim 4.6)"
            )
        self.folder = Path(tempfile.mkdtemp(prefix="imc-opensim-"))
        self._count = 0
        self._lock = threading.Lock()
        self._stderr = open(self.folder / "worker_stderr.txt", "w+b")  # noqa: SIM115
        self._process = subprocess.Popen(
            [opensim_python(), str(WORKER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            text=True,
            bufsize=1,
        )

    def file(self, stem: str) -> Path:
        """A fresh path in the worker's exchange folder."""
        self._count += 1
        return self.folder / f"{stem}_{self._count}.npz"

    def save(self, stem: str, **arrays: np.ndarray) -> str:
        """Write ``arrays`` to a fresh ``.npz`` for the worker; its path as text."""
        path = self.file(stem)
        np.savez(path, **arrays)
        return str(path)

    @staticmethod
    def load(path: str | Path) -> dict[str, np.ndarray]:
        """The arrays of an ``.npz`` the worker wrote (the file is removed)."""
        with np.load(path) as data:
            out = {k: np.array(data[k]) for k in data.files}
        Path(path).unlink(missing_ok=True)
        return out

    def request(self, command: str, **args: Any) -> Any:
        """Send one request and wait for its reply.

        Raises
        ------
        OpenSimInputError
            OpenSim cannot load the model file of the request (the reason whole).
        OpenSimError
            The worker died or the request failed there (its message is kept).
        """
        with self._lock:
            if self._process.poll() is not None:
                raise OpenSimError(f"opensim worker exited ({self._process.returncode})")
            self._process.stdin.write(json.dumps({"command": command, "args": args}) + "\n")
            self._process.stdin.flush()
            line = self._process.stdout.readline()
        if not line:
            self._stderr.seek(0)
            tail = self._stderr.read().decode(errors="replace")[-2000:]
            raise OpenSimError(f"opensim worker died during {command!r}: {tail}")
        reply = json.loads(line)
        if not reply["ok"]:
            if reply.get("input"):
                raise OpenSimInputError(reply["error"].removeprefix("ModelFileError: "))
            raise OpenSimError(f"opensim {command}: {reply['error']}")
        return reply["result"]

    def close(self) -> None:
        """Stop the worker and remove its exchange folder."""
        if self._process.poll() is None:
            self._process.stdin.close()
            try:
                self._process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        for stream in (self._process.stdin, self._process.stdout, self._stderr):
            if stream is not None and not stream.closed:
                stream.close()
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> OpenSimWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_SHARED: OpenSimWorker | None = None


def worker() -> OpenSimWorker:
    """The process-wide worker, started on first use and stopped at exit."""
    global _SHARED
    if _SHARED is None or _SHARED._process.poll() is not None:
        _SHARED = OpenSimWorker()
        atexit.register(_SHARED.close)
    return _SHARED
