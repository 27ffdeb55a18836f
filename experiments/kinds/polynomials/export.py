"""``experiments export DIR --format opensim`` of a ``polynomials`` result on an ``.osim``
model: the model with its well-fitted muscles on ``FunctionBasedPath``s (issue 24, item 5).

From the result folder: ``config.yaml`` (the model), ``polynomials_<mode>.json`` (the
fitted set; ``--mode``, default ``exact`` when written, else the first written of
``benchmark_modes``) and the ``fit_summary`` table (each muscle's test errors in that
mode: ``rmse_length_test_pct`` and ``rmse_moment_arm_worst_dof_test_pct``). A result of
``repair_paths: true`` exports into the repaired model it sampled
(``<model>_repaired.osim`` in the folder).
``ocp.opensim.export_paths`` writes a muscle's FunctionBasedPath only when those errors
and its self-check in OpenSim are within the default tolerance
(``ocp.opensim.export_policy.ExportTolerance``); ``--force`` writes every muscle. The
export folder (``DIR/opensim`` or ``--out``, written whole through a hidden sibling,
``experiments.core.export_folder``) holds ``<model>_polynomial_paths.osim``, its table
``<model>_polynomial_paths_export.csv`` (one row per muscle: exported or kept, and why)
and ``export.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from experiments.core.config import ConfigError, read_yaml
from experiments.core.export_folder import check_replaceable, write_export_folder
from experiments.kinds.polynomials.repair import repaired_file
from ocp.opensim.export import ExportResult, export_paths
from ocp.opensim.export_policy import FitAccuracy
from ocp.opensim.model import is_osim, resolve_osim
from ocp.polynomials.fit import MODES
from ocp.polynomials.sets import PolynomialSet

__all__ = ["PathExport", "export_polynomial_paths"]


@dataclass(frozen=True)
class PathExport:
    """An exported polynomials result: the folder and the export's table."""

    folder: Path
    model: Path
    table: pd.DataFrame


def _manifest_kind(folder: Path) -> str | None:
    try:
        data = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    return data.get("kind") if isinstance(data, dict) else None


def _mode(folder: Path, config: dict, mode: str | None) -> str:
    if mode is not None:
        if mode not in MODES:
            raise ConfigError(f"--mode: unknown mode {mode!r}; allowed: {', '.join(MODES)}")
        if not (folder / f"polynomials_{mode}.json").is_file():
            raise ConfigError(f"--mode: {folder} has no polynomials_{mode}.json (benchmark_modes)")
        return mode
    written = [m for m in MODES if (folder / f"polynomials_{m}.json").is_file()]
    if not written:
        raise ConfigError(f"{folder}: no polynomials_<mode>.json (the kind writes benchmark_modes)")
    if "exact" in written:
        return "exact"
    order = [m for m in config.get("benchmark_modes") or [] if m in written]
    return (order or written)[0]


def _accuracy(folder: Path, mode: str) -> dict[str, FitAccuracy]:
    file = folder / "fit_summary.parquet"
    if not file.is_file():
        raise ConfigError(f"{folder}: no fit_summary table (the polynomials kind writes it)")
    table = pd.read_parquet(file)
    needed = {"muscle", "method", "rmse_length_test_pct", "rmse_moment_arm_worst_dof_test_pct"}
    missing = sorted(needed - set(table.columns))
    if missing:
        raise ConfigError(f"{folder}: table fit_summary lacks columns {', '.join(missing)}")
    rows = table[table.method == mode]
    return {
        str(r.muscle): FitAccuracy(
            float(r.rmse_length_test_pct), float(r.rmse_moment_arm_worst_dof_test_pct)
        )
        for r in rows.itertuples(index=False)
    }


def export_polynomial_paths(
    folder: str | Path, out: str | Path | None = None, mode: str | None = None, force: bool = False
) -> PathExport:
    """Export a polynomials result's fitted paths into its OpenSim model.

    Parameters
    ----------
    folder
        A ``polynomials`` result folder whose ``model`` is an ``.osim`` file.
    out
        The folder to create (default ``folder/opensim``); an existing one is replaced only
        when an earlier export wrote it.
    mode
        Which written set (default ``exact`` when written).
    force
        Export every muscle, whatever its errors (the table still says what fails).

    Returns
    -------
    PathExport
        The export folder, the model file in it and the export's table.

    Raises
    ------
    ConfigError
        Not a polynomials result folder, its model is no ``.osim``, a file or column is
        missing, or ``out`` is not replaceable. Nothing is written then.
    """
    folder = Path(folder).resolve()
    if not (folder / "manifest.json").is_file() or not (folder / "config.yaml").is_file():
        raise ConfigError(f"{folder}: not a result folder (needs manifest.json and config.yaml)")
    if _manifest_kind(folder) != "polynomials":
        raise ConfigError(f"{folder}: kind {_manifest_kind(folder)!r}; expected polynomials")
    config = read_yaml(folder / "config.yaml")
    model = str(config.get("model", ""))
    if not is_osim(model):
        raise ConfigError(
            f"{folder}: model {model!r} is not an OpenSim .osim file; only an .osim "
            "model's paths can be exported to OpenSim"
        )
    source = resolve_osim(model)
    if config.get("repair_paths") and repaired_file(folder, model).is_file():
        source = repaired_file(folder, model)  # what the fit sampled
    chosen = _mode(folder, config, mode)
    pset = PolynomialSet.from_json((folder / f"polynomials_{chosen}.json").read_text())
    accuracy = _accuracy(folder, chosen)
    final = Path(out).resolve() if out is not None else folder / "opensim"
    check_replaceable(final)
    name = f"{Path(source).stem}_polynomial_paths.osim"
    results: list[ExportResult] = []

    def write(partial: Path) -> list[str]:
        result = export_paths(source, pset, partial / name, accuracy=accuracy, force=force)
        results.append(result)
        return [result.path.name, result.table_path.name]

    extra = {"kind": "polynomials", "mode": chosen, "model": str(source), "force": force}
    written = write_export_folder(final, folder, write, extra)
    return PathExport(written, written / name, results[0].table)
