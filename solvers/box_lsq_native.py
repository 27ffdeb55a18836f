"""A compiled primal active-set solver for batches of box-bounded least squares.

    minimize ||U a - t||^2 + sum_j w_j^2 a_j^2   subject to 0 <= a <= upper   (spec section 2)

The static CME problem (spec section 2: eq. 3-7 with the stiffness rows of eq. 3-10) has this shape:
U holds the 8 weighted torque rows and, with stiffness, the 8 stiffness rows; w is the
diagonal of the metabolic rows. A general ||C a - d||^2 is the case U = C, w = 0.

Why this method: many muscles sit at a = 0, so a primal active-set method needs one
iteration per freed variable or blocking bound: ~25-35 from a = 0, ~1-10 when warm-started
from a neighbouring problem (the same posture at the previous stiffness level, or the
neighbouring posture of the grid at the same level). Each iteration takes the Newton step
z_F = -H_FF^-1 g_F, H = 2 U^T U + 2 diag(w^2). The gradient g = 2 U^T (U a - t) + 2 w^2 a
is always computed from the data (never from H), which is what makes the solve accurate:
cond(H) ~ 1e11 here. Entries of H are computed from U only when the Cholesky factor of
H_FF needs them, and cached for the problem; the factor grows by one row per freed
variable and is rebuilt when one is fixed. A blocked step fixes the blocking variable at
its bound; at a stationary point the most violated bound multiplier is freed when it
exceeds 1e-16 (1 + max|2 U^T t|). Two refinement rounds end the solve, with the residual
U a - t accumulated in extended precision (``long double``: it is ~1e-11, the difference
of O(1) terms, so in double it carries ~1e-16 of round-off), and the multipliers are
tested again, down to 1e-18 (1 + max|2 U^T t|) (each variable freed at most once by this
finer test, so round-off cannot make it cycle). The 40-digit certificate
(``solvers.kkt_certificate``) found 2 of 2,400 problems 7e-17 short of optimal before
this finer test and none after. The KKT residual is the largest multiplier violation over
1e-14 (1 + max|2 U^T t|), or bound violation over 1e-12, and is accepted when <= 1. This
is stricter than the 1e-9 of the DAQP/BVLS polish in ``solvers.batch_qp``, because the
optimal multipliers here are ~1e-11.

``box_lsq_levels`` solves N postures x L stiffness levels in one ctypes call: U is
assembled per problem from the posture's torque rows (and stiffness rows at the levels
that have them), and each problem may be warm-started from the solution (a, active set)
of any earlier problem of the call (``source``). The C source is compiled once
(``-O3 -march=native`` with reassociation) with the compiler ``ocp.polynomials.codegen``
uses and cached under the user cache (``box_lsq/``), keyed by a hash of source, flags,
compiler and CPU; a corrupt file is rebuilt. ``load_native`` returns None when no
compiler is available, and callers fall back to DAQP or BVLS.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ocp.native.toolchain import CFLAGS as _BASE_CFLAGS
from ocp.native.toolchain import build_library

# Reassociation and -march=native let gcc vectorise the dot products (2x measured); no
# -ffinite-math-only, so the NaN tests stay. The cache key includes the CPU (below).
CFLAGS = (
    *_BASE_CFLAGS,
    "-march=native",
    "-fassociative-math",
    "-fno-signed-zeros",
    "-fno-trapping-math",
)


NMAX = 64
MMAX = 512

C_SOURCE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
#define NMAX 64
#define RMAX 512
#define KKT_SCALE 1e-14

/* The data of one problem: U as Ut (n x r, column j of U contiguous), and a cache of the
   entries of H = 2 U^T U + 2 diag(w2) computed so far (hc, valid where have != 0). */
typedef struct {
    int r, n;
    const double *Ut, *w2;
    double *hc;
    unsigned char *have;
} Prob;

/* H_ij = 2 U_i . U_j + 2 w2_i [i == j], computed once per problem and cached. */
static inline double hij(const Prob *P, int i, int j) {
    long ij = (long)i * NMAX + j;
    if (P->have[ij]) return P->hc[ij];
    const double *a = P->Ut + (long)i * P->r, *b = P->Ut + (long)j * P->r;
    double s = 0.0;
    for (int k = 0; k < P->r; k++) s += a[k] * b[k];
    s = 2.0 * s + (i == j ? 2.0 * P->w2[i] : 0.0);
    long ji = (long)j * NMAX + i;
    P->hc[ij] = P->hc[ji] = s;
    P->have[ij] = P->have[ji] = 1;
    return s;
}

/* L (row i, column k at L[i NMAX + k]) and its transpose Lt, so both triangular solves
   run along contiguous memory. */
static int chol(int nf, const int *F, const Prob *P, double *L, double *Lt, double *di) {
    for (int i = 0; i < nf; i++) {
        for (int j = 0; j <= i; j++) {
            double s = hij(P, F[i], F[j]);
            for (int k = 0; k < j; k++) s -= L[i * NMAX + k] * L[j * NMAX + k];
            if (i == j) {
                if (!(s > 0.0)) return -1;
                L[i * NMAX + i] = Lt[i * NMAX + i] = sqrt(s);
                di[i] = 1.0 / L[i * NMAX + i];
            } else {
                L[i * NMAX + j] = Lt[j * NMAX + i] = s * di[j];
            }
        }
    }
    return 0;
}

/* Append variable F[nf] to the factor of H[F, F] (nf rows already factored). */
static int chol_append(int nf, const int *F, const Prob *P, double *L, double *Lt,
                       double *di) {
    int j = F[nf];
    double s = hij(P, j, j);
    for (int i = 0; i < nf; i++) {
        double v = hij(P, F[i], j);
        for (int k = 0; k < i; k++) v -= L[i * NMAX + k] * L[nf * NMAX + k];
        v *= di[i];
        L[nf * NMAX + i] = Lt[i * NMAX + nf] = v;
        s -= v * v;
    }
    if (!(s > 0.0)) return -1;
    L[nf * NMAX + nf] = Lt[nf * NMAX + nf] = sqrt(s);
    di[nf] = 1.0 / L[nf * NMAX + nf];
    return 0;
}

/* b <- H_FF^-1 b with H_FF = L L^T (di: the inverse diagonal of L). */
static void chol_solve(int nf, const double *L, const double *Lt, const double *di, double *b) {
    for (int i = 0; i < nf; i++) {
        double s = b[i];
        const double *row = L + i * NMAX;
        for (int k = 0; k < i; k++) s -= row[k] * b[k];
        b[i] = s * di[i];
    }
    for (int i = nf - 1; i >= 0; i--) {
        double s = b[i];
        const double *row = Lt + i * NMAX;
        for (int k = i + 1; k < nf; k++) s -= row[k] * b[k];
        b[i] = s * di[i];
    }
}

/* rho = U x - t (from the data, over the nonzero x only), g = 2 U^T rho + 2 w2 x. */
static void gradient(int r, int n, const double *Ut, const double *t, const double *w2,
                     const double *x, double *rho, double *g) {
    for (int k = 0; k < r; k++) rho[k] = -t[k];
    for (int j = 0; j < n; j++) {
        double xj = x[j];
        if (xj == 0.0) continue;
        const double *col = Ut + (long)j * r;
        for (int k = 0; k < r; k++) rho[k] += xj * col[k];
    }
    for (int j = 0; j < n; j++) {
        const double *col = Ut + (long)j * r;
        double s = 0.0;
        for (int k = 0; k < r; k++) s += col[k] * rho[k];
        g[j] = 2.0 * s + 2.0 * w2[j] * x[j];
    }
}

/* The same with rho accumulated in extended precision (long double): rho ~ 1e-11 is the
   difference of O(1) terms, so in double it carries ~1e-16 absolute error, which is
   larger than the smallest multipliers that still matter (~1e-17 (1 + max|2 U^T t|)). */
static void gradient_ext(int r, int n, const double *Ut, const double *t, const double *w2,
                         const double *x, double *rho, double *g) {
    long double acc[RMAX];
    for (int k = 0; k < r; k++) acc[k] = -(long double)t[k];
    for (int j = 0; j < n; j++) {
        long double xj = x[j];
        if (x[j] == 0.0) continue;
        const double *col = Ut + (long)j * r;
        for (int k = 0; k < r; k++) acc[k] += xj * (long double)col[k];
    }
    for (int k = 0; k < r; k++) rho[k] = (double)acc[k];
    for (int j = 0; j < n; j++) {
        const double *col = Ut + (long)j * r;
        double s = 0.0;
        for (int k = 0; k < r; k++) s += col[k] * rho[k];
        g[j] = 2.0 * s + 2.0 * w2[j] * x[j];
    }
}

/* The bound variable whose multiplier is most violated by more than tol, or -1. */
static int most_violated(int n, const int *state, const double *g, double tol) {
    int jmax = -1;
    double vmax = tol;
    for (int j = 0; j < n; j++) {
        double v = state[j] == 0 ? -g[j] : (state[j] == 1 ? g[j] : 0.0);
        if (v > vmax) { vmax = v; jmax = j; }
    }
    return jmax;
}

/* One problem min ||U x - t||^2 + sum w2 x^2, 0 <= x <= u. state: 0 at 0, 1 at u, 2 free.
   warm != 0: start from (x, state) as given (x is clipped into the box), else from x = 0.
   Returns the iteration count (>= 1), -1 (iteration limit) or -2 (H_FF not positive
   definite); *kkt is the scaled KKT residual, *obj the objective at the returned x. */
static int solve_one(int r, int n, const double *Ut, const double *t, const double *w2,
                     const double *u, double *x, int *state, int warm, double *kkt,
                     double *obj, int max_iter) {
    double L[NMAX * NMAX], Lt[NMAX * NMAX], hc[NMAX * NMAX], di[NMAX], z[NMAX], g[NMAX], rho[RMAX];
    unsigned char have[NMAX * NMAX];
    int F[NMAX];
    memset(have, 0, sizeof(have));
    Prob P = {r, n, Ut, w2, hc, have};
    double scale = 0.0;
    int nf = 0;
    for (int j = 0; j < n; j++) {
        const double *col = Ut + (long)j * r;
        double s = 0.0;
        for (int k = 0; k < r; k++) s += col[k] * t[k];
        if (fabs(2.0 * s) > scale) scale = fabs(2.0 * s);
        if (!warm || state[j] < 0 || state[j] > 2) state[j] = 0;
        if (state[j] == 0) x[j] = 0.0;
        else if (state[j] == 1) x[j] = u[j];
        else {
            if (!(x[j] >= 0.0)) x[j] = 0.0;
            if (x[j] > u[j]) x[j] = u[j];
            F[nf++] = j;
        }
    }
    scale = KKT_SCALE * (1.0 + scale);
    double tol_add = 1e-2 * scale, tol_fine = 1e-4 * scale;
    unsigned char refreed[NMAX];
    memset(refreed, 0, sizeof(refreed));
    int it, valid = 0, fresh = 0; /* fresh: g (and rho) are those of the current x */
    for (it = 1; it <= max_iter; it++) {
        if (nf > 0) {
            if (!valid) {
                if (chol(nf, F, &P, L, Lt, di)) return -2;
                valid = 1;
            }
            if (!fresh) gradient(r, n, Ut, t, w2, x, rho, g);
            for (int i = 0; i < nf; i++) z[i] = -g[F[i]];
            chol_solve(nf, L, Lt, di, z);
            double alpha = 1.0;
            int block = -1, block_up = 0;
            for (int i = 0; i < nf; i++) {
                int j = F[i];
                double xn = x[j] + z[i];
                if (xn < 0.0 && z[i] < 0.0) {
                    double a = -x[j] / z[i];
                    if (a < alpha) { alpha = a; block = i; block_up = 0; }
                } else if (xn > u[j] && z[i] > 0.0) {
                    double a = (u[j] - x[j]) / z[i];
                    if (a < alpha) { alpha = a; block = i; block_up = 1; }
                }
            }
            if (alpha < 0.0) alpha = 0.0;
            for (int i = 0; i < nf; i++) x[F[i]] += alpha * z[i];
            fresh = 0;
            if (block >= 0) {
                int j = F[block];
                x[j] = block_up ? u[j] : 0.0;
                state[j] = block_up ? 1 : 0;
                int kept = 0;
                for (int i = 0; i < nf; i++) {
                    int k = F[i];
                    if (state[k] == 2 && x[k] <= 0.0) { x[k] = 0.0; state[k] = 0; }
                    else if (state[k] == 2 && x[k] >= u[k]) { x[k] = u[k]; state[k] = 1; }
                    if (state[k] == 2) F[kept++] = k;
                }
                nf = kept;
                valid = 0;
                continue;
            }
        }
        if (!fresh) gradient(r, n, Ut, t, w2, x, rho, g);
        fresh = 1;
        int jmax = most_violated(n, state, g, tol_add);
        if (jmax < 0) {
            /* stationary on this active set: refine with the extended-precision residual,
               then look for multipliers down to tol_fine (each variable once, so round-off
               cannot make it cycle) */
            if (nf > 0 && valid) {
                for (int round = 0; round < 2; round++) {
                    gradient_ext(r, n, Ut, t, w2, x, rho, g);
                    for (int i = 0; i < nf; i++) z[i] = -g[F[i]];
                    chol_solve(nf, L, Lt, di, z);
                    for (int i = 0; i < nf; i++) x[F[i]] += z[i];
                }
            }
            gradient_ext(r, n, Ut, t, w2, x, rho, g);
            jmax = most_violated(n, state, g, tol_add);
            if (jmax < 0) {
                jmax = most_violated(n, state, g, tol_fine);
                if (jmax >= 0 && refreed[jmax]) jmax = -1;
                if (jmax >= 0) refreed[jmax] = 1;
            }
            if (jmax < 0) break;
        }
        state[jmax] = 2;
        F[nf] = jmax;
        if (valid && chol_append(nf, F, &P, L, Lt, di)) valid = 0;
        nf++;
    }
    double viol = 0.0;
    for (int j = 0; j < n; j++) {
        double v;
        if (state[j] == 0) v = -g[j] / scale;
        else if (state[j] == 1) v = g[j] / scale;
        else {
            v = -x[j] / 1e-12;
            double w = (x[j] - u[j]) / 1e-12;
            if (w > v) v = w;
            if (x[j] < 0.0) { x[j] = 0.0; fresh = 0; }
            if (x[j] > u[j]) { x[j] = u[j]; fresh = 0; }
        }
        if (v > viol) viol = v;
    }
    *kkt = viol;
    if (!fresh) gradient(r, n, Ut, t, w2, x, rho, g);
    double f = 0.0;
    for (int k = 0; k < r; k++) f += rho[k] * rho[k];
    for (int j = 0; j < n; j++) f += w2[j] * x[j] * x[j];
    *obj = f;
    return it > max_iter ? -1 : it;
}

/* N postures x L levels. Problem (p, l) has the rows T[p] (nc x n, target tt[p]) and,
   when has_k[l], K[p] (nk x n, target kt[p, l]); plus sum w2 x^2. Problem id = p L + l is
   warm-started from the solution of problem source[id] (< id) when source[id] >= 0, from
   the (x, state) given in its own slots when source[id] == -2, and cold when -1.
   Returns 0, or -1 when n > NMAX, the row count > RMAX, a source is not earlier, or out
   of memory. */
int box_lsq_levels(int N, int L, int nc, int nk, int n, const double *T, const double *tt,
                   const double *K, const double *kt, const int *has_k, const double *w2,
                   const double *u, const int *source, double *x, int *state, int *iters,
                   double *kkt, double *obj, int max_iter) {
    if (n > NMAX || nc + nk > RMAX) return -1;
    double *Ut = malloc(sizeof(double) * (size_t)n * (size_t)(nc + nk));
    double *t = malloc(sizeof(double) * (size_t)(nc + nk));
    if (!Ut || !t) { free(Ut); free(t); return -1; }
    for (long p = 0; p < N; p++) {
        const double *Tp = T + p * nc * n, *Kp = K ? K + p * nk * n : 0;
        for (int l = 0; l < L; l++) {
            long id = p * L + l;
            int r = nc + (has_k[l] ? nk : 0);
            for (int j = 0; j < n; j++) {
                double *col = Ut + (long)j * r;
                for (int k = 0; k < nc; k++) col[k] = Tp[(long)k * n + j];
                if (r > nc)
                    for (int k = 0; k < nk; k++) col[nc + k] = Kp[(long)k * n + j];
            }
            for (int k = 0; k < nc; k++) t[k] = tt[p * nc + k];
            for (int k = nc; k < r; k++) t[k] = kt[(p * L + l) * nk + (k - nc)];
            long s = source[id];
            if (s >= id) { free(Ut); free(t); return -1; }
            if (s >= 0)
                for (int j = 0; j < n; j++) {
                    x[id * n + j] = x[s * n + j];
                    state[id * n + j] = state[s * n + j];
                }
            iters[id] = solve_one(r, n, Ut, t, w2, u, x + id * n, state + id * n,
                                  s >= 0 || s == -2, kkt + id, obj + id, max_iter);
        }
    }
    free(Ut);
    free(t);
    return 0;
}
"""


