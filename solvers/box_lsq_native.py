"""A compiled primal active-set solver for batches of box-bounded least squares.

    minimize ||C a - d||^2   subject to 0 <= a <= upper          (SPEC section 2)

Why: on the static CME problems (39 activations, 16 data rows plus 39 tiny metabolic
rows) many muscles sit at a = 0, so a primal active-set method started at a = 0 (or
warm-started from the previous stiffness level of the same posture) needs one iteration
per free variable or blocking bound, ~25-40 from cold and ~5 warm at 2 x K*. Each
iteration takes the Newton step z_F = -H_FF^-1 g_F with g = H a + f. The Cholesky
factor of H_FF grows by one row when a variable is freed and is rebuilt when one is
fixed. cond(H) ~ 1e11 here (cond(C) ~ 4e5), so the accuracy comes from refinement with
residuals computed from C (below). A blocked step fixes the
blocking variable at its bound; at a stationary point the most violated bound multiplier
is freed when it exceeds 1e-16 (1 + max|2 C^T d|). Two refinement rounds with the
gradient from C end the solve, and the multipliers are tested again. The KKT residual is
the largest multiplier violation over 1e-14 (1 + max|2 C^T d|), or bound violation over
1e-12, and is accepted when <= 1. This is stricter than the 1e-9 of the DAQP/BVLS polish
in ``solvers.batch_qp``, because the optimal multipliers here are ~1e-11.

The whole batch is one ctypes call, so there is no per-problem Python overhead. The C
source is compiled once (``-O3 -march=native`` with reassociation) with the compiler
``ocp.polynomial_codegen`` uses and cached under the user cache (``box_lsq/``), keyed by
a hash of source, flags, compiler and CPU; a corrupt file is rebuilt.
``load_native`` returns None when no compiler is available, and callers fall
back to DAQP or BVLS.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from ocp.polynomial_codegen import CFLAGS as _BASE_CFLAGS
from ocp.polynomial_codegen import cache_dir, find_compiler

# Reassociation and -march=native let gcc vectorise the dot products (2x measured); no
# -ffinite-math-only, so the NaN tests stay. The cache key includes the CPU (below).
CFLAGS = (
    *_BASE_CFLAGS,
    "-march=native",
    "-fassociative-math",
    "-fno-signed-zeros",
    "-fno-trapping-math",
)


def _cpu_signature() -> str:
    """Model name and flags of this CPU, so a -march=native library never moves machines."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        import platform

        return platform.machine() + platform.processor()
    keep = [ln for ln in text.splitlines() if ln.startswith(("model name", "flags"))][:2]
    return "\n".join(keep)


NMAX = 64
MMAX = 512

