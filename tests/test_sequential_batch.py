"""The sequential method's per-frame QPs in one batch call (solvers/sequential.py) against
the same QPs solved frame by frame through CVXPY, the batched frame rows against the rows
built frame by frame, and the solver defaults ("auto") of both movement methods."""

from dataclasses import fields

import numpy as np
import pytest

from ocp.errors import InputError
from solvers.sequential import sequential_backend, solve_sequential


@pytest.fixture(scope="module")
def grasp_20(model, params):
    """grasp's first 20 frames on MyoHand."""
    from ocp.movements import build_movement
    from ocp.movements.library import Trajectory

    full = build_movement(model, "grasp")
    part = slice(0, 20)
    return Trajectory(
        "grasp", full.time[part], full.q[part], full.qdot[part], full.qddot[part],
        full.moving_dofs,
    )  # fmt: skip


def test_the_batched_frame_rows_are_the_rows_built_frame_by_frame(model, params, grasp_20):
    from problems.movement_cme import MovementCMEProblem
    from problems.static_cme import static_rows

    problem = MovementCMEProblem.declare(model, params, grasp_20, 1.0)
    batched = problem.frame_rows()
    c = model.controlled_index
    assert len(batched) == 20
    for k, rows in enumerate(batched):
        one = static_rows(
            problem.kinematics, params, grasp_20.q[k], grasp_20.qdot[k],
            problem.tau_inverse[k], c, model.range_of_motion, problem.k_star_target,
        )  # fmt: skip
        for f in fields(one):
            expected, got = getattr(one, f.name), getattr(rows, f.name)
            if expected is None:
                assert got is None, f.name
            else:
                np.testing.assert_allclose(got, expected, rtol=1e-13, atol=0, err_msg=f.name)


@pytest.mark.parametrize("stiffness", [None, 1.0])
def test_the_batch_route_reaches_the_cvxpy_routes_optimum_frame_by_frame(
    model, params, grasp_20, stiffness
):
    from problems.movement_cme import MovementCMEProblem

    excluded = ("FDS2_r",) if stiffness else ()
    problem = MovementCMEProblem.declare(
        model, params, grasp_20, stiffness, excluded_muscles=excluded
    )
    batch = solve_sequential(problem, "native")
    cvxpy = solve_sequential(problem, "clarabel")
    assert batch.failed_solves == 0 and cvxpy.failed_solves == 0
    assert {r.solver for r in batch.solves} == {"native"}
    j_batch = np.array([r.objective for r in batch.solves])
    j_cvxpy = np.array([r.objective for r in cvxpy.solves])
    np.testing.assert_allclose(j_batch, j_cvxpy, rtol=1e-9)
    # the same J recomputed from the declared cost at the returned activations
    rows = problem.frame_rows()
    recomputed = [problem.cost.objective(a, r) for a, r in zip(batch.activation, rows, strict=True)]
    np.testing.assert_allclose(j_batch, recomputed, rtol=1e-12)
    np.testing.assert_allclose(batch.activation, cvxpy.activation, atol=1e-6)
    np.testing.assert_allclose(batch.excitation, cvxpy.excitation, atol=1e-4)
    for name in excluded:
        assert np.all(batch.activation[:, model.muscle_names.index(name)] == 0.0)
    assert max(r.primal_residual for r in batch.solves) == 0.0


def test_auto_is_the_batch_for_least_squares_and_clarabel_for_hard_torque_tracking():
    from solvers.batch_qp import check_batch_solver

    assert sequential_backend("auto") == check_batch_solver("auto")
    assert sequential_backend("auto", "equality") == "clarabel"
    assert sequential_backend("osqp", "equality", {"max_iter": 10}) == "osqp"


@pytest.mark.parametrize(
    ("solver", "tracking", "options", "field"),
    [
        ("gurobi", "least_squares", None, "^solver: unknown QP solver 'gurobi'; allowed: auto"),
        ("native", "equality", None, "^solver: 'native' solves least-squares"),
        ("auto", "least_squares", {"eps_abs": 1e-9}, "^solver_options: .* batch solver"),
        ("auto", "hard", None, "^torque_tracking: 'hard'; allowed: least_squares, equality"),
    ],
)
def test_a_backend_the_method_cannot_run_is_one_line_naming_the_field(
    solver, tracking, options, field
):
    with pytest.raises(InputError, match=field):
        sequential_backend(solver, tracking, options)


def test_the_ocp_solver_auto_is_the_ipm_for_reachable_and_ipopt_for_shooting():
    from experiments.fields.ocp import OCPOptions as OCPConfig
    from solvers.movement import OCPOptions

    assert OCPOptions().solver == "ipm"
    assert OCPOptions(formulation="shooting").solver == "ipopt"
    assert OCPOptions(solver="ipopt").solver == "ipopt"
    assert OCPConfig().options().solver == "ipm"
    assert OCPConfig(formulation="shooting").options().solver == "ipopt"
