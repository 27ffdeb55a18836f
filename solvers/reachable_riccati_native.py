"""The Riccati factorisation (K-3) of ``solvers.reachable_kkt.RiccatiKKT`` compiled: the
stage loop in C, its products in scipy's BLAS and LAPACK.

The numpy recursion spends about half its time in Python around ten small BLAS and LAPACK
calls per stage (the variants with fewer flops per stage, triangular solves and a
symmetric rank-k update, took the same time: docs/dynamic_cmes.md, "An interior point for
the reachable OCP"). Here the same recursion runs in one C call per factorisation,
calling ``dpotrf``, ``dpotri`` and ``dgemm`` through the function pointers that
``scipy.linalg.cython_blas`` / ``cython_lapack`` export (no link step, the same OpenBLAS
numpy-side code uses). Per stage, with P = P_{k+1} (all arrays row-major; a row-major
(r, c) array is the column-major (c, r) matrix, and P is symmetric):

1. the lower Cholesky factor of P_aa (``dpotrf``; a non-positive pivot returns the stage)
   and from it P_aa^-1 (``dpotri``, symmetrised);
2. F' = E_k' P_ya (+ diag(C_k) in its leading block);
3. the transition G_k = [-K_k; E_k] with -K_k' = -F' P_aa^-1;
4. P_k = H_k + E_k' (P_yy E_k) + F' (-K_k), symmetrised.

The output is the numpy recursion's (``RiccatiKKT.factor``): P_k, P_aa^-1 and G_k; the
solve and the rollout are the same Python code. ``load_native`` returns None without a C
compiler or without scipy's exported BLAS, and ``RiccatiKKT`` then uses numpy.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from ocp.native.toolchain import CFLAGS, build_library

__all__ = ["C_SOURCE", "factor_native", "load_native", "rollout_native", "solve_native"]

C_SOURCE = r"""
#include <string.h>

typedef void (*dgemm_t)(char *, char *, int *, int *, int *, double *, double *, int *,
                        double *, int *, double *, double *, int *);
typedef void (*dpotrf_t)(char *, int *, double *, int *, int *);
typedef void (*dpotri_t)(char *, int *, double *, int *, int *);

/* the inverse of the symmetric positive definite (m, m) block at p (leading dimension
   ld) into inv (m, m, full); 0, or 1 at a non-positive pivot */
static int spd_inverse(int m, const double *p, int ld, double *inv, dpotrf_t potrf,
                       dpotri_t potri) {
    int info = 0, i, j;
    char lo = 'L';
    for (j = 0; j < m; j++) memcpy(inv + (size_t)j * m, p + (size_t)j * ld, m * sizeof(double));
    potrf(&lo, &m, inv, &m, &info);
    if (info != 0) return 1;
    potri(&lo, &m, inv, &m, &info);
    if (info != 0) return 1;
    for (j = 0; j < m; j++)
        for (i = j + 1; i < m; i++) inv[(size_t)i * m + j] = inv[(size_t)j * m + i];
    return 0;
}

/* (K-3) over the stages: p (t, nx, nx) P_k, inv (t, m, m) P_aa,k^-1, g (t - 1, nx, nx)
   G_k; work: nx * (m + ny) doubles. Returns -1, or the stage whose P_aa is not positive
   definite. */
int riccati_factor(int t, int m, int ny, const double *h, const double *c, const double *e,
                   double *p, double *inv, double *g, double *work, void *gemm_ptr,
                   void *potrf_ptr, void *potri_ptr) {
    dgemm_t gemm = (dgemm_t)gemm_ptr;
    dpotrf_t potrf = (dpotrf_t)potrf_ptr;
    dpotri_t potri = (dpotri_t)potri_ptr;
    int nx = m + ny, i, j, k;
    size_t nn = (size_t)nx * nx;
    char n = 'N', tr = 'T';
    double one = 1.0, zero = 0.0, minus = -1.0;
    double *ft = work;                   /* F' (nx, m), column-major, ld nx */
    double *t1 = work + (size_t)nx * m;  /* E' P_yy (nx, ny) */
    memcpy(p + (t - 1) * nn, h + (t - 1) * nn, nn * sizeof(double));
    for (k = t - 2; k >= 0; k--) {
        const double *pk1 = p + (k + 1) * nn, *ek = e + (size_t)k * ny * nx;
        double *pk = p + k * nn, *gk = g + k * nn, *ik = inv + (size_t)(k + 1) * m * m;
        if (spd_inverse(m, pk1, nx, ik, potrf, potri)) return k + 1;
        memset(ft, 0, (size_t)nx * m * sizeof(double));
        if (ny > 0) gemm(&n, &n, &nx, &m, &ny, &one, (double *)ek, &nx, (double *)pk1 + m, &nx,
                         &zero, ft, &nx);
        for (i = 0; i < m; i++) ft[(size_t)i * nx + i] += c[(size_t)k * m + i];
        /* G_k' = [-K_k', E_k']: its first m columns -F' P_aa^-1, then E_k' */
        gemm(&n, &n, &nx, &m, &m, &minus, ft, &nx, ik, &m, &zero, gk, &nx);
        memcpy(gk + (size_t)m * nx, ek, (size_t)ny * nx * sizeof(double));
        memcpy(pk, h + k * nn, nn * sizeof(double));
        if (ny > 0) {
            gemm(&n, &n, &nx, &ny, &ny, &one, (double *)ek, &nx, (double *)pk1 + (size_t)m * nx + m,
                 &nx, &zero, t1, &nx);
            gemm(&n, &tr, &nx, &nx, &ny, &one, (double *)ek, &nx, t1, &nx, &one, pk, &nx);
        }
        gemm(&n, &tr, &nx, &nx, &m, &one, ft, &nx, gk, &nx, &one, pk, &nx);
        for (j = 0; j < nx; j++)
            for (i = j + 1; i < nx; i++) {
                double v = 0.5 * (pk[(size_t)j * nx + i] + pk[(size_t)i * nx + j]);
                pk[(size_t)j * nx + i] = v;
                pk[(size_t)i * nx + j] = v;
            }
    }
    if (spd_inverse(m, p, nx, inv, potrf, potri)) return 0; /* y_0 = 0: only a_0 is free */
    return -1;
}

