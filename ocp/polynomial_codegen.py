"""Compiled fast path for a ``PolynomialSet``: CasADi C code generation + gcc + ctypes.

The set's SX function is generated as C, a small driver is appended (a batch loop with a
range check, and a timing loop that measures the compiled call without Python), and the
result is compiled into a shared library cached on disk under the user cache directory
(``$XDG_CACHE_HOME/inverse-motor-control`` or ``~/.cache/inverse-motor-control``), keyed
by a hash of the C source and compiler flags. It is written atomically (temp file, then
``os.replace``). ``fast_evaluator`` falls back to the numpy evaluator when no C compiler
is available.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ocp.polynomial_set import PolynomialSet

CFLAGS = ("-O2", "-fPIC", "-shared", "-fno-math-errno")
_FN = "imc_poly"

_DRIVER = r"""
#include <stdlib.h>
#include <time.h>

#define IMC_NQ {nq}
#define IMC_NM {nm}
static const double imc_lo[IMC_NQ] = {{ {lo} }};
static const double imc_hi[IMC_NQ] = {{ {hi} }};

/* Evaluate n postures q (n, NQ) row-major into L (n, NM) and M (n, NM, NQ).
   Returns 0, or -(1 + k * NQ + j) for the first posture k, DOF j out of range
   (only when check != 0). */
