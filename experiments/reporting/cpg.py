"""Report parts shared by the CPG kinds ``cpg_fit`` and ``cpg_analysis``: Table 1 lines
from the saved tables and the Fig. 4-2/4-5 figure of a gait sweep."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.reporting.targets import Measurement, Target
from experiments.reporting.tools import Tables, pyplot
from ocp.cpg.gait import gait_statistics
from ocp.cpg.oscillator import PARAM_NAMES
from ocp.cpg.phenomenology import (
    HALBERTSMA_TC_RANGE,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
)

#: the seed's published figures (Fig. 4-2, 4-5 text): R^2 of phases and of V(u)
SEED_R2 = 0.999


def gait_measurements(case: str, df: pd.DataFrame) -> list[Measurement]:
    """The seed's Fig. 4-2 and 4-5 figures measured on one gait sweep: R^2 of swing and
    stance against Halbertsma over the walking range, r^2 of V = a u + b.

    Parameters
    ----------
    case
        The parameters the sweep ran (``Table 1``, ``NLP optimum``, ...).
    df
        A gait sweep (``ocp.cpg.gait.gait_sweep``: ``u``, ``swing``, ``stance``,
        ``halbertsma_*``, ``speed``, ``walking_range``).

    Returns
    -------
    list of Measurement
        Targets ``r2_swing``, ``r2_stance``, ``r2_velocity``; a miss says where the sweep
        departs most (the largest phase error and its Tc, or the fitted line).
    """
    stats = gait_statistics(df)
    walking = df[df["walking_range"]]
    out = []
    for name, phase, r2 in (
        ("r2_swing", "swing", stats.r2_swing),
        ("r2_stance", "stance", stats.r2_stance),
    ):
        error = (walking[phase] - walking[f"halbertsma_{phase}"]).abs()
        reason = (
            f"{phase} off Halbertsma by up to {error.max():.3f} s (at Tc = "
            f"{walking['cycle_duration'].loc[error.idxmax()]:.2f} s), over "
            f"{stats.n_walking} inputs in the walking range, where Halbertsma's {phase} spans "
            f"{np.ptp(walking[f'halbertsma_{phase}']):.3f} s"
            if len(error)
            else "no input in the walking range"
        )
        out.append(Measurement(name, r2, case, reason))
    out.append(
        Measurement(
            "r2_velocity",
            stats.r2_velocity,
            case,
            f"V = {stats.velocity_slope:.3f} u {'-' if stats.velocity_intercept < 0 else '+'} "
            f"{abs(stats.velocity_intercept):.3f}: the speed is not linear in u over the whole "
            "range (docs/cpg.md)",
        )
    )
    return out


def params_line(row: pd.Series) -> str:
    """``name = value`` for the 11 parameters of a ``table1_params`` row, one line."""
    return ", ".join(f"{n} = {row[n]:.4g}" for n in PARAM_NAMES)


def table1_jc(tables: Tables, cycle: str) -> pd.Series:
    """The ``table1_jc`` row of one cycle (``Jc``, ``H``, ``M``, ``O``, ``C``)."""
    return tables["table1_jc"].set_index("cycle").loc[cycle]


def gait_figure(ctx: RunContext, name: str, df: pd.DataFrame, title: str) -> None:
    """Fig. 4-2 (phases and speed against Tc) and Fig. 4-5 (speed against u)."""
    plt = pyplot()
    stats = gait_statistics(df)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    tc = np.linspace(*HALBERTSMA_TC_RANGE, 50)
    ax[0].plot(tc, halbertsma_swing(tc), "b-", label="Halbertsma swing")
    ax[0].plot(tc, halbertsma_stance(tc), "r-", label="Halbertsma stance")
    ax[0].plot(df["cycle_duration"], df["swing"], "bo", ms=3, label="CPG swing")
    ax[0].plot(df["cycle_duration"], df["stance"], "ro", ms=3, label="CPG stance")
    ax[0].set(
        xlabel="cycle duration Tc (s)", ylabel="phase duration (s)", title=f"{title}: Fig. 4-2 top"
    )
    ax[0].legend(fontsize=7)
    ax[1].plot(tc, goslow_speed(tc), "k-", label="Goslow")
    ax[1].plot(df["cycle_duration"], df["speed"], "ko", ms=3, label="CPG")
    ax[1].axhline(0.1, ls="--", c="gray")
    ax[1].axhline(1.5, ls="--", c="gray")
    ax[1].set(xlabel="Tc (s)", ylabel="speed (m/s)", title="Fig. 4-2 bottom")
    ax[2].plot(df["u"], df["speed"], "ko", ms=3, label=f"CPG, r^2 = {stats.r2_velocity:.4f}")
    ax[2].plot([0, 1.6], [0, 1.6], "k-", lw=0.8, label="identity")
    ax[2].set(xlabel="input u", ylabel="speed (m/s)", title="Fig. 4-5")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    ctx.add_figure(name, fig)


def halbertsma_targets(durations: str) -> tuple[Target, ...]:
    """The CPG's three fits to Halbertsma's cat data (Fig. 4-2, 4-5), for ``durations``
    (``"fitted"``: the cpg_fit optimum; ``"Table 1"``: the seed's published parameters)."""
    return (
        Target(
            "r2_swing",
            f"R^2 of the {durations} swing durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_stance",
            f"R^2 of the {durations} stance durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_velocity",
            "r^2 of the speed on the input, V = a u + b",
            0.999,
            ">=",
            "",
            "Fig. 4-5",
        ),
    )
