"""The reachable NLP's stage is declared once (problems/reachable_stage.py): the routes,
IPOPT (solvers/reachable.py), the SQP on HPIPM (solvers/reachable_sqp.py) and the interior
point (solvers/reachable_ipm.py, whose numpy a-form writes the same model vectorised over
stages), evaluate the declaration's cost and dynamics, checked numerically at random
points, and the numeric twins of the declaration (guess, residual, static cost) equal its
symbolic form."""

from __future__ import annotations

import ast
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ocp.muscle import integrate_activation
from problems.dynamic_cme import DriftModel, ReachableCMEProblem
from problems.reachable_stage import ReachableStage, StageLayout
from problems.static_cme import CMEWeights, StaticCMECost
from solvers import reachable, reachable_ipm, reachable_sqp

DT, SUBSTEPS, N_M, N_C, N_R = 0.01, 5, 5, 2, 4


def _problem(t: int, drift: bool, seed: int = 0) -> ReachableCMEProblem:
    """Random rows with structural zeros (a muscle in no residual row, a moment arm of 0),
    an excluded muscle, the prior, and optionally a random drift model."""
    rng = np.random.default_rng(seed)
    residual = rng.normal(size=(t, N_R, N_M))
    residual[:, :, 1] = 0.0
    upper = np.ones(N_M)
    upper[3] = 0.0
    model = None
    if drift:
        torque = rng.normal(size=(t, N_C, N_M))
        torque[:, 0, 2] = 0.0
        model = DriftModel(
            torque_matrix=torque,
            torque_target=rng.normal(size=(t, N_C)),
            stiffness_matrix=rng.normal(size=(t, N_C, N_M)),
            passive_stiffness=rng.normal(size=(t, N_C)),
            velocity_gain=np.eye(N_C) + 0.1 * rng.normal(size=(t, N_C, N_C)),
            torque_gain=0.01 * rng.normal(size=(t, N_C, N_C)),
            range_of_motion=np.array([1.5, 2.0]),
            weight=0.7,
        )
    a, u, h = ca.SX.sym("a", N_M), ca.SX.sym("u", N_M), ca.SX.sym("h")
    return ReachableCMEProblem(
        residual_matrices=residual,
        residual_targets=rng.normal(size=(t, N_R)),
        cost=StaticCMECost(np.arange(1.0, N_M + 1), np.ones(2), weights=CMEWeights(metabolic=0.03)),
        upper=upper,
        frame_dt=DT,
        substeps=SUBSTEPS,
        activation_guess=rng.uniform(0, 1, (t, N_M)) * upper,
        step=ca.Function("step", [a, u, h], [integrate_activation(a, u, h)]),
        drift=model,
        prior_weight=0.2,
    )


def _declared_rollout(decl: ReachableCMEProblem, seed: int):
    """Random a_0, dq_0, dv_0 and s_k, the declaration's dynamics rolled out from them, and
    the sum of the declaration's stage costs (direct form) along the rollout."""
    stage = ReachableStage(decl)
    cost, dynamics = stage.functions()
    p = stage.parameter_values()
    t, nc = decl.n_frames, stage.sizes["dq"]
    rng = np.random.default_rng(seed)
    a, s = np.zeros((t, N_M)), rng.uniform(0, 1, (t, N_M))
    dq, dv = np.zeros((t, nc)), np.zeros((t, nc))
    a[0] = rng.uniform(0, 1, N_M)
    dq[0], dv[0] = rng.normal(size=nc), rng.normal(size=nc)
    for k in range(t - 1):
        out = dynamics(a[k], dq[k], dv[k], s[k], p[:, k])
        a[k + 1], dq[k + 1], dv[k + 1] = (np.array(o).ravel() for o in out)
    total = sum(float(cost(a[k], dq[k], p[:, k])) for k in range(t))
    r = stage.residual_values(a)
    return {"a": a, "s": s, "r": r, "dq": dq, "dv": dv}, total


