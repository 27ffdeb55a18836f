"""The fast path for batches of static CME problems (SPEC section 2): box-bounded least squares

    minimize ||C a - d||^2   subject to 0 <= a <= upper,

the same problem as ``problems.static_cme.StaticCMEProblem`` (``stack_problems`` builds C
and d with the same normalization and weights), solved for many postures at once.

Backends (chosen by measurement, see docs/static_postures.md):

- ``daqp`` (default when the ``daqp`` wheel is installed): DAQP's dual active-set method
  on H = 2 C^T C, f = -2 C^T d, one call per problem, cold-started (a warm start would make
  a result depend on its neighbour in the chunk), then a **polish**: the least-squares
  problem restricted to DAQP's free set is refined by iterative refinement of the
  semi-normal equations with residuals from C (cond(C) ~ 1e5 here, H has cond ~1e11, so
  plain Cholesky of H leaves errors ~1e-6 in a), and the KKT conditions are checked.
  A problem whose polished point fails the KKT check falls back to BVLS.
- ``bvls``: SciPy ``lsq_linear(method="bvls")`` per problem, then the same polish.

Every problem gets a status ("optimal", "optimal_fallback", or "failed"); failures are
counted by the caller, never dropped.
"""

from __future__ import annotations

import time
from ctypes import c_int
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from problems.static_cme import CMEWeights

BATCH_SOLVERS = ("native", "daqp", "bvls")
ACTIVE_TOLERANCE = 1e-9  # a is "at a bound" when within this of it


