"""The report of the ``opensim_fitter`` kind, drawn from the saved tables alone
(``experiments report DIR``): the ``comparison`` table and the targets against OpenSim's
order 6."""

from __future__ import annotations

import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.opensim_fitter.config import Config
from experiments.kinds.opensim_fitter.targets import TARGETS
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import Tables, md_table


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """The comparison table and the targets block, from the saved ``comparison`` table."""
    table = tables["comparison"]
    last = config.ours[-1]
    ours_label = f"{last.mode} {last.max_power_length}/{last.max_power_moment_arm}"
    report_targets(ctx, TARGETS, target_measurements(table, ours_label))
    shown = table[
        [
            "muscle",
            "fitter",
            "method",
            "terms",
            "rmse_length_test_pct",
            "rmse_moment_arm_worst_dof_test_pct",
            "fit_seconds",
            "evaluation_us",
        ]
    ]
    ctx.report(
        "## OpenSim's PolynomialPathFitter and ours on the same samples\n\n"
        "Test RMSE at the grid's cell midpoints: length in % of the fitted length range, "
        "moment arm of the worst DOF in % of its max |M|. OpenSim's fit seconds include "
        "its own sampling (its `run()`); ours are the fit of already-sampled data.\n\n"
        + md_table(shown)
    )
    ctx.summary(shown.to_string(index=False))


def target_measurements(table: pd.DataFrame, ours: str, order: int = 6) -> list[Measurement]:
    """Issue 15 item 3's goal: our fit ``ours`` (a ``method`` label) against OpenSim's
    ``order`` on every muscle (ratios, the worst muscle; fit seconds summed)."""
    mine = table[table.method == ours].set_index("muscle")
    label = f"PolynomialPathFitter order {order} "
    theirs = table[table.method.str.startswith(label)].set_index("muscle")
    both = mine.index.intersection(theirs.index)
    if not len(both):
        return []
    mine, theirs = mine.loc[both], theirs.loc[both]
    terms = mine.terms.str.split("/").str[0].astype(float) / theirs.terms.astype(float)
    case = f"{ours} vs order {order}"
    return [
        Measurement(
            "length_vs_opensim6",
            float((mine.rmse_length_test_pct / theirs.rmse_length_test_pct).max()),
            case,
        ),
        Measurement(
            "moment_arm_vs_opensim6",
            float(
                (
                    mine.rmse_moment_arm_worst_dof_test_pct
                    / theirs.rmse_moment_arm_worst_dof_test_pct
                ).max()
            ),
            case,
        ),
        Measurement("terms_vs_opensim6", float(terms.max()), case),
        Measurement(
            "fit_speedup_vs_opensim6",
            float(theirs.fit_seconds.sum() / mine.fit_seconds.sum()),
            case,
        ),
    ]
