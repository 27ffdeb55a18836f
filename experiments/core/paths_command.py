"""``experiments paths check MODEL`` and ``experiments paths repair MODEL``: muscle-path
discontinuities of an OpenSim model found, and repaired into a new model file
(``ocp.opensim.paths``, ``ocp.opensim.path_repair``; docs/opensim.md).

``check`` scans an OpenSim ``.osim`` model, or a MuJoCo model (a myo_sim name or an MJCF
path: its muscles whose tendons wrap a geom, ``ocp.tendon_paths``), and writes a folder
(``--out``, default ``results/paths_<model>``) with the tables
``discontinuities`` (one row per discontinuity a scan line crosses) and ``summary`` (one
row per muscle), each as Parquet and CSV, and ``paths.json`` (the model, its hash, the
settings and the file list). ``repair`` writes the repaired model (``--out``, default
``<model>_repaired.osim`` beside a model file given by path, in the current folder for
a bundled one) and a folder of tables (``--tables``, default ``<out stem>_repair``
beside it): ``repair_diff``, ``repair_muscles``, ``repair_candidates``,
``discontinuities_before``, ``discontinuities_after`` and ``default_lengths``.

Every folder is written into a hidden sibling and renamed into place, so a failed
command leaves nothing; an existing folder is replaced only when an earlier ``paths``
command wrote it (its ``paths.json`` names this toolkit and lists every file in it). A
bad argument (a model that does not load, an unknown muscle or DOF, a tolerance out of
range, an ``--out`` that is the original model) is one line naming it, exit 2, before
anything runs or is written. ``--from FILE`` takes the model, ``muscles`` and
``sampling.hold_dofs`` of an experiment file (``polynomials_aah.yaml``: AAH's 29 fitted
muscles over its 18 fitted DOFs).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["MARKER", "add_parser", "run", "write_table_folder"]

MARKER = "paths.json"


def add_parser(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Add the ``paths`` subcommand through the CLI's ``add(name, help=...)``."""
    paths = add(
        "paths", help="find (check) or repair muscle-path discontinuities of an .osim model"
    )
    action = paths.add_subparsers(dest="paths_action", required=True)
    check = action.add_parser(
        "check", help="scan every muscle's length for jumps, moment-arm steps, wrap switching"
    )
    repair = action.add_parser(
        "repair", help="write a repaired copy of the model beside it, and the diff tables"
    )
    for parser in (check, repair):
        parser.add_argument(
            "model",
            nargs="?",
            default=None,
            help="an .osim file, or a bundled one such as RightArmAndHand.osim (default: "
            "the model of --from)",
        )
        parser.add_argument(
            "--from",
            dest="from_file",
            metavar="FILE",
            default=None,
            help="take the model, muscles and sampling.hold_dofs of an experiment file "
            "(e.g. polynomials_aah.yaml)",
        )
        parser.add_argument(
            "--muscle",
            action="append",
            default=[],
            metavar="NAME",
            help="a muscle to check (repeatable; default: every path actuator)",
        )
        parser.add_argument(
            "--hold",
            action="append",
            default=[],
            metavar="DOF",
            help="a DOF held at neutral and not scanned (repeatable)",
        )
        parser.add_argument(
            "--step-deg",
            type=float,
            default=1.0,
            metavar="DEG",
            help="spacing of the samples along a scan line, degrees (default 1; 0.05 to 10)",
        )
        parser.add_argument(
            "--base-levels",
            type=int,
            default=3,
            metavar="N",
            help="grid levels per other DOF for the base postures of the lines (default 3)",
        )
    check.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="folder to write (default results/paths_<model stem>)",
    )
    repair.add_argument(
        "--out",
        metavar="NEW.osim",
        default=None,
        help="the repaired model (default <model stem>_repaired.osim beside the model)",
    )
    repair.add_argument(
        "--tables",
        metavar="DIR",
        default=None,
        help="folder of the repair's tables (default <out stem>_repair beside --out)",
    )
    repair.add_argument(
        "--length-tolerance-mm",
        type=float,
        default=1.0,
        metavar="MM",
        help="the most a muscle's default-pose length may change (default 1 mm)",
    )
    repair.add_argument(
        "--moment-arm-tolerance-pct",
        type=float,
        default=5.0,
        metavar="PCT",
        help="the most its moment arms may change on the continuous region, in %% of max "
        "|dL/dq| per DOF (default 5)",
    )
    repair.add_argument(
        "--overwrite", action="store_true", help="replace an existing --out model file"
    )


def _bad(field: str, message: str) -> Exception:
    from experiments.core.config import ConfigError

    return ConfigError(f"{field}: {message}")