/* y = A x (+ y if add), A (r, c) row-major */
static void matvec(int r, int cc, const double *a, const double *x, double *y, int add) {
    int i, j;
    for (i = 0; i < r; i++) {
        double s = add ? y[i] : 0.0;
        const double *row = a + (size_t)i * cc;
        for (j = 0; j < cc; j++) s += row[j] * x[j];
        y[i] = s;
    }
}

/* the solve of RiccatiKKT (its numpy loops, row-major): lin (t, nx) and v (nx) work */
void riccati_solve(int t, int m, int ny, const double *p, const double *inv, const double *g,
                   const double *q, const double *e, double *x, double *lam, double *feed,
                   double *lin, double *v) {
    int nx = m + ny, i, j, k;
    size_t nn = (size_t)nx * nx;
    memcpy(lin + (size_t)(t - 1) * nx, q + (size_t)(t - 1) * nx, nx * sizeof(double));
    for (k = t - 2; k >= 0; k--) {
        const double *pk1 = p + (k + 1) * nn, *gk = g + k * nn, *ek = e + (size_t)k * ny;
        const double *l1 = lin + (size_t)(k + 1) * nx;
        double *lk = lin + (size_t)k * nx;
        for (i = 0; i < nx; i++) {  /* v = P_{k+1}[:, y] e_k + lin_{k+1} */
            double s = l1[i];
            for (j = 0; j < ny; j++) s += pk1[(size_t)i * nx + m + j] * ek[j];
            v[i] = s;
        }
        matvec(m, m, inv + (size_t)(k + 1) * m * m, v, feed + (size_t)k * m, 0);
        memcpy(lk, q + (size_t)k * nx, nx * sizeof(double));
        for (i = 0; i < nx; i++)  /* lin_k = q_k + G_k' v */
            for (j = 0; j < nx; j++) lk[j] += gk[(size_t)i * nx + j] * v[i];
    }
    memset(x, 0, (size_t)t * nx * sizeof(double));
    matvec(m, m, inv, lin, x, 0);
    for (i = 0; i < m; i++) x[i] = -x[i];
    for (k = 0; k < t - 1; k++) {
        double *xn = x + (size_t)(k + 1) * nx;
        matvec(nx, nx, g + k * nn, x + (size_t)k * nx, xn, 0);
        for (i = 0; i < m; i++) xn[i] -= feed[(size_t)k * m + i];
        for (i = 0; i < ny; i++) xn[m + i] += e[(size_t)k * ny + i];
        /* lambda_k = -(P_{k+1} x_{k+1} + lin_{k+1})_y */
        for (i = 0; i < ny; i++) {
            const double *row = p + (k + 1) * nn + (size_t)(m + i) * nx;
            double s = lin[(size_t)(k + 1) * nx + m + i];
            for (j = 0; j < nx; j++) s += row[j] * xn[j];
            lam[(size_t)k * ny + i] = -s;
        }
    }
}

