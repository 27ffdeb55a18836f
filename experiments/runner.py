"""Run one experiment file into one result folder, atomically; rebuild a folder's report.

The folder is built as a hidden temporary sibling (``.<name>.partial-<pid>``) and renamed
to ``<out>/<name>/`` only after the run succeeded; a failed run removes it, so no
half-written result folder is ever left behind. Each folder holds ``config.yaml``,
``manifest.json``, every table as Parquet and CSV, figures as PNG, ``report.md``, a
self-contained ``report.html`` (figures embedded) and ``log.txt``.

A kind writes through a ``RunContext``; its ``report()`` reads the tables back from a
``SavedTables`` when ``rebuild_report`` redraws a folder. Loading an experiment file is in
``experiments.experiment_files``; the folder mechanics (atomic writes, safe names, the swap
into place, provenance) are in ``experiments.result_folder``.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import logging
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd
import yaml

from experiments.config import ConfigError, ExperimentConfig, read_yaml, validate
from experiments.executor import use_dask_address
from experiments.experiment_files import check_config, load_config, resolve_experiment
from experiments.glossary import glossary_markdown
from experiments.html_report import markdown_to_html
from experiments.logs import FILE_ONLY, log_file
from experiments.progress import Progress, track
from experiments.registry import kind_module
from experiments.result_folder import (
    _check_file_name,
    _check_replaceable,
    _git_revision,
    _make_folders,
    _names_inside,
    _remove_dead_partials,
    _remove_empty,
    _safe_name,
    _swap_into_place,
    _versions,
    _write_atomic,
    inside,
    read_result_table,
    result_folder_error,
)

T = TypeVar("T")
_LOG = logging.getLogger(__name__)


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
    top_parts: list[str] = field(default_factory=list)
    summary_parts: list[str] = field(default_factory=list)
    summary_markdown: list[str] = field(default_factory=list)
    records: dict[str, Any] = field(default_factory=dict)
    on_success: list[Callable[[], Any]] = field(default_factory=list)

    def after_success(self, action: Callable[[], Any]) -> None:
        """Call ``action()`` once the result folder is in place (a failed or interrupted run
        never calls it): e.g. removing the finished chunks of its sweep."""
        self.on_success.append(action)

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
        """An INFO record of this module's logger: a line in ``log.txt`` of the folder and,
        under the CLI, on the console unless ``--quiet`` (``experiments.logs``)."""
        _LOG.info(message)

    def _log_file(self, message: str) -> None:
        """A line for ``log.txt`` only (progress lines: the console shows the bar)."""
        _LOG.info(message, extra=FILE_ONLY)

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

    def report(self, markdown: str, top: bool = False) -> None:
        """Append a markdown section to ``report.md`` (``top``: to the block at the top,
        under the title, before the summary: the targets block)."""
        (self.top_parts if top else self.report_parts).append(markdown.strip())

    def summary(self, text: str, markdown: str | None = None) -> None:
        """Text printed on the console at the end of the run, kept in the report's
        summary; ``markdown`` (e.g. with real tables) replaces it there when given."""
        self.summary_parts.append(text.rstrip())
        self.summary_markdown.append((text if markdown is None else markdown).rstrip())

    def record(self, key: str, value: Any) -> None:
        """A JSON-serialisable fact about the run kept in ``manifest.json`` (e.g. a sweep's
        executor, chunk counts and scheduling overhead)."""
        self.records[key] = value


def run_experiment(
    file: str,
    out: str | Path = "results",
    quiet: bool = False,
    overrides: list[str] | None = None,
    resume: bool = False,
    dask_address: str | None = None,
    overwrite: bool = False,
    keep_chunks: bool = False,
) -> Path:
    """Validate, run and write one experiment; return its result folder.

    The config goes through the same validation pass as ``experiments validate``
    (``experiment_files.load_config``: schema, overrides, the kind's ``check()``) before
    anything is written. ``resume`` (``--resume``) reuses the finished, intact chunks of a
    killed sweep; it is allowed for kinds with a ``resume`` field only. ``keep_chunks``
    (``--keep-chunks``, or the config field) keeps the finished chunks of a sweep, which are
    otherwise removed once the result folder is in place. ``dask_address``
    (``--dask-address``; else the environment variable ``IMC_DASK_ADDRESS``) is the Dask
    scheduler a sweep with ``executor.kind: dask`` connects to; it is never read from a
    YAML file.

    Nothing is created in ``out`` before the configuration is valid, and a run that fails
    removes every folder it created (``out`` itself included when the run made it and it is
    empty). An existing ``out/<name>`` is replaced only when it is a result folder and
    ``overwrite`` (``--overwrite``) is given; otherwise the run stops before it starts (and,
    should a concurrent run have written it meanwhile, before the swap).

    Raises
    ------
    ConfigError
        Invalid configuration, an unusable ``--out``, an ``out/<name>`` in the way that is
        not a result folder, or a result folder there without ``overwrite``.
    """
    path = resolve_experiment(file)
    overrides = list(overrides or [])
    config = load_config(path, overrides, check=False)
    module = kind_module(config.kind)
    if resume:
        if "resume" not in type(config).model_fields:
            raise ConfigError(f"--resume: kind {config.kind!r} has no chunked sweep to resume")
        overrides.append("resume=true")
    if keep_chunks:
        if "keep_chunks" not in type(config).model_fields:
            raise ConfigError(f"--keep-chunks: kind {config.kind!r} has no chunked sweep")
        overrides.append("keep_chunks=true")
    if resume or keep_chunks:
        config = load_config(path, overrides, check=False)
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
    _check_replaceable(final, overwrite)
    check_config(config, path, overrides)
    created = _make_folders(out)
    try:
        if not os.access(out, os.W_OK):
            raise ConfigError(f"--out: {out} is not writable")
        _remove_dead_partials(out, name)
        partial = out / f".{name}.partial-{os.getpid()}"
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir()
        try:
            with use_dask_address(dask_address), log_file(partial / "log.txt"):
                ctx = _run_into(partial, path, config, module, quiet)
            _swap_into_place(partial, final, overwrite)
        except OSError as exc:
            shutil.rmtree(partial, ignore_errors=True)
            unwritable = result_folder_error(exc, partial, final)
            if unwritable is None:
                raise
            raise unwritable from None
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise
    except BaseException:
        _remove_empty(created)
        raise
    for action in ctx.on_success:
        action()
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
        with log_file(partial / "log.txt"):
            ctx.log(f"[{config.name}] report rebuilt from saved tables")
            for line in skipped:
                ctx.log(f"[{config.name}] {line}")
            module.report(config, tables, ctx)
            manifest["figures"] = ctx.figures
            manifest["tables"] = list(dict.fromkeys(ctx.tables))  # with a table report() derives
            manifest["report_rebuilt_utc"] = dt.datetime.now(dt.timezone.utc).isoformat()
            _write_report_files(partial, config, ctx, manifest)
        _swap_into_place(partial, folder, overwrite=True)
    except OSError as exc:  # a full disk: name the result folder, not .<name>.report-<pid>
        shutil.rmtree(partial, ignore_errors=True)
        unwritable = result_folder_error(exc, partial, folder)
        if unwritable is None:
            raise
        raise unwritable from None
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    if not quiet:
        for text in ctx.summary_parts:
            print(text)
    return folder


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
            self._cache[name] = read_result_table(self.folder / f"{name}.parquet")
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


def _report_text(config: ExperimentConfig, ctx: RunContext, manifest: dict[str, Any]) -> str:
    lines = [f"# {config.name}", ""]
    if config.description:
        lines += [config.description.strip(), ""]
    lines += [
        f"Kind `{config.kind}`, random seed {config.seed}, git `{manifest['git_revision']}`, "
        f"{manifest['wall_seconds']:.1f} s wall.",
        "",
    ]
    lines += [part + "\n" for part in ctx.top_parts]
    if ctx.summary_parts:
        lines += ["## Summary", ""]
        plain: list[str] = []  # console text without a Markdown form keeps its layout
        for text, markdown in zip(ctx.summary_parts, ctx.summary_markdown, strict=True):
            if text == markdown:
                plain.append(text)
                continue
            lines += ["```", *plain, "```", ""] if plain else []
            lines += [markdown, ""]
            plain = []
        lines += ["```", *plain, "```", ""] if plain else []
    lines += [part + "\n" for part in ctx.report_parts]
    if ctx.figures:
        lines += ["## Figures", ""] + [f"![{f}]({f}.png)" for f in ctx.figures] + [""]
    tables = list(dict.fromkeys(ctx.tables))
    lines += ["## Tables", ""] + [f"- `{t}` (`{t}.parquet`, `{t}.csv`)" for t in tables]
    text = "\n".join(lines) + "\n"
    glossary = glossary_markdown(text)
    return text + ("\n" + glossary if glossary else "")
