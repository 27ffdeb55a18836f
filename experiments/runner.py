"""Run one experiment file into one result folder, atomically.

The folder is built as a hidden temporary sibling (``.<name>.partial-<pid>``) and renamed
to ``<out>/<name>/`` only after the run succeeded; a failed run removes it, so no
half-written result folder is ever left behind. Each folder holds ``config.yaml``,
``manifest.json``, every table as Parquet and CSV, figures as PNG, ``report.md``, a
self-contained ``report.html`` (figures embedded) and ``log.txt``.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import importlib.metadata
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd
import yaml

from experiments.config import (
    NAME_PATTERN,
    ConfigError,
    ExperimentConfig,
    apply_overrides,
    read_yaml,
    validate,
)
from experiments.executor import process_alive, use_dask_address
from experiments.html_report import markdown_to_html
from experiments.progress import Progress, track
from experiments.registry import kind_module

T = TypeVar("T")

BUNDLED_DIR = Path(__file__).parent
PACKAGES = (
    "inverse-motor-control",
    "numpy",
    "scipy",
    "pandas",
    "pyarrow",
    "casadi",
    "cvxpy",
    "clarabel",
    "osqp",
    "mujoco",
    "myo-sim",
    "pydantic",
    "matplotlib",
)


def bundled_experiments() -> list[Path]:
    """The experiment files shipped inside the package."""
    return sorted(BUNDLED_DIR.glob("*.yaml"))


def resolve_experiment(file: str) -> Path:
    """A path, or the name of a bundled file such as ``grasp.yaml`` (or ``grasp``)."""
    path = Path(file)
    if path.is_file():
        return path
    for candidate in (BUNDLED_DIR / file, BUNDLED_DIR / f"{file}.yaml"):
        if candidate.is_file():
            return candidate
    names = ", ".join(p.name for p in bundled_experiments())
    raise ConfigError(
        f"{file}: no such file and no bundled experiment of that name; bundled: {names}"
    )


def load_config(path: Path, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read an experiment file, apply ``--set`` overrides, validate against its kind.

    Raises
    ------
    ConfigError
        One line naming the file and field: malformed YAML, an unknown kind or field, a
        value out of range, or ``solver_options`` the configured QP solver does not accept.
    """
    data = apply_overrides(read_yaml(path), overrides or [])
    if "kind" not in data:
        raise ConfigError(f"{path}: missing field 'kind'")
    module = kind_module(str(data["kind"]))
    config = validate(module.Config, data, str(path))
    _check_solver_options(config, str(path))
    return config


def _check_solver_options(config: ExperimentConfig, source: str) -> None:
    """Reject ``solver_options`` the QP solver does not accept, before anything runs.

    ``solvers.qp.solve_qp`` hands the options to CVXPY, which raises a TypeError deep in the
    first solve for an unknown setting. The check is made here, at the runner level (the
    solver module belongs to the solver layer), by solving a one-variable QP with the same
    solver and options: the solver itself says what it accepts.
    """
    options = getattr(config, "solver_options", None)
    solver = getattr(config, "solver", None)
    if not options:
        return
    import cvxpy as cp

    from solvers.qp import QP_SOLVERS

    if solver not in QP_SOLVERS:
        return
    x = cp.Variable(1)
    probe = cp.Problem(cp.Minimize(cp.sum_squares(x - 1)), [x >= 0])
    try:
        with _silenced_output(), warnings.catch_warnings():  # OSQP prints on the C stderr
            warnings.simplefilter("ignore")  # an inaccurate probe solve is no option error
            probe.solve(solver=QP_SOLVERS[solver], warm_start=True, **dict(options))
    except Exception as exc:  # noqa: BLE001 - whatever the solver raises: the options are bad
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        reason = reason if len(reason) > 3 else type(exc).__name__
        raise ConfigError(
            f"{source}: field 'solver_options': {dict(options)} rejected by {solver} ({reason})"
        ) from None