C_SOURCE = r"""
#include <math.h>
#define NMAX 64
#define MMAX 512
#define KKT_SCALE 1e-14

static int chol(int nf, const int *F, const double *H, int n, double *L) {
    for (int i = 0; i < nf; i++) {
        for (int j = 0; j <= i; j++) {
            double s = H[F[i] * n + F[j]];
            for (int k = 0; k < j; k++) s -= L[i * NMAX + k] * L[j * NMAX + k];
            if (i == j) {
                if (!(s > 0.0)) return -1;
                L[i * NMAX + i] = sqrt(s);
            } else {
                L[i * NMAX + j] = s / L[j * NMAX + j];
            }
        }
    }
    return 0;
}

/* Append variable F[nf] to the factor of H[F, F] (nf rows already factored). */
static int chol_append(int nf, const int *F, const double *H, int n, double *L) {
    int j = F[nf];
    double s = H[j * n + j];
    for (int i = 0; i < nf; i++) {
        double v = H[F[i] * n + j];
        for (int k = 0; k < i; k++) v -= L[i * NMAX + k] * L[nf * NMAX + k];
        v /= L[i * NMAX + i];
        L[nf * NMAX + i] = v;
        s -= v * v;
    }
    if (!(s > 0.0)) return -1;
    L[nf * NMAX + nf] = sqrt(s);
    return 0;
}

static void chol_solve(int nf, const double *L, double *b) {
    for (int i = 0; i < nf; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++) s -= L[i * NMAX + k] * b[k];
        b[i] = s / L[i * NMAX + i];
    }
    for (int i = nf - 1; i >= 0; i--) {
        double s = b[i];
        for (int k = i + 1; k < nf; k++) s -= L[k * NMAX + i] * b[k];
        b[i] = s / L[i * NMAX + i];
    }
}

/* g = 2 C^T (C x - d) */
static void gradient(int m, int n, const double *C, const double *d, const double *x,
                     double *g, double *r) {
    for (int i = 0; i < m; i++) {
        double s = -d[i];
        const double *row = C + (long)i * n;
        for (int j = 0; j < n; j++) s += row[j] * x[j];
        r[i] = 2.0 * s;
    }
    for (int j = 0; j < n; j++) g[j] = 0.0;
    for (int i = 0; i < m; i++) {
        const double *row = C + (long)i * n;
        double ri = r[i];
        for (int j = 0; j < n; j++) g[j] += row[j] * ri;
    }
}

/* g = H x + f */
static void gradient_h(int n, const double *H, const double *f, const double *x, double *g) {
    for (int i = 0; i < n; i++) {
        const double *row = H + (long)i * n;
        double s = f[i];
        for (int j = 0; j < n; j++) s += row[j] * x[j];
        g[i] = s;
    }
}

/* One problem. state: 0 at lower bound 0, 1 at upper bound, 2 free; on entry a warm
   start when warm != 0 (else all at 0), on exit the final active set. Returns the
   iteration count (>= 1), or -1 (iteration limit), -2 (H_FF not positive definite). */
static int solve_one(int m, int n, const double *C, const double *d, const double *H,
                     const double *u, double *x, int *state, int warm, double *kkt,
                     int max_iter) {
    double L[NMAX * NMAX], z[NMAX], g[NMAX], f[NMAX], r[MMAX];
    int F[NMAX];
    double scale = 0.0;
    for (int j = 0; j < n; j++) {
        double s = 0.0;
        for (int i = 0; i < m; i++) s += C[(long)i * n + j] * d[i];
        f[j] = -2.0 * s;
        if (fabs(2.0 * s) > scale) scale = fabs(2.0 * s);
        if (!warm || state[j] < 0 || state[j] > 2) state[j] = 0;
        x[j] = state[j] == 1 ? u[j] : 0.0;
    }
    scale = KKT_SCALE * (1.0 + scale);
    double tol_add = 1e-2 * scale;
    int it, nf = 0, valid = 0;
    for (int j = 0; j < n; j++)
        if (state[j] == 2) F[nf++] = j;
    for (it = 1; it <= max_iter; it++) {
        if (nf > 0) {
            if (!valid) {
                if (chol(nf, F, H, n, L)) return -2;
                valid = 1;
            }
            gradient_h(n, H, f, x, g);
            for (int i = 0; i < nf; i++) z[i] = -g[F[i]];
            chol_solve(nf, L, z);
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
        gradient_h(n, H, f, x, g);
        int jmax = -1;
        double vmax = tol_add;
        for (int j = 0; j < n; j++) {
            double v = state[j] == 0 ? -g[j] : (state[j] == 1 ? g[j] : 0.0);
            if (v > vmax) { vmax = v; jmax = j; }
        }
        if (jmax < 0) {
            /* stationary on this active set: refine with residuals from C and re-test */
            if (nf > 0 && valid) {
                for (int round = 0; round < 2; round++) {
                    gradient(m, n, C, d, x, g, r);
                    for (int i = 0; i < nf; i++) z[i] = -g[F[i]];
                    chol_solve(nf, L, z);
                    for (int i = 0; i < nf; i++) x[F[i]] += z[i];
                }
            }
            gradient(m, n, C, d, x, g, r);
            vmax = tol_add;
            for (int j = 0; j < n; j++) {
                double v = state[j] == 0 ? -g[j] : (state[j] == 1 ? g[j] : 0.0);
                if (v > vmax) { vmax = v; jmax = j; }
            }
            if (jmax < 0) break;
        }
        state[jmax] = 2;
        F[nf] = jmax;
        if (valid && chol_append(nf, F, H, n, L)) valid = 0;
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
            if (x[j] < 0.0) x[j] = 0.0;
            if (x[j] > u[j]) x[j] = u[j];
        }
        if (v > viol) viol = v;
    }
    *kkt = viol;
    return it > max_iter ? -1 : it;
}

int box_lsq_batch(int b, int m, int n, const double *C, const double *d, const double *H,
                  const double *u, double *x, int *state, int warm, int *iters, double *kkt,
                  int max_iter) {
    if (n > NMAX || m > MMAX) return -1;
    for (int k = 0; k < b; k++) {
        iters[k] = solve_one(m, n, C + (long)k * m * n, d + (long)k * m, H + (long)k * n * n,
                             u, x + (long)k * n, state + (long)k * n, warm, kkt + k, max_iter);
    }
    return 0;
}
"""


