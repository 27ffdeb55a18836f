"""The forward-check spread of the ``movement_cmes`` report: each case's tracking beside
its perturbed forward checks (the ``forward_spread`` table, ``solvers.forward_spread``),
and whether an OCP that tracks worse than the sequential method does so beyond what 1% of
excitation noise alone makes. Reads the saved tables only.
"""

from __future__ import annotations

import pandas as pd

from experiments.kinds.movement_cmes.figures import _level
from experiments.kinds.movement_cmes.tables import case_tracking
from experiments.reporting.tools import md_table

__all__ = ["spread_findings", "spread_table"]


def spread_table(tracking: pd.DataFrame, spread: pd.DataFrame) -> pd.DataFrame:
    """The nominal tracking of each case beside its perturbed forward checks.

    Parameters
    ----------
    tracking : pandas.DataFrame
        The ``tracking`` table.
    spread : pandas.DataFrame
        The ``forward_spread`` table (movement, stiffness, method, repeat, dof,
        mean_abs_dev_pct_rom), from ``solvers.forward_spread``.

    Returns
    -------
    pandas.DataFrame
        One row per case: movement, stiffness, method, ``nominal`` (mean |deviation| over
        the cDOFs, % of ROM) and ``perturbed_min``, ``perturbed_median``,
        ``perturbed_max`` over the repeats of the same mean.
    """
    keys = ["movement", "stiffness", "method"]
    nominal = case_tracking(tracking)
    per_repeat = spread.groupby([*keys, "repeat"], sort=False).mean_abs_dev_pct_rom.mean()
    stats = per_repeat.groupby(level=keys, sort=False).agg(["min", "median", "max"])
    stats.columns = [f"perturbed_{c}" for c in stats.columns]
    return nominal.rename("nominal").to_frame().join(stats, how="inner").reset_index()


def spread_findings(tracking: pd.DataFrame, spread: pd.DataFrame, noise: float) -> str:
    """Where the OCP tracks worse than the sequential method, whether 1% (``noise``) of
    excitation noise on the OCP's own solution already spans the difference."""
    table = spread_table(tracking, spread)
    lines = [
        "### How much of the tracking is chance (open-loop sensitivity)",
        "",
        f"Each solution simulated again with its excitations x (1 + {noise:g} z), z standard "
        "normal (`forward_spread`): mean |deviation| over the cDOFs, % of ROM, unperturbed "
        "and over the perturbed repeats:",
        "",
        md_table(table.assign(stiffness=table.stiffness.map(_level)), floatfmt=".2f"),
    ]
    wide = table.pivot_table(
        index=["stiffness", "movement"], columns="method", values=["nominal", "perturbed_min"]
    )
    if ("nominal", "ocp") not in wide or ("nominal", "sequential") not in wide:
        return "\n".join(lines)
    worse = wide[wide[("nominal", "ocp")] > wide[("nominal", "sequential")]]
    reached = worse[worse[("perturbed_min", "ocp")] <= worse[("nominal", "sequential")]]
    lines += [
        "",
        f"The OCP tracks worse than the sequential method in {len(worse)} of {len(wide)} "
        f"cases; in {len(reached)} of them a perturbed repeat of the OCP's own solution "
        "tracks as well as the sequential one, so the difference is within what the noise "
        "alone makes:",
    ]
    for (level, movement), row in worse.iterrows():
        verdict = "within the noise" if (level, movement) in reached.index else "beyond it"
        lines.append(
            f"- {movement}, {_level(level)}: OCP {row[('nominal', 'ocp')]:.2f}% (perturbed "
            f"from {row[('perturbed_min', 'ocp')]:.2f}%), sequential "
            f"{row[('nominal', 'sequential')]:.2f}%: {verdict}"
        )
    return "\n".join(lines)
