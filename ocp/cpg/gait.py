"""Gait of the CPG against cat phenomenology: phases per input, the speed relation V(u).

A gait sweep evaluates the steady walking orbit (``periodic_cycle``) per input u and sets
it beside Halbertsma's phases and Goslow's speed (eq. 4-5 text, Fig. 4-2); its statistics
are R^2 of swing and stance over Halbertsma's walking range and the velocity hypothesis
V = a u + b with its linear r^2 (Fig. 4-5). Also: the Table 1 tables (parameters and Jc
per cycle), the first-cycle phases of the seed, and the input of a given cycle duration.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from ocp.cpg.cost import cost_jc
from ocp.cpg.oscillator import PARAM_NAMES, CPGParams, Params, periodic_cycle, step_cycle
from ocp.cpg.phenomenology import (
    HALBERTSMA_TC_RANGE,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
    linear_r_squared,
    r_squared,
)

__all__ = [
    "GaitStatistics",
    "gait_sweep",
    "gait_statistics",
    "first_cycle_phases",
    "input_for_cycle",
    "stance_speed",
    "table1_tables",
]


def gait_sweep(
    params: Params,
    inputs: np.ndarray,
    progress: Callable[[Iterable[float]], Iterable[float]] | None = None,
) -> pd.DataFrame:
    """Steady walking orbit (``periodic_cycle``) per input u, with Halbertsma and Goslow.

    Parameters
    ----------
    params
        CPG parameters.
    inputs
        The inputs u.
    progress
        Optional wrapper of the input iterable (e.g. a progress bar).

    Returns
    -------
    pandas.DataFrame
        One row per input: u, status, swing, stance, cycle_duration and the Poincare
        multiplier of the left limb; speed (Goslow at the cycle duration), Halbertsma's
        swing and stance at that cycle, and ``walking_range`` (Tc in 0.57..1.91 s).
    """
    rows = []
    items = inputs if progress is None else progress(inputs)
    for u in items:
        cyc = periodic_cycle(params, float(u))
        rows.append(
            {
                "u": float(u),
                "status": cyc.status,
                "swing": cyc.left.swing,
                "stance": cyc.left.stance,
                "cycle_duration": cyc.left.cycle_duration,
                "multiplier": cyc.multiplier,
            }
        )
    df = pd.DataFrame(rows)
    df["speed"] = goslow_speed(df["cycle_duration"])
    df["halbertsma_swing"] = halbertsma_swing(df["cycle_duration"])
    df["halbertsma_stance"] = halbertsma_stance(df["cycle_duration"])
    df["walking_range"] = df["cycle_duration"].between(*HALBERTSMA_TC_RANGE)
    return df


def first_cycle_phases(params: Params, inputs: np.ndarray) -> pd.DataFrame:
    """Swing and stance of both limbs in the seed's first full step cycle per input.

    Parameters
    ----------
    params
        CPG parameters.
    inputs
        The inputs u.

    Returns
    -------
    pandas.DataFrame
        Columns first_swing_left, first_stance_left, first_swing_right,
        first_stance_right (s), one row per input (``step_cycle(steady=False)``).
    """
    first = [step_cycle(params, float(u), steady=False) for u in inputs]
    return pd.DataFrame(
        {
            "first_swing_left": [c.left.swing for c in first],
            "first_stance_left": [c.left.stance for c in first],
            "first_swing_right": [c.right.swing for c in first],
            "first_stance_right": [c.right.stance for c in first],
        }
    )


@dataclass(frozen=True)
class GaitStatistics:
    """R^2 of swing and stance against Halbertsma over the walking range, the V(u) line.

    Attributes
    ----------
    r2_swing, r2_stance
        Coefficient of determination of the CPG's phases against Halbertsma's at the same
        cycle durations, over the inputs in the walking range.
    n_walking
        Inputs whose cycle lies in the walking range.
    velocity_slope, velocity_intercept, r2_velocity
        Least-squares line V = a u + b of the Goslow speed on the input, and its r^2.
    max_multiplier
        The largest Poincare multiplier of the orbits (> 1: the orbit repels).
    """

    r2_swing: float
    r2_stance: float
    n_walking: int
    velocity_slope: float
    velocity_intercept: float
    r2_velocity: float
    max_multiplier: float

    def row(self, label: str) -> dict[str, float | str | int]:
        """The statistics as one table row, ``parameters`` = ``label`` first."""
        return {
            "parameters": label,
            "inputs_in_walking_range": self.n_walking,
            "r2_swing": self.r2_swing,
            "r2_stance": self.r2_stance,
            "velocity_slope": self.velocity_slope,
            "velocity_intercept": self.velocity_intercept,
            "r2_velocity": self.r2_velocity,
            "max_multiplier": self.max_multiplier,
        }


def gait_statistics(df: pd.DataFrame) -> GaitStatistics:
    """Statistics of a :func:`gait_sweep` table (walking range: Tc in 0.57..1.91 s).

    Parameters
    ----------
    df
        A gait sweep.

    Returns
    -------
    GaitStatistics
        R^2 against Halbertsma, the velocity line and the largest multiplier.
    """
    w = df["walking_range"]
    slope, icpt, r2_v = linear_r_squared(df["u"], df["speed"])
    return GaitStatistics(
        r2_swing=r_squared(df.loc[w, "swing"], df.loc[w, "halbertsma_swing"]),
        r2_stance=r_squared(df.loc[w, "stance"], df.loc[w, "halbertsma_stance"]),
        n_walking=int(w.sum()),
        velocity_slope=slope,
        velocity_intercept=icpt,
        r2_velocity=r2_v,
        max_multiplier=float(df["multiplier"].max()),
    )


def input_for_cycle(params: CPGParams, cycle: float) -> float:
    """The input u in 0.1..1.5 whose steady walking cycle lasts ``cycle`` seconds.

    Parameters
    ----------
    params
        CPG parameters.
    cycle
        Cycle duration Tc (s).

    Returns
    -------
    float
        u, by Brent's method to 1e-6.

    Raises
    ------
    ValueError
        If no input in 0.1..1.5 gives that cycle (the root is not bracketed).
    """

    def g(u: float) -> float:
        return periodic_cycle(params, u, with_multiplier=False).left.cycle_duration - cycle

    return float(brentq(g, 0.1, 1.5, xtol=1e-6))


def stance_speed(stance: np.ndarray) -> np.ndarray:
    """Limb speed (m/s) from its stance duration: Goslow at the Halbertsma-equivalent cycle.

    Tc = (stance + 0.168) / 0.9062 inverts Halbertsma's stance law; V = (1.84 Tc)^-1.68.

    Parameters
    ----------
    stance
        Stance durations (s).

    Returns
    -------
    ndarray
        Speeds, NaN where Tc <= 0.
    """
    return goslow_speed((np.asarray(stance) + 0.168) / 0.9062)


def table1_tables(params: CPGParams, cycles: tuple[str, ...]) -> dict[str, pd.DataFrame]:
    """A parameter set's values and its Jc (eq. 4-4) per cycle, as two tables.

    Parameters
    ----------
    params
        CPG parameters (the seed's Table 1 in the bundled experiments).
    cycles
        Which gait each Jc row uses: "periodic" (walking orbit), "first" (first cycle).

    Returns
    -------
    dict
        ``table1_params`` (one row, ``PARAM_NAMES``) and ``table1_jc`` (cycle, H, M, O,
        C, Jc per cycle).
    """
    return {
        "table1_params": pd.DataFrame([{n: getattr(params, n) for n in PARAM_NAMES}]),
        "table1_jc": pd.DataFrame(
            [{"cycle": c, **cost_jc(params, cycle=c).as_dict()} for c in cycles]
        ),
    }