CASADI_SYMBOL_EXPORT long long imc_batch(const double* q, double* L, double* M, long long n,
                                         int check) {{
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  const casadi_real* arg[{sz_arg} + 1];
  casadi_real* res[{sz_res} + 1];
  for (long long k = 0; k < n; ++k) {{
    const double* qk = q + k * IMC_NQ;
    if (check) {{
      for (int j = 0; j < IMC_NQ; ++j) {{
        if (!(qk[j] >= imc_lo[j] && qk[j] <= imc_hi[j])) return -(1 + k * IMC_NQ + j);
      }}
    }}
    arg[0] = qk;
    res[0] = L + k * IMC_NM;
    res[1] = M + k * IMC_NM * IMC_NQ;
    if ({fn}(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}

/* Nanoseconds per single-posture call, cycling through n postures reps times. */
CASADI_SYMBOL_EXPORT double imc_bench(const double* q, double* L, double* M, long long n,
                                      long long reps) {{
  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (long long r = 0; r < reps; ++r) {{
    for (long long k = 0; k < n; ++k) imc_batch(q + k * IMC_NQ, L, M, 1, 0);
  }}
  clock_gettime(CLOCK_MONOTONIC, &t1);
  double ns = (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
  return ns / (double)(n * reps);
}}
"""


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/inverse-motor-control`` or ``~/.cache/inverse-motor-control``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "inverse-motor-control"


def c_source(pset: PolynomialSet) -> str:
    """C source of the set: CasADi's generated function plus the batch/timing driver."""
    import casadi as ca

    q = ca.SX.sym("q", pset.n_dofs)
    lengths, moments = pset.casadi_expressions(q)
    flat = ca.reshape(ca.densify(moments).T, pset.n_muscles * pset.n_dofs, 1)
    fun = ca.Function(_FN, [q], [lengths, flat])
    cg = ca.CodeGenerator(f"{_FN}.c", {"with_header": False})
    cg.add(fun)
    tol = 1e-9 * (pset.q_max - pset.q_min)
    return cg.dump() + _DRIVER.format(
        nq=pset.n_dofs,
        nm=pset.n_muscles,
        lo=", ".join(repr(float(v)) for v in pset.q_min - tol),
        hi=", ".join(repr(float(v)) for v in pset.q_max + tol),
        sz_iw=fun.sz_iw(),
        sz_w=fun.sz_w(),
        sz_arg=fun.sz_arg(),
        sz_res=fun.sz_res(),
        fn=_FN,
    )


def find_compiler() -> str | None:
    """Path of ``$CC``, gcc or cc, or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@dataclass
class CompiledPolynomialSet:
    """ctypes handle on a compiled set; same ``evaluate`` API as ``PolynomialSet``.

    Attributes:
        pset: the numpy set it was compiled from.
        library: path of the shared library.
        compile_seconds: seconds spent in the compiler (0 when loaded from the cache).
    """

    pset: PolynomialSet
    library: Path
    compile_seconds: float = 0.0
    _lib: Any = field(default=None, repr=False)
    _buf: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._lib = ctypes.CDLL(str(self.library))
        vp, ll = ctypes.c_void_p, ctypes.c_longlong
        self._lib.imc_batch.argtypes = [vp, vp, vp, ll, ctypes.c_int]
        self._lib.imc_batch.restype = ll
        self._lib.imc_bench.argtypes = [vp, vp, vp, ll, ll]
        self._lib.imc_bench.restype = ctypes.c_double
        nq, nm = self.pset.n_dofs, self.pset.n_muscles
        q1, l1, m1 = np.zeros(nq), np.zeros(nm), np.zeros((nm, nq))
        self._buf = {
            "q": q1,
            "L": l1,
            "M": m1,
            "ptr": (q1.ctypes.data, l1.ctypes.data, m1.ctypes.data),
        }

    @property
    def library_kilobytes(self) -> float:
        return self.library.stat().st_size / 1000.0

    def _raise(self, code: int, q: np.ndarray) -> None:
        k, j = divmod(-code - 1, self.pset.n_dofs)
        value = q.reshape(-1, self.pset.n_dofs)[k, j]
        msg = (
            f"q: posture {k} DOF {self.pset.dof_names[j]!r} = {value:.6g} "
            f"is outside [{self.pset.q_min[j]:.6g}, {self.pset.q_max[j]:.6g}]"
        )
        if self.pset.out_of_range == "error":
            raise ValueError(msg)
        warnings.warn(msg, stacklevel=3)

    def evaluate_one(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One posture (n_dofs,) -> (L (n_muscles,), M (n_muscles, n_dofs)); the returned
        arrays are internal buffers, overwritten by the next call (copy to keep)."""
        b = self._buf
        b["q"][:] = q
        code = self._lib.imc_batch(*b["ptr"], 1, self.pset.out_of_range != "ignore")
        if code:
            if code > 0:
                raise RuntimeError("compiled polynomial evaluation failed")
            self._raise(code, b["q"])
            self._lib.imc_batch(*b["ptr"], 1, 0)
        return b["L"], b["M"]

    def evaluate(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """Batch q (N, n_dofs) -> lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs)."""
        arr, single = self.pset._check(q)
        arr = np.ascontiguousarray(arr)
        n = arr.shape[0]
        lengths = np.empty((n, self.pset.n_muscles))
        moments = np.empty((n, self.pset.n_muscles, self.pset.n_dofs))
        ptrs = (arr.ctypes.data, lengths.ctypes.data, moments.ctypes.data)
        code = self._lib.imc_batch(*ptrs, n, self.pset.out_of_range != "ignore")
        if code:
            if code > 0:
                raise RuntimeError("compiled polynomial evaluation failed")
            self._raise(code, arr)
            self._lib.imc_batch(*ptrs, n, 0)
        if single:
            return lengths[0], moments[0]
        return lengths, moments

    def bench_ns(self, q: np.ndarray, reps: int = 100) -> float:
        """Nanoseconds per single-posture call measured inside C (no Python overhead)."""
        arr = np.ascontiguousarray(np.atleast_2d(np.asarray(q, dtype=float)))
        l1 = np.empty(self.pset.n_muscles)
        m1 = np.empty((self.pset.n_muscles, self.pset.n_dofs))
        return float(
            self._lib.imc_bench(arr.ctypes.data, l1.ctypes.data, m1.ctypes.data, arr.shape[0], reps)
        )


def compile_set(
    pset: PolynomialSet, directory: Path | None = None, compiler: str | None = None
) -> CompiledPolynomialSet:
    """Compile (or load from the cache) the shared library of ``pset``.

    Raises RuntimeError when no compiler is found or compilation fails.
    """
    import time

    cc = compiler or find_compiler()
    if cc is None:
        raise RuntimeError("compiler: no C compiler found ($CC, gcc or cc)")
    src = c_source(pset)
    key = hashlib.sha256((src + " ".join(CFLAGS) + cc).encode()).hexdigest()[:20]
    out_dir = Path(directory) if directory is not None else cache_dir() / "polynomials"
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"imc_poly_{key}.so"
    if lib.is_file():
        try:
            return CompiledPolynomialSet(pset, lib, 0.0)
        except OSError:
            lib.unlink(missing_ok=True)  # corrupt cache entry: rebuild it
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        c_file = Path(tmp) / f"imc_poly_{key}.c"
        c_file.write_text(src)
        tmp_lib = Path(tmp) / lib.name
        proc = subprocess.run(
            [cc, *CFLAGS, "-o", str(tmp_lib), str(c_file), "-lm"],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["?"])[0]
            raise RuntimeError(f"compiler: {cc} failed: {first}")
        os.replace(tmp_lib, lib)
    return CompiledPolynomialSet(pset, lib, time.perf_counter() - t0)


def fast_evaluator(pset: PolynomialSet, directory: Path | None = None) -> Any:
    """The compiled evaluator, or the numpy ``PolynomialSet`` itself when compiling fails."""
    try:
        return compile_set(pset, directory)
    except RuntimeError as err:
        warnings.warn(f"compiled polynomials unavailable ({err}); using numpy", stacklevel=2)
        return pset
