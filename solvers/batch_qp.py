"""The fast path for batches of static CME problems (docs/spec.md section 2.4, eq. 3-7, 3-10):
box-bounded least squares

    minimize ||C a - d||^2   subject to 0 <= a <= upper,

the same problem as ``problems.static_cme.StaticCMEProblem``: C and d (or the blocks U, t,
w of the native kernel) are made by the one cost declaration,
``problems.static_cme.StaticCMECost``, for many postures at once.

- ``solve_static_levels``: N postures x L stiffness levels. With ``native`` (the default
  where a C compiler works) all of them go to ``solvers.box_lsq_native`` in one call,
  without stacking C (the torque and stiffness rows plus the metabolic diagonal), each
  problem warm-started from an earlier one (``source``).
- ``solve_box_lsq_batch``: a batch of stacked problems (C, d), with one of
  - ``native``: the same C solver with U = C, w = 0;
  - ``daqp``: DAQP's dual active-set method on H = 2 C^T C, f = -2 C^T d, one call per
    problem, cold-started, then a **polish**: the least-squares problem restricted to
    DAQP's free set is refined by iterative refinement of the semi-normal equations with
    residuals from C (cond(C) ~ 1e5 here, H has cond ~1e11, so plain Cholesky of H leaves
    errors ~1e-6 in a), and the KKT conditions are checked;
  - ``bvls``: SciPy ``lsq_linear(method="bvls")`` per problem, then the same polish.

Every problem gets a status ("optimal", "optimal_fallback" after a BVLS + polish re-solve
of a problem that failed its KKT check, "failed", or "non_finite" when the objective or
solution is NaN or inf, never a success); failures are counted by the caller, never
dropped. Choices and measurements: docs/static_postures.md.
"""

from __future__ import annotations

import time
from ctypes import c_int
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from ocp.errors import InputError
from problems.static_cme import StaticCMECost, StaticRows

BATCH_SOLVERS = ("native", "daqp", "bvls")
ACTIVE_TOLERANCE = 1e-9  # a is "at a bound" when within this of it
START_TOLERANCE = 1e-6  # refine_box_lsq starts entries this close to a bound fixed there
NON_FINITE = "non_finite"  # the status of a problem whose objective or solution is NaN/inf


WARM_FROM_POSTURE = ("any", "0", "0.5")  # measured: docs/static_postures.md


