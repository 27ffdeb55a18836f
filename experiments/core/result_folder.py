"""The result folder on disk: atomic writes, safe names, swapping into place, dead
partials, and the provenance of a run (package versions, git revision).

A folder is built as a hidden temporary sibling (``.<name>.partial-<pid>``, or
``.<name>.report-<pid>`` for a report rebuild) and swapped into place only when complete
(``_swap_into_place``); only a folder this toolkit wrote is ever replaced
(``_check_replaceable``): a real directory whose ``manifest.json`` parses, names this
toolkit and lists every file in the folder (``foreign_entries``; anything else there is
the user's and the folder is refused, never deleted), and the leftovers of killed runs are
removed (``_remove_dead_partials``). Every file is written by a temporary file and
``os.replace`` (``_write_atomic``); table, figure and folder names are one plain file name
(``_check_file_name``, ``_safe_name``), and nothing outside the folder is read or touched
(``inside``, ``_names_inside``). ``_git_revision`` and ``_versions`` go to
``manifest.json``.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

from experiments.core.config import NAME_PATTERN, ConfigError
from experiments.sweep.processes import process_alive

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
    root = Path(__file__).resolve().parents[2]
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


#: the name a manifest (``"toolkit"``) and an export's ``export.json`` give their writer
TOOLKIT = "inverse-motor-control"
#: the files of every result folder besides its tables and figures
FIXED_FILES = ("config.yaml", "manifest.json", "report.md", "report.html", "log.txt")


def _read_marker(file: Path) -> dict[str, Any] | None:
    """The JSON object in ``file`` (a manifest, an ``export.json``), None when it is missing,
    not a regular file, not JSON or not an object."""
    if file.is_symlink() or not file.is_file():
        return None
    try:
        data = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def listed_files(manifest: dict[str, Any]) -> set[str] | None:
    """The file names a result folder's manifest says this toolkit wrote there, or None
    when the manifest does not name this toolkit.

    A manifest written since the ``files`` list exists names ``"toolkit":
    "inverse-motor-control"`` and lists every file. An older one names the toolkit only in
    its ``versions``; its files are derived: ``FIXED_FILES``, ``<table>.parquet`` and
    ``<table>.csv`` of each table, ``<figure>.png`` of each figure, and for the
    ``polynomials`` kind the ``polynomials_<mode>.json`` it wrote beside them.
    """
    versions = manifest.get("versions")
    if manifest.get("toolkit") == TOOLKIT and isinstance(manifest.get("files"), list):
        return {f for f in manifest["files"] if isinstance(f, str)}
    if manifest.get("toolkit") is not None or not isinstance(versions, dict):
        return None
    if TOOLKIT not in versions:
        return None
    tables, figures = manifest.get("tables", []), manifest.get("figures", [])
    if not isinstance(tables, list) or not isinstance(figures, list):
        return None
    names = set(FIXED_FILES)
    for table in (t for t in tables if isinstance(t, str)):
        names |= {f"{table}.parquet", f"{table}.csv"}
    names |= {f"{f}.png" for f in figures if isinstance(f, str)}
    if manifest.get("kind") == "polynomials":
        names |= {f"polynomials_{mode}.json" for mode in ("exact", "constrained", "unconstrained")}
    return names


def foreign_entries(folder: Path, marker: str = "manifest.json") -> list[str] | None:
    """What in ``folder`` this toolkit did not write: the entries its ``marker`` file
    (``manifest.json`` of a result folder, ``export.json`` of an export) does not list, and
    any link or subfolder (but an export folder inside, itself all listed). None when
    ``folder`` is no real directory or its marker does not parse or name this toolkit."""
    if folder.is_symlink() or not folder.is_dir():
        return None
    data = _read_marker(folder / marker)
    if data is None:
        return None
    if marker == "manifest.json":
        if not (folder / "config.yaml").is_file():
            return None
        listed = listed_files(data)
    else:
        listed = export_files(data)
    if listed is None:
        return None
    foreign = []
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.is_symlink():
            foreign.append(entry.name)
        elif entry.is_dir():
            if marker != "manifest.json" or foreign_entries(entry, "export.json") != []:
                foreign.append(f"{entry.name}/")
        elif entry.name not in listed or not entry.is_file():
            foreign.append(entry.name)
    return foreign


def export_files(data: dict[str, Any]) -> set[str] | None:
    """The files an ``export.json`` lists (itself included), None when it is not one this
    toolkit wrote: ``"toolkit": "inverse-motor-control"`` with a ``files`` list, or (an
    export written before that key) ``"format": "opensim"`` with ``source`` and ``files``."""
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    ours = data.get("toolkit") == TOOLKIT
    legacy = "toolkit" not in data and data.get("format") == "opensim" and "source" in data
    return {*files, "export.json"} if ours or legacy else None


def _is_result_folder(folder: Path) -> bool:
    """A real directory (not a link) with a ``config.yaml`` and a ``manifest.json`` that
    parses and names this toolkit (``foreign_entries`` is not None)."""
    return foreign_entries(folder) is not None


def _check_replaceable(final: Path, overwrite: bool = False, copied: bool = False) -> None:
    """Refuse, before anything runs, to replace an ``out/<name>`` that is not a result folder
    (a file, a link, or a folder of the user's own), a result folder without ``overwrite``
    (``--overwrite``), or one that holds anything its manifest does not list (the user's
    files: never deleted). ``copied``: the replacement holds a copy of everything in
    ``final`` (a report rebuild), so only the result folder itself is checked."""
    if not (final.exists() or final.is_symlink()):
        return
    foreign = foreign_entries(final)
    if foreign is None:
        raise ConfigError(
            f"field 'name': {final} exists and is not a result folder (it needs a "
            f"config.yaml and a manifest.json that names {TOOLKIT}); it is never replaced "
            "(choose another name or --out)"
        )
    if not overwrite:
        raise ConfigError(
            f"{final} exists (an earlier result folder); give --overwrite to replace it, or "
            "another --out or --set name=..."
        )
    if foreign and not copied:
        more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        raise ConfigError(
            f"--overwrite: {final} holds {foreign[0]!r}{more}, which its manifest.json does "
            "not list (not written by this toolkit); the folder is not replaced: move that "
            "away, or choose another name or --out"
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


def _swap_into_place(
    partial: Path, final: Path, overwrite: bool = False, copied: bool = False
) -> None:
    """Rename the finished folder ``partial`` (made by this process) to ``final``, replacing
    an older result folder there (two renames) only with ``overwrite``. Anything else at
    ``final`` (a file, a link, a folder that is not a result folder or holds files its
    manifest does not list) is never moved or deleted; ``copied``: ``partial`` holds a copy
    of all of ``final`` (``_check_replaceable``)."""
    if final.exists() or final.is_symlink():
        _check_replaceable(final, overwrite, copied)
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
