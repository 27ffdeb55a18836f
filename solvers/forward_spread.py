"""How sensitive a movement's open-loop forward check is to its excitations.

The forward check (``solvers.movement.forward_check``) is open loop: nothing corrects a
drift, so a DOF whose measured stiffness is negative (no stiffness rows, eq. 3-9) falls
away from its desired path one way or the other, and which way can depend on the last
digits of the excitations. ``forward_spread`` measures that: it perturbs the excitations
by relative Gaussian noise and simulates again, so a difference between two methods can
be set against the spread that noise alone produces.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from problems.movement_cme import MovementCMEProblem
from solvers.movement import forward_check
from solvers.movement_solution import MovementSolution

__all__ = ["forward_spread"]


def forward_spread(
    problem: MovementCMEProblem,
    solution: MovementSolution,
    noise: float = 0.01,
    repeats: int = 6,
    seed: int = 0,
) -> pd.DataFrame:
    """The forward check of ``solution`` with its excitations perturbed, ``repeats`` times.

    Each repeat multiplies every excitation (frame x muscle) by ``1 + noise * z`` with z
    standard normal (``numpy.random.default_rng(seed)``), clips to [0, 1] and simulates
    as ``forward_check`` does.

    Parameters
    ----------
    problem : the declared movement.
    solution : its CMEs (``solvers.solve_movement``).
    noise : relative standard deviation of the perturbation (>= 0; 0 repeats the
        unperturbed check).
    repeats : how many perturbed simulations (>= 1).
    seed : seed of the perturbations.

    Returns
    -------
    pandas.DataFrame
        One row per repeat and cDOF: ``repeat``, ``dof``, ``mean_abs_dev_pct_rom`` (mean
        |deviation| over the frames, % of ROM, as in the ``tracking`` table) and
        ``unstable`` (the simulation diverged).

    Raises
    ------
    ValueError : a negative ``noise`` or ``repeats`` < 1.
    """
    if not noise >= 0:
        raise ValueError(f"forward_spread.noise: {noise!r} is not allowed; a number >= 0")
    if repeats < 1:
        raise ValueError(f"forward_spread.repeats: {repeats!r} is not allowed; an integer >= 1")
    rng = np.random.default_rng(seed)
    rows = []
    for repeat in range(repeats):
        factor = 1.0 + noise * rng.standard_normal(solution.excitation.shape)
        perturbed = replace(solution, excitation=np.clip(solution.excitation * factor, 0.0, 1.0))
        check = forward_check(problem, perturbed)
        for dof, value in check.mean_deviation().items():
            rows.append(
                {
                    "repeat": repeat,
                    "dof": dof,
                    "mean_abs_dev_pct_rom": float(value),
                    "unstable": check.unstable,
                }
            )
    return pd.DataFrame(rows, columns=["repeat", "dof", "mean_abs_dev_pct_rom", "unstable"])
