"""The ``experiments`` command: ``list``, ``run FILE [--out DIR] [--set key=value]
[--resume] [--overwrite]``, ``validate FILE``, ``schema KIND``, ``report DIR`` (rebuild a
report from saved tables), ``render DIR`` (filmstrips of a movement result, into its
report), ``compare DIR1 DIR2`` (exit 1 when they differ), ``export DIR
--format opensim [--out DIR] [--mode MODE] [--force]`` (a movement_cmes result as OpenSim
.mot/.sto files; a polynomials result on an .osim model as that model with its
well-fitted muscles on FunctionBasedPaths, and the table of which were kept and why) and
``paths check|repair MODEL`` (muscle-path discontinuities of an .osim model found, or
repaired into a new model file).

Exit status (``EXIT_CODES``): 0 success, 1 an internal error (a bug: one line, ``--debug``
shows the traceback; ``compare`` also exits 1 when the folders differ, as ``diff`` does),
2 bad input (one line naming the field, before anything runs where it can be seen
beforehand), 3 a solve that failed (unless ``on_failed_solve: count``), 130 interrupted
by Ctrl-C (SIGINT; one line). Every command imports what it needs when it runs, so
``list`` and ``--help`` answer without loading the solver stack.
"""

from __future__ import annotations

import argparse
import errno
import importlib.metadata
import os
import re
import sys
import textwrap
import traceback
from pathlib import Path

from experiments.core import cache_command, paths_command, render_command
from experiments.core.config import is_input_error
from experiments.core.logs import configure_console

__all__ = ["EXIT_CODES", "exit_code", "main"]

#: exit status of the command by outcome
EXIT_CODES = {"ok": 0, "internal error": 1, "bad input": 2, "solve failed": 3, "interrupted": 130}

DESCRIPTION = """\
Run the bundled experiments (or your own YAML files) into result folders, and inspect them.

exit status: 0 success; 1 internal error (a bug; --debug shows the traceback), or for
compare: the folders differ; 2 bad input (one line naming the field); 3 a solve failed
(set on_failed_solve: count to count failures instead); 130 interrupted by Ctrl-C.
"""

#: OSErrors that are the machine's state, not a bug: a full disk or quota, a permission
#: refused, a read-only file system. The message names the file (``OSError.filename``).
ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS})

#: the values of ``MUJOCO_GL`` that ``import mujoco`` accepts (on any platform); any other
#: makes every import of mujoco fail, which is the machine's setting, not a bug
MUJOCO_GL_VALUES = frozenset(
    {"", "disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1"}
    | {"glfw", "glx", "egl", "osmesa", "wgl", "cgl"}
)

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


def exit_code(exc: BaseException) -> int:
    """The exit status for an exception that ended a command (``EXIT_CODES``).

    A ``solvers.result.SolveError`` is a failed solve (3). Bad input (2) is one of the
    toolkit's own input errors (``experiments.core.config.is_input_error``: a ``ConfigError``,
    or an ``ocp.errors.InputError`` such as ``ModelError``, ``JointAngleError``,
    ``InputFileError``; a user's file that cannot be read is one of these, named by its
    field, and so is a result folder that cannot be written, ``ResultFolderError``), or an
    ``OSError`` of a full disk or a refused permission (``ENVIRONMENT_ERRNOS``). Anything
    else is an internal error (1), a ``ValueError`` too: a numpy broadcasting error
    mid-run is a bug, not the user's mistake. ``solvers.result`` is looked up only when it
    was imported: no solve can have failed otherwise.

    Parameters
    ----------
    exc
        The exception.

    Returns
    -------
    int
        2, 3 or 1.
    """
    solve_error = getattr(sys.modules.get("solvers.result"), "SolveError", None)
    if solve_error is not None and isinstance(exc, solve_error):
        return EXIT_CODES["solve failed"]
    if is_input_error(exc):
        return EXIT_CODES["bad input"]
    if isinstance(exc, OSError) and exc.errno in ENVIRONMENT_ERRNOS:
        return EXIT_CODES["bad input"]
    return EXIT_CODES["internal error"]


