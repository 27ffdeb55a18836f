"""The stall watch (solvers/stall_watch.py): it fires on a settled, feasible objective that
IPOPT keeps iterating on, and never on a solve that converges."""

import casadi as ca
import numpy as np

from problems.nlp import NonlinearProgram
from solvers.nlp import solve_nlp
from solvers.stall_watch import STALLED_STATUS, StallWatch


def _program() -> NonlinearProgram:
    """min (x0 - 1)^2 + (x1 - 2)^2  s.t.  x0 + x1 = 3 (optimum on the constraint)."""
    x = ca.SX.sym("x", 2)
    return NonlinearProgram(
        x=x, f=(x[0] - 1) ** 2 + (x[1] - 2) ** 2, g=x[0] + x[1],
        lbx=np.full(2, -10.0), ubx=np.full(2, 10.0), lbg=np.array([3.0]), ubg=np.array([3.0]),
        x0=np.array([5.0, -4.0]),
    )  # fmt: skip


def test_settled_needs_a_full_window_of_feasible_flat_iterations():
    watch = StallWatch(2, np.zeros(1), np.zeros(1), 0, window=4, rtol=1e-6, feasibility=1e-6)
    for f, v in [(5.0, 0.0), (2.0, 0.0), (2.0, 0.0), (2.0, 0.0)]:
        watch.objective.append(f), watch.violation.append(v)
    assert not watch.settled()  # 5.0 is still in the window
    watch.objective.append(2.0 + 1e-7), watch.violation.append(0.0)
    assert watch.settled()
    watch.objective.append(2.0), watch.violation.append(1e-3)  # infeasible iterate
    assert not watch.settled()
    big = StallWatch(2, np.zeros(1), np.zeros(1), 0, window=2, rtol=1e-6)
    big.objective, big.violation = [1e6, 1e6 + 0.5], [0.0, 0.0]  # relative to |f|
    assert big.settled()


def test_a_fired_watch_stops_ipopt_and_the_result_says_stalled(monkeypatch):
    """The plumbing: once ``settled()`` says so, IPOPT stops at that iteration and the result
    is ``Stalled`` and unsuccessful (the criterion itself is tested above)."""
    monkeypatch.setattr(StallWatch, "settled", lambda self: len(self.objective) >= 3)
    result = solve_nlp(_program(), options={"ipopt": {"max_iter": 100}}, stall_window=50)
    assert result.status == STALLED_STATUS and not result.success
    assert result.iterations <= 3 and "settled" in result.message


def test_a_converging_solve_is_not_stopped():
    result = solve_nlp(_program(), stall_window=5)
    assert result.success and result.status == "Solve_Succeeded"
    np.testing.assert_allclose(result.x, [1.0, 2.0], atol=1e-8)
