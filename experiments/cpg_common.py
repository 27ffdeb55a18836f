"""Helpers shared by the CPG experiment kinds ``cpg_fit`` and ``cpg_analysis`` (spec section 3).

A gait sweep (steady walking orbit per input), its statistics against Halbertsma and
Goslow (Fig. 4-2, 4-5: R^2 of swing and stance over the walking range, the velocity
hypothesis), the figure of both, a markdown table, and the Table 1 tables both kinds write
(``table1_params``, ``table1_jc``) so that their ``report()`` reads Table 1 from the result
folder, not from the package data.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from experiments.runner import RunContext, SavedTables
from ocp.cpg.oscillator import PARAM_NAMES, CPGParams, Params, periodic_cycle
from ocp.cpg.phenomenology import (
    HALBERTSMA_TC_RANGE,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
    linear_r_squared,
    r_squared,
)
from problems.cpg_fit import cost_jc

#: what ``report()`` reads: the tables a run just wrote, or a result folder's saved ones
Tables = Mapping[str, pd.DataFrame] | SavedTables

#: the seed's published figures (Fig. 4-2, 4-5 text): R^2 of phases and of V(u)
SEED_R2 = 0.999


def md_table(df: pd.DataFrame) -> str:
    """A markdown table (no tabulate dependency); floats with 4 significant digits."""

    def cell(v: object) -> str:
        return f"{v:.4g}" if isinstance(v, float | np.floating) else str(v)

    head = "| " + " | ".join(map(str, df.columns)) + " |"
    sep = "| " + " | ".join("---" for _ in df.columns) + " |"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, sep, *body])


def params_line(row: pd.Series) -> str:
    """``name = value`` for the 11 parameters of a ``table1_params`` row, one line."""
    return ", ".join(f"{n} = {row[n]:.4g}" for n in PARAM_NAMES)


def table1_tables(params: CPGParams, cycles: tuple[str, ...]) -> dict[str, pd.DataFrame]:
    """``table1_params`` (one row, ``PARAM_NAMES``) and ``table1_jc`` (Jc of eq. 4-4 and its
    parts H, M, O, C per ``cycle``: ``"periodic"`` walking orbit, ``"first"`` cycle)."""
    return {
        "table1_params": pd.DataFrame([{n: getattr(params, n) for n in PARAM_NAMES}]),
        "table1_jc": pd.DataFrame(
            [{"cycle": c, **cost_jc(params, cycle=c).as_dict()} for c in cycles]
        ),
    }


def table1_jc(tables: Tables, cycle: str) -> pd.Series:
    """The ``table1_jc`` row of one cycle (``Jc``, ``H``, ``M``, ``O``, ``C``)."""
    return tables["table1_jc"].set_index("cycle").loc[cycle]


def write_tables(ctx: RunContext, tables: dict[str, pd.DataFrame]) -> dict[str, pd.DataFrame]:
    """Write each table (Parquet and CSV) and return them, for ``report()``."""
    for name, table in tables.items():
        ctx.write_table(name, table)
    return tables


def gait_sweep(params: Params, inputs: np.ndarray, progress=None) -> pd.DataFrame:  # type: ignore[no-untyped-def]
    """Steady walking orbit (``periodic_cycle``) per input u, with Halbertsma and Goslow.

    ``progress``: optional wrapper of the input iterable (``ctx.progress``-like).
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


@dataclass(frozen=True)
class GaitStatistics:
    """R^2 of swing and stance against Halbertsma over the walking range, V(u) line."""

    r2_swing: float
    r2_stance: float
    n_walking: int
    velocity_slope: float
    velocity_intercept: float
    r2_velocity: float
    max_multiplier: float

    def row(self, label: str) -> dict[str, float | str | int]:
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
    """Statistics of a :func:`gait_sweep` table (walking range: Tc in 0.57..1.91 s)."""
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


def gait_figure(ctx: RunContext, name: str, df: pd.DataFrame, title: str) -> None:
    """Fig. 4-2 (phases and speed against Tc) and Fig. 4-5 (speed against u)."""
    import matplotlib.pyplot as plt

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
