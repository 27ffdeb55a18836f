"""``repair_paths: true`` in the ``polynomials`` kind: the model's muscle-path
discontinuities repaired before sampling (``ocp.opensim.repaired_model``), the raw paths
of the repaired muscles fitted as well, and the report's side-by-side table of the seed,
the raw model and the repaired one (seed Tables 2-2 and 2-3; docs/opensim.md).

The result folder holds the repaired ``.osim`` (``<model>_repaired.osim``, the file the
fit sampled, so ``experiments export DIR`` writes its paths into it) and the tables
``repair_diff``, ``repair_muscles``, ``default_lengths``, ``discontinuities_before`` and
``raw_paths`` (one row per repaired muscle and mode: its fit on the original paths, the
columns of ``fit_summary``). A muscle that was not repaired has the same path in both
models, hence the same samples and fit: the raw model's means take its ``fit_summary``
row.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.polynomials.targets import SEED_UP, TARGETS
from experiments.reporting.targets import find_target
from experiments.reporting.tools import Tables, md_table
from ocp.kinematics_source import exact_source
from ocp.opensim.model import resolve_osim
from ocp.opensim.repaired_model import RepairedModel, repaired_model
from ocp.polynomials.evaluation import fit_rows
from ocp.polynomials.sampling import SamplingConfig
from ocp.polynomials.whole_model import fit_muscles, sample_muscles

__all__ = ["RAW_TABLE", "raw_path_rows", "repair_model", "repair_report", "repaired_file"]

#: the table of the repaired muscles' fits on their original paths
RAW_TABLE = "raw_paths"
_SHORT = {"unconstrained": "UP", "constrained": "CP", "exact": "exact"}
#: the seed's Table 2-2 means over its 33 actuators (test RMSE, %), per mode
SEED_TABLE_2_2 = {
    "unconstrained": (SEED_UP["rmse_length_pct"], SEED_UP["rmse_moment_arm_pct"]),
    "constrained": (
        find_target(TARGETS, "rmse_length").seed,
        find_target(TARGETS, "rmse_moment_arm").seed,
    ),
}


def repaired_file(folder: Path, model: str) -> Path:
    """Where a result folder keeps the repaired copy of ``model``."""
    return folder / f"{resolve_osim(model).stem}_repaired.osim"


def repair_model(config: Any, sampling: SamplingConfig, ctx: RunContext) -> RepairedModel:
    """The repaired model of ``config`` (cached), copied into the result folder, and its
    counts in the log."""
    repaired = repaired_model(
        config.model,
        config.muscles,
        sampling.hold_dofs,
        cache=config.cache,
        progress=lambda names: ctx.progress(names, "repair paths"),
    )
    counts = repaired.counts
    ctx.log(
        f"paths: repaired {counts['repaired']}, left {counts['left']}, untouched "
        f"{counts['untouched']}" + (" (cached)" if repaired.cached else "")
    )
    if repaired.path != repaired.original:
        shutil.copyfile(repaired.path, repaired_file(ctx.folder, config.model))
    return repaired


def raw_path_rows(
    config: Any, sampling: SamplingConfig, muscles: list[str], ctx: RunContext
) -> pd.DataFrame:
    """The repaired muscles fitted on the original model's paths: one ``fit_summary``
    row per muscle and mode (``config.modes``)."""
    lp, mp = config.max_power_length, config.max_power_moment_arm
    model, exact, raw_sampling = exact_source(config.model, sampling, muscles)
    datasets = sample_muscles(
        model,
        raw_sampling,
        muscles,
        config.cache,
        exact,
        progress=lambda groups: ctx.progress(groups, "sample raw paths"),
    )
    rows = []
    for mode in config.modes:
        rows += fit_rows(datasets, fit_muscles(datasets, mode, lp, mp), mode, lp, mp)
    return pd.DataFrame(rows)


def _means(rows: pd.DataFrame) -> tuple[str, str]:
    def cell(column: str) -> str:
        return f"{rows[column].mean():.3g} ({rows[column].median():.3g})"

    return cell("rmse_length_test_pct"), cell("rmse_moment_arm_test_pct")


def side_by_side(tables: Tables) -> pd.DataFrame:
    """Per mode: test RMSE of lengths and moment arms on all test postures, mean (median)
    over the muscles, for the seed, the raw model and the repaired model."""
    fit = tables["fit_summary"]
    fit = fit[fit.method != "cubic_spline"]
    raw_rows = tables.get(RAW_TABLE, fit.iloc[:0])
    out = []
    for mode in [m for m in _SHORT if m in set(fit.method)]:
        repaired = fit[fit.method == mode]
        raw_mode = raw_rows[raw_rows.method == mode] if len(raw_rows) else raw_rows
        raw = pd.concat([repaired[~repaired.muscle.isin(raw_mode.muscle)], raw_mode])
        seed = SEED_TABLE_2_2.get(mode)
        (raw_l, raw_m), (rep_l, rep_m) = _means(raw), _means(repaired)
        out.append(
            {
                "mode": _SHORT[mode],
                "seed length %": f"{seed[0]:g}" if seed else "",
                "raw length %": raw_l,
                "repaired length %": rep_l,
                "seed moment arm %": f"{seed[1]:g}" if seed else "",
                "raw moment arm %": raw_m,
                "repaired moment arm %": rep_m,
                "muscles": len(repaired),
            }
        )
    return pd.DataFrame(out)


def _per_muscle(tables: Tables) -> pd.DataFrame:
    """The repaired muscles' CP (or first mode's) errors before and after."""
    fit, raw = tables["fit_summary"], tables[RAW_TABLE]
    mode = "constrained" if "constrained" in set(raw.method) else raw.method.iloc[0]
    cols = ["muscle", "rmse_length_test_pct", "rmse_moment_arm_test_pct"]
    before = raw[raw.method == mode][cols]
    after = fit[fit.method == mode][cols]
    short = _SHORT[mode]
    names = {"rmse_length_test_pct": f"{short} length %",
             "rmse_moment_arm_test_pct": f"{short} moment arm %"}  # fmt: skip
    return before.rename(columns=names).merge(
        after.rename(columns=names), on="muscle", suffixes=(" raw", " repaired")
    )


def repair_report(config: Any, tables: Tables, ctx: RunContext) -> None:
    """The report's section on the repaired paths, from the saved tables alone."""
    muscles = tables["repair_muscles"]
    counts = muscles.status.value_counts()
    text = [
        "## Muscle paths repaired before fitting",
        "",
        f"`repair_paths: true`: {int(counts.get('repaired', 0))} muscles repaired, "
        f"{int(counts.get('left', 0))} left unchanged (no repair within 1 mm at the default "
        f"pose and 5% of max |dL/dq| on the continuous region), "
        f"{int(counts.get('untouched', 0))} without a discontinuity "
        "(`ocp.opensim.path_repair`, docs/opensim.md).",
        "",
        "Seed Table 2-2 beside the model as shipped (raw) and repaired: test RMSE on all "
        "test postures, % of the length range and of max |M| per DOF, mean (median) over "
        "the muscles.",
        "",
        md_table(side_by_side(tables)),
        "",
    ]
    if RAW_TABLE in tables and len(tables[RAW_TABLE]):
        text += ["The repaired muscles, before and after:", "", md_table(_per_muscle(tables)), ""]
    diff = tables["repair_diff"]
    if len(diff):
        cols = ["muscle", "wrap_object", "property", "before", "after",
                "default_length_change_mm", "worst_moment_arm_change_pct"]  # fmt: skip
        text += ["What was changed:", "", md_table(diff[cols]), ""]
    left = muscles[muscles.status == "left"]
    if len(left):
        text += ["Left unchanged:", ""]
        text += [f"- {r.muscle}: {r.reason}" for r in left.itertuples()] + [""]
    ctx.report("\n".join(text))
