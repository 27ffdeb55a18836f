"""Which DOFs a muscle spans: one rule and one sample design for the whole toolkit.

A muscle spans a DOF when ``|dL/dq| > SPAN_THRESHOLD_M`` (1e-4 m, docs/spec.md, section
0.3) somewhere in the sampled range. The sample is a 1-D sweep of every DOF through the
neutral posture (9 points, the others neutral) plus 256 scrambled Sobol postures over the
whole box. Both the muscle-parameter table (``ocp.parameters.derive_muscle_table``: its
``spanned_dofs`` column and the corners of its length range) and the polynomials
(``ocp.polynomials.sampling.KinematicsSampler``: which DOFs each polynomial depends on)
call ``spanned_dofs``, so they cannot disagree on what a muscle spans.

Measured when the two were merged (issue 23): the muscle table's former sample (20,000
uniform random postures) and this one give the same spans on myohand_r (170 muscle-DOF
pairs), myoarm_r (367) and myoelbow (6), so no table or fit changed; this sample costs
463 postures on MyoHand instead of 20,000 (0.1 s instead of 4 s).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import qmc

__all__ = ["SPAN_THRESHOLD_M", "spanned_dofs"]

#: docs/spec.md, section 0.3: a muscle spans a DOF when |dL/dq| > 1e-4 m
SPAN_THRESHOLD_M = 1e-4


def spanned_dofs(
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    dof_range: np.ndarray,
    neutral: np.ndarray,
    threshold: float = SPAN_THRESHOLD_M,
    points: int = 9,
    random_points: int = 256,
    seed: int = 0,
) -> np.ndarray:
    """(n_muscles, n_dofs) mask: |dL/dq| > threshold somewhere in the sampled range.

    Parameters
    ----------
    evaluate : batch kinematics q (N, n_dofs) -> (lengths (N, n_m), moment arms
        (N, n_m, n_dofs)); a model with joint couplings passes one that applies them.
    dof_range : (n_dofs, 2) the range of each DOF.
    neutral : (n_dofs,) the posture the 1-D sweeps pass through.
    threshold : |dL/dq| (m per rad) above which a muscle spans a DOF.
    points : points of each 1-D sweep.
    random_points : scrambled Sobol postures over the whole box.
    seed : the Sobol scrambling seed.

    Returns
    -------
    numpy.ndarray : bool (n_muscles, n_dofs).
    """
    dof_range = np.asarray(dof_range, dtype=float)
    n = dof_range.shape[0]
    sweeps = []
    for j in range(n):
        q = np.tile(neutral, (points, 1))
        q[:, j] = np.linspace(dof_range[j, 0], dof_range[j, 1], points)
        sweeps.append(q)
    u = qmc.Sobol(n, scramble=True, seed=seed).random(random_points)
    rand = qmc.scale(u, dof_range[:, 0], dof_range[:, 1])
    _, m = evaluate(np.vstack(sweeps + [rand]))
    return np.abs(m).max(axis=0) > threshold
