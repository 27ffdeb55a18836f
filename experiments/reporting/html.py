"""``report.md`` as a self-contained ``report.html``: Markdown rendered by markdown-it-py
(CommonMark with pipe tables), figures (PNG) and animations (WebP) embedded as base64.

Raw HTML in the Markdown is not passed through (a description cannot inject markup), and an
image is embedded only when it is a figure the run wrote inside its own folder. Each table
sits in a box that scrolls sideways when the table is wider than the page.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Any

from markdown_it import MarkdownIt

__all__ = ["markdown_to_html"]

_STYLE = (
    "body{font-family:system-ui,sans-serif;max-width:72em;margin:2em auto;padding:0 1em;"
    "line-height:1.45;color:#222}"
    "h1,h2,h3{line-height:1.2}h2{border-bottom:1px solid #ddd;padding-bottom:.2em}"
    "pre{background:#f4f4f4;padding:.8em;overflow-x:auto}"
    "code{background:#f4f4f4;padding:0 .2em}pre code{padding:0}"
    ".table{overflow-x:auto;max-width:100%;margin:.8em 0}"
    "table{border-collapse:collapse;font-size:.9em;font-variant-numeric:tabular-nums}"
    "td,th{border:1px solid #ccc;padding:.25em .55em;vertical-align:top}"
    "th{background:#f0f0f0;text-align:left}tbody tr:nth-child(even){background:#fafafa}"
    "img{max-width:100%}figure{margin:1em 0}"
)


#: the media type of an embedded image by its suffix (figures are PNG, animations WebP)
IMAGE_TYPES = {".png": "image/png", ".webp": "image/webp", ".gif": "image/gif"}


def _image_html(
    folder: Path, alt: str, name: str, figures: Collection[str] | None, log: Callable[[str], None]
) -> str:
    """The figure ``name`` embedded as base64 when it is one of ``figures`` (the PNG files
    this run wrote) and lies inside ``folder`` with every link resolved; anything else (an
    absolute path, ``../``, a link leading out, a file the run did not write) is left as
    plain text, not read, and logged."""
    target = name.strip().removeprefix("<").removesuffix(">").strip()
    path = folder / target
    written = figures is None or target in figures
    try:
        contained = path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a link loop
        contained = False
    if not (written and contained):
        log(f"report.html: image {target!r} not embedded (not a figure this run wrote)")
        return f"<span>[image not embedded: {html.escape(target)}]</span>"
    if not path.is_file():
        return f"<span>[missing figure {html.escape(target)}]</span>"
    data = base64.b64encode(path.read_bytes()).decode()
    mime = IMAGE_TYPES.get(path.suffix.lower(), "image/png")
    return f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{data}">'


def _renderer(
    folder: Path, figures: Collection[str] | None, log: Callable[[str], None]
) -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": False}).enable("table")

    def image(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        token = tokens[idx]
        alt = self.renderInlineAsText(token.children or [], options, env)
        return _image_html(folder, alt, str(token.attrGet("src") or ""), figures, log)

    def table_open(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        return '<div class="table">' + self.renderToken(tokens, idx, options, env)

    def table_close(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        return self.renderToken(tokens, idx, options, env) + "</div>\n"

    md.add_render_rule("image", image)
    md.add_render_rule("table_open", table_open)
    md.add_render_rule("table_close", table_close)
    return md


def markdown_to_html(
    markdown: str,
    folder: Path,
    title: str,
    figures: Collection[str] | None = (),
    log: Callable[[str], None] = lambda message: None,
) -> str:
    """Convert ``markdown`` to one HTML page with images resolved against ``folder``.

    Parameters
    ----------
    markdown
        The report text (CommonMark and pipe tables; raw HTML is escaped, not passed on).
    folder
        The result folder; an image is embedded only when it lies inside it.
    title
        The page title.
    figures
        File names (``<name>.png``, ``<name>.webp``) of the figures and animations the run
        wrote into ``folder``: only these are embedded (default: none; ``None`` allows any
        file inside ``folder``). Every other image link becomes plain text and is reported
        through ``log``.
    log
        Called with one line per image left out.

    Returns
    -------
    str
        The self-contained HTML page.
    """
    body = _renderer(folder, figures, log).render(markdown)
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>\n"
        + body
        + "</body></html>\n"
    )
