"""Derived measures of a CME solution (docs/spec.md, section 2.6)."""

from __future__ import annotations

import numpy as np

from ocp.spans import SPAN_THRESHOLD_M


def coactivation(
    excitation: np.ndarray, moment_arms: np.ndarray, dofs: np.ndarray | None = None
) -> np.ndarray:
    """Agonist-antagonist coactivation (eq. 3-11) per frame (or posture) and DOF.

    Omega_i = min(mean{u_j : M_ij < 0}, mean{u_j : M_ij > 0}) over the muscles spanning DOF
    i (|dL/dq| > 1e-4 m).

    Parameters
    ----------
    excitation : (T, n_muscles), or (T, L, n_muscles) for L solutions per frame (e.g. the
        stiffness levels of a static posture); activations are measured the same way.
    moment_arms : (T, n_muscles, n_dofs) dL/dq.
    dofs : the DOF columns to measure (None: all columns of ``moment_arms``).

    Returns
    -------
    (T, len(dofs)) or (T, L, len(dofs)); NaN where one side has no muscle.
    """
    arms = moment_arms if dofs is None else moment_arms[:, :, np.asarray(dofs)]
    shortening = (arms < -SPAN_THRESHOLD_M).astype(float)
    lengthening = (arms > SPAN_THRESHOLD_M).astype(float)
    levels = excitation if np.ndim(excitation) == 3 else excitation[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_neg = np.einsum("nlm,nmi->nli", levels, shortening) / shortening.sum(1)[:, None]
        mean_pos = np.einsum("nlm,nmi->nli", levels, lengthening) / lengthening.sum(1)[:, None]
    out = np.minimum(mean_neg, mean_pos)
    return out if np.ndim(excitation) == 3 else out[:, 0]


def deviation_pct_rom(
    q: np.ndarray, q_desired: np.ndarray, range_of_motion: np.ndarray
) -> np.ndarray:
    """|q - q_desired| as % of each DOF's range of motion, (T, n_dofs)."""
    return 100.0 * np.abs(q - q_desired) / range_of_motion
