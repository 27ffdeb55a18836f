"""Limit numpy's OpenBLAS threads while fitting polynomials.

Forward selection is a long sequence of matrix-vector products of moderate size. With
OpenBLAS threads on a machine whose cores are busy with other work the threads spin and
wait on each other: on 2 shared cores one 7-DOF fit took 20x longer with 2 BLAS threads
than with 1. ``blas_threads(1)`` sets the thread count for the duration of a ``with``
block and restores it afterwards; it does nothing when the library is not found.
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


@lru_cache(maxsize=1)
def _openblas() -> tuple[ctypes._CFuncPtr, ctypes._CFuncPtr] | None:
    import numpy

    root = os.path.dirname(numpy.__file__)
    for path in glob.glob(os.path.join(root, os.pardir, "numpy.libs", "*openblas*")):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _NAMES:
            if hasattr(lib, get) and hasattr(lib, put):
                return getattr(lib, get), getattr(lib, put)
    return None


@contextlib.contextmanager
def blas_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` OpenBLAS threads (None: leave unchanged)."""
    funcs = _openblas() if n is not None else None
    if funcs is None:
        yield
        return
    get, put = funcs
    before = int(get())
    put(int(n))
    try:
        yield
    finally:
        put(before)