def reference_settings(with_stiffness: bool) -> tuple[float, dict[str, float]]:
    """(alpha, Clarabel options) of the CVXPY reference the fast path is checked against.

    At the default weights the optimal objective is ~1e-13 without stiffness rows and
    ~1e-7..1e-5 with them, far below Clarabel's absolute gap tolerance, so the default
    solve stops up to 2x above the optimum. The reference multiplies every block weight
    by alpha (same minimizer, objective x alpha^2 ~ O(1)) and tightens the tolerances;
    these pairs were measured to reach 1e-5 in activations (docs/static_postures.md).
    """
    if with_stiffness:
        return 1e4, {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
    return 1e6, {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


def check_batch_solver(solver: str) -> str:
    """Return the backend name or raise; "auto" -> native when a C compiler works, else
    daqp when installed, else bvls."""
    if solver == "auto":
        from solvers.box_lsq_native import load_native

        if load_native() is not None:
            return "native"
        try:
            import daqp  # noqa: F401

            return "daqp"
        except ImportError:
            return "bvls"
    if solver not in BATCH_SOLVERS:
        raise ValueError(
            f"solver: unknown batch solver {solver!r}; allowed: auto, {', '.join(BATCH_SOLVERS)}"
        )
    if solver == "daqp":
        try:
            import daqp  # noqa: F401
        except ImportError:
            raise ValueError("solver: 'daqp' needs the daqp package (pip install daqp)") from None
    if solver == "native":
        from solvers.box_lsq_native import load_native

        if load_native() is None:
            raise ValueError("solver: 'native' needs a working C compiler ($CC, gcc or cc)")
    return solver


@dataclass(frozen=True)
class BatchSolution:
    """Solutions of B problems: x (B, n), objective ||C x - d||^2 (B,), status (B,) strings,
    success (B,), iterations (B,) of the first backend, kkt_residual (B,) (max violation of
    the sign conditions on the bound multipliers, scaled), seconds (wall time, whole batch),
    state (B, n): 0 at 0, 1 at the upper bound, 2 free (a warm start for a similar batch)."""

    x: np.ndarray
    objective: np.ndarray
    status: np.ndarray
    success: np.ndarray
    iterations: np.ndarray
    kkt_residual: np.ndarray
    seconds: float
    state: np.ndarray | None = None


def stack_problems(
    torque_matrix: np.ndarray,
    torque_target: np.ndarray,
    torque_scale: np.ndarray,
    f_max: np.ndarray,
    weights: CMEWeights = CMEWeights(),
    stiffness_matrix: np.ndarray | None = None,
    stiffness_target: np.ndarray | None = None,
    stiffness_scale: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """C (B, m, n) and d (B, m): torque rows, metabolic rows, optional stiffness rows,
    normalized and weighted exactly as ``StaticCMEProblem.set_rows`` does."""
    b, n_c, n = torque_matrix.shape
    scale = weights.torque / np.asarray(torque_scale)
    blocks = [torque_matrix * scale[None, :, None]]
    targets = [torque_target * scale[None, :]]
    metabolic = weights.metabolic * np.asarray(f_max) / np.linalg.norm(f_max)
    blocks.append(np.broadcast_to(np.diag(metabolic), (b, n, n)))
    targets.append(np.zeros((b, n)))
    if stiffness_matrix is not None:
        if stiffness_target is None or stiffness_scale is None:
            raise ValueError("stiffness_target: needed with stiffness_matrix (and its scale)")
        k_scale = weights.stiffness / np.asarray(stiffness_scale)
        blocks.append(stiffness_matrix * k_scale[None, :, None])
        targets.append(stiffness_target * k_scale[None, :])
    matrix, target = np.concatenate(blocks, axis=1), np.concatenate(targets, axis=1)
    if not np.all(np.isfinite(matrix)):
        raise ValueError("matrix: contains NaN or inf")
    if not np.all(np.isfinite(target)):
        raise ValueError("target: contains NaN or inf")
    return matrix, target


def _polish(
    matrix: np.ndarray,
    target: np.ndarray,
    upper: np.ndarray,
    x: np.ndarray,
    steps: int = 2,
    hess: np.ndarray | None = None,
):
    """Refine x on its free set; return (x, kkt_residual).

    The bound-fixed entries are set exactly to their bound, then ``steps`` rounds of
    iterative refinement of the semi-normal equations H_FF dx = -g_F, with the gradient
    g = 2 C^T (C x - d) computed from C (not from H). As cond(H) eps ~ 1e-5 < 1 here, each
    round gains about five digits; two rounds from DAQP's point (~1e-6) reach round-off.
    """
    b, m, n = matrix.shape
    low = x <= ACTIVE_TOLERANCE
    high = (x >= upper - ACTIVE_TOLERANCE) & ~low
    fixed = low | high
    free = ~fixed
    sol = np.where(low, 0.0, np.where(high, upper[None, :], x))
    c_t = matrix.transpose(0, 2, 1)
    hess = 2.0 * np.matmul(c_t, matrix) if hess is None else hess
    mask = free[:, :, None] & free[:, None, :]
    hess_ff = np.where(mask, hess, 0.0) + fixed[:, :, None] * np.eye(n)[None]
    for _ in range(steps):
        grad = 2.0 * np.matmul(c_t, (np.matmul(matrix, sol[..., None])[..., 0] - target)[..., None])
        rhs = np.where(free, -grad[..., 0], 0.0)
        sol = sol + np.linalg.solve(hess_ff, rhs[..., None])[..., 0]
    residual = np.matmul(matrix, sol[..., None])[..., 0] - target
    grad = 2.0 * np.matmul(c_t, residual[..., None])[..., 0]
    scale = 1e-9 * (1.0 + 2.0 * np.abs(np.matmul(c_t, target[..., None])[..., 0]).max(axis=1))
    viol = np.maximum.reduce(
        [
            np.where(low, -grad, 0.0).max(axis=1) / scale,
            np.where(high, grad, 0.0).max(axis=1) / scale,
            np.where(free, -sol, 0.0).max(axis=1) / 1e-12,
            np.where(free, sol - upper[None, :], 0.0).max(axis=1) / 1e-12,
        ]
    )
    return sol, viol


def _daqp(matrix: np.ndarray, target: np.ndarray, upper: np.ndarray):
    import daqp

    c_t = matrix.transpose(0, 2, 1)
    hess = 2.0 * np.matmul(c_t, matrix)
    lin = -2.0 * np.matmul(c_t, target[..., None])[..., 0]
    b, n = lin.shape
    x = np.empty((b, n))
    iters = np.empty(b, dtype=int)
    flags = np.empty(b, dtype=int)
    empty, lower, sense = np.zeros((0, n)), np.zeros(n), np.zeros(n, dtype=c_int)
    up = np.ascontiguousarray(upper, dtype=float)
    for k in range(b):
        xk, _, flag, info = daqp.solve(hess[k], lin[k], empty, up, lower, sense)
        x[k], flags[k], iters[k] = xk, flag, int(info.get("iterations", -1))
    return x, iters, flags > 0, hess


def _bvls(matrix: np.ndarray, target: np.ndarray, upper: np.ndarray, rows=None):
    b, _, n = matrix.shape
    rows = range(b) if rows is None else rows
    x = np.zeros((b, n))
    iters = np.full(b, -1)
    ok = np.zeros(b, dtype=bool)
    for k in rows:
        res = lsq_linear(
            matrix[k], target[k], bounds=(np.zeros(n), upper), method="bvls", tol=1e-14
        )
        x[k], iters[k], ok[k] = np.clip(res.x, 0.0, upper), res.nit, res.status >= 0
    return x, iters, ok, None


def solve_box_lsq_batch(
    matrix: np.ndarray,
    target: np.ndarray,
    upper: np.ndarray | None = None,
    solver: str = "auto",
    polish: bool = True,
    state: np.ndarray | None = None,
) -> BatchSolution:
    """Solve min ||C a - d||^2, 0 <= a <= upper for every problem of the batch.

    matrix (B, m, n), target (B, m), upper (n,) (default ones). ``native``
    (``solvers.box_lsq_native``) ends with its own refinement and KKT check; ``daqp``
    and ``bvls`` are refined to the same accuracy and KKT-checked when ``polish``
    (module docstring). ``state`` (B, n) warm-starts ``native`` (e.g. from the previous
    stiffness level of the same posture). Problems failing the KKT check are re-solved by
    BVLS + polish (status "optimal_fallback") or reported "failed".
    """
    solver = check_batch_solver(solver)
    matrix = np.asarray(matrix, dtype=float)
    target = np.asarray(target, dtype=float)
    if matrix.ndim != 3 or target.shape != matrix.shape[:2]:
        raise ValueError(f"matrix: expected (B, m, n) with target (B, m), got {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError("matrix: contains NaN or inf")
    if not np.all(np.isfinite(target)):
        raise ValueError("target: contains NaN or inf")
    n = matrix.shape[2]
    upper = np.ones(n) if upper is None else np.asarray(upper, dtype=float)
    t0 = time.perf_counter()
    out_state = None
    if solver == "native":
        from solvers.box_lsq_native import solve_native

        res = solve_native(matrix, target, upper, state=state)
        x, iters, kkt, out_state = res.x, res.iterations, res.kkt, res.state
        ok = (iters > 0) & (kkt <= 1.0)
        status = np.where(ok, "optimal", "failed").astype(object)
        bad = np.nonzero(~ok)[0]
    else:
        x, iters, ok, hess = (_daqp if solver == "daqp" else _bvls)(matrix, target, upper)
        status = np.where(ok, "optimal", "failed").astype(object)
        kkt = np.zeros(len(x))
        bad = np.zeros(0, dtype=int)
        if polish:
            x, kkt = _polish(matrix, target, upper, x, hess=hess)
            bad = np.nonzero(~ok | (kkt > 1.0))[0]
    if bad.size:
        xb, _, okb, _ = _bvls(matrix[bad], target[bad], upper)
        xb, kb = _polish(matrix[bad], target[bad], upper, xb, steps=4)
        good = okb & (kb <= 1.0)
        x[bad], kkt[bad] = xb, kb
        status[bad] = np.where(good, "optimal_fallback", "failed")
    residual = np.matmul(matrix, x[..., None])[..., 0] - target
    objective = np.einsum("bm,bm->b", residual, residual)
    success = status != "failed"
    return BatchSolution(
        x,
        objective,
        status.astype(str),
        success,
        iters,
        kkt,
        time.perf_counter() - t0,
        out_state,
    )
