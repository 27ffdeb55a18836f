"""A small reachable-activation problem for the route tests (tests/test_reachable_ipm.py,
tests/test_reachable_sqp.py): a target that jumps from 0 to 1, unreachable in one frame,
so the reach constraints are active; optionally a random drift model."""

import casadi as ca
import numpy as np

from ocp.muscle import integrate_activation, integrate_frame
from problems.dynamic_cme import DriftModel, ReachableCMEProblem
from problems.static_cme import CMEWeights, StaticCMECost

DT, SUBSTEPS, N_M = 0.01, 5, 3


def small_problem(t: int, drift: bool, seed: int = 0) -> ReachableCMEProblem:
    """min sum_k ||a_k - target_k||^2 (+ metabolic, prior, drift): a target that jumps from
    0 to 1, unreachable in one frame, so the reach constraints are active."""
    a, u, h = ca.SX.sym("a", N_M), ca.SX.sym("u", N_M), ca.SX.sym("h")
    target = np.zeros((t, N_M))
    target[t // 2 :] = [1.0, 0.6, 0.8]
    model = None
    if drift:
        rng = np.random.default_rng(seed)
        mass = np.array([[2.0, 0.3], [0.3, 1.0]])
        implicit = np.linalg.inv(mass + DT * np.diag([0.5, 0.2]))
        model = DriftModel(
            torque_matrix=rng.normal(size=(t, 2, N_M)),
            torque_target=rng.normal(size=(t, 2)),
            stiffness_matrix=rng.normal(size=(t, 2, N_M)),
            passive_stiffness=rng.normal(size=(t, 2)),
            velocity_gain=np.repeat((implicit @ mass)[None], t, axis=0),
            torque_gain=np.repeat((DT * implicit)[None], t, axis=0),
            range_of_motion=np.array([1.5, 2.0]),
            weight=0.7,
        )
    return ReachableCMEProblem(
        residual_matrices=np.repeat(np.eye(N_M)[None], t, axis=0),
        residual_targets=target,
        cost=StaticCMECost(np.ones(N_M), np.ones(1), weights=CMEWeights(metabolic=0.01)),
        upper=np.ones(N_M),
        frame_dt=DT,
        substeps=SUBSTEPS,
        activation_guess=np.full_like(target, 0.5),
        step=ca.Function("step", [a, u, h], [integrate_activation(a, u, h)]),
        drift=model,
        prior_weight=0.1,
    )


def assert_reproduced_by_integrator(activation: np.ndarray, excitation: np.ndarray) -> None:
    """The forward integrator (``ocp.muscle.integrate_frame``), driven by a solution's
    excitations from its first activation, reproduces its activations."""
    a = activation[0]
    for k in range(len(activation) - 1):
        a = integrate_frame(a, excitation[k], DT, SUBSTEPS)
        np.testing.assert_allclose(a, activation[k + 1], atol=1e-6)