@lru_cache(maxsize=4)
def load_native(directory: str | None = None) -> ctypes.CDLL | None:
    """The compiled library (built once and cached), or None without a working compiler."""
    try:
        lib, _ = build_library(
            C_SOURCE,
            "imc_box_lsq",
            lambda path, name: _bind(ctypes.CDLL(str(path))),
            CFLAGS,
            directory=Path(directory) if directory else None,
        )
    except RuntimeError:
        return None
    return lib


def _bind(lib: ctypes.CDLL) -> ctypes.CDLL:
    # raw addresses (``_address``): numpy's ndpointer costs ~10 µs per argument and call
    lib.box_lsq_levels.argtypes = [ctypes.c_int] * 5 + [ctypes.c_void_p] * 13 + [ctypes.c_int]
    lib.box_lsq_levels.restype = ctypes.c_int
    return lib


def _address(a: np.ndarray | None, dtype: type) -> int | None:
    """The data address of a C-contiguous array of ``dtype`` (None stays NULL)."""
    if a is None:
        return None
    if a.dtype != dtype or not a.flags.c_contiguous:
        raise TypeError(f"box_lsq_levels: expected a C-contiguous {dtype.__name__} array")
    return a.__array_interface__["data"][0]


@dataclass(frozen=True)
class NativeResult:
    """x (B, n); iterations (B,) (< 0: failed); kkt (B,) scaled KKT residual (<= 1: passed);
    objective (B,) ||U x - t||^2 + sum w2 x^2; state (B, n): 0 at 0, 1 at upper, 2 free."""

    x: np.ndarray
    iterations: np.ndarray
    kkt: np.ndarray
    objective: np.ndarray
    state: np.ndarray