def _first_sentence(text: str) -> str:
    """The first sentence of a description, whole (lines joined): up to the first ``.``,
    ``!`` or ``?`` followed by a space and a capital letter, or the end."""
    flat = " ".join(text.split())
    return re.split(r"(?<=[.!?])\s+(?=[A-Z])", flat, maxsplit=1)[0] if flat else ""


def _list() -> int:
    """``experiments list``: each bundled file, its kind and the first sentence of its
    description, read from the YAML alone, then every experiment kind found (by listing
    their folders: no kind module is imported)."""
    from experiments.core.config import ConfigError, read_yaml
    from experiments.core.experiment_files import bundled_experiments
    from experiments.core.kinds import kind_names

    for path in bundled_experiments():
        try:
            data = read_yaml(path)
        except ConfigError as exc:
            print(f"{path.name:24s} (invalid: {str(exc).splitlines()[0]})")
            continue
        print(f"{path.name:24s} {data.get('kind', '?')}")
        sentence = _first_sentence(str(data.get("description") or ""))
        if sentence:
            print(
                textwrap.fill(
                    sentence,
                    96,
                    initial_indent="    ",
                    subsequent_indent="    ",
                    break_on_hyphens=False,
                )
            )
    print(f"kinds: {', '.join(kind_names())}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="experiments",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")
    # the same two flags after the subcommand; SUPPRESS keeps a flag given before it
    anywhere = argparse.ArgumentParser(add_help=False)
    anywhere.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks"
    )
    anywhere.add_argument(
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="no progress lines or bars",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[anywhere], help=help, description=help)

    add("list", "list the bundled experiment files")
    run = add("run", "run an experiment file into DIR/<name>/")
    run.add_argument("file", help="a path, or the name of a bundled file such as grasp.yaml")
    run.add_argument(
        "--out",
        metavar="DIR",
        default="results",
        help="parent folder of result folders (default: ./results)",
    )
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing result folder DIR/<name> (without it the run stops "
        "before it starts, exit 2)",
    )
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
    check = add(
        "validate",
        "check an experiment file (and overrides) as run would, without running it",
    )
    check.add_argument("file", help="a path, or the name of a bundled file")
    for command in (run, check):
        _repeatable(
            command, "--set", "PATH=VALUE", "override a field, e.g. --set ocp.solver=fatrop"
        )
    compare = add("compare", "diff two result folders table by table (exit 1 if they differ)")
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
        help="leave out the wall-time tables and columns (experiments.reporting.compare.TIMING)",
    )
    schema = add("schema", "print the fields of an experiment kind: type, bounds, default")
    schema.add_argument("kind")
    report = add("report", "rebuild a result folder's report from its tables")
    report.add_argument("folder")
    render_command.add_parser(add)
    cache_command.add_parser(add)
    paths_command.add_parser(add)
    export = add(
        "export",
        "write a movement_cmes result as OpenSim .mot/.sto files, or a polynomials result "
        "on an .osim model as that model with FunctionBasedPaths (and a table of which "
        "muscles were exported or kept, and why)",
    )
    export.add_argument("folder")
    export.add_argument("--format", choices=["opensim"], required=True)
    export.add_argument("--out", default=None, help="folder to write (default DIR/opensim)")
    export.add_argument(
        "--mode",
        default=None,
        help="polynomials: the fitted set to export (default exact when written)",
    )
    export.add_argument(
        "--force",
        action="store_true",
        help="polynomials: export every muscle, also those outside the tolerance",
    )
    return parser