@lru_cache(maxsize=4)
def load_native(directory: str | None = None) -> ctypes.CDLL | None:
    """The compiled library (built once and cached), or None without a working compiler."""
    cc = find_compiler()
    if cc is None:
        return None
    spec = C_SOURCE + " ".join(CFLAGS) + cc + _cpu_signature()
    key = hashlib.sha256(spec.encode()).hexdigest()[:20]
    out_dir = Path(directory) if directory else cache_dir() / "box_lsq"
    out_dir.mkdir(parents=True, exist_ok=True)
    lib_path = out_dir / f"imc_box_lsq_{key}.so"
    if lib_path.is_file():
        try:
            return _bind(ctypes.CDLL(str(lib_path)))
        except OSError:
            lib_path.unlink(missing_ok=True)  # corrupt cache entry: rebuild it
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        src = Path(tmp) / "box_lsq.c"
        src.write_text(C_SOURCE)
        tmp_lib = Path(tmp) / lib_path.name
        proc = subprocess.run(
            [cc, *CFLAGS, "-o", str(tmp_lib), str(src), "-lm"], capture_output=True, text=True
        )
        if proc.returncode != 0:
            return None
        os.replace(tmp_lib, lib_path)
    return _bind(ctypes.CDLL(str(lib_path)))


def _bind(lib: ctypes.CDLL) -> ctypes.CDLL:
    ptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    iptr = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
    lib.box_lsq_batch.argtypes = (
        [ctypes.c_int] * 3 + [ptr] * 5 + [iptr, ctypes.c_int, iptr, ptr, ctypes.c_int]
    )
    lib.box_lsq_batch.restype = ctypes.c_int
    return lib


def solve_native(
    matrix: np.ndarray,
    target: np.ndarray,
    upper: np.ndarray,
    hess: np.ndarray | None = None,
    state: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(x (B, n), iterations (B,) (< 0: failed), kkt (B,), state (B, n)), or None without
    the library. ``state`` (B, n) of 0 (at 0), 1 (at upper), 2 (free) warm-starts each
    problem, e.g. from the previous stiffness level of the same posture."""
    lib = load_native()
    b, m, n = matrix.shape
    if lib is None or n > NMAX or m > MMAX:
        return None
    matrix = np.ascontiguousarray(matrix, dtype=np.float64)
    if hess is None:
        hess = 2.0 * np.matmul(matrix.transpose(0, 2, 1), matrix)
    x = np.zeros((b, n))
    warm = state is not None
    st = np.ascontiguousarray(state, dtype=np.int32).copy() if warm else np.zeros((b, n), np.int32)
    iters = np.zeros(b, dtype=np.int32)
    kkt = np.zeros(b)
    lib.box_lsq_batch(
        b,
        m,
        n,
        matrix,
        np.ascontiguousarray(target, dtype=np.float64),
        np.ascontiguousarray(hess, dtype=np.float64),
        np.ascontiguousarray(upper, dtype=np.float64),
        x,
        st,
        int(warm),
        iters,
        kkt,
        50 * n,
    )
    return x, iters.astype(int), kkt, st
