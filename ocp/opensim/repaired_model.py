"""A model's repaired copy, made once and kept in the cache: what a fit on repaired paths
samples (``polynomials`` with ``repair_paths: true``, docs/opensim.md, "Chapter 2 on the
repaired AAH").

``repaired_model`` runs ``repair_paths`` (``ocp.opensim.path_repair``) on the muscles and
held DOFs of a fit, and keeps the repaired ``.osim`` with its tables under the cache kind
``path_repairs``, keyed by the model file's SHA-256, the muscles, the held DOFs, the scan
settings, the tolerances and the source of the repair code (``ocp.native.cache.cache_key``).
A repair of AAH's 29 fitted muscles takes tens of minutes in OpenSim; a second run reads
the entry. An entry is written into a hidden sibling folder and renamed into place, so a
run stopped midway leaves nothing that a later run would take for a finished repair; the
muscles it had decided are kept (``.<key>.muscles``, one JSON file each) and a later run
resumes from them.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from ocp.native.cache import cache_key, cache_root
from ocp.opensim.model import resolve_osim
from ocp.opensim.path_repair import RepairTolerances, repair_paths
from ocp.path_discontinuities import ScanSettings

__all__ = ["RepairedModel", "repaired_model"]

_INFO = "repair.json"


@dataclass(frozen=True)
class RepairedModel:
    """The model a fit samples after its paths were repaired.

    Attributes
    ----------
    path : the repaired ``.osim`` (in the cache), or the original when no muscle needed
        or allowed a repair.
    original : the original ``.osim``.
    tables : ``repair_diff``, ``repair_muscles``, ``discontinuities_before`` and, when a
        file was written, ``default_lengths`` (``PathRepair``'s tables).
    counts : muscles ``repaired``, ``left`` and ``untouched``.
    cached : whether the entry was read from the cache rather than made now.
    """

    path: Path
    original: Path
    tables: dict[str, pd.DataFrame]
    counts: dict[str, int]
    cached: bool

    @property
    def repaired_muscles(self) -> list[str]:
        """The muscles whose paths were changed."""
        table = self.tables["repair_muscles"]
        return list(table.muscle[table.status == "repaired"])


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read(folder: Path, original: Path) -> RepairedModel:
    info = json.loads((folder / _INFO).read_text())
    tables = {name: pd.read_parquet(folder / f"{name}.parquet") for name in info["tables"]}
    path = folder / info["model"] if info["model"] else original
    return RepairedModel(path, original, tables, info["counts"], cached=True)


def repaired_model(
    model: str | Path,
    muscles: Sequence[str] | None,
    hold_dofs: Sequence[str] = (),
    settings: ScanSettings = ScanSettings(),
    tolerances: RepairTolerances = RepairTolerances(),
    cache: bool = True,
    progress: Callable[[list[str]], Iterable[str]] | None = None,
) -> RepairedModel:
    """The repaired copy of ``model`` for these muscles and held DOFs, from the cache when
    it holds one (module docstring).

    Parameters
    ----------
    model : an ``.osim`` file, or the name of a bundled one (``RightArmAndHand.osim``).
    muscles : the muscles to check and repair (None: every path actuator).
    hold_dofs : DOFs held at neutral and not scanned (the fit's ``sampling.hold_dofs``).
    settings, tolerances : as ``repair_paths`` takes them.
    cache : False repairs into a temporary folder and keeps nothing (the file then lives
        as long as the process: copy it to keep it).
    progress : wraps each list of muscles (a progress bar).

    Returns
    -------
    RepairedModel

    Raises
    ------
    ModelError : the model cannot be loaded, or a muscle or DOF is not in it.
    """
    original = resolve_osim(model)
    inputs = {
        "model_sha256": _digest(original),
        "muscles": list(muscles) if muscles is not None else None,
        "hold_dofs": sorted(hold_dofs),
        "settings": asdict(settings),
        "tolerances": asdict(tolerances),
    }
    key = cache_key(inputs, ("ocp.opensim.path_repair", "ocp.opensim.worker"))
    folder = cache_root("path_repairs") / key
    if cache and (folder / _INFO).is_file():
        return _read(folder, original)
    parent = folder.parent if cache else Path(tempfile.mkdtemp(prefix="imc_repair_"))
    parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=parent))
    output = partial / f"{original.stem}_repaired.osim"
    finished = parent / f".{key}.muscles" if cache else None  # resumes a stopped repair
    result = repair_paths(original, output, muscles, hold_dofs, settings, tolerances,
                          progress=progress, finished=finished)  # fmt: skip
    tables = {
        "repair_diff": result.diff(),
        "repair_muscles": result.muscle_table(),
        "discontinuities_before": result.before.table(),
    }
    if result.default_lengths is not None:
        tables["default_lengths"] = result.default_lengths
    for name, frame in tables.items():
        frame.to_parquet(partial / f"{name}.parquet", index=False)
    info = {
        "inputs": inputs,
        "model": output.name if result.output is not None else None,
        "counts": result.counts(),
        "tables": list(tables),
    }
    (partial / _INFO).write_text(json.dumps(info, indent=1))
    if cache:
        try:
            os.replace(partial, folder)
        except OSError:  # another run finished the same entry first: keep theirs
            shutil.rmtree(partial, ignore_errors=True)
            return _read(folder, original)
        shutil.rmtree(finished, ignore_errors=True)  # the entry holds every outcome now
        output = folder / output.name
    path = output if result.output is not None else original
    return RepairedModel(path, original, tables, result.counts(), cached=False)