def _inputs(args: argparse.Namespace) -> tuple[str, list[str] | None, list[str]]:
    """The model, muscles and held DOFs from the arguments (and ``--from``)."""
    model, muscles, hold = args.model, list(args.muscle) or None, list(args.hold)
    if args.from_file is not None:
        from experiments.core.config import read_yaml
        from experiments.core.experiment_files import resolve_experiment

        data = read_yaml(resolve_experiment(args.from_file))
        sampling = data.get("sampling") or {}
        if "model" not in data or not isinstance(sampling, dict):
            raise _bad("--from", f"{args.from_file!r} has no model; allowed: an experiment file")
        model = model or str(data["model"])
        if muscles is None and isinstance(data.get("muscles"), list):
            muscles = [str(m) for m in data["muscles"]]
        if not hold and isinstance(sampling.get("hold_dofs"), list):
            hold = [str(h) for h in sampling["hold_dofs"]]
    if model is None:
        raise _bad("model", "missing; allowed: a model file (or --from an experiment file)")
    if args.paths_action == "repair" and not str(model).lower().endswith(".osim"):
        raise _bad(
            "model",
            f"{model!r}: repair edits OpenSim wrap objects; allowed: an .osim file "
            "(paths check also scans MuJoCo models)",
        )
    return str(model), muscles, hold


def _settings(args: argparse.Namespace) -> Any:
    from ocp.path_discontinuities import ScanSettings

    if not (math.isfinite(args.step_deg) and 0.05 <= args.step_deg <= 10):
        raise _bad("--step-deg", f"{args.step_deg!r}; allowed: 0.05 to 10 (degrees)")
    if not 1 <= args.base_levels <= 9:
        raise _bad("--base-levels", f"{args.base_levels!r}; allowed: 1 to 9")
    return ScanSettings(step=math.radians(args.step_deg), base_levels=args.base_levels)


def write_table_folder(
    final: Path, tables: dict[str, pd.DataFrame], marker: dict[str, Any], field: str = "--out"
) -> Path:
    """Write ``tables`` (Parquet and CSV each) and ``paths.json`` into ``final`` through a
    hidden sibling renamed into place; an existing ``final`` is replaced only when an
    earlier ``paths`` command wrote it.

    Parameters
    ----------
    final : the folder.
    tables : name -> table.
    marker : what ``paths.json`` records besides the toolkit and the file list.
    field : the option that named the folder (for the error message).

    Returns
    -------
    Path
        ``final``, resolved.

    Raises
    ------
    ConfigError
        ``final`` exists and is not an earlier ``paths`` folder (nothing is written).
    """
    from experiments.core.export_folder import write_folder

    def write(partial: Path) -> list[str]:
        files = []
        for name, table in tables.items():
            table.to_parquet(partial / f"{name}.parquet", index=False)
            table.to_csv(partial / f"{name}.csv", index=False)
            files += [f"{name}.parquet", f"{name}.csv"]
        return files

    return write_folder(final.resolve(), write, marker, MARKER, "an earlier paths folder", field)


def _progress(quiet: bool, label: str) -> Callable[[list[str]], Any]:
    import sys

    from experiments.core.progress import Progress, track

    def wrap(names: list[str]) -> Any:
        console = None if quiet else sys.stderr
        return track(names, Progress(label, len(names), lambda _line: None, console))

    return wrap


def _check_folder(args: argparse.Namespace, model: str) -> Path:
    if args.out is not None:
        return Path(args.out)
    return Path("results") / f"paths_{Path(model).stem}"


def _marker(check: Any, settings: Any) -> dict[str, Any]:
    from dataclasses import asdict

    model = check.model
    path = getattr(model, "path", None)
    return {
        "command": "paths",
        "model": str(path if path is not None else model.name),
        "sha256": getattr(model, "sha256", None),
        "opensim_version": getattr(model, "opensim_version", None),
        "mujoco_version": None if path is not None else _mujoco_version(),
        "muscles": check.muscles,
        "dofs": check.dofs,
        "settings": asdict(settings),
    }


def _mujoco_version() -> str:
    import mujoco

    return str(mujoco.__version__)


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _print_check(check: Any) -> None:
    summary = check.summary()
    for row in summary.itertuples():
        if row.discontinuities:
            print(
                f"{row.muscle}: {_count(row.discontinuities, 'discontinuity', 'discontinuities')}"
                f" ({_count(row.length_jumps, 'length jump', 'length jumps')}, biggest "
                f"{row.biggest_jump_mm:.3g} mm; "
                f"{_count(row.moment_arm_steps, 'moment-arm step', 'moment-arm steps')}) across "
                f"{row.across.replace('+', ', ')}; wrap objects: "
                f"{row.wrap_objects.replace('+', ', ') or 'none'}"
            )
    flagged = int((summary.discontinuities > 0).sum())
    print(f"{flagged} of {len(summary)} muscles have discontinuities")


