"""Compiled fast path for a ``PolynomialSet``: generated C + gcc, loaded as a CPython
extension (single postures) and through ctypes (batches, timing loop).

Every output (a length, or one structural non-zero moment arm (muscle, DOF)) is emitted as
one straight-line nested Horner expression over the DOFs its terms use (docs/spec.md, section 1:
the polynomial is evaluated exactly as fitted, only the order of the floating-point
operations differs, at round-off level). Each coefficient is one constant in the code and
one multiply-add; there is no monomial table and no column-index load. Measured on MyoHand
(docs/polynomials.md, Benchmark) against the former CSR table kernel (three loads per
coefficient), per-muscle dense 4/8-wide vector kernels and straight-line monomial sums;
Horner was the fastest of the four. The dense moment-arm matrix (n_muscles, n_dofs) is
mostly structural zeros: the kernel writes only the non-zeros, and the caller zeroes the
output once (a fresh ``np.zeros`` per batch, the single-posture buffers once at load).

Single postures go through a ``METH_FASTCALL`` CPython entry point in the same library,
with the output pointers bound once in a capsule (about 0.2 µs of call overhead, measured,
against 0.3 µs with three buffer look-ups per call and 0.6-1 µs for ctypes plus a numpy
copy); without ``Python.h`` the library is built without it and ctypes is used. CasADi's own code
generation of the SX function was measured first and was 3-4x slower than even the CSR
kernel. The library is compiled and cached on disk under the user cache directory
(``$XDG_CACHE_HOME/inverse-motor-control`` or ``~/.cache/inverse-motor-control``), keyed
by a hash of the C source, compiler, flags and Python ABI. It is written atomically (temp
file, then ``os.replace``), and a corrupt file is rebuilt. ``fast_evaluator`` falls back to
the numpy evaluator when no C compiler is available.
"""

from __future__ import annotations

import ctypes
import sysconfig
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ocp.native.toolchain import build_library, load_extension, python_include
from ocp.polynomials.sets import Factors, PolynomialSet

# The polynomial kernel: -march=native measured 17% faster, -O3 no faster than -O2 and
# slower to compile (docs/polynomials.md, Benchmark). The cache key includes the CPU.
KERNEL_CFLAGS = ("-O2", "-march=native", "-fPIC", "-shared", "-fno-math-errno")

