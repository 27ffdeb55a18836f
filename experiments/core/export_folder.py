"""An export folder (``experiments export DIR``): written whole or not at all, and never
over a folder that an export did not write.

The files are written into a hidden sibling folder, which is renamed into place. An
existing folder is replaced only when an earlier export wrote it: its ``export.json``
parses, names this toolkit and lists every file in it
(``experiments.core.result_folder.foreign_entries``); anything else is refused, never
deleted.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from experiments.core.config import ConfigError
from experiments.core.result_folder import TOOLKIT, foreign_entries

__all__ = ["MARKER", "check_replaceable", "swap_into_place", "write_export_folder", "write_folder"]

MARKER = "export.json"


def check_replaceable(
    final: Path, marker: str = MARKER, what: str = "an earlier export", field: str = "--out"
) -> None:
    """Raise a ``ConfigError`` naming ``field`` when ``final`` exists and is not ``what``: a
    folder whose ``marker`` file names this toolkit and lists every file in it."""
    if final.exists() or final.is_symlink():
        foreign = foreign_entries(final, marker)
        if foreign is None:
            raise ConfigError(
                f"{field}: {final} exists and is not {what} (no {marker} of this toolkit "
                "listing its files); not replaced"
            )
        if foreign:
            raise ConfigError(
                f"{field}: {final} holds {foreign[0]!r}, which its {marker} does not list "
                f"(not written there by this toolkit); not replaced: move it away or choose "
                f"another {field}"
            )


def swap_into_place(partial: Path, final: Path) -> None:
    """Rename the finished folder ``partial`` to ``final``; an existing ``final`` (checked
    replaceable by the caller) is first renamed to a hidden sibling, removed afterwards."""
    if final.exists():
        stale = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, stale)
        os.replace(partial, final)
        shutil.rmtree(stale, ignore_errors=True)
    else:
        os.replace(partial, final)


def write_folder(
    final: Path,
    write: Callable[[Path], list[str]],
    marker: dict[str, Any],
    marker_name: str = MARKER,
    what: str = "an earlier export",
    field: str = "--out",
) -> Path:
    """Write a folder at ``final`` whole: ``write(partial)`` fills a hidden sibling and
    returns the names of its files, ``marker_name`` records ``marker``, this toolkit and
    those names, and the sibling is renamed into place. An existing ``final`` is replaced
    only when it is ``what`` (``check_replaceable``), before and after the writing.

    Returns
    -------
    Path
        ``final``.

    Raises
    ------
    ConfigError
        ``final`` is not replaceable, or changed while the files were written (naming
        ``field``; nothing is left behind).
    """
    check_replaceable(final, marker_name, what, field)
    final.parent.mkdir(parents=True, exist_ok=True)
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir()
    try:
        written = write(partial) + [marker_name]
        (partial / marker_name).write_text(
            json.dumps({"toolkit": TOOLKIT, **marker, "files": written}, indent=1, default=str)
        )
        if final.exists() and foreign_entries(final, marker_name) != []:  # changed meanwhile
            raise ConfigError(f"{field}: {final} changed while it was written; not replaced")
        swap_into_place(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return final


def write_export_folder(
    final: Path,
    source: Path,
    write: Callable[[Path], list[str]],
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write an export folder at ``final`` through a hidden sibling renamed into place
    (``write_folder`` with the marker ``export.json``: the source result folder, the
    format and ``extra``)."""
    marker = {"source": str(source), "format": "opensim", **(extra or {})}
    return write_folder(final, write, marker)