def reference_options(with_stiffness: bool) -> dict[str, float]:
    """Clarabel options of the independent interior-point check of the fast path
    (``solvers.static_reference``: CVXPY + Clarabel, tight, without refinement).

    ``StaticCMEProblem`` already scales its objective to O(1)
    (``StaticCMECost.conditioning_scale``). Measured on the 400 postures of
    ``solver_comparison.yaml`` (2026-12-23, docs/static_postures.md): without stiffness
    rows ("any") 1e-9 reports all 400 optimal, within 2.0e-6 of the fast path in
    activation, while 1e-10 (the former setting) stalls on 33 of them
    (``optimal_inaccurate`` or ``solver_error``, up to 2.3e-4 away) and 1e-11 on 289;
    with stiffness rows 1e-12 is the best measured (1e-9 to 1e-11 leave up to 1e-3). An
    interior-point point cannot resolve the activations beyond ~1e-4 where only the
    metabolic rows fix them (cond(H) ~ 1e11): the 40-digit certificate
    (``solvers.kkt_certificate``) is the arbiter where the two disagree.
    """
    if with_stiffness:
        return {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
    return {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9}


def problem_sources(
    posture_source: np.ndarray, multiples: list[float | None], warm_from_posture=WARM_FROM_POSTURE
) -> np.ndarray:
    """Warm-start sources of posture-major problems (posture p at level l is p L + l).

    Parameters
    ----------
    posture_source : (N,) the position of each posture's grid neighbour among the N
        postures, or -1 (``problems.static_dataset.PostureGrid.warm_chain``).
    multiples : the stiffness levels (None = "any").
    warm_from_posture : the level labels that start from the same level of the posture's
        neighbour (its active set changes by ~0-4 muscles there); the other levels start
        from the previous level of the same posture (~0-2 changes from 1 x K* up), the
        first level of a posture without a neighbour cold.

    Returns
    -------
    (N L,) sources for ``solve_static_levels`` (-1: cold).
    """
    n_lev = len(multiples)
    ids = np.arange(len(posture_source) * n_lev).reshape(-1, n_lev)
    src = np.full(ids.shape, -1, dtype=np.int64)
    has_nb = np.asarray(posture_source) >= 0
    for lev, multiple in enumerate(multiples):
        if lev > 0:
            src[:, lev] = ids[:, lev - 1]
        label = "any" if multiple is None else f"{multiple:g}"
        if label in warm_from_posture or lev == 0:
            src[has_nb, lev] = ids[posture_source[has_nb], lev]
    return src.ravel()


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
        raise InputError(
            f"solver: unknown batch solver {solver!r}; allowed: auto, {', '.join(BATCH_SOLVERS)}"
        )
    if solver == "daqp":
        try:
            import daqp  # noqa: F401
        except ImportError:
            raise InputError("solver: 'daqp' needs the daqp package (pip install daqp)") from None
    if solver == "native":
        from solvers.box_lsq_native import load_native

        if load_native() is None:
            raise InputError("solver: 'native' needs a working C compiler ($CC, gcc or cc)")
    return solver


@dataclass(frozen=True)
class BatchSolution:
    """Solutions of B problems: x (B, n), objective ||C x - d||^2 (B,), status (B,) strings,
    success (B,), iterations (B,) of the first backend, kkt_residual (B,) (max violation of
    the sign conditions on the bound multipliers, scaled), seconds (wall time, whole batch),
    state (B, n): 0 at 0, 1 at the upper bound, 2 free (a warm start for a similar batch).

    A problem whose objective or solution is not finite is never a success, whatever the
    backend said: on construction it gets status "non_finite" and success False (the rule
    of ``solvers.result.SolveResult``, decided here once for every batch backend)."""

    x: np.ndarray
    objective: np.ndarray
    status: np.ndarray
    success: np.ndarray
    iterations: np.ndarray
    kkt_residual: np.ndarray
    seconds: float
    state: np.ndarray | None = None

    def __post_init__(self) -> None:
        finite = np.isfinite(self.objective) & np.isfinite(self.x).all(axis=1)
        demote = np.asarray(self.success, dtype=bool) & ~finite
        if demote.any():
            status = np.asarray(self.status, dtype=object).copy()
            status[demote] = NON_FINITE
            object.__setattr__(self, "status", status.astype(str))
            object.__setattr__(self, "success", np.asarray(self.success, dtype=bool) & finite)

    def named(self, names: list[str] | tuple[str, ...]):
        """``x`` as a pandas DataFrame, one row per problem, one column per name (e.g. the
        problem's muscle names)."""
        import pandas as pd

        if len(names) != self.x.shape[1]:
            raise ValueError(f"names: {len(names)} given for {self.x.shape[1]} columns of x")
        return pd.DataFrame(self.x, columns=list(names))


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


def solve_static_levels(
    rows: StaticRows,
    cost: StaticCMECost,
    multiples: list[float | None],
    source: np.ndarray | None = None,
    solver: str = "auto",
) -> BatchSolution:
    """The static CME problems of N postures at L stiffness levels, posture-major (problem
    p L + l is posture p at ``multiples[l]``; None = "any", no stiffness rows).

    Parameters
    ----------
    rows : StaticRows of N postures (stiffness rows needed for the K* levels).
    cost : the cost declaration; its ``stiffness_scale`` is the reference K* (N m/rad), and
        level l's desired stiffness is ``multiples[l]`` K* (eq. 3-10).
    source : (N L,) warm starts for ``native`` (``problem_sources``): problem i starts from
        problem ``source[i]`` (an earlier one, or -1); ignored by the other backends, which
        solve each level with ``solve_box_lsq_batch``.

    Returns
    -------
    BatchSolution; problems failing the KKT check are re-solved by BVLS + polish.

    Raises
    ------
    ValueError : stiffness rows or K* missing for a K* level, NaN or inf in the blocks.
    """
    solver = check_batch_solver(solver)
    n_post, _, n = rows.torque_matrix.shape
    has_k = np.array([m is not None for m in multiples], dtype=np.int32)
    if has_k.any() and (rows.stiffness_matrix is None or not cost.with_stiffness):
        raise ValueError("stiffness_matrix: needed (with cost.stiffness_scale) for K* levels")
    if solver != "native":
        parts = []
        for m in multiples:
            matrix, target = _stack_level(rows, cost, m, np.arange(n_post))
            parts.append(solve_box_lsq_batch(matrix, target, solver=solver))
        return _interleave(parts)
    from solvers.box_lsq_native import solve_levels

    t0 = time.perf_counter()
    t_mat, t_tgt = cost.torque_block(rows)
    metabolic = cost.metabolic_diagonal()
    k_mat = k_tgt = None
    if has_k.any():
        k_star = np.asarray(cost.stiffness_scale)
        mult = np.array([0.0 if m is None else m for m in multiples])
        k_target = -mult[:, None] * k_star[None, :] - rows.passive_stiffness[:, None, :]
        k_scale = cost.stiffness_row_weights()
        k_mat, k_tgt = rows.stiffness_matrix * k_scale[:, None], k_target * k_scale
    blocks = (
        ("torque_matrix", t_mat),
        ("torque_target", t_tgt),
        ("stiffness", k_mat),
        ("metabolic_diagonal", metabolic),
    )
    for name, arr in blocks:
        if arr is not None and not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: contains NaN or inf")
    if k_tgt is not None and not np.all(np.isfinite(k_tgt)):
        raise ValueError("stiffness_target: contains NaN or inf")
    upper = np.ones(n)
    res = solve_levels(t_mat, t_tgt, metabolic, upper, has_k, k_mat, k_tgt, source)
    x, iters, kkt, objective = res.x, res.iterations, res.kkt, res.objective
    ok = (iters > 0) & (kkt <= 1.0)
    status = np.where(ok, "optimal", "failed").astype(object)
    bad = np.nonzero(~ok)[0]
    if bad.size:  # re-solve the failed problems on the stacked rows
        post, lev = np.divmod(bad, len(multiples))
        for level in np.unique(lev):
            sel = bad[lev == level]
            matrix, target = _stack_level(rows, cost, multiples[level], post[lev == level])
            xb, _, okb, _ = _bvls(matrix, target, upper)
            xb, kb = _polish(matrix, target, upper, xb, steps=4)
            x[sel], kkt[sel] = xb, kb
            residual = np.matmul(matrix, xb[..., None])[..., 0] - target
            objective[sel] = np.einsum("bm,bm->b", residual, residual)
            status[sel] = np.where(okb & (kb <= 1.0), "optimal_fallback", "failed")
    return BatchSolution(
        x,
        objective,
        status.astype(str),
        status != "failed",
        iters,
        kkt,
        time.perf_counter() - t0,
        res.state,
    )


def level_problems(
    rows: StaticRows, cost: StaticCMECost, multiple: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """C (N, m, n), d (N, m) of all postures of ``rows`` at one stiffness level: the cost's
    ``stacked`` blocks at K* = multiple x ``cost.stiffness_scale`` (None: no stiffness)."""
    if multiple is None:
        return cost.without_stiffness().stacked(rows)
    return cost.stacked(rows.at_stiffness(multiple * np.asarray(cost.stiffness_scale)))


def _stack_level(rows: StaticRows, cost: StaticCMECost, multiple, posture: np.ndarray):
    """``level_problems`` for the postures ``posture``."""
    return level_problems(rows.take(posture), cost, multiple)


def refine_box_lsq(
    matrix: np.ndarray,
    target: np.ndarray,
    upper: np.ndarray,
    start: np.ndarray,
    max_iter: int | None = None,
    kkt_tolerance: float = 1e-15,
) -> tuple[np.ndarray, int, bool]:
    """min ||C a - d||^2, 0 <= a <= upper, by a primal active-set method from ``start``.

    The start (e.g. an interior-point or ADMM solution) is clipped into the box; entries
    within ``START_TOLERANCE`` of a bound start fixed there (a wrong guess only costs
    iterations). Each iteration solves the least-squares problem on the free set
    (``lstsq``) with one round of iterative refinement
    (residuals from C, never from C^T C, whose cond ~1e11 here), steps to the first
    blocking bound, or frees the bound variable whose multiplier g_j = 2 C_j^T (C a - d)
    violates its sign by more than ``kkt_tolerance`` (1 + max|2 C^T d|): the optimal
    multipliers are ~1e-11 here, and the objective so flat along some muscles that a
    multiplier of 1e-13 left unfreed moves activations by ~1e-3. One iteration when the
    start's active set is optimal.

    Parameters
    ----------
    matrix, target : C (m, n), d (m,).
    upper : (n,) upper bounds (0 fixes a muscle out).
    start : (n,) the starting point (NaN taken as 0).

    Returns
    -------
    (a, iterations, converged): converged is True when the KKT conditions hold.
    """
    n = matrix.shape[1]
    max_iter = max_iter or 5 * n
    x = np.clip(np.nan_to_num(np.asarray(start, dtype=float)), 0.0, upper)
    near = START_TOLERANCE
    state = np.where(x <= near, 0, np.where(x >= upper - near, 1, 2))
    state[upper <= 0] = 0
    x = np.where(state == 0, 0.0, np.where(state == 1, upper, x))
    tol = kkt_tolerance * (1.0 + np.abs(2.0 * matrix.T @ target).max())
    for it in range(1, max_iter + 1):
        free = state == 2
        z = x.copy()
        if free.any():
            sub = matrix[:, free]
            rhs = target - matrix[:, ~free] @ x[~free]
            z[free] = np.linalg.lstsq(sub, rhs, rcond=None)[0]
            z[free] -= np.linalg.lstsq(sub, sub @ z[free] - rhs, rcond=None)[0]
        out = free & ((z < 0.0) | (z > upper))
        if out.any():
            step = z - x
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(step < 0, -x / step, (upper - x) / step)
            t = np.where(out | (free & (step != 0)), t, np.inf)
            j = int(np.argmin(np.where(free, t, np.inf)))
            x = x + min(1.0, max(0.0, float(t[j]))) * step
            state[j] = 0 if step[j] < 0 else 1
            x[j] = 0.0 if step[j] < 0 else upper[j]
            continue
        x = z
        grad = 2.0 * matrix.T @ (matrix @ x - target)
        violation = np.where(state == 0, -grad, np.where(state == 1, grad, 0.0))
        violation[upper <= 0] = 0.0
        j = int(np.argmax(violation))
        if violation[j] <= tol:
            return x, it, True
        state[j] = 2
    return x, max_iter, False


def _interleave(parts: list[BatchSolution]) -> BatchSolution:
    """Level-major solutions (one BatchSolution per level) -> one posture-major solution."""

    def weave(name: str) -> np.ndarray:
        arr = np.stack([getattr(p, name) for p in parts], axis=1)
        return arr.reshape(-1, *arr.shape[2:])

    return BatchSolution(
        weave("x"),
        weave("objective"),
        weave("status"),
        weave("success"),
        weave("iterations"),
        weave("kkt_residual"),
        sum(p.seconds for p in parts),
        None,
    )