_TEMPLATE = r"""
#ifndef IMC_NO_PYTHON
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#endif
#include <string.h>
#include <time.h>

#define NQ {nq}
#define NM {nm}
static const double q_lo[NQ] = {{ {lo} }};
static const double q_hi[NQ] = {{ {hi} }};

/* One posture. Writes L[0..NM) and only the structural non-zeros of M (NM x NQ,
   row-major); the caller zeroes M once. x_j = 2 (q_j - q_min_j) / span_j - 1, p<j>_<e> =
   x_j^e, and each output is one nested Horner expression. */
static void imc_eval(const double* q, double* L, double* M) {{
{body}
}}

/* n postures q (n, NQ) row-major -> L (n, NM), M (n, NM, NQ) (zeroed by the caller).
   Returns 0, or -(1 + k * NQ + j) for the first posture k, DOF j out of range (when
   check != 0); postures after it are not evaluated. */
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
  memset(M, 0, sizeof(double) * NM * NQ);
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (long long r = 0; r < reps; ++r) {{
    for (long long k = 0; k < n; ++k) imc_eval(q + k * NQ, L, M);
  }}
  clock_gettime(CLOCK_MONOTONIC, &t1);
  double ns = (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
  return ns / (double)(n * reps);
}}

#ifndef IMC_NO_PYTHON
static int imc_buffer(PyObject* obj, Py_buffer* view, Py_ssize_t n, int flags) {{
  if (PyObject_GetBuffer(obj, view, flags | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
  if (view->len != n * (Py_ssize_t)sizeof(double) || view->format == NULL ||
      strcmp(view->format, "d") != 0) {{
    PyBuffer_Release(view);
    PyErr_SetString(PyExc_TypeError, "expected a C-contiguous float64 buffer");
    return -1;
  }}
  return 0;
}}

/* bind(L, M) -> capsule of the output pointers; the caller keeps L (NM,), M (NM, NQ) alive. */
static void imc_free_capsule(PyObject* cap) {{ PyMem_Free(PyCapsule_GetPointer(cap, "imc_out")); }}

static PyObject* imc_py_bind(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {{
  (void)self;
  if (nargs != 2) {{
    PyErr_SetString(PyExc_TypeError, "bind(L, M)");
    return NULL;
  }}
  Py_buffer bl, bm;
  if (imc_buffer(args[0], &bl, NM, PyBUF_WRITABLE) < 0) return NULL;
  if (imc_buffer(args[1], &bm, NM * NQ, PyBUF_WRITABLE) < 0) {{
    PyBuffer_Release(&bl);
    return NULL;
  }}
  double** out = PyMem_Malloc(2 * sizeof(double*));
  if (out == NULL) {{
    PyBuffer_Release(&bl);
    PyBuffer_Release(&bm);
    return PyErr_NoMemory();
  }}
  out[0] = (double*)bl.buf;
  out[1] = (double*)bm.buf;
  PyBuffer_Release(&bl);
  PyBuffer_Release(&bm);
  PyObject* cap = PyCapsule_New(out, "imc_out", imc_free_capsule);
  if (cap == NULL) PyMem_Free(out);
  return cap;
}}

/* one(q, capsule, check) -> 0 or the imc_batch code; q (NQ,) float64. */
static PyObject* imc_py_one(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {{
  (void)self;
  if (nargs != 3) {{
    PyErr_SetString(PyExc_TypeError, "one(q, capsule, check)");
    return NULL;
  }}
  double** out = PyCapsule_GetPointer(args[1], "imc_out");
  if (out == NULL) return NULL;
  Py_buffer bq;
  if (imc_buffer(args[0], &bq, NQ, PyBUF_SIMPLE) < 0) return NULL;
  long long code = imc_batch((const double*)bq.buf, out[0], out[1], 1, PyObject_IsTrue(args[2]));
  PyBuffer_Release(&bq);
  return PyLong_FromLongLong(code);
}}

static PyMethodDef imc_methods[] = {{
    {{"one", (PyCFunction)(void (*)(void))imc_py_one, METH_FASTCALL, "one posture"}},
    {{"bind", (PyCFunction)(void (*)(void))imc_py_bind, METH_FASTCALL, "output buffers"}},
    {{NULL, NULL, 0, NULL}}}};
#define IMC_CAT2(a, b) a##b
#define IMC_CAT(a, b) IMC_CAT2(a, b)
#define IMC_STR2(a) #a
#define IMC_STR(a) IMC_STR2(a)
static struct PyModuleDef imc_module = {{PyModuleDef_HEAD_INIT, IMC_STR(IMC_MODULE), NULL, -1,
                                         imc_methods}};
PyMODINIT_FUNC IMC_CAT(PyInit_, IMC_MODULE)(void) {{ return PyModule_Create(&imc_module); }}
#endif
"""


def _join(values: Sequence[Any], fmt=repr) -> str:
    return ", ".join(fmt(v) for v in values) or "0"


def _power(j: int, e: int) -> str:
    return f"x{j}" if e == 1 else f"p{j}_{e}"


