"""Derived measures of a CME solution (docs/spec.md, section 2.6)."""

from __future__ import annotations

import numpy as np

from ocp.parameters import SPAN_THRESHOLD_M


def coactivation(excitation: np.ndarray, moment_arms: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """Agonist-antagonist coactivation (eq. 3-11) per frame and DOF.

    Omega_i = min(mean{u_j : M_ij < 0}, mean{u_j : M_ij > 0}) over the muscles spanning DOF
    i (|dL/dq| > 1e-4 m). excitation (T, n_muscles), moment_arms (T, n_muscles, n_dofs)
    -> (T, len(dofs)); NaN where one side has no muscle.
    """
    out = np.full((excitation.shape[0], len(dofs)), np.nan)
    for col, i in enumerate(dofs):
        arm = moment_arms[:, :, i]
        shortening = arm < -SPAN_THRESHOLD_M
        lengthening = arm > SPAN_THRESHOLD_M
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_neg = (excitation * shortening).sum(1) / shortening.sum(1)
            mean_pos = (excitation * lengthening).sum(1) / lengthening.sum(1)
        out[:, col] = np.minimum(mean_neg, mean_pos)
    return out


def deviation_pct_rom(
    q: np.ndarray, q_desired: np.ndarray, range_of_motion: np.ndarray
) -> np.ndarray:
    """|q - q_desired| as % of each DOF's range of motion, (T, n_dofs)."""
    return 100.0 * np.abs(q - q_desired) / range_of_motion
