"""The result folder on disk: atomic writes, safe names, swapping into place, dead
partials, and the provenance of a run (package versions, git revision).

A folder is built as a hidden temporary sibling (``.<name>.partial-<pid>``, or
``.<name>.report-<pid>`` for a report rebuild) and swapped into place only when complete
(``_swap_into_place``); only a result folder (a real directory with ``manifest.json`` and
``config.yaml``) is ever replaced (``_check_replaceable``), and the leftovers of killed
runs are removed (``_remove_dead_partials``). Every file is written by a temporary file and
``os.replace`` (``_write_atomic``); table, figure and folder names are one plain file name
(``_check_file_name``, ``_safe_name``), and nothing outside the folder is read or touched
(``inside``, ``_names_inside``). ``_git_revision`` and ``_versions`` go to
``manifest.json``.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

from experiments.config import NAME_PATTERN, ConfigError
from experiments.processes import process_alive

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


class ResultFolderError(ConfigError):
    """The result folder cannot be written (a full disk, a refused permission, a read-only
    file system): one line naming the result folder (``--out``/``name``, never the hidden
    ``.<name>.partial-<pid>`` it is built in), the file and the reason. Exit 2."""


def result_folder_error(exc: OSError, partial: Path, final: Path) -> ResultFolderError | None:
    """The ``ResultFolderError`` for an ``OSError`` raised while writing the result folder
    ``final`` in its temporary ``partial``, or None when the error is about another file.

    Parameters
    ----------
    exc
        The error; its ``filename`` says which file it is about.
    partial
        The hidden folder the result is built in.
    final
        The result folder it becomes (the one the message names).

    Returns
    -------
    ResultFolderError or None
        ``cannot write NAME in the result folder FINAL: REASON``.
    """
    if exc.filename is None:
        return None
    path = Path(os.fsdecode(exc.filename))
    try:
        relative = path.relative_to(partial)
    except ValueError:
        return None
    reason = exc.strerror or str(exc)
    if not relative.parts:
        return ResultFolderError(f"cannot write the result folder {final}: {reason}")
    name = relative.as_posix()
    match = re.fullmatch(r"\.(.+)\.tmp-[0-9]+", relative.name)
    if match:  # a temporary ".<file>.tmp-<pid>": name the file
        name = (relative.parent / match.group(1)).as_posix()
    return ResultFolderError(f"cannot write {name} in the result folder {final}: {reason}")


def read_result_table(path: Path) -> Any:
    """The ``pandas.DataFrame`` of a result folder's ``<table>.parquet``; a missing,
    truncated or corrupt file (the user's folder) is one ``ConfigError`` naming it, not an
    internal error (pyarrow raises ``ArrowInvalid``, a ``ValueError``, or an ``OSError``).

    Parameters
    ----------
    path
        The ``.parquet`` file.

    Returns
    -------
    pandas.DataFrame
        The table.
    """
    import pandas as pd

    try:
        return pd.read_parquet(path)
    except (OSError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError(f"{path}: not a readable Parquet table ({reason})") from None


def _write_atomic(path: Path, write) -> None:
    """``write(tmp)`` then rename to ``path``; a failed write (disk full, no permission)
    leaves no file and raises an ``OSError`` whose ``filename`` is ``path``."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise OSError(exc.errno, reason, str(path)) from None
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


def _check_file_name(name: str, what: str) -> None:
    """A table or figure name is one plain file name inside the result folder."""
    if not re.fullmatch(NAME_PATTERN, name):
        raise ValueError(f"{what} name {name!r}: not one plain file name inside the folder")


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


def _check_replaceable(final: Path, overwrite: bool = False) -> None:
    """Refuse, before anything runs, to replace an ``out/<name>`` that is not a result folder
    (a file, a link, or a folder of the user's own), or a result folder without
    ``overwrite`` (``--overwrite``)."""
    if not (final.exists() or final.is_symlink()):
        return
    if not _is_result_folder(final):
        raise ConfigError(
            f"field 'name': {final} exists and is not a result folder; it is never replaced "
            "(choose another name or --out)"
        )
    if not overwrite:
        raise ConfigError(
            f"{final} exists (an earlier result folder); give --overwrite to replace it, or "
            "another --out or --set name=..."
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


def _swap_into_place(partial: Path, final: Path, overwrite: bool = False) -> None:
    """Rename the finished folder ``partial`` (made by this process) to ``final``, replacing
    an older result folder there (two renames) only with ``overwrite``. Anything else at
    ``final`` (a file, a link, a folder without ``manifest.json`` and ``config.yaml``) is
    never moved or deleted."""
    if final.exists() or final.is_symlink():
        _check_replaceable(final, overwrite)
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