def horner(terms: Sequence[tuple[Factors, float]]) -> str:
    """C expression of sum_t c_t prod_j x_j^e_tj as a nested Horner scheme.

    At each level the DOF used by most remaining terms is factored out:
    P = Q_a0 + x^(a1 - a0) (Q_a1 + x^(a2 - a1) (...)) times x^a0, each Q over the other
    DOFs. Every coefficient appears once; x_j^e is written ``p<j>_<e>`` (``x<j>`` for e = 1).
    """
    const = sum(c for f, c in terms if not f)
    rest = [(dict(f), c) for f, c in terms if f]
    if not rest:
        return repr(float(const))
    count: dict[int, int] = {}
    for f, _ in rest:
        for j in f:
            count[j] = count.get(j, 0) + 1
    v = min(count, key=lambda j: (-count[j], j))
    groups: dict[int, list[tuple[Factors, float]]] = {0: [((), const)]} if const else {}
    for f, c in rest:
        e = f.pop(v, 0)
        groups.setdefault(e, []).append((tuple(sorted(f.items())), c))
    exps = sorted(groups)
    y = horner(groups[exps[-1]])
    for k in range(len(exps) - 2, -1, -1):
        y = f"({horner(groups[exps[k]])} + {_power(v, exps[k + 1] - exps[k])} * {y})"
    return f"({_power(v, exps[0])} * {y})" if exps[0] else y


def c_source(pset: PolynomialSet) -> str:
    """Self-contained C source of the set: one Horner expression per non-zero output.

    The same coefficients as the numpy and CasADi evaluators (``evaluation_table``).
    Outputs are grouped by muscle (its length, then its moment arms): measured 15-20%
    faster than all lengths first for the exact set, and within 5% for CP. Powers x_j^e
    are computed once, for the powers used.
    """
    t = pset.evaluation_table()
    a, factors, nq = t["a"], t["factors"], pset.n_dofs
    top: dict[int, int] = {}
    for f in factors:
        for j, e in f:
            top[j] = max(top.get(j, 1), e)
    span = pset.q_max - pset.q_min
    fl = lambda v: repr(float(v))  # noqa: E731
    lines = []
    for j in sorted(top):
        x = f"2.0 * (q[{j}] - {fl(pset.q_min[j])}) / {fl(span[j])} - 1.0"
        lines.append(f"  const double x{j} = {x};")
        for e in range(2, top[j] + 1):
            lines.append(f"  const double p{j}_{e} = {_power(j, e - 1)} * x{j};")
    rows: list[list[str]] = [[] for _ in pset.muscles]
    for r in range(a.shape[0]):
        lo, hi = a.indptr[r], a.indptr[r + 1]
        row = zip(a.indices[lo:hi], a.data[lo:hi], strict=True)
        terms = [(factors[c], float(v)) for c, v in row]
        if r < pset.n_muscles:
            terms.append(((), float(t["offsets"][r])))
            rows[r].append(f"  L[{r}] = {horner(terms)};")
        else:
            m, j = (int(v) for v in t["entries"][r - pset.n_muscles])
            rows[m].append(f"  M[{m * nq + j}] = {horner(terms)};")
    lines += [line for block in rows for line in block]
    tol = 1e-9 * span
    return _TEMPLATE.format(
        nq=nq,
        nm=pset.n_muscles,
        lo=_join(pset.q_min - tol, fl),
        hi=_join(pset.q_max + tol, fl),
        body="\n".join(lines) or "  (void)q; (void)L; (void)M;",
    )


