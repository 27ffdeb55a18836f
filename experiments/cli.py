"""The ``experiments`` command: ``list``, ``run FILE [--out DIR] [--set key=value]
[--resume] [--quiet]``, ``validate FILE``, ``schema KIND``, ``report DIR`` (rebuild a
report from saved tables) and ``compare DIR1 DIR2`` (exit 1 when they differ).

Bad input exits with status 2 and one line on stderr (``--debug`` shows the traceback);
Ctrl-C (SIGINT) exits with status 130 and one line.
"""

from __future__ import annotations

import argparse
import functools
import importlib.metadata
import sys
import traceback
from pathlib import Path

from experiments import cache_command
from experiments.compare import TIMING, compare_folders
from experiments.config import ConfigError, describe
from experiments.experiment_files import bundled_experiments, load_config, resolve_experiment
from experiments.logs import configure_console
from experiments.registry import kind_module
from experiments.runner import rebuild_report, run_experiment
from ocp.model import ModelError
from solvers.result import SolveError

USER_ERRORS = (ConfigError, ModelError, SolveError, ValueError, OSError)
INTERRUPTED = (
    "interrupted: no result folder written; finished sweep chunks are kept (run again "
    "with --resume to reuse them)"
)


def _repeatable(parser: argparse.ArgumentParser, flag: str, metavar: str, help: str) -> None:
    """An option that may be given several times; its values are collected in a list."""
    parser.add_argument(
        flag, action="append", default=[], metavar=metavar, help=f"{help} (repeatable)"
    )


def _version() -> str:
    """The installed distribution's version (the source tree's when not installed)."""
    try:
        return importlib.metadata.version("inverse-motor-control")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="experiments", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")
    # the same two flags after the subcommand; SUPPRESS keeps a flag given before it
    anywhere = argparse.ArgumentParser(add_help=False)
    anywhere.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    anywhere.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", required=True)
    add = functools.partial(sub.add_parser, parents=[anywhere])
    add("list", help="list the bundled experiment files")
    run = add("run", help="run an experiment file")
    run.add_argument("file", help="a path, or the name of a bundled file such as grasp.yaml")
    run.add_argument("--out", default="results", help="parent folder of result folders")
    run.add_argument(
        "--resume",
        action="store_true",
        help="reuse the finished, intact chunks of an interrupted sweep",
    )
    run.add_argument(
        "--keep-chunks",
        action="store_true",
        help="keep the finished sweep chunks in the cache (default: removed once the result "
        "folder is written)",
    )
    run.add_argument(
        "--dask-address",
        metavar="URL",
        default=None,
        help="Dask scheduler for executor.kind dask, e.g. tcp://host:8786 (else "
        "$IMC_DASK_ADDRESS, else a local cluster); never read from a YAML file, because "
        "this process unpickles what the scheduler sends: give only one you trust",
    )
    check = add("validate", help="check an experiment file without running it")
    check.add_argument("file")
    for command in (run, check):
        _repeatable(
            command, "--set", "PATH=VALUE", "override a field, e.g. --set ocp.solver=fatrop"
        )
    compare = add("compare", help="diff two result folders table by table")
    compare.add_argument("first")
    compare.add_argument("second")
    _repeatable(
        compare,
        "--ignore",
        "PATTERN",
        "leave a table (TABLE) or a column (TABLE.COLUMN) out; fnmatch patterns, e.g. "
        "'*.solve_seconds'",
    )
    compare.add_argument(
        "--ignore-timing",
        action="store_true",
        help="leave out the wall-time tables and columns (experiments.compare.TIMING)",
    )
    schema = add("schema", help="print the documented fields of an experiment kind")
    schema.add_argument("kind")
    report = add("report", help="rebuild a result folder's report from its tables")
    report.add_argument("folder")
    cache_command.add_parser(add)
    args = parser.parse_args(argv)
    configure_console(quiet=args.quiet, debug=args.debug)
    try:
        if args.command == "cache":
            return cache_command.run(args)
        if args.command == "list":
            for path in bundled_experiments():
                try:
                    config = load_config(path)
                except USER_ERRORS as exc:
                    print(f"{path.name:24s} (invalid: {str(exc).splitlines()[0]})")
                    continue
                first = config.description.strip().splitlines()[0] if config.description else ""
                print(f"{path.name:24s} {config.kind:16s} {first}")
            return 0
        if args.command == "validate":
            config = load_config(resolve_experiment(args.file), args.set)
            print(f"{args.file}: valid {config.kind} experiment {config.name!r}")
            return 0
        if args.command == "compare":
            ignore = [*args.ignore, *(TIMING if args.ignore_timing else ())]
            result = compare_folders(Path(args.first), Path(args.second), ignore)
            print(result.tables.drop(columns="ignored_columns").to_string(index=False))
            if len(result.columns):
                print("\ndiffering columns:")
                print(result.columns.to_string(index=False))
            return 0 if result.identical else 1
        if args.command == "schema":
            print("\n".join(describe(kind_module(args.kind).Config)))
            return 0
        if args.command == "report":
            folder = rebuild_report(args.folder, quiet=args.quiet)
            print(f"report: {folder / 'report.html'}")
            return 0
        folder = run_experiment(
            args.file,
            args.out,
            quiet=args.quiet,
            overrides=args.set,
            resume=args.resume,
            dask_address=args.dask_address,
            keep_chunks=args.keep_chunks,
        )
        print(f"results: {folder}")
        return 0
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc()
        print(INTERRUPTED, file=sys.stderr)
        return 130
    except USER_ERRORS as exc:
        if args.debug:
            traceback.print_exc()
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
