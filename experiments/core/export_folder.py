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

__all__ = ["MARKER", "check_replaceable", "swap_into_place", "write_export_folder"]

MARKER = "export.json"


def check_replaceable(final: Path) -> None:
    """Raise a ``ConfigError`` (``--out``) when ``final`` exists and is not an earlier export."""
    if final.exists() or final.is_symlink():
        foreign = foreign_entries(final, MARKER)
        if foreign is None:
            raise ConfigError(
                f"--out: {final} exists and is not an earlier export (no {MARKER} of this "
                "toolkit listing its files); not replaced"
            )
        if foreign:
            raise ConfigError(
                f"--out: {final} holds {foreign[0]!r}, which its {MARKER} does not list (not "
                "written by an export); not replaced: move it away or choose another --out"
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


def write_export_folder(
    final: Path,
    source: Path,
    write: Callable[[Path], list[str]],
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write an export folder at ``final`` through a hidden sibling renamed into place.

    Parameters
    ----------
    final
        The folder to create or replace (``check_replaceable`` first).
    source
        The result folder exported (recorded in the marker).
    write
        Writes the files into the folder it is given; returns their names.
    extra
        More fields of the marker ``export.json``.

    Returns
    -------
    Path
        ``final``.

    Raises
    ------
    ConfigError
        ``final`` is not replaceable, or changed while the files were written.
    """
    check_replaceable(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir()
    try:
        written = write(partial)
        marker = {"toolkit": TOOLKIT, "source": str(source), "format": "opensim"}
        (partial / MARKER).write_text(
            json.dumps({**marker, **(extra or {}), "files": written}, indent=1)
        )
        if final.exists() and foreign_entries(final, MARKER) != []:  # changed meanwhile
            raise ConfigError(f"--out: {final} changed during the export; not replaced")
        swap_into_place(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return final
