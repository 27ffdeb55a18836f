"""Item 3 of the redesign: at every backend's default settings, ``solve_qp`` with Clarabel
and with OSQP reaches the fast path's optimum on real postures, with and without stiffness
rows, to 1e-10 in activation as README and ``solve_qp`` claim (measured: <= 2.3e-12), and
reports the objective in the cost's own units."""

import numpy as np
import pytest

from ocp.dynamics import inverse_dynamics
from ocp.parameters import k_star
from problems.static_cme import StaticCMEProblem, max_static_torque, static_rows
from problems.static_dataset import PostureGrid
from solvers.batch_qp import solve_box_lsq_batch
from solvers.qp import solve_qp


@pytest.fixture(scope="module")
def postures(model):
    """The README posture (neutral) and two random grid postures."""
    grid = PostureGrid.from_model(model)
    return np.vstack([model.neutral_posture, grid.postures(grid.subset(2, seed=3))])


@pytest.mark.parametrize("multiple", [None, 0.5, 1.0])
def test_clarabel_and_osqp_reach_the_fast_path_at_default_settings(
    model, params, kinematics, postures, multiple
):
    c, zero = model.controlled_index, np.zeros(model.n_dofs)
    ks = k_star(model)
    scale = max_static_torque(params, kinematics.at(model.neutral_posture)[1], c)
    k_target = None if multiple is None else multiple * ks
    problem = StaticCMEProblem(params, scale, None if multiple is None else ks)
    for q in postures:
        tau = inverse_dynamics(model, q, zero, zero)[0, c]
        rows = static_rows(kinematics, params, q, zero, tau, c, model.range_of_motion, k_target)
        problem.set_rows(rows)
        matrix, target = problem.cost.stacked(rows)
        fast = solve_box_lsq_batch(matrix[None], target[None], solver="auto")  # the fast path
        assert fast.success[0]
        for solver in ("clarabel", "osqp"):
            result = solve_qp(problem, solver)  # no options: the backend's defaults
            assert result.success, (solver, result.status, result.message)
            np.testing.assert_allclose(result.x, fast.x[0], rtol=0, atol=1e-10)  # the claim
            # J in the cost's units (not alpha^2 J of the scaled CVXPY problem)
            assert result.objective == pytest.approx(fast.objective[0], rel=1e-10)
            assert "backend_status" in result.extra
        named = result.named(problem.muscle_names)
        assert list(named.index) == list(params.names)


def test_without_refinement_the_backend_point_is_returned(model, params, kinematics):
    """refine=False gives the backend's own point, which at default settings misses the
    optimum along the directions only the metabolic rows fix (what refinement repairs)."""
    c, q, zero = model.controlled_index, model.neutral_posture, np.zeros(model.n_dofs)
    ks = k_star(model)
    scale = max_static_torque(params, kinematics.at(q)[1], c)
    tau = inverse_dynamics(model, q, zero, zero)[0, c]
    rows = static_rows(kinematics, params, q, zero, tau, c, model.range_of_motion, ks)
    problem = StaticCMEProblem(params, scale, ks)
    problem.set_rows(rows)
    raw = solve_qp(problem, "osqp", refine=False)
    refined = solve_qp(problem, "osqp")
    assert "refine_iterations" not in raw.extra and refined.extra["refine_iterations"] >= 1
    assert refined.objective <= raw.objective * (1 + 1e-9)
