"""Compile generated C into a cached shared library.

The toolkit generates C for two hot paths, the polynomial kinematics
(``ocp.polynomials.codegen``) and the static-CME active-set solver
(``solvers.box_lsq_native``). Both build through ``build_library``: the library is keyed
by ``ocp.native.cache.cache_key`` of its source, flags, compiler and CPU (a
``-march=native`` library never moves machines), compiled in a temporary folder, moved
into the cache atomically (``os.replace``), and rebuilt when the cached file cannot be loaded.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import logging
import os
import platform
import shutil
import subprocess
import sysconfig
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from ocp.native.cache import cache_key, cache_root

__all__ = [
    "CFLAGS",
    "build_library",
    "cpu_signature",
    "find_compiler",
    "load_extension",
    "python_include",
]

# Base flags of every generated library.
CFLAGS = ("-O3", "-fPIC", "-shared", "-fno-math-errno")

Handle = TypeVar("Handle")
_LOG = logging.getLogger(__name__)


def find_compiler() -> str | None:
    """Path of ``$CC``, gcc or cc, or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cpu_signature() -> str:
    """Model name and flags of this CPU, so that a -march=native library never moves machines."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.machine() + platform.processor()
    keep = [ln for ln in text.splitlines() if ln.startswith(("model name", "flags"))][:2]
    return "\n".join(keep)


def python_include() -> str | None:
    """Directory of ``Python.h``, or None (a library is then built for ctypes only)."""
    inc = sysconfig.get_paths().get("include")
    return inc if inc and (Path(inc) / "Python.h").is_file() else None


def load_extension(name: str, path: Path) -> Any:
    """Import the CPython extension module ``name`` from the shared library ``path``."""
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, str(path), loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def build_library(
    source: str,
    prefix: str,
    load: Callable[[Path, str], Handle],
    flags: Sequence[str] = CFLAGS,
    extra_args: Callable[[str], Sequence[str]] = lambda name: (),
    key_extra: str = "",
    directory: Path | None = None,
    compiler: str | None = None,
) -> tuple[Handle, bool]:
    """Compile ``source`` (or reuse the cached library) and load it.

    Parameters
    ----------
    source : C source text.
    prefix : file-name prefix; the library is ``<prefix>_<key>.so`` under ``directory``
        (default: the ``native`` subfolder of the cache root).
    load : ``load(path, name)`` opens the library (ctypes or an extension import) and
        returns the handle; an ``OSError`` from it marks a corrupt cache entry, rebuilt once.
    flags, extra_args : compiler flags; ``extra_args(name)`` adds name-dependent ones
        (placed after the flags), for example ``-DMODULE=name``.
    key_extra : anything else the library depends on (the Python ABI, say).

    Returns
    -------
    (handle, compiled) : ``compiled`` is False when the cached library was reused.

    Raises
    ------
    RuntimeError : no C compiler was found, or compiling failed (first line of stderr).
    """
    cc = compiler or find_compiler()
    if cc is None:
        raise RuntimeError("compiler: no C compiler found ($CC, gcc or cc)")
    source_sha = hashlib.sha256(source.encode()).hexdigest()
    name = f"{prefix}_{cache_key([source_sha, list(flags), cc, key_extra, cpu_signature()])}"
    out_dir = Path(directory) if directory is not None else cache_root("native")
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"{name}.so"
    if lib.is_file():
        try:
            handle = load(lib, name)
            _LOG.debug("cache: reused %s", lib)
            return handle, False
        except OSError:
            _LOG.warning("cache: %s cannot be loaded; rebuilding it", lib)
            lib.unlink(missing_ok=True)  # corrupt cache entry: rebuild it
    _LOG.info("compiling %s (cached in %s)", lib.name, out_dir)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        c_file = Path(tmp) / f"{name}.c"
        c_file.write_text(source)
        tmp_lib = Path(tmp) / lib.name
        proc = subprocess.run(
            [cc, *flags, *extra_args(name), "-o", str(tmp_lib), str(c_file), "-lm"],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["?"])[0]
            raise RuntimeError(f"compiler: {cc} failed: {first}")
        os.replace(tmp_lib, lib)
    return load(lib, name), True