@contextlib.contextmanager
def _silenced_output() -> Iterator[None]:
    """Send the process's stdout and stderr file descriptors to /dev/null (C libraries
    write there directly, past ``sys.stdout``)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def _write_atomic(path: Path, write) -> None:
    """``write(tmp)`` then rename to ``path``; a failed write (disk full, no permission)
    leaves no file and raises one ``OSError`` line naming the file."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise OSError(exc.errno, f"cannot write {path.name} in {path.parent}: {reason}") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def _git_revision() -> str:
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
        if rev.returncode != 0:
            return "unknown (not a git checkout)"
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return rev.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown (git not available)"


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@dataclass
class RunContext:
    """What an experiment kind writes through: tables, figures, report text and stages."""

    folder: Path
    config: ExperimentConfig
    rng: np.random.Generator
    quiet: bool = False
    stages: dict[str, float] = field(default_factory=dict)
    tables: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    report_parts: list[str] = field(default_factory=list)
    summary_parts: list[str] = field(default_factory=list)
    records: dict[str, Any] = field(default_factory=dict)

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time a stage; its wall seconds go to the manifest."""
        self.log(f"[{self.config.name}] {name} ...")
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.stages[name] = self.stages.get(name, 0.0) + time.perf_counter() - t0

    def log(self, message: str) -> None:
        """A progress line on the console (unless quiet) and in ``log.txt`` of the folder."""
        self._log_file(message)
        if not self.quiet:
            print(message, flush=True)

    def _log_file(self, message: str) -> None:
        stamp = dt.datetime.now(dt.timezone.utc).strftime("%H:%M:%S")
        with open(self.folder / "log.txt", "a") as log_file:
            log_file.write(f"{stamp} {message}\n")

    @contextlib.contextmanager
    def progress_bar(self, label: str, total: int | None) -> Iterator[Progress]:
        """A progress bar with ETA for ``total`` units; call ``.advance()`` per finished unit."""
        bar = self._bar(label, total)
        try:
            yield bar
        finally:
            bar.close()

    def progress(self, items: Iterable[T], label: str, total: int | None = None) -> Iterator[T]:
        """Iterate ``items`` under a progress bar (``total`` defaults to ``len(items)``)."""
        if total is None and hasattr(items, "__len__"):
            total = len(items)  # type: ignore[arg-type]
        return track(items, self._bar(label, total))

    def _bar(self, label: str, total: int | None) -> Progress:
        return Progress(label, total, self._log_file, console=None if self.quiet else sys.stderr)

    def write_table(self, name: str, table: pd.DataFrame, csv: bool = True) -> None:
        """Write a tidy table as ``<name>.parquet`` and ``<name>.csv``, each atomically
        (``csv=False`` for tables of millions of rows: Parquet only)."""
        _check_file_name(name, "table")
        table = table.reset_index(drop=True)
        _write_atomic(self.folder / f"{name}.parquet", lambda p: table.to_parquet(p, index=False))
        if csv:
            _write_atomic(self.folder / f"{name}.csv", lambda p: table.to_csv(p, index=False))
        self.tables.append(name)

    def add_figure(self, name: str, figure: Any) -> None:
        """Save a matplotlib figure as ``<name>.png`` and close it."""
        import matplotlib.pyplot as plt

        _check_file_name(name, "figure")
        _write_atomic(
            self.folder / f"{name}.png", lambda p: figure.savefig(p, dpi=110, format="png")
        )
        plt.close(figure)
        self.figures.append(name)

    def report(self, markdown: str) -> None:
        """Append a markdown section to ``report.md``."""
        self.report_parts.append(markdown.strip())

    def summary(self, text: str) -> None:
        """Text printed on the console at the end of the run (and kept in the report)."""
        self.summary_parts.append(text.rstrip())

    def record(self, key: str, value: Any) -> None:
        """A JSON-serialisable fact about the run kept in ``manifest.json`` (e.g. a sweep's
        executor, chunk counts and scheduling overhead)."""
        self.records[key] = value


def _check_file_name(name: str, what: str) -> None:
    """A table or figure name is one plain file name inside the result folder."""
    if not re.fullmatch(NAME_PATTERN, name):
        raise ValueError(f"{what} name {name!r}: not one plain file name inside the folder")


def run_experiment(
    file: str,
    out: str | Path = "results",
    quiet: bool = False,
    overrides: list[str] | None = None,
    resume: bool = False,
    dask_address: str | None = None,
) -> Path:
    """Validate, run and write one experiment; return its result folder.

    ``resume`` (``--resume``) reuses the finished, intact chunks of a killed sweep; it is
    allowed for kinds with a ``resume`` field only. ``dask_address`` (``--dask-address``;
    else the environment variable ``IMC_DASK_ADDRESS``) is the Dask scheduler a sweep with
    ``executor.kind: dask`` connects to; it is never read from a YAML file.

    Nothing is created in ``out`` before the configuration is valid, and a run that fails
    removes every folder it created (``out`` itself included when the run made it and it is
    empty). An existing ``out/<name>`` is replaced only when it is a result folder.

    Raises
    ------
    ConfigError
        Invalid configuration, an unusable ``--out``, or an ``out/<name>`` in the way that is
        not a result folder.
    """
    path = resolve_experiment(file)
    overrides = list(overrides or [])
    config = load_config(path, overrides)
    module = kind_module(config.kind)
    if resume:
        if "resume" not in type(config).model_fields:
            raise ConfigError(f"--resume: kind {config.kind!r} has no chunked sweep to resume")
        config = load_config(path, [*overrides, "resume=true"])
    if dask_address is not None:
        executor = getattr(config, "executor", None)
        if getattr(executor, "kind", None) != "dask":
            raise ConfigError(
                "--dask-address: only used by a sweep with executor.kind 'dask' "
                "(add --set executor.kind=dask)"
            )
    name = _safe_name(config.name)
    out = Path(out)
    final = out / name
    _check_replaceable(final)
    created = _make_folders(out)
    try:
        if not os.access(out, os.W_OK):
            raise ConfigError(f"--out: {out} is not writable")
        _remove_dead_partials(out, name)
        partial = out / f".{name}.partial-{os.getpid()}"
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir()
        try:
            with use_dask_address(dask_address):
                ctx = _run_into(partial, path, config, module, quiet)
            _swap_into_place(partial, final)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise
    except BaseException:
        _remove_empty(created)
        raise
    for text in ctx.summary_parts:
        print(text)
    return final


def _run_into(
    partial: Path, path: Path, config: ExperimentConfig, module: Any, quiet: bool
) -> RunContext:
    """Run ``module`` on ``config`` writing every file of the result folder into ``partial``."""
    started = dt.datetime.now(dt.timezone.utc)
    t0 = time.perf_counter()
    ctx = RunContext(partial, config, np.random.default_rng(config.seed), quiet=quiet)
    (partial / "config.yaml").write_text(
        yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
    )
    module.run(config, ctx)
    manifest = {
        "experiment": config.name,
        "kind": config.kind,
        "source_file": str(path.resolve()),
        "seed": config.seed,
        "git_revision": _git_revision(),
        "versions": _versions(),
        "platform": platform.platform(),
        "started_utc": started.isoformat(),
        "finished_utc": dt.datetime.now(dt.timezone.utc).isoformat(),
        "wall_seconds": time.perf_counter() - t0,
        "stage_seconds": ctx.stages,
        "tables": ctx.tables,
        "figures": ctx.figures,
        **ctx.records,
    }
    _write_report_files(partial, config, ctx, manifest)
    return ctx


def _safe_name(name: str) -> str:
    """``name`` when it is one path component that is neither ``.`` nor ``..`` (the config
    schema checks the same; this guards every caller of the runner)."""
    if (
        not re.fullmatch(NAME_PATTERN, name)
        or Path(name).name != name
        or name in (".", "..")
        or os.sep in name
        or (os.altsep and os.altsep in name)
    ):
        raise ConfigError(f"field 'name': {name!r} is not one safe folder name")
    return name


def _is_result_folder(folder: Path) -> bool:
    """A real directory (not a link) holding ``manifest.json`` and ``config.yaml``."""
    return (
        folder.is_dir()
        and not folder.is_symlink()
        and (folder / "manifest.json").is_file()
        and (folder / "config.yaml").is_file()
    )


def _check_replaceable(final: Path) -> None:
    """Refuse, before anything runs, to replace an ``out/<name>`` that is not a result folder
    (a file, a link, or a folder of the user's own)."""
    if (final.exists() or final.is_symlink()) and not _is_result_folder(final):
        raise ConfigError(
            f"field 'name': {final} exists and is not a result folder; it is never replaced "
            "(choose another name or --out)"
        )


def _make_folders(out: Path) -> list[Path]:
    """Create ``out`` and its missing parents; return those created, deepest first."""
    missing = []
    folder = out.absolute()
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty(missing)
        raise ConfigError(f"--out: cannot create {out} ({exc.strerror})") from None
    if not out.is_dir():
        raise ConfigError(f"--out: {out} is not a folder")
    return missing


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders a failed run created, deepest first, each only while empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def rebuild_report(folder: str | Path, quiet: bool = False) -> Path:
    """``experiments report DIR``: redraw the figures and rewrite ``report.md`` and
    ``report.html`` of a result folder from its saved config and tables, without
    recomputing. Needs the kind's ``report(config, tables, ctx)``.

    Only files inside ``DIR`` are read, written, removed or embedded: a ``manifest.json``
    that names a table or figure elsewhere (an absolute path, ``..``, a link leading out)
    has those names skipped with a log line, and links leading out of ``DIR`` are left out
    of the rebuilt folder (logged), never followed.

    Raises
    ------
    ConfigError
        ``DIR`` is not a result folder, its manifest is not valid JSON, or its kind has no
        ``report``.
    """
    folder = Path(folder).resolve()
    manifest_file, config_file = folder / "manifest.json", folder / "config.yaml"
    if not manifest_file.is_file() or not config_file.is_file():
        raise ConfigError(f"{folder}: not a result folder (needs manifest.json and config.yaml)")
    try:
        manifest = json.loads(manifest_file.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{manifest_file}: not valid JSON ({exc.msg})") from None
    if not isinstance(manifest, dict):
        raise ConfigError(f"{manifest_file}: expected a JSON object")
    data = read_yaml(config_file)
    module = kind_module(str(data.get("kind")))
    if not hasattr(module, "report"):
        raise ConfigError(f"kind {data.get('kind')!r}: no report(config, tables, ctx) to rebuild")
    config = validate(module.Config, data, str(config_file))
    skipped: list[str] = []
    table_names = _names_inside(folder, manifest.get("tables", []), ".parquet", skipped)
    old_figures = _names_inside(folder, manifest.get("figures", []), ".png", skipped)
    tables = SavedTables(folder, table_names)
    _remove_dead_partials(folder.parent, folder.name)
    partial = folder.parent / f".{folder.name}.report-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(folder, partial, symlinks=True)  # links stay links: nothing is followed
    try:
        for link in [p for p in partial.rglob("*") if p.is_symlink()]:
            if not inside(folder, folder / link.relative_to(partial)):
                link.unlink()  # appending to log.txt, say, must not write through it
                skipped.append(f"{link.name}: a link leading out of the folder, left out")
        for name in old_figures:
            (partial / f"{name}.png").unlink(missing_ok=True)
        for name in ("report.md", "report.html"):
            (partial / name).unlink(missing_ok=True)
        ctx = RunContext(partial, config, np.random.default_rng(config.seed), quiet=quiet)
        ctx.tables = list(tables.names)
        ctx.log(f"[{config.name}] report rebuilt from saved tables")
        for line in skipped:
            ctx.log(f"[{config.name}] {line}")
        module.report(config, tables, ctx)
        manifest["figures"] = ctx.figures
        manifest["report_rebuilt_utc"] = dt.datetime.now(dt.timezone.utc).isoformat()
        _write_report_files(partial, config, ctx, manifest)
        _swap_into_place(partial, folder)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    if not quiet:
        for text in ctx.summary_parts:
            print(text)
    return folder


def inside(folder: Path, path: Path) -> bool:
    """Whether ``path``, with every link resolved, lies inside ``folder`` (resolved)."""
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a link loop
        return False


def _names_inside(folder: Path, names: Any, suffix: str, skipped: list[str]) -> list[str]:
    """The manifest ``names`` whose ``<name><suffix>`` is a file directly inside ``folder``;
    each other name is described in ``skipped``."""
    if not isinstance(names, list):
        skipped.append(f"manifest.json: {suffix} list is not a list; ignored")
        return []
    keep = []
    for name in names:
        plain = isinstance(name, str) and Path(name).name == name and name not in ("", ".", "..")
        if plain and inside(folder, folder / f"{name}{suffix}"):
            keep.append(name)
        else:
            skipped.append(f"manifest.json names {name!r}: outside the folder, not touched")
    return keep


@dataclass
class SavedTables:
    """The tables of a result folder by name, read from Parquet on first use."""

    folder: Path
    names: list[str]
    _cache: dict[str, pd.DataFrame] = field(default_factory=dict, repr=False)

    def __getitem__(self, name: str) -> pd.DataFrame:
        if name not in self.names:
            raise ConfigError(f"{self.folder}: no table {name!r}; saved: {', '.join(self.names)}")
        if name not in self._cache:
            self._cache[name] = pd.read_parquet(self.folder / f"{name}.parquet")
        return self._cache[name]

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def get(self, name: str) -> pd.DataFrame | None:
        return self[name] if name in self.names else None


def _write_report_files(
    folder: Path, config: ExperimentConfig, ctx: RunContext, manifest: dict[str, Any]
) -> None:
    """``manifest.json``, ``report.md`` and the self-contained ``report.html``, atomically."""
    _write_atomic(folder / "manifest.json", lambda p: p.write_text(json.dumps(manifest, indent=2)))
    report = _report_text(config, ctx, manifest)
    _write_atomic(folder / "report.md", lambda p: p.write_text(report))
    page = markdown_to_html(
        report, folder, config.name, figures=[f"{f}.png" for f in ctx.figures], log=ctx.log
    )
    _write_atomic(folder / "report.html", lambda p: p.write_text(page))


def _swap_into_place(partial: Path, final: Path) -> None:
    """Rename the finished folder ``partial`` (made by this process) to ``final``, replacing
    an older result folder there (two renames). Anything else at ``final`` (a file, a link, a
    folder without ``manifest.json`` and ``config.yaml``) is never moved or deleted."""
    if final.exists() or final.is_symlink():
        if not _is_result_folder(final):
            raise ConfigError(
                f"field 'name': {final} exists and is not a result folder; it is never replaced"
            )
        stale = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, stale)
        try:
            os.replace(partial, final)
        except OSError:
            os.replace(stale, final)  # put the old result back
            raise
        shutil.rmtree(stale, ignore_errors=True)
    else:
        os.replace(partial, final)


def _remove_dead_partials(out: Path, name: str) -> None:
    """Remove this runner's own leftovers of ``name`` whose process is gone: the
    ``.<name>.partial-<pid>`` folders of killed runs, ``.<name>.report-<pid>`` of killed
    report rebuilds and ``.<name>.old-<pid>`` of a swap killed between its renames (when no
    ``<name>`` exists, that one is the result and is put back). Only folders whose whole
    name matches, never through a link."""
    pattern = re.compile(rf"\.{re.escape(name)}\.(partial|report|old)-([0-9]+)")
    for folder in out.iterdir():
        match = pattern.fullmatch(folder.name)
        if not match or folder.is_symlink() or not folder.is_dir():
            continue
        if process_alive(int(match.group(2))):
            continue
        if match.group(1) == "old" and not (out / name).exists():
            os.replace(folder, out / name)
            continue
        shutil.rmtree(folder, ignore_errors=True)


def _report_text(config: ExperimentConfig, ctx: RunContext, manifest: dict[str, Any]) -> str:
    lines = [f"# {config.name}", ""]
    if config.description:
        lines += [config.description.strip(), ""]
    lines += [
        f"Kind `{config.kind}`, seed {config.seed}, git `{manifest['git_revision']}`, "
        f"{manifest['wall_seconds']:.1f} s wall.",
        "",
    ]
    if ctx.summary_parts:
        lines += ["## Summary", "", "```", *ctx.summary_parts, "```", ""]
    lines += [*ctx.report_parts, ""]
    if ctx.figures:
        lines += ["## Figures", ""] + [f"![{f}]({f}.png)" for f in ctx.figures] + [""]
    lines += ["## Tables", ""] + [f"- `{t}` (`{t}.parquet`, `{t}.csv`)" for t in ctx.tables]
    return "\n".join(lines) + "\n"
