"""Compiled fast path for a ``PolynomialSet``: generated C + gcc + ctypes.

The set's monomial table and sparse coefficient matrix are written as static C arrays with
a small evaluator (monomials by one multiplication each, CSR row dot products with four
independent accumulators), a batch loop with a range check, and a timing loop that
measures the compiled call without Python. CasADi's own code generation of the SX
function was measured first and was 3-4x slower: its straight-line code sums each output
in one dependency chain. The library is compiled and cached on disk under the user cache
directory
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

CFLAGS = ("-O3", "-fPIC", "-shared", "-fno-math-errno")

_TEMPLATE = r"""
#include <string.h>
#include <time.h>

#define NQ {nq}
#define NM {nm}
#define NMONO {nmono}
#define NOUT {nout}
#define NENT {nent}
static const double q_lo[NQ] = {{ {lo} }};
static const double q_hi[NQ] = {{ {hi} }};
static const double q_min[NQ] = {{ {qmin} }};
static const double q_span[NQ] = {{ {span} }};
static const int mono_parent[NMONO] = {{ {parent} }};
static const int mono_dof[NMONO] = {{ {dof} }};
static const int row_ptr[NOUT + 1] = {{ {rowptr} }};
static const int col[{nnz}] = {{ {col} }};
static const double val[{nnz}] = {{ {val} }};
static const double offset[NM] = {{ {offset} }};
static const int entry[NENT + 1] = {{ {entry} }};

/* One posture: x = 2 (q - q_min) / span - 1, monomials m[k] = m[parent[k]] * x[dof[k]],
   then each output is a CSR row dot product with four independent accumulators. */
static void imc_eval(const double* q, double* L, double* M) {{
  double x[NQ];
  double m[NMONO];
  for (int j = 0; j < NQ; ++j) x[j] = 2.0 * (q[j] - q_min[j]) / q_span[j] - 1.0;
  m[0] = 1.0;
  for (int k = 1; k < NMONO; ++k) m[k] = m[mono_parent[k]] * x[mono_dof[k]];
  memset(M, 0, sizeof(double) * NM * NQ);
  for (int r = 0; r < NOUT; ++r) {{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int k = row_ptr[r];
    const int e = row_ptr[r + 1];
    for (; k + 3 < e; k += 4) {{
      s0 += val[k] * m[col[k]];
      s1 += val[k + 1] * m[col[k + 1]];
      s2 += val[k + 2] * m[col[k + 2]];
      s3 += val[k + 3] * m[col[k + 3]];
    }}
    for (; k < e; ++k) s0 += val[k] * m[col[k]];
    const double s = (s0 + s1) + (s2 + s3);
    if (r < NM) L[r] = offset[r] + s;
    else M[entry[r - NM]] = s;
  }}
}}

/* n postures q (n, NQ) row-major -> L (n, NM), M (n, NM, NQ). Returns 0, or
   -(1 + k * NQ + j) for the first posture k, DOF j out of range (when check != 0). */
long long imc_batch(const double* q, double* L, double* M, long long n, int check) {{
  for (long long k = 0; k < n; ++k) {{
    const double* qk = q + k * NQ;
    if (check) {{
      for (int j = 0; j < NQ; ++j) {{
        if (!(qk[j] >= q_lo[j] && qk[j] <= q_hi[j])) return -(1 + k * NQ + j);
      }}
    }}
    imc_eval(qk, L + k * NM, M + k * NM * NQ);
  }}
  return 0;
}}

/* Nanoseconds per single-posture call, cycling through n postures reps times. */
double imc_bench(const double* q, double* L, double* M, long long n, long long reps) {{
  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (long long r = 0; r < reps; ++r) {{
    for (long long k = 0; k < n; ++k) imc_eval(q + k * NQ, L, M);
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


def _closed_monomials(factors: list) -> tuple[list, dict]:
    """Monomials plus every parent on the way down (a power of its last DOF lowered),
    sorted by degree so that each parent precedes its children."""
    seen = set(factors)
    stack = list(factors)
    while stack:
        f = stack.pop()
        if not f:
            continue
        j, e = f[-1]
        parent = f[:-1] + (((j, e - 1),) if e > 1 else ())
        if parent not in seen:
            seen.add(parent)
            stack.append(parent)
    order = sorted(seen, key=lambda f: (sum(e for _, e in f), f))
    return order, {f: k for k, f in enumerate(order)}


def _join(values, fmt=repr) -> str:
    return ", ".join(fmt(v) for v in values) or "0"


def c_source(pset: PolynomialSet) -> str:
    """Self-contained C source of the set: static coefficient tables and a CSR evaluator.

    The same monomial table and coefficient matrix as the numpy and CasADi evaluators;
    only the order of the floating-point additions differs (round-off level).
    """
    t = pset.evaluation_table()
    order, index = _closed_monomials(list(t["factors"]))
    parent = [0] * len(order)
    dof = [0] * len(order)
    for k, f in enumerate(order):
        if f:
            j, e = f[-1]
            parent[k] = index[f[:-1] + (((j, e - 1),) if e > 1 else ())]
            dof[k] = j
    a = t["a"]
    remap = np.array([index[f] for f in t["factors"]], dtype=int)
    entries = t["entries"]
    flat = [int(m) * pset.n_dofs + int(j) for m, j in entries]
    tol = 1e-9 * (pset.q_max - pset.q_min)
    fl = lambda v: repr(float(v))  # noqa: E731
    return _TEMPLATE.format(
        nq=pset.n_dofs,
        nm=pset.n_muscles,
        nmono=len(order),
        nout=a.shape[0],
        nent=len(flat),
        nnz=max(a.nnz, 1),
        lo=_join(pset.q_min - tol, fl),
        hi=_join(pset.q_max + tol, fl),
        qmin=_join(pset.q_min, fl),
        span=_join(pset.q_max - pset.q_min, fl),
        parent=_join(parent, str),
        dof=_join(dof, str),
        rowptr=_join(a.indptr, str),
        col=_join(remap[a.indices], str),
        val=_join(a.data, fl),
        offset=_join(t["offsets"], fl),
        entry=_join(flat, str),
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
        self._call = self._lib.imc_batch
        self._buf = {
            "q": q1,
            "L": l1,
            "M": m1,
            "ptr": (q1.ctypes.data, l1.ctypes.data, m1.ctypes.data),
            "check": int(self.pset.out_of_range != "ignore"),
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
        code = self._call(*b["ptr"], 1, b["check"])
        if code:
            if code > 0:
                raise RuntimeError("compiled polynomial evaluation failed")
            self._raise(code, b["q"])
            self._call(*b["ptr"], 1, 0)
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