/* the rollout (K-4): dx (t, nx); c = 0 without the bilinear term; w (c) work */
void riccati_rollout(int t, int m, int ny, int c, const double *g, const double *feed,
                     const double *offset, const double *u, const double *s, double alpha,
                     const double *first, double *dx, double *w) {
    int nx = m + ny, i, k;
    size_t nn = (size_t)nx * nx;
    memset(dx, 0, (size_t)t * nx * sizeof(double));
    for (i = 0; i < m; i++) dx[i] = alpha * first[i];
    for (k = 0; k < t - 1; k++) {
        const double *xk = dx + (size_t)k * nx;
        double *xn = dx + (size_t)(k + 1) * nx;
        matvec(nx, nx, g + k * nn, xk, xn, 0);
        for (i = 0; i < m; i++) xn[i] -= alpha * feed[(size_t)k * m + i];
        for (i = 0; i < ny; i++) xn[m + i] += offset[(size_t)k * ny + i];
        if (c > 0) {
            matvec(c, m, s + (size_t)k * c * m, xk, w, 0);
            for (i = 0; i < c; i++) w[i] *= xk[m + i];
            matvec(ny, c, u + (size_t)k * ny * c, w, xn + m, 1);
        }
    }
}
"""


def _capsule_pointer(module, name: str) -> int:
    """The address of ``name`` exported by a scipy Cython BLAS/LAPACK module."""
    capsule = module.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype = ctypes.c_void_p
    get_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return int(get_pointer(capsule, get_name(capsule)))


@lru_cache(maxsize=1)
def load_native() -> tuple[ctypes.CDLL, tuple[int, int, int]] | None:
    """The compiled library and the (dgemm, dpotrf, dpotri) addresses, or None without a
    working C compiler or scipy's exported BLAS."""
    try:
        from scipy.linalg import cython_blas, cython_lapack

        pointers = (
            _capsule_pointer(cython_blas, "dgemm"),
            _capsule_pointer(cython_lapack, "dpotrf"),
            _capsule_pointer(cython_lapack, "dpotri"),
        )
        lib, _ = build_library(C_SOURCE, "imc_riccati", lambda path, name: _bind(path), CFLAGS)
    except (RuntimeError, OSError, KeyError, AttributeError, ImportError):
        return None
    return lib, pointers


def _bind(path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.riccati_factor.argtypes = [ctypes.c_int] * 3 + [ctypes.c_void_p] * 10
    lib.riccati_factor.restype = ctypes.c_int
    lib.riccati_solve.argtypes = [ctypes.c_int] * 3 + [ctypes.c_void_p] * 10
    lib.riccati_solve.restype = None
    lib.riccati_rollout.argtypes = (
        [ctypes.c_int] * 4 + [ctypes.c_void_p] * 5 + [ctypes.c_double] + [ctypes.c_void_p] * 3
    )
    lib.riccati_rollout.restype = None
    return lib


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def factor_native(hessian: np.ndarray, coupling: np.ndarray, dynamics: np.ndarray, m: int):
    """(K-3) by the compiled recursion: (P (T, nx, nx), P_aa^-1 (T, m, m), G (T - 1, nx,
    nx)), or None when some P_aa is not positive definite.

    Raises
    ------
    RuntimeError : the library is not available (``load_native`` returned None).
    """
    native = load_native()
    if native is None:
        raise RuntimeError("riccati_factor: no compiled library (no C compiler?)")
    lib, (gemm, potrf, potri) = native
    t, nx = hessian.shape[0], hessian.shape[1]
    ny = nx - m
    h = np.ascontiguousarray(hessian, dtype=np.float64)
    c = np.ascontiguousarray(coupling, dtype=np.float64)
    e = np.ascontiguousarray(dynamics, dtype=np.float64)
    p = np.empty((t, nx, nx))
    inv = np.empty((t, m, m))
    g = np.empty((max(t - 1, 0), nx, nx))
    work = np.empty(nx * (m + ny) + 1)
    status = lib.riccati_factor(
        t, m, ny, *(_address(v) for v in (h, c, e, p, inv, g, work)), gemm, potrf, potri
    )
    if status >= 0:
        return None
    return p, inv, g


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def solve_native(p, inv, g, q: np.ndarray, e: np.ndarray):
    """``RiccatiKKT.solve`` compiled: x (T, nx), lambda (N, ny), feed (N, m)."""
    lib = load_native()[0]
    t, nx = q.shape
    m = inv.shape[1]
    q, e = _f64(q), _f64(e)
    x, lam, feed = np.empty((t, nx)), np.empty((t - 1, nx - m)), np.empty((t - 1, m))
    work = np.empty(t * nx + nx)
    lib.riccati_solve(
        t, m, nx - m, *(_address(v) for v in (p, inv, g, q, e, x, lam, feed)),
        _address(work), _address(work) + 8 * t * nx,
    )  # fmt: skip
    return x, lam, feed


def rollout_native(g, feed, offset, bilinear, alpha: float, first: np.ndarray):
    """``RiccatiKKT.rollout`` compiled: dx (T, nx)."""
    lib = load_native()[0]
    n, m = feed.shape
    nx = g.shape[1]
    offset, first = _f64(offset), _f64(first)
    if bilinear is None:
        c, u, s = 0, np.zeros(1), np.zeros(1)
    else:
        u, s = _f64(bilinear[0]), _f64(bilinear[1])
        c = s.shape[1]
    dx, work = np.empty((n + 1, nx)), np.empty(max(c, 1))
    lib.riccati_rollout(
        n + 1, m, nx - m, c, *(_address(v) for v in (g, feed, offset, u, s)), float(alpha),
        _address(first), _address(dx), _address(work),
    )  # fmt: skip
    return dx