def _command(args: argparse.Namespace) -> int:
    """Run the parsed command; return its exit status (exceptions propagate)."""
    if args.command == "cache":
        return cache_command.run(args)
    if args.command == "paths":
        return paths_command.run(args)
    if args.command == "list":
        return _list()
    if args.command == "validate":
        from experiments.core.experiment_files import load_config, resolve_experiment

        config = load_config(resolve_experiment(args.file), args.set)
        print(f"{args.file}: valid {config.kind} experiment {config.name!r}")
        return 0
    if args.command == "compare":
        from experiments.reporting.compare import (
            compare_folders,
            declared_timing,
            format_comparison,
        )

        ignore = list(args.ignore)
        if args.ignore_timing:  # each folder's own declaration (its manifest)
            ignore += [*declared_timing(Path(args.first)), *declared_timing(Path(args.second))]
        result = compare_folders(Path(args.first), Path(args.second), ignore)
        print(format_comparison(result))
        return 0 if result.identical else 1
    if args.command == "schema":
        from experiments.core.kinds import kind_config
        from experiments.core.schema import describe

        print("\n".join(describe(kind_config(args.kind))))
        return 0
    if args.command == "report":
        from experiments.core.runner import rebuild_report

        folder = rebuild_report(args.folder, quiet=args.quiet)
        print(f"report: {folder / 'report.html'}")
        return 0
    if args.command == "render":
        return render_command.run(args)
    if args.command == "export":
        return _export(args)
    from experiments.core.runner import run_experiment

    folder = run_experiment(
        args.file,
        args.out,
        quiet=args.quiet,
        overrides=args.set,
        resume=args.resume,
        dask_address=args.dask_address,
        overwrite=args.overwrite,
        keep_chunks=args.keep_chunks,
    )
    print(f"results: {folder}")
    return 0


def _export(args: argparse.Namespace) -> int:
    """``export``: by the result's kind, a polynomials result's paths or a movement_cmes
    result's storage files."""
    from experiments.core.config import ConfigError, read_yaml

    config = Path(args.folder) / "config.yaml"
    kind = read_yaml(config).get("kind") if config.is_file() else None
    if kind == "polynomials":
        from experiments.kinds.polynomials.export import export_polynomial_paths

        done = export_polynomial_paths(args.folder, args.out, args.mode, args.force)
        table = done.table
        kept = table[table.status == "kept"]
        print(
            f"exported: {done.model} ({len(table) - len(kept)} of {len(table)} muscles on "
            f"FunctionBasedPaths{'; forced' if args.force else ''})"
        )
        for row in kept.itertuples(index=False):
            print(f"kept {row.muscle}: {row.reason}")
        return 0
    if args.mode is not None or args.force:
        raise ConfigError("--mode, --force: only for a polynomials result")
    from experiments.kinds.movement_cmes.export import export_opensim

    print(f"exported: {export_opensim(args.folder, args.out)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """The ``experiments`` command line.

    Parameters
    ----------
    argv
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (``EXIT_CODES``); errors are one line on stderr.
    """
    args = _parser().parse_args(argv)
    configure_console(quiet=args.quiet, debug=args.debug)
    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    if gl not in MUJOCO_GL_VALUES:
        print(
            f"error: MUJOCO_GL={gl!r} is not an OpenGL backend MuJoCo accepts; allowed: egl, "
            "osmesa, glfw, or unset",
            file=sys.stderr,
        )
        return EXIT_CODES["bad input"]
    try:
        return _command(args)
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc()
        print(INTERRUPTED, file=sys.stderr)
        return EXIT_CODES["interrupted"]
    except Exception as exc:  # noqa: BLE001 - every failure is one line and an exit status
        if args.debug:
            traceback.print_exc()
        code = exit_code(exc)
        text = str(exc).strip()
        message = text.splitlines()[0] if text else type(exc).__name__
        if code == EXIT_CODES["internal error"]:
            message = (
                f"internal error ({type(exc).__name__}: {message}); this is a bug; --debug "
                "shows the traceback (please report it)"
            )
        print(f"error: {message}", file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
