"""``experiments export DIR --format opensim``: a movement_cmes result as OpenSim files.

From the saved tables of a ``movement_cmes`` result folder (``trajectories`` and
``cmes``; only the movements whose per-frame tables were written, ``detail_movements``):

- ``<movement>.mot``: the desired kinematics ``q_desired``, one column per DOF named as
  in the model (``inDegrees=no``: rad for hinges, m for slides, as the toolkit stores them);
- ``<movement>_<method>_<level>_controls.sto``: the CMEs (excitations), an OpenSim
  controls file with one column per muscle named as in the model;
- ``<movement>_<method>_<level>_activations.sto``: the activations, same layout.

``/`` in a movement name becomes ``-``; two movements, or two cases, whose file names
would then be the same (also when they differ only in case: ``A.mot`` and ``a.mot`` are one
file on macOS and Windows) are refused, naming both, before anything is written. The files
are written into a new folder that is renamed into place (``DIR/opensim`` or ``--out``),
so a failed export leaves nothing. An existing ``--out`` is replaced only when an earlier
export wrote it: its ``export.json`` parses, names this toolkit and lists every file in
the folder (``experiments.core.result_folder.foreign_entries``); anything else is refused, never
deleted.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from experiments.core.config import ConfigError
from experiments.core.export_folder import MARKER, check_replaceable, write_export_folder
from ocp.movements.storage_files import write_storage

__all__ = ["MARKER", "export_opensim"]

_TABLES = ("trajectories", "cmes")


def _read(folder: Path) -> dict[str, pd.DataFrame]:
    manifest_file = folder / "manifest.json"
    if not folder.is_dir() or not manifest_file.is_file() or not (folder / "config.yaml").is_file():
        raise ConfigError(f"{folder}: not a result folder (needs manifest.json and config.yaml)")
    try:
        manifest = json.loads(manifest_file.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{manifest_file}: not valid JSON ({exc.msg})") from None
    if not isinstance(manifest, dict) or manifest.get("kind") != "movement_cmes":
        kind = manifest.get("kind") if isinstance(manifest, dict) else None
        raise ConfigError(f"{folder}: kind {kind!r}; export --format opensim needs movement_cmes")
    tables = {}
    for name in _TABLES:
        file = folder / f"{name}.parquet"
        if name not in manifest.get("tables", []) or not file.is_file():
            raise ConfigError(f"{folder}: no {name} table (movement_cmes writes it)")
        tables[name] = pd.read_parquet(file)
    needed = {
        "trajectories": {"time", "movement", "method", "stiffness", "dof", "q_desired"},
        "cmes": {"time", "movement", "method", "stiffness", "muscle", "excitation", "activation"},
    }
    for name, columns in needed.items():
        missing = sorted(columns - set(tables[name].columns))
        if missing:
            raise ConfigError(f"{folder}: table {name} lacks columns {', '.join(missing)}")
    return tables


def _wide(table: pd.DataFrame, column: str, value: str) -> pd.DataFrame:
    """time x ``column`` (in order of first appearance) of ``value``."""
    order = list(dict.fromkeys(table[column]))
    wide = table.pivot(index="time", columns=column, values=value)
    return wide[order].sort_index()


def _file_names(tables: dict[str, pd.DataFrame]) -> dict[str, str]:
    """{file name: what it holds} of every file of the export.

    Raises
    ------
    ConfigError
        Two files would have one name (compared case-folded), naming both.
    """
    names: dict[str, str] = {}
    seen: dict[str, str] = {}

    def add(name: str, what: str) -> None:
        clash = seen.get(name.casefold())
        if clash is not None:
            raise ConfigError(
                f"export: {what} and {names[clash]} would both be written as {name} ('/' in "
                "a movement name becomes '-'); rename one of the movements"
            )
        seen[name.casefold()], names[name] = name, what

    for movement in dict.fromkeys(tables["trajectories"]["movement"]):
        add(f"{str(movement).replace('/', '-')}.mot", f"movement {movement!r}")
    cases = tables["cmes"][["movement", "method", "stiffness"]].drop_duplicates()
    for movement, method, level in cases.itertuples(index=False):
        stem = f"{str(movement).replace('/', '-')}_{method}_{level}"
        for what in ("controls", "activations"):
            add(f"{stem}_{what}.sto", f"the {what} of movement {movement!r} {method} {level}")
    return names


def _files(tables: dict[str, pd.DataFrame], out: Path) -> list[str]:
    _file_names(tables)  # unique names, or a ConfigError before anything is written
    written = []
    trajectories, cmes = tables["trajectories"], tables["cmes"]
    for movement, rows in trajectories.groupby("movement", sort=False):
        first = rows[["method", "stiffness"]].iloc[0]
        case = rows[(rows["method"] == first["method"]) & (rows["stiffness"] == first["stiffness"])]
        q = _wide(case, "dof", "q_desired")
        name = f"{str(movement).replace('/', '-')}.mot"
        write_storage(out / name, q.index.to_numpy(), list(q.columns), q.to_numpy(), name=name)
        written.append(name)
    for (movement, method, level), rows in cmes.groupby(
        ["movement", "method", "stiffness"], sort=False
    ):
        stem = f"{str(movement).replace('/', '-')}_{method}_{level}"
        for what, column in (("controls", "excitation"), ("activations", "activation")):
            wide = _wide(rows, "muscle", column)
            name = f"{stem}_{what}.sto"
            write_storage(
                out / name, wide.index.to_numpy(), list(wide.columns), wide.to_numpy(), name=name
            )
            written.append(name)
    return written


def export_opensim(folder: str | Path, out: str | Path | None = None) -> Path:
    """Export a movement_cmes result folder's kinematics and CMEs as OpenSim files.

    Parameters
    ----------
    folder : str or Path
        A ``movement_cmes`` result folder (``manifest.json``, ``config.yaml``, the
        ``trajectories`` and ``cmes`` tables).
    out : str or Path, optional
        The folder to create (default ``folder/opensim``). An existing one is replaced
        only if an earlier export wrote it: its ``export.json`` parses, names this toolkit
        and lists every file in it.

    Returns
    -------
    Path
        The export folder: one ``.mot`` per movement, one controls and one activations
        ``.sto`` per movement x method x stiffness level, and ``export.json`` listing them.

    Raises
    ------
    ConfigError
        ``folder`` is not a movement_cmes result folder, a table or column is missing, two
        files would have one name, or ``out`` exists and is not an earlier export (or holds
        a file that export did not write). Nothing is written then.
    """
    folder = Path(folder).resolve()
    tables = _read(folder)
    final = Path(out).resolve() if out is not None else folder / "opensim"
    check_replaceable(final)
    _file_names(tables)
    return write_export_folder(final, folder, lambda partial: _files(tables, partial))
