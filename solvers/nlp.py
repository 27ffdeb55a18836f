"""Solve a declared :class:`problems.nlp.NonlinearProgram` with IPOPT or fatrop.

Both backends ship inside the casadi wheel. The result is a uniform ``SolveResult``.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from problems.nlp import NonlinearProgram
from solvers.result import SolveResult
from solvers.stall_watch import STALLED_STATUS, StallWatch

NLP_SOLVERS = ("ipopt", "fatrop")
_ACCEPTED = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "Success"}


def solve_nlp(
    program: NonlinearProgram,
    solver: str = "ipopt",
    options: dict[str, Any] | None = None,
    verbose: bool = False,
    stall_window: int = 0,
) -> SolveResult:
    """Solve ``program`` and report status, iterations, time, residual and objective.

    ``stall_window`` > 0 (IPOPT only) stops a solve whose objective has settled over that
    many feasible iterations (``solvers.stall_watch``); its status is then ``"Stalled"``.
    """
    if solver not in NLP_SOLVERS:
        raise ValueError(
            f"solver: unknown NLP solver {solver!r}; allowed: {', '.join(NLP_SOLVERS)}"
        )
    opts: dict[str, Any] = {"error_on_fail": False}
    if solver == "ipopt":
        opts["ipopt"] = {"print_level": 5 if verbose else 0, "sb": "yes"}
        if program.ocp_structure:  # PORD: 2x faster than MUMPS' default order on the CME OCP
            opts["ipopt"]["mumps_pivot_order"] = 4
        opts["print_time"] = verbose
    else:
        opts["structure_detection"] = "auto" if program.ocp_structure else "none"
        opts["equality"] = [bool(v) for v in (program.lbg == program.ubg)]
        opts["fatrop"] = {"print_level": 5 if verbose else 0}
        opts["print_time"] = verbose
    if program.hessian is not None and solver == "ipopt":  # fatrop builds its own
        opts["hess_lag"] = program.hessian
    if program.jacobian is not None and solver == "ipopt":
        opts["jac_g"] = program.jacobian
    for key, value in (options or {}).items():
        if isinstance(value, dict) and isinstance(opts.get(key), dict):
            opts[key].update(value)
        else:
            opts[key] = value

    nlp: dict[str, Any] = {"x": program.x, "f": program.f, "g": program.g}
    args: dict[str, Any] = dict(
        x0=program.x0, lbx=program.lbx, ubx=program.ubx, lbg=program.lbg, ubg=program.ubg
    )
    if program.p is not None:
        nlp["p"] = program.p
        args["p"] = program.p_value
    watch = None
    if stall_window > 0 and solver == "ipopt":
        n_p = 0 if program.p is None else program.p.numel()
        watch = StallWatch(program.x.numel(), program.lbg, program.ubg, n_p, stall_window)
        opts["iteration_callback"] = watch
    t0 = time.perf_counter()
    backend = ca.nlpsol("nlp", solver, nlp, opts)
    t1 = time.perf_counter()
    try:
        out = backend(**args)
        stats = backend.stats()
    except RuntimeError as exc:  # a backend crash is reported, never swallowed
        return SolveResult(
            x=np.full(program.x.numel(), np.nan),
            status="error",
            success=False,
            solver=solver,
            solve_seconds=time.perf_counter() - t1,
            setup_seconds=t1 - t0,
            message=str(exc).splitlines()[0] if str(exc) else "backend error",
        )
    t2 = time.perf_counter()
    x = np.asarray(out["x"]).ravel()
    g = np.asarray(out["g"]).ravel()
    residual = 0.0
    if g.size:
        residual = float(np.max(np.maximum(0.0, np.maximum(program.lbg - g, g - program.ubg))))
    residual = max(
        residual, float(np.max(np.maximum(0.0, np.maximum(program.lbx - x, x - program.ubx))))
    )
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) or status in _ACCEPTED
    message = ""
    if watch is not None and watch.stopped:
        status, success = STALLED_STATUS, False
        message = (
            f"objective settled to {watch.rtol:g} over {watch.window} feasible iterations "
            "without IPOPT converging"
        )
    return SolveResult(
        x=x,
        status=status,
        success=success,
        solver=solver,
        objective=float(out["f"]),
        primal_residual=residual,
        iterations=int(stats.get("iter_count", -1)),
        solve_seconds=t2 - t1,
        setup_seconds=t1 - t0,
        message=message,
        extra={"lam_g": np.asarray(out["lam_g"]).ravel(), "stats": stats},
    )
