"""``report.md`` as a self-contained ``report.html``: figures embedded as base64 PNG.

A deliberately small converter for the markdown the experiment kinds write: headings,
paragraphs, bullet lists, fenced code blocks, pipe tables and image links.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Callable, Collection
from pathlib import Path

_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)]+)\)")


def _inline(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)


def _image(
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
        return f"<p>[image not embedded: {html.escape(target)}]</p>"
    if not path.is_file():
        return f"<p>[missing figure {html.escape(target)}]</p>"
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"></figure>'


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
        The report text.
    folder
        The result folder; an image is embedded only when it lies inside it.
    title
        The page title.
    figures
        File names (``<name>.png``) of the figures the run wrote into ``folder``: only these
        are embedded (default: none; ``None`` allows any file inside ``folder``). Every
        other image link becomes plain text and is reported through ``log``.
    log
        Called with one line per image left out.

    Returns
    -------
    str
        The self-contained HTML page.
    """
    out: list[str] = []
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            block = []
            i += 1
            while i < len(lines) and not lines[i].startswith("```"):
                block.append(lines[i])
                i += 1
            out.append("<pre>" + html.escape("\n".join(block)) + "</pre>")
        elif line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")), 6)
            out.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
                if not all(set(c) <= set("-: ") for c in cells):
                    tag = "th" if not rows else "td"
                    rows.append("".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells))
                i += 1
            out.append("<table>" + "".join(f"<tr>{r}</tr>" for r in rows) + "</table>")
            continue
        elif line.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            out.append("<ul>" + "".join(items) + "</ul>")
            continue
        elif _IMAGE.fullmatch(line.strip()):
            match = _IMAGE.fullmatch(line.strip())
            out.append(_image(folder, match.group(1), match.group(2), figures, log))
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
        i += 1
    style = (
        "body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em}"
        "pre{background:#f4f4f4;padding:.8em;overflow-x:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.2em .5em}"
        "img{max-width:100%}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>\n" + "\n".join(out) + "\n</body></html>\n"
    )
