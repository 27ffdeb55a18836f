"""``experiments render DIR``: filmstrips (and animations) of a movement_cmes result
folder's movements, drawn from its tables, and its report rebuilt with them
(docs/rendering.md). The drawing is ``experiments.reporting.render``; this module is the
command's flags and the hand-over to ``experiments.core.runner.rebuild_report``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["add_parser", "run"]


def add_parser(add: Callable[..., argparse.ArgumentParser]) -> None:
    """The ``render`` subcommand and its flags."""
    render = add(
        "render",
        "draw filmstrips (and animations) of a movement_cmes result folder's movements from "
        "its tables, and rebuild its report with them (needs OpenGL: MUJOCO_GL)",
    )
    render.add_argument("folder")
    render.add_argument("--frames", type=int, help="key frames per filmstrip (default 8)")
    render.add_argument("--size", type=int, help="pixels of each square frame (default 360)")
    render.add_argument("--colour-by", choices=["excitation", "activation"], default=None)
    render.add_argument("--video", action="store_true", help="also an animated WebP per case")
    render.add_argument("--fps", type=float, help="animation frame rate (default 25)")


def run(args: argparse.Namespace) -> int:
    """Render the folder; exit status 0 (errors propagate to the CLI's one-line handler)."""
    from experiments.core.runner import rebuild_report
    from experiments.reporting.render import check_gl

    check_gl()  # before the folder is copied: no OpenGL is one line, nothing written
    given = {"frames": args.frames, "size": args.size, "colour_by": args.colour_by}
    given |= {"video": args.video or None, "fps": args.fps}
    options = {"enabled": True, **{k: v for k, v in given.items() if v is not None}}
    folder = rebuild_report(args.folder, quiet=args.quiet, report_options={"render": options})
    print(f"report: {folder / 'report.html'}")
    return 0