@pytest.mark.parametrize("drift", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_ipopt_route_is_the_declared_cost_and_dynamics(drift, seed):
    decl = _problem(7, drift, seed)
    values, total = _declared_rollout(decl, seed + 10)
    program = reachable.transcribe_reachable(decl)
    layout = StageLayout(ReachableStage(decl).sizes, reachable.STAGE_ORDER)
    x = layout.stack(values).ravel()
    f, g = ca.Function("fg", [program.x, program.p], [program.f, program.g])(x, program.p_value)
    assert float(f) == pytest.approx(total, rel=1e-12)
    assert np.abs(np.array(g)).max() < 1e-12  # the declared rollout satisfies every row


@pytest.mark.parametrize("drift", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_sqp_route_is_the_declared_cost_and_dynamics(drift, seed):
    decl = _problem(7, drift, seed)
    values, total = _declared_rollout(decl, seed + 10)
    prog = reachable_sqp.transcribe_reachable_ocp(decl, scale=3.0)
    nlp, p = prog["nlp"], prog["args"]["p"]
    layout = StageLayout(ReachableStage(decl).sizes, reachable_sqp.STAGE_ORDER)
    x = layout.stack(values).ravel()[: nlp["x"].numel()]
    f, g = ca.Function("fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])(x, p)
    assert float(f) / 3.0 == pytest.approx(total, rel=1e-12)
    assert np.abs(np.array(g)).max() < 1e-12


@pytest.mark.parametrize("drift", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_interior_point_is_the_declared_cost_and_dynamics(drift, seed):
    """The IPM's a-form (excluded muscles left out, drift states from 0) along a rollout
    of the declared dynamics: its objective is the sum of the declared stage costs, its
    drift recursion the declared one, and its ECC interval the declared one."""
    decl = _problem(7, drift, seed)
    stage = ReachableStage(decl)
    cost, dynamics = stage.functions()
    p = stage.parameter_values()
    t, nc = decl.n_frames, stage.sizes["dq"]
    rng = np.random.default_rng(seed + 20)
    a, s = np.zeros((t, N_M)), rng.uniform(0, 1, (t, N_M)) * decl.upper
    dq, dv = np.zeros((t, nc)), np.zeros((t, nc))
    a[0] = rng.uniform(0, 1, N_M) * decl.upper  # the excluded muscle stays at 0
    for k in range(t - 1):
        out = dynamics(a[k], dq[k], dv[k], s[k], p[:, k])
        a[k + 1], dq[k + 1], dv[k + 1] = (np.array(o).ravel() for o in out)
    total = sum(float(cost(a[k], dq[k], p[:, k])) for k in range(t))
    nlp = reachable_ipm.ReachableNLP(decl)
    free = a[:, nlp.free]
    y = nlp.drift_states(free)
    assert np.allclose(y, np.hstack([dq, dv]), rtol=1e-12, atol=1e-14)
    assert nlp.objective(free, y) == pytest.approx(total, rel=1e-12)
    lo, hi = nlp.ecc(free)[:2]
    assert np.allclose(lo + s[:-1, nlp.free] * (hi - lo), free[1:], rtol=0, atol=1e-14)


@pytest.mark.parametrize("drift", [False, True])
def test_both_routes_start_from_the_declared_bounds_and_guess(drift):
    decl = _problem(6, drift, 3)
    variables = ReachableStage(decl).variables()
    program = reachable.transcribe_reachable(decl)
    prog = reachable_sqp.transcribe_reachable_ocp(decl)
    x0, lbx, ubx = prog["args"]["x0"], prog["args"]["lbx"], prog["args"]["ubx"]
    ipopt = StageLayout(ReachableStage(decl).sizes, reachable.STAGE_ORDER)
    sqp = StageLayout(ReachableStage(decl).sizes, reachable_sqp.STAGE_ORDER)
    n = x0.size
    for name, v in variables.items():
        got = program.x0.reshape(-1, ipopt.width)[:, ipopt[name]]
        np.testing.assert_array_equal(got, v.guess)
        np.testing.assert_array_equal(program.lbx.reshape(-1, ipopt.width)[:, ipopt[name]], v.lower)
        if name == "r":
            continue
        padded = [np.concatenate([w, np.zeros(sqp.width * 6 - n)]) for w in (x0, lbx, ubx)]
        guess, lower, upper = (w.reshape(-1, sqp.width)[:, sqp[name]] for w in padded)
        rows = slice(None) if name != "s" else slice(0, -1)  # no u_N
        np.testing.assert_array_equal(guess[rows], v.guess[rows])
        finite = np.isfinite(v.lower)  # the free variables get HPIPM's boxes
        np.testing.assert_array_equal(lower[rows][finite[rows]], v.lower[rows][finite[rows]])
        np.testing.assert_array_equal(upper[rows] >= v.guess[rows], True)


def test_the_numeric_twins_equal_the_symbolic_declaration():
    decl = _problem(8, True, 4)
    stage = ReachableStage(decl)
    _, dynamics = stage.functions()
    p = stage.parameter_values()
    a = stage.reachable_guess()
    dq, dv = stage.drift_guess(a)
    for k in range(decl.n_frames - 1):  # the guess's drift states follow the declared recursion
        out = dynamics(a[k], dq[k], dv[k], np.zeros(N_M), p[:, k])
        np.testing.assert_allclose(np.array(out[1]).ravel(), dq[k + 1], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(np.array(out[2]).ravel(), dv[k + 1], rtol=1e-13, atol=1e-15)
    a_sym, p_sym = ca.SX.sym("a", N_M), ca.SX.sym("p", stage.n_parameters)
    r_fun = ca.Function("r", [a_sym, p_sym], [stage.residual(stage.parameters(p_sym), a_sym)])
    r = np.array([np.array(r_fun(a[k], p[:, k])).ravel() for k in range(decl.n_frames)])
    np.testing.assert_allclose(stage.residual_values(a), r, rtol=1e-13, atol=1e-14)
    # the static cost is the stage cost without the prior and the drift term
    plain = ReachableStage(
        ReachableCMEProblem(**{**decl.__dict__, "drift": None, "prior_weight": 0.0})
    )
    plain_cost, _ = plain.functions()
    p_plain = plain.parameter_values()
    total = sum(float(plain_cost(a[k], [], p_plain[:, k])) for k in range(decl.n_frames))
    assert stage.static_cost(a) == pytest.approx(total, rel=1e-13)


def _imports(module) -> list[tuple[str, str]]:
    tree = ast.parse(Path(module.__file__).read_text())
    return [
        (node.module, alias.name)
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    ]


def test_the_routes_import_only_public_names_and_not_each_other():
    for module in (reachable, reachable_sqp):
        private = [(m, n) for m, n in _imports(module) if n.startswith("_")]
        assert not private, f"{module.__name__} imports private names: {private}"
    assert not [m for m, _ in _imports(reachable_sqp) if m == "solvers.reachable"]
