"""Run one experiment file into one result folder, atomically; rebuild a folder's report.

The folder is built as a hidden temporary sibling (``.<name>.partial-<pid>``) and renamed
to ``<out>/<name>/`` only after the run succeeded; a failed run removes it, so no
half-written result folder is ever left behind. Each folder holds ``config.yaml``,
``manifest.json``, every table as Parquet and CSV, figures as PNG, ``report.md``, a
self-contained ``report.html`` (figures embedded) and ``log.txt``.

A kind writes through a ``RunContext``; its ``report()`` reads the tables back from a
``SavedTables`` when ``rebuild_report`` redraws a folder. Loading an experiment file is in
``experiments.core.experiment_files``; the folder mechanics (atomic writes, safe names, the swap
into place, provenance) are in ``experiments.core.result_folder``.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import logging
import os
import platform
import shutil
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from experiments.core.config import ConfigError, ExperimentConfig, read_yaml, validate
from experiments.core.context import RunContext, SavedTables
from experiments.core.experiment_files import check_config, load_config, resolve_experiment
from experiments.core.kinds import kind_module
from experiments.core.logs import log_file
from experiments.core.result_folder import (
    FIXED_FILES,
    TOOLKIT,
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
    listed_files,
    result_folder_error,
)
from experiments.reporting.glossary import glossary_markdown
from experiments.reporting.html import markdown_to_html
from experiments.sweep.executor import use_dask_address

T = TypeVar("T")
_LOG = logging.getLogger(__name__)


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
        with _removed_on_failure(partial, final):
            with use_dask_address(dask_address), log_file(partial / "log.txt"):
                ctx = _run_into(partial, path, config, module, quiet)
            _swap_into_place(partial, final, overwrite)
    except BaseException:
        _remove_empty(created)
        raise
    for action in ctx.on_success:
        action()
    for text in ctx.summary_parts:
        print(text)
    return final


@contextlib.contextmanager
def _removed_on_failure(partial: Path, final: Path) -> Iterator[None]:
    """Remove the hidden ``partial`` folder when the block fails; an ``OSError`` of a full
    disk or a refused permission is reported naming the result folder ``final``, never
    ``partial`` (``result_folder_error``)."""
    try:
        yield
    except OSError as exc:
        shutil.rmtree(partial, ignore_errors=True)
        unwritable = result_folder_error(exc, partial, final)
        if unwritable is None:
            raise
        raise unwritable from None
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise


def _run_into(
    partial: Path, path: Path, config: ExperimentConfig, module: Any, quiet: bool
) -> RunContext:
    """Run ``module`` on ``config`` writing every file of the result folder into ``partial``."""
    started = dt.datetime.now(dt.timezone.utc)
    t0 = time.perf_counter()
    ctx = RunContext(partial, config, np.random.default_rng(config.seed), quiet=quiet)
    _write_config(partial, config)
    module.run(config, ctx)
    manifest = {
        "toolkit": TOOLKIT,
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
        "animations": ctx.animations,
        "timing": ctx.timing,
        **ctx.records,
    }
    # every file of the folder: what --overwrite may replace (result_folder.foreign_entries)
    written = {p.name for p in partial.iterdir() if p.is_file() and not p.is_symlink()}
    manifest["files"] = sorted(written | set(FIXED_FILES))
    _write_report_files(partial, config, ctx, manifest, module)
    return ctx


def rebuild_report(
    folder: str | Path, quiet: bool = False, report_options: dict[str, Any] | None = None
) -> Path:
    """``experiments report DIR``: redraw the figures and rewrite ``report.md`` and
    ``report.html`` of a result folder from its saved config and tables, without
    recomputing. Needs the kind's ``report(config, tables, ctx)``.

    ``report_options`` (``experiments render DIR``) replaces fields of the saved config
    that change only the report, such as ``{"render": {...}}``; the folder's
    ``config.yaml`` is rewritten with them, so a later ``experiments report DIR`` draws
    the same. A kind whose config has no such field is a ``ConfigError``.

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
    if listed_files(manifest) is None:  # checked again by the swap: fail before the work
        raise ConfigError(f"{manifest_file}: not written by {TOOLKIT} (no 'toolkit' nor versions)")
    data = read_yaml(config_file)
    module = kind_module(str(data.get("kind")))
    if not hasattr(module, "report"):
        raise ConfigError(f"kind {data.get('kind')!r}: no report(config, tables, ctx) to rebuild")
    for key in report_options or {}:
        if key not in module.Config.model_fields:
            raise ConfigError(f"{key}: kind {data.get('kind')!r} has no {key!r} option")
    data = {**data, **(report_options or {})}
    config = validate(module.Config, data, str(config_file))
    skipped: list[str] = []
    table_names = _names_inside(folder, manifest.get("tables", []), ".parquet", skipped)
    old_figures = _names_inside(folder, manifest.get("figures", []), ".png", skipped)
    old_animations = _names_inside(folder, manifest.get("animations", []), "", skipped)
    tables = SavedTables(folder, table_names)
    _remove_dead_partials(folder.parent, folder.name)
    partial = folder.parent / f".{folder.name}.report-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(folder, partial, symlinks=True)  # links stay links: nothing is followed
    with _removed_on_failure(partial, folder):
        for link in [p for p in partial.rglob("*") if p.is_symlink()]:
            if not inside(folder, folder / link.relative_to(partial)):
                link.unlink()  # appending to log.txt, say, must not write through it
                skipped.append(f"{link.name}: a link leading out of the folder, left out")
        for name in old_figures:
            (partial / f"{name}.png").unlink(missing_ok=True)
        for name in old_animations:
            (partial / name).unlink(missing_ok=True)
        if report_options:
            _write_config(partial, config)
        for name in ("report.md", "report.html"):
            (partial / name).unlink(missing_ok=True)
        ctx = RunContext(partial, config, np.random.default_rng(config.seed), quiet=quiet)
        ctx.tables = list(tables.names)
        with log_file(partial / "log.txt"):
            ctx.log(f"[{config.name}] report rebuilt from saved tables")
            for line in skipped:
                ctx.log(f"[{config.name}] {line}")
            module.report(config, tables, ctx)
            listed = listed_files(manifest) or set(FIXED_FILES)
            manifest["figures"] = ctx.figures
            manifest["animations"] = ctx.animations
            manifest["tables"] = list(dict.fromkeys(ctx.tables))  # with a table report() derives
            if "timing" in manifest:  # a folder from before timing was declared keeps none
                manifest["timing"] = {**manifest["timing"], **ctx.timing}
            manifest["report_rebuilt_utc"] = dt.datetime.now(dt.timezone.utc).isoformat()
            # the files it listed, less the old figures, with the new figures and tables
            # (a file of the user's, copied along, stays unlisted: --overwrite refuses it)
            listed -= {f"{name}.png" for name in old_figures} | set(old_animations)
            listed |= {f"{name}.png" for name in ctx.figures} | set(FIXED_FILES)
            listed |= set(ctx.animations)
            for name in manifest["tables"]:
                listed |= {f for f in (f"{name}.parquet", f"{name}.csv") if (partial / f).is_file()}
            manifest["toolkit"], manifest["files"] = TOOLKIT, sorted(listed)
            _write_report_files(partial, config, ctx, manifest, module)
        _swap_into_place(partial, folder, overwrite=True, copied=True)
    if not quiet:
        for text in ctx.summary_parts:
            print(text)
    return folder


