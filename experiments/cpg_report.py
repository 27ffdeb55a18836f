"""Report parts shared by the CPG kinds ``cpg_fit`` and ``cpg_analysis``: Table 1 lines
from the saved tables and the Fig. 4-2/4-5 figure of a gait sweep."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.report_tools import Tables, pyplot
from experiments.runner import RunContext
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
