"""``experiments cache info`` and ``experiments cache clear [--kind KIND ...]``.

The toolkit is imported only when the command runs, so adding the parser costs nothing.

``info`` prints the cache folder (``ocp.native.cache.cache_root``), then one line per kind
(``ocp.native.cache.CACHE_KINDS``) with its entry count and size, and the total. ``clear``
removes every kind, or those named by ``--kind``, and prints one line per kind removed, and
one line per folder kept because a running run holds it (its sweep's chunks). An
unknown kind is bad input: ``ValueError`` (the CLI's exit 2 with one line naming the allowed
kinds), raised before anything is removed. Anything else in the cache folder (a user's
``My-Stuff``) is no kind: listed by ``info``, left in place by ``clear``. A file where the
cache folder goes is bad input (exit 2), for both.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ocp.native.cache import CacheUsage

__all__ = ["add_parser", "format_bytes", "info_lines", "run"]


def format_bytes(size: int) -> str:
    """``1536`` -> ``'1.5 KB'`` (powers of 1024; bytes below 1 KB as ``'512 B'``)."""
    value = float(size)
    for unit in ("B", "KB", "MB", "GB"):
        if value < 1024 or unit == "GB":
            return f"{int(value)} B" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def add_parser(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Add the ``cache`` subcommand through the CLI's ``add(name, help=...)``."""
    cache = add("cache", help="show or clear the on-disk cache (location, size per kind)")
    action = cache.add_subparsers(dest="cache_action", required=True)
    action.add_parser("info", help="location, entry count and size per kind")
    clear = action.add_parser("clear", help="remove the cache, or only some kinds of it")
    clear.add_argument(
        "--kind",
        action="append",
        default=[],
        metavar="KIND",
        help="a kind to remove (repeatable; default: all; the kinds: experiments cache info)",
    )


def info_lines(usage: list[CacheUsage]) -> list[str]:
    """The lines of ``experiments cache info`` for ``usage`` (``cache_usage()``)."""
    from experiments.core.kinds import kind_names
    from ocp.native.cache import CACHE_KINDS, cache_root

    experiment_kinds = set(kind_names())  # a new sweep kind's chunk folder needs no entry
    lines = [f"cache: {cache_root()}", f"{'kind':16s} {'entries':>8s} {'size':>10s}  holds"]
    for item in usage:
        holds = CACHE_KINDS.get(item.kind) or (
            f"sweep chunks of the experiment kind {item.kind}"
            if item.kind in experiment_kinds
            else "not a documented kind"
        )
        lines.append(f"{item.kind:16s} {item.entries:8d} {format_bytes(item.bytes):>10s}  {holds}")
    total_entries = sum(u.entries for u in usage)
    total = format_bytes(sum(u.bytes for u in usage))
    lines.append(f"{'total':16s} {total_entries:8d} {total:>10s}")
    return lines


def run(args: argparse.Namespace) -> int:
    """Carry out ``experiments cache ACTION``; return the exit status (0).

    Raises
    ------
    ValueError
        An unknown ``--kind`` (nothing is removed then).
    ConfigError
        The cache folder is a file (nothing is measured or removed).
    """
    from experiments.core.config import ConfigError
    from ocp.native.cache import (  # lazily: ocp is a heavy import
        cache_root,
        cache_usage,
        clear_cache,
        stray_entries,
    )

    root = cache_root()
    if root.exists() and not root.is_dir():  # every kind would be "0 entries", "removed"
        raise ConfigError(
            f"cache: {root} is not a folder; remove that file, or set XDG_CACHE_HOME to "
            "another folder"
        )
    if args.cache_action == "info":
        print("\n".join(info_lines(cache_usage())))
        for path in stray_entries():
            print(f"not a cache kind: {path} (left in place by cache clear)")
        return 0
    for item in clear_cache(args.kind or None):
        size = format_bytes(item.bytes)
        entries = "1 entry" if item.entries == 1 else f"{item.entries} entries"
        print(f"removed {item.kind}: {entries}, {size} ({item.path})")
        for folder, pid in item.kept:
            holder = f"pid {pid}" if pid else "a live process"
            print(f"kept {item.kind}: {folder} (in use by the running run, {holder})")
    if not args.kind:
        for path in stray_entries():
            print(f"left {path}: not a cache kind")
    return 0