def _f64(a: np.ndarray | None) -> np.ndarray | None:
    return None if a is None else np.ascontiguousarray(a, dtype=np.float64)


def solve_levels(
    torque_matrix: np.ndarray,
    torque_target: np.ndarray,
    metabolic: np.ndarray,
    upper: np.ndarray,
    has_stiffness: np.ndarray,
    stiffness_matrix: np.ndarray | None = None,
    stiffness_target: np.ndarray | None = None,
    source: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    state: np.ndarray | None = None,
) -> NativeResult | None:
    """N postures x L levels of min ||T a - tt||^2 [+ ||K a - kt_l||^2] + ||w a||^2, in one call.

    torque_matrix (N, nc, n) and torque_target (N, nc) are the weighted, normalized torque
    rows; metabolic (n,) the diagonal w; has_stiffness (L,) which levels add the stiffness
    rows stiffness_matrix (N, nk, n) with targets stiffness_target (N, L, nk). Problem
    p L + l is warm-started from the solution of problem source[p L + l] (an earlier one),
    or -1 for a cold start, or -2 for the start given in x0/state (B = N L rows; the
    default with x0 or state). Returns None without the library.
    """
    lib = load_native()
    n_post, n_c, n = torque_matrix.shape
    n_lev = len(has_stiffness)
    n_k = 0 if stiffness_matrix is None else stiffness_matrix.shape[1]
    if lib is None or n > NMAX or n_c + n_k > MMAX:
        return None
    b = n_post * n_lev
    given = x0 is not None or state is not None  # a start given in the problem's own slots
    src = np.full(b, -2 if given else -1, np.int32) if source is None else source
    src = np.ascontiguousarray(src, np.int32)
    if src.shape != (b,) or np.any(src >= np.arange(b)) or np.any(src < -2):
        raise ValueError("source: each warm start must name an earlier problem, -1 or -2")
    x = np.zeros((b, n)) if x0 is None else np.array(x0, dtype=np.float64, order="C")
    st = np.zeros((b, n), np.int32) if state is None else np.array(state, np.int32, order="C")
    if state is None and x0 is not None:
        st[:] = np.where(x > 0, np.where(x < upper, 2, 1), 0)
    iters = np.zeros(b, np.int32)
    kkt, obj = np.zeros(b), np.zeros(b)
    k_mat = _f64(stiffness_matrix)
    k_tgt = _f64(stiffness_target) if stiffness_target is not None else np.zeros((n_post, n_lev, 0))
    args = [
        _f64(torque_matrix),
        _f64(torque_target),
        k_mat,
        k_tgt,
        np.ascontiguousarray(has_stiffness, np.int32),
        _f64(np.asarray(metabolic) ** 2),
        _f64(upper),
        src,
        x,
        st,
        iters,
        kkt,
        obj,
    ]
    types = [np.float64] * 4 + [np.int32, np.float64, np.float64, np.int32]
    types += [np.float64, np.int32, np.int32, np.float64, np.float64]
    addresses = [_address(a, t) for a, t in zip(args, types, strict=True)]
    rc = lib.box_lsq_levels(n_post, n_lev, n_c, n_k, n, *addresses, 50 * n)
    if rc != 0:
        raise RuntimeError("box_lsq_levels: rejected its input (sizes or sources)")
    return NativeResult(x, iters.astype(int), kkt, obj, st)


def solve_native(
    matrix: np.ndarray,
    target: np.ndarray,
    upper: np.ndarray,
    state: np.ndarray | None = None,
    x0: np.ndarray | None = None,
) -> NativeResult | None:
    """A batch of general problems min ||C a - d||^2, 0 <= a <= upper: C (B, m, n) is taken
    as the U of ``solve_levels`` with w = 0. ``state`` (and ``x0``) warm-start each problem."""
    b, m, n = matrix.shape
    return solve_levels(
        matrix, target, np.zeros(n), upper, np.zeros(1, np.int32), x0=x0, state=state
    )