@dataclass
class CompiledPolynomialSet:
    """Handle on a compiled set; same ``evaluate`` API as ``PolynomialSet``.

    Attributes:
        pset: the numpy set it was compiled from.
        library: path of the shared library.
        compile_seconds: seconds spent in the compiler (0 when loaded from the cache).
        python_entry: True when single postures use the CPython entry point (else ctypes).
    """

    pset: PolynomialSet
    library: Path
    compile_seconds: float = 0.0
    python_entry: bool = field(default=False, init=False)
    _lib: Any = field(default=None, repr=False)
    _one: Any = field(default=None, repr=False)
    _out: tuple[np.ndarray, np.ndarray] = field(default=None, repr=False)  # type: ignore[assignment]
    _bound: Any = field(default=None, repr=False)  # capsule of the _out pointers

    def __post_init__(self) -> None:
        self._lib = ctypes.CDLL(str(self.library))
        vp, ll = ctypes.c_void_p, ctypes.c_longlong
        self._lib.imc_batch.argtypes = [vp, vp, vp, ll, ctypes.c_int]
        self._lib.imc_batch.restype = ll
        self._lib.imc_bench.argtypes = [vp, vp, vp, ll, ll]
        self._lib.imc_bench.restype = ctypes.c_double
        nq, nm = self.pset.n_dofs, self.pset.n_muscles
        # Zeroed once: the kernel writes only the structural non-zeros of M.
        self._out = (np.zeros(nm), np.zeros((nm, nq)))
        self._check = int(self.pset.out_of_range != "ignore")
        name = self.library.stem
        if hasattr(self._lib, f"PyInit_{name}"):
            try:
                module = load_extension(name, self.library)
                self._one, self._bound = module.one, module.bind(*self._out)
                self.python_entry = True
            except ImportError:
                self._one = None
        if self._one is None:
            q1 = np.zeros(nq)
            ptrs = (q1.ctypes.data, self._out[0].ctypes.data, self._out[1].ctypes.data)
            call = self._lib.imc_batch

            self._bound = None

            def one(q: Any, bound: Any, check: int) -> int:
                if getattr(q, "shape", None) != (nq,):
                    raise TypeError("q: expected an array of shape (n_dofs,)")
                q1[:] = q
                return call(*ptrs, 1, check)

            self._one = one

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

    def evaluate_one(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """One posture (n_dofs,) -> (L (n_muscles,), M (n_muscles, n_dofs)).

        The returned arrays are internal buffers, overwritten by the next call: copy them
        to keep them, and do not write into them (M's structural zeros are never rewritten).
        """
        try:
            code = self._one(q, self._bound, self._check)
        except TypeError:  # not a C-contiguous float64 array of n_dofs values
            arr, _ = self.pset._check(q)
            if arr.shape[0] != 1:
                raise ValueError(f"q: expected one posture ({self.pset.n_dofs},)") from None
            q = np.ascontiguousarray(arr[0])
            code = self._one(q, self._bound, self._check)
        if code:
            if code > 0:
                raise RuntimeError("compiled polynomial evaluation failed")
            self._raise(code, np.asarray(q, dtype=float))
            self._one(q, self._bound, 0)
        return self._out

    def evaluate(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """Batch q (N, n_dofs) -> lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs)."""
        arr, single = self.pset._check(q)
        arr = np.ascontiguousarray(arr)
        n = arr.shape[0]
        lengths = np.empty((n, self.pset.n_muscles))
        moments = np.zeros((n, self.pset.n_muscles, self.pset.n_dofs))
        ptrs = (arr.ctypes.data, lengths.ctypes.data, moments.ctypes.data)
        code = self._lib.imc_batch(*ptrs, n, self._check)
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
    include = python_include()
    abi = f"{include} {sysconfig.get_config_var('EXT_SUFFIX')}" if include else "no-python"

    def python_args(name: str) -> list[str]:
        return [f"-I{include}", f"-DIMC_MODULE={name}"] if include else ["-DIMC_NO_PYTHON"]

    t0 = time.perf_counter()
    compiled, fresh = build_library(
        c_source(pset),
        "imc_poly",
        lambda path, name: CompiledPolynomialSet(pset, path),
        KERNEL_CFLAGS,
        python_args,
        abi,
        directory,
        compiler,
    )
    compiled.compile_seconds = time.perf_counter() - t0 if fresh else 0.0
    return compiled


def fast_evaluator(pset: PolynomialSet, directory: Path | None = None) -> Any:
    """The compiled evaluator, or the numpy ``PolynomialSet`` itself when compiling fails."""
    try:
        return compile_set(pset, directory)
    except RuntimeError as err:
        warnings.warn(f"compiled polynomials unavailable ({err}); using numpy", stacklevel=2)
        return pset