def run(args: argparse.Namespace) -> int:
    """Carry out ``experiments paths ACTION``; return the exit status (0).

    Raises
    ------
    ConfigError, InputError
        A bad argument (before anything is scanned or written).
    """
    from ocp.opensim import is_osim, load_osim

    model, muscles, hold = _inputs(args)
    settings = _settings(args)
    progress = _progress(args.quiet, f"paths {args.paths_action}")
    if args.paths_action == "check":
        folder = _check_folder(args, model)
        if folder.exists() and not folder.is_dir():
            raise _bad("--out", f"{folder} is a file; allowed: a folder")
        if is_osim(model):
            from ocp.opensim.paths import check_paths

            loaded = load_osim(model, hold, muscles)  # ModelError: file, muscle, DOF names
            check = check_paths(loaded, loaded.muscle_names, hold, settings, progress)
        else:  # a MuJoCo model: its wrapping tendons
            from ocp.tendon_paths import check_tendon_paths

            check = check_tendon_paths(model, muscles, hold, settings, progress)
        written = write_table_folder(
            folder,
            {"discontinuities": check.table(), "summary": check.summary()},
            _marker(check, settings),
        )
        _print_check(check)
        print(f"tables: {written}")
        return 0
    from ocp.opensim.model import resolve_osim
    from ocp.opensim.path_repair import RepairTolerances, repair_paths, repaired_name

    loaded = load_osim(model, hold, muscles)  # ModelError: file, muscle or DOF names

    if not (math.isfinite(args.length_tolerance_mm) and 0 < args.length_tolerance_mm <= 100):
        raise _bad("--length-tolerance-mm", f"{args.length_tolerance_mm!r}; allowed: (0, 100]")
    if not (
        math.isfinite(args.moment_arm_tolerance_pct) and 0 < args.moment_arm_tolerance_pct < 100
    ):
        raise _bad(
            "--moment-arm-tolerance-pct", f"{args.moment_arm_tolerance_pct!r}; allowed: (0, 100)"
        )
    tolerances = RepairTolerances(
        length=1e-3 * args.length_tolerance_mm, moment_arm=args.moment_arm_tolerance_pct / 100
    )
    source = resolve_osim(model)
    if args.out is not None:
        out = Path(args.out)
    elif Path(model).parent == Path(".") and not Path(model).is_file():  # a bundled name
        out = Path(f"{source.stem}_repaired.osim")
    else:
        out = repaired_name(source)
    tables = Path(args.tables) if args.tables else out.with_name(f"{out.stem}_repair")
    if tables.exists() and not tables.is_dir():
        raise _bad("--tables", f"{tables} is a file; allowed: a folder")
    if out.suffix.lower() != ".osim":
        raise _bad("--out", f"{str(out)!r}; allowed: a file name ending in .osim")
    if out.resolve() == source.resolve():
        raise _bad("--out", f"{str(out)!r} is the original model; allowed: a new file")
    if out.exists() and not args.overwrite:
        raise _bad("--out", f"{str(out)!r} exists; allowed: a new file (or --overwrite)")
    if not out.resolve().parent.is_dir():
        raise _bad("--out", f"the folder {str(out.resolve().parent)!r} does not exist")
    result = repair_paths(
        loaded.path,
        out,
        loaded.muscle_names,
        hold,
        settings,
        tolerances,
        overwrite=args.overwrite,
        progress=progress,
    )
    after = result.after.table() if result.after is not None else result.before.table().iloc[:0]
    frames = {
        "repair_diff": result.diff(),
        "repair_muscles": result.muscle_table(),
        "repair_candidates": result.candidates(),
        "discontinuities_before": result.before.table(),
        "discontinuities_after": after,
    }
    if result.default_lengths is not None:
        frames["default_lengths"] = result.default_lengths
    marker = {
        **_marker(result.before, settings),
        "repaired_model": str(result.output) if result.output else None,
        "tolerances": {"length_m": tolerances.length, "moment_arm": tolerances.moment_arm},
        "counts": result.counts(),
    }
    written = write_table_folder(tables, frames, marker, "--tables")
    for row in result.muscle_table().itertuples():
        if row.status == "repaired":
            print(
                f"{row.muscle}: repaired ({row.edits}); default-pose length "
                f"{row.default_length_change_mm:+.3g} mm, moment arms "
                f"{row.worst_moment_arm_change_pct:.3g}%"
            )
        elif row.status == "left":
            print(f"{row.muscle}: left unchanged: {row.reason}")
    counts = result.counts()
    print(f"repaired {counts['repaired']}, left {counts['left']}, untouched {counts['untouched']}")
    print(f"model: {result.output}" if result.output else "model: none written (nothing repaired)")
    print(f"tables: {written}")
    return 0