def _write_config(folder: Path, config: ExperimentConfig) -> None:
    """``config.yaml``: the validated config, every default written out."""
    (folder / "config.yaml").write_text(
        yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
    )


def _write_report_files(
    folder: Path,
    config: ExperimentConfig,
    ctx: RunContext,
    manifest: dict[str, Any],
    module: Any,
) -> None:
    """``manifest.json``, ``report.md`` and the self-contained ``report.html``, atomically;
    ``module`` is the kind's ``run`` module (its own glossary terms, ``GLOSSARY``)."""
    _write_atomic(folder / "manifest.json", lambda p: p.write_text(json.dumps(manifest, indent=2)))
    report = _report_text(config, ctx, manifest, getattr(module, "GLOSSARY", ()))
    _write_atomic(folder / "report.md", lambda p: p.write_text(report))
    embedded = [f"{f}.png" for f in ctx.figures] + ctx.animations
    page = markdown_to_html(report, folder, config.name, figures=embedded, log=ctx.log)
    _write_atomic(folder / "report.html", lambda p: p.write_text(page))


def _report_text(
    config: ExperimentConfig, ctx: RunContext, manifest: dict[str, Any], terms: Sequence[Any]
) -> str:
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
    glossary = glossary_markdown(text, terms)
    return text + ("\n" + glossary if glossary else "")
