"""The reachable-activation NLP of the dynamic CMEs by a Gauss-Newton SQP whose QP
subproblems are solved by HPIPM's Riccati-based interior point method.

The problem is the stage declaration of :mod:`problems.reachable_stage` (the one
:mod:`solvers.reachable` solves by IPOPT), ordered in the optimal-control form HPIPM
needs (casadi's ``conic`` plugin ``hpipm``): states x_k = [a_k, dq_k, dv_k] (activations
and the drift states), controls u_k = s_k (the position of a_{k+1} in its reachable
interval), variables ordered [x_0, u_0, x_1, u_1, ..., x_N] and one gap-closing
constraint per stage,

    x_{k+1} = f(x_k, u_k):  a_{k+1} = lo_k + s_k (hi_k - lo_k),
                            dv_{k+1} = V_k dv_k + T_k dtau_k,  dq_{k+1} = dq_k + dt dv_{k+1},

with lo_k = F(a_k, 0), hi_k = F(a_k, 1) (the exact ECC step of eq. 3-1) and dtau_k the
drift model's torque error. The lifted residuals of the IPOPT transcription are not
needed: the cost sum_k ||M_k a_k - b_k||^2 + ||m * a_k||^2 + w^2 ||a_k - g_k||^2
+ drift^2 ||dq_k / ROM||^2 is quadratic in x, so its Hessian is exact and constant, and the
Gauss-Newton Hessian of the Lagrangian is this Hessian with the constraint curvature left
out (positive definite: the prior and metabolic terms make it so in a, and the barrier of
s's box in u). casadi's ``sqpmethod`` runs the SQP (merit line search), with the stage
Jacobian assembled from mapped SX blocks as in :mod:`solvers.reachable`. The fixed point of
a Gauss-Newton SQP is a KKT point of the NLP, so at convergence it reaches IPOPT's optimum.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from problems.dynamic_cme import ReachableCMEProblem
from problems.reachable_stage import ReachableStage, StageLayout, recover_excitation
from solvers.result import SolveResult

__all__ = [
    "SQP_TOL",
    "STAGE_ORDER",
    "objective_scale",
    "solve_reachable_sqp",
    "transcribe_reachable_ocp",
]

SQP_TOL = 1e-8  # primal and dual tolerance of the SQP (IPOPT's default tol)

#: the variable groups of one stage w_k = [x_k, u_k], x = [a, dq, dv], u = s (the lifted
#: residual of ``ReachableStage`` is not used: the cost is quadratic in x as it stands)
STAGE_ORDER = ("a", "dq", "dv", "s")


class _OCPLayout:
    """Sizes of the OCP form: x = [a, dq, dv] (nx), u = s (nu), N intervals."""

    def __init__(self, stage: ReachableStage) -> None:
        self.w = StageLayout(stage.sizes, STAGE_ORDER)
        self.nm, self.nc = stage.sizes["a"], stage.sizes["dq"]
        self.nx = self.nm + 2 * self.nc
        self.nu = stage.sizes["s"]
        self.n = stage.decl.n_frames - 1
        self.a, self.dq, self.dv, self.s = (self.w[name] for name in STAGE_ORDER)

    @property
    def width(self) -> int:
        return self.w.width

    @property
    def n_variables(self) -> int:
        return self.n * self.width + self.nx

    @property
    def n_constraints(self) -> int:
        return self.n * self.nx


def _stage_functions(stage: ReachableStage, lay: _OCPLayout):
    """SX stage cost, dynamics f(w, p) with w = [x; u], its Jacobian, the cost Hessian."""
    w, p = ca.SX.sym("w", lay.width), ca.SX.sym("p", stage.n_parameters)
    a, dq, dv, s = w[lay.a], w[lay.dq], w[lay.dv], w[lay.s]
    par = stage.parameters(p)
    cost = stage.cost(par, a, dq)  # the residual M a - b in place, not lifted
    dynamics = [stage.next_activation(a, s)]
    if lay.nc:
        dq_next, dv_next = stage.next_drift(par, a, dq, dv)
        dynamics += [dq_next, dv_next]
    f = ca.vertcat(*dynamics)
    return (
        ca.Function("stage_cost", [w, p], [cost]),
        ca.Function("stage_dynamics", [w, p], [f]),
        ca.Function("stage_jacobian", [w, p], [ca.densify(ca.jacobian(f, w))]),
        ca.Function("stage_cost_hessian", [w, p], [ca.densify(ca.hessian(cost, w)[0])]),
    )


def _block_diagonal(blocks: ca.MX, width: int, count: int) -> ca.MX:
    return ca.diagcat(*ca.horzsplit(blocks, list(range(0, width * count + 1, width))))


def transcribe_reachable_ocp(decl: ReachableCMEProblem, scale: float = 1.0) -> dict[str, Any]:
    """The OCP-ordered NLP of ``decl`` for a structure-exploiting QP solver.

    Parameters
    ----------
    decl : the declared reachable-activation problem.
    scale : the objective is ``scale`` times the cost (same minimiser).

    Returns
    -------
    dict : ``nlp`` (casadi ``x``, ``p``, ``f``, ``g``), ``args`` (``x0``, ``p``, ``lbx``,
        ``ubx``, ``lbg``, ``ubg``), ``hess_lag`` (the Gauss-Newton Hessian: lam_f times the
        cost's, the constraint curvature left out), ``jac_g`` (the stage-assembled
        Jacobian), ``structure`` (HPIPM's ``N``, ``nx``, ``nu``, ``ng``) and ``layout``.
    """
    stage = ReachableStage(decl)
    lay = _OCPLayout(stage)
    p_value = stage.parameter_values()
    cost, dynamics, jacobian, hessian = _stage_functions(stage, lay)
    t, n, nx = lay.n + 1, lay.n, lay.nx
    v = ca.MX.sym("v", lay.n_variables)
    p = ca.MX.sym("p", p_value.size)
    w_mat = ca.reshape(ca.vertcat(v, ca.MX.zeros(lay.nu)), lay.width, t)
    p_mat = ca.reshape(p, -1, t)
    f = scale * ca.sum2(cost.map(t)(w_mat, p_mat))
    g = ca.vec(dynamics.map(n)(w_mat[:, :n], p_mat[:, :n]) - w_mat[:nx, 1:])
    coupling = ca.DM.triplet(
        list(range(lay.n_constraints)),
        [(k + 1) * lay.width + i for k in range(n) for i in range(nx)],
        ca.DM(-np.ones(lay.n_constraints)),
        lay.n_constraints,
        lay.n_variables,
    )
    stage_jac = _block_diagonal(jacobian.map(n)(w_mat[:, :n], p_mat[:, :n]), lay.width, n)
    jac = ca.horzcat(stage_jac, ca.MX(lay.n_constraints, nx)) + coupling
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", lay.n_constraints)
    hess_blocks = _block_diagonal(hessian.map(t)(w_mat, p_mat), lay.width, t)
    hess = (lam_f * scale) * hess_blocks[: lay.n_variables, : lay.n_variables]
    lbx, ubx, x0 = _ocp_bounds_and_guess(stage, lay)
    return {
        "nlp": {"x": v, "p": p, "f": f, "g": g},
        "args": {
            "x0": x0, "p": p_value.T.ravel(), "lbx": lbx, "ubx": ubx,
            "lbg": np.zeros(lay.n_constraints), "ubg": np.zeros(lay.n_constraints),
        },
        "hess_lag": ca.Function(
            "gauss_newton_hessian", [v, p, lam_f, lam_g], [hess],
            ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"],
        ),
        "jac_fg": ca.Function(
            "ocp_jacobian", [v, p], [f, ca.gradient(f, v), g, jac],
            ["x", "p"], ["f", "grad_f_x", "g", "jac_g_x"],
        ),
        "structure": {"N": n, "nx": [nx] * t, "nu": [lay.nu] * n + [0], "ng": [0] * t},
        "layout": lay,
    }  # fmt: skip


#: Bounds on the variables the NLP leaves free, for HPIPM (whose casadi interface boxes
#: every variable, an infinite bound becoming 1e8 and the interior point then stalling):
#: a_k for k >= 1 lies in [F(a, 0), F(a, 1)] inside [0, 1] through s, so [-1, 2] is never
#: active; the drift states stay within a few ROM at any solution worth the name.
FREE_ACTIVATION_BOUNDS = (-1.0, 2.0)
FREE_DRIFT_BOUND = 1e3


def _ocp_bounds_and_guess(stage: ReachableStage, lay: _OCPLayout):
    """The declared bounds and feasible initial point (``ReachableStage.variables``) in OCP
    order, with the free variables boxed (``FREE_ACTIVATION_BOUNDS``, ``FREE_DRIFT_BOUND``)."""
    lbx, ubx, x0 = (v.ravel()[: lay.n_variables] for v in lay.w.stack_variables(stage.variables()))
    is_activation = np.zeros(lay.width, dtype=bool)
    is_activation[lay.a] = True
    is_activation = np.tile(is_activation, lay.n + 1)[: lay.n_variables]
    low = np.where(is_activation, FREE_ACTIVATION_BOUNDS[0], -FREE_DRIFT_BOUND)
    high = np.where(is_activation, FREE_ACTIVATION_BOUNDS[1], FREE_DRIFT_BOUND)
    lbx, ubx = np.where(np.isinf(lbx), low, lbx), np.where(np.isinf(ubx), high, ubx)
    return lbx, ubx, np.clip(x0, lbx, ubx)


def objective_scale(decl: ReachableCMEProblem) -> float:
    """1 / the static node cost of the activation guess (eq. 3-9, 3-10 rows at every frame):
    the objective is multiplied by it so that the QPs are of order 1 at the optimum (HPIPM's
    residual tolerances are absolute; the grasp's first 20 frames cost 1.7e-5, and unscaled
    HPIPM stopped 4e-5 away from the QP optimum)."""
    return 1.0 / max(ReachableStage(decl).static_cost(decl.activation_guess), 1e-12)


_ACCEPTED = {"Solve_Succeeded"}


def solve_reachable_sqp(
    decl: ReachableCMEProblem, max_iter: int = 100, tol: float = SQP_TOL, **options: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, SolveResult]:
    """Activations, excitations, clipped mask and the SQP result of ``decl``.

    Parameters
    ----------
    decl : the declared reachable-activation problem.
    max_iter : SQP iterations.
    tol : the primal (``tol_pr``, max constraint violation) and dual (``tol_du``, max
        |gradient of the Lagrangian|) tolerances of ``sqpmethod``.
    options : further ``sqpmethod`` options (e.g. ``hpipm`` settings under
        ``qpsol_options``).

    Returns
    -------
    tuple : activation (T, m), excitation (T, m), clipped (T, m), SolveResult with
        ``solver="sqp_hpipm"``, the sqpmethod status (``"Solve_Succeeded"`` is success;
        else e.g. ``"Maximum_Iterations_Exceeded"``, or ``"error"`` with the backend's
        message), iterations, the objective (the cost, unscaled), the primal residual
        (max constraint and bound violation), and in ``extra`` the tolerance, casadi's stats
        and the multipliers ``lam_g``, ``lam_x`` of the unscaled problem (OCP order).
    """
    t0 = time.perf_counter()
    scale = objective_scale(decl)
    prog = transcribe_reachable_ocp(decl, scale)
    lay: _OCPLayout = prog["layout"]
    qp_options = {
        **prog["structure"],
        "error_on_fail": False,
        "hpipm": {"mode": "speed", "iter_max": 100, "res_g_max": 1e-10, "res_b_max": 1e-10,
                  "res_d_max": 1e-10, "res_m_max": 1e-10},
        **options.pop("qpsol_options", {}),
    }  # fmt: skip
    opts = {
        "qpsol": "hpipm",
        "qpsol_options": qp_options,
        "hess_lag": prog["hess_lag"],
        "jac_fg": prog["jac_fg"],
        "max_iter": max_iter,
        "tol_pr": tol,
        "tol_du": tol,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "print_time": False,
        "error_on_fail": False,
        **options,
    }
    backend = ca.nlpsol("reachable_sqp", "sqpmethod", prog["nlp"], opts)
    t1 = time.perf_counter()
    try:
        out = backend(**prog["args"])
        stats = backend.stats()
        x = np.asarray(out["x"]).ravel()
        status = str(stats.get("return_status", "unknown"))
        objective = float(out["f"]) / scale
        g = np.asarray(out["g"]).ravel()
        multipliers = {k: np.asarray(out[k]).ravel() / scale for k in ("lam_g", "lam_x")}
        message = ""
    except RuntimeError as exc:  # a backend crash is reported, never swallowed
        x, g, stats, objective = np.full(lay.n_variables, np.nan), np.zeros(0), {}, np.nan
        multipliers = {}
        status, message = "error", str(exc).splitlines()[0] if str(exc) else "backend error"
    t2 = time.perf_counter()
    args = prog["args"]
    bound = np.maximum(np.maximum(args["lbx"] - x, x - args["ubx"]), 0.0)
    residual = float(max(np.max(np.abs(g), initial=0.0), np.max(bound, initial=0.0)))
    result = SolveResult(
        x=x,
        status=status,
        success=status in _ACCEPTED and bool(stats.get("success", False)),
        solver="sqp_hpipm",
        objective=objective,
        primal_residual=residual,
        iterations=int(stats.get("iter_count", -1)),
        solve_seconds=t2 - t1,
        setup_seconds=t1 - t0,
        message=message,
        extra={"tolerance": tol, "stats": stats, **multipliers},
    )
    full = np.concatenate([x, np.zeros(lay.nu)]).reshape(lay.n + 1, lay.width)
    activation = np.clip(full[:, lay.a], 0.0, decl.upper)
    excitation, clipped = recover_excitation(decl, activation)
    result.extra["drift"] = full[:, lay.dq] if lay.nc else None
    return activation, excitation, clipped, result
