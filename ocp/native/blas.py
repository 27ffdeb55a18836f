"""Limit OpenBLAS threads: numpy's and scipy's (polynomial fits) and the copy inside the
casadi wheel (IPOPT's MUMPS).

Forward selection is a long sequence of matrix-vector products of moderate size. With
OpenBLAS threads on a machine whose cores are busy with other work the threads spin and
wait on each other: on 2 shared cores one 7-DOF fit took 20x longer with 2 BLAS threads
than with 1. IPOPT on a movement OCP spends half its CPU in the kernel when MUMPS' BLAS
runs 2 threads (a grasp OCP: 6.4 s system time against 1.3 s with one thread), and two
OCPs side by side finish 10% sooner with one thread each (docs/dynamic_cmes.md).
``blas_threads(1)`` sets the thread count of every library found for the duration of a
``with`` block and restores it afterwards; it does nothing for a library not found.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from collections.abc import Iterator
from functools import lru_cache

_NAMES = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


def _functions(pattern: str) -> tuple[ctypes._CFuncPtr, ctypes._CFuncPtr] | None:
    """(get, set) thread-count functions of the first OpenBLAS matching ``pattern``."""
    for path in glob.glob(pattern):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _NAMES:
            if hasattr(lib, get) and hasattr(lib, put):
                return getattr(lib, get), getattr(lib, put)
    return None


@lru_cache(maxsize=1)
def _openblas() -> tuple[ctypes._CFuncPtr, ctypes._CFuncPtr] | None:
    """numpy's OpenBLAS."""
    import numpy

    root = os.path.dirname(numpy.__file__)
    return _functions(os.path.join(root, os.pardir, "numpy.libs", "*openblas*"))


@lru_cache(maxsize=1)
def _scipy_openblas() -> tuple[ctypes._CFuncPtr, ctypes._CFuncPtr] | None:
    """scipy's own OpenBLAS (its LAPACK: the QR of ``ocp.polynomials.compression``)."""
    import scipy

    root = os.path.dirname(scipy.__file__)
    return _functions(os.path.join(root, os.pardir, "scipy.libs", "*openblas*"))


@lru_cache(maxsize=1)
def _casadi_openblas() -> tuple[ctypes._CFuncPtr, ctypes._CFuncPtr] | None:
    """The OpenBLAS shipped in the casadi wheel (used by its MUMPS)."""
    import casadi

    return _functions(os.path.join(os.path.dirname(casadi.__file__), "libcasadi-tp-openblas.so*"))


@contextlib.contextmanager
def blas_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` OpenBLAS threads (None: leave unchanged)."""
    found = (_openblas(), _scipy_openblas(), _casadi_openblas()) if n else ()
    libraries = [f for f in found if f is not None]
    before = [int(get()) for get, _ in libraries]
    for _, put in libraries:
        put(int(n))
    try:
        yield
    finally:
        for (_, put), count in zip(libraries, before, strict=True):
            put(count)
