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
import shutil
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd
import yaml

from experiments.config import ConfigError, ExperimentConfig, apply_overrides, read_yaml, validate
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
    """Read an experiment file, apply ``--set`` overrides, validate against its kind."""
    data = apply_overrides(read_yaml(path), overrides or [])
    if "kind" not in data:
        raise ConfigError(f"{path}: missing field 'kind'")
    module = kind_module(str(data["kind"]))
    return validate(module.Config, data, str(path))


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
        table = table.reset_index(drop=True)
        _write_atomic(self.folder / f"{name}.parquet", lambda p: table.to_parquet(p, index=False))
        if csv:
            _write_atomic(self.folder / f"{name}.csv", lambda p: table.to_csv(p, index=False))
        self.tables.append(name)

    def add_figure(self, name: str, figure: Any) -> None:
        """Save a matplotlib figure as ``<name>.png`` and close it."""
        import matplotlib.pyplot as plt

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


def run_experiment(
    file: str,
    out: str | Path = "results",
    quiet: bool = False,
    overrides: list[str] | None = None,
    resume: bool = False,
) -> Path:
    """Validate, run and write one experiment; return its result folder.

    ``resume`` (``--resume``) reuses the finished, intact chunks of a killed sweep; it is
    allowed for kinds with a ``resume`` field only.
    """
    path = resolve_experiment(file)
    overrides = list(overrides or [])
    config = load_config(path, overrides)
    module = kind_module(config.kind)
    if resume:
        if "resume" not in type(config).model_fields:
            raise ConfigError(f"--resume: kind {config.kind!r} has no chunked sweep to resume")
        config = load_config(path, [*overrides, "resume=true"])
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out: cannot create {out} ({exc.strerror})") from None
    if not os.access(out, os.W_OK):
        raise ConfigError(f"--out: {out} is not writable")
    _remove_dead_partials(out, config.name)
    partial = out / f".{config.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir()
    started = dt.datetime.now(dt.timezone.utc)
    t0 = time.perf_counter()
    ctx = RunContext(partial, config, np.random.default_rng(config.seed), quiet=quiet)
    try:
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
        _swap_into_place(partial, out / config.name)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    for text in ctx.summary_parts:
        print(text)
    return out / config.name


def rebuild_report(folder: str | Path, quiet: bool = False) -> Path:
    """``experiments report DIR``: redraw the figures and rewrite ``report.md`` and
    ``report.html`` of a result folder from its saved config and tables, without
    recomputing. Needs the kind's ``report(config, tables, ctx)``."""
    folder = Path(folder)
    manifest_file, config_file = folder / "manifest.json", folder / "config.yaml"
    if not manifest_file.is_file() or not config_file.is_file():
        raise ConfigError(f"{folder}: not a result folder (needs manifest.json and config.yaml)")
    try:
        manifest = json.loads(manifest_file.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{manifest_file}: not valid JSON ({exc.msg})") from None
    data = read_yaml(config_file)
    module = kind_module(str(data.get("kind")))
    if not hasattr(module, "report"):
        raise ConfigError(f"kind {data.get('kind')!r}: no report(config, tables, ctx) to rebuild")
    config = validate(module.Config, data, str(config_file))
    tables = SavedTables(folder, manifest.get("tables", []))
    partial = folder.parent / f".{folder.name}.report-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(folder, partial)
    try:
        for name in manifest.get("figures", []):
            (partial / f"{name}.png").unlink(missing_ok=True)
        for name in ("report.md", "report.html"):
            (partial / name).unlink(missing_ok=True)
        ctx = RunContext(partial, config, np.random.default_rng(config.seed), quiet=quiet)
        ctx.tables = list(tables.names)
        ctx.log(f"[{config.name}] report rebuilt from saved tables")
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
    page = markdown_to_html(report, folder, config.name)
    _write_atomic(folder / "report.html", lambda p: p.write_text(page))


def _swap_into_place(partial: Path, final: Path) -> None:
    """Rename a finished folder to ``final``, replacing an older one (two renames)."""
    if final.exists():
        stale = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, stale)
        os.replace(partial, final)
        shutil.rmtree(stale, ignore_errors=True)
    else:
        os.replace(partial, final)


def _remove_dead_partials(out: Path, name: str) -> None:
    """Remove ``.<name>.partial-<pid>`` folders of runs that were killed (their process is
    gone), so an interrupted run leaves nothing behind once the next run starts."""
    for folder in out.glob(f".{name}.partial-*"):
        pid = folder.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _process_alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
