"""A Jupyter notebook as a Markdown page with its stored outputs, for the documentation site.

No dependency beyond the standard library: markdown cells as they are, code cells as Python
blocks, then each stored output (stream text and plain results as text blocks, HTML results
such as pandas tables as they are, PNG and SVG figures as image files beside the page, an
error's name and message). Nothing is executed: the page shows what the committed ``.ipynb``
holds. ``docs/hooks.py`` puts every notebook a page links on the site this way.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path
from typing import Any

ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _text(value: Any) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def _fenced(text: str, lang: str = "") -> str:
    text = text.rstrip("\n")
    fence = "```"
    while fence in text:
        fence += "`"
    return f"{fence}{lang}\n{text}\n{fence}"


def render(nb: dict[str, Any], stem: str) -> tuple[str, dict[str, bytes]]:
    """The page's Markdown and its images (file name -> bytes, names ``STEM-K.png``)."""
    parts: list[str] = []
    images: dict[str, bytes] = {}
    lang = (nb.get("metadata", {}).get("kernelspec", {}).get("language") or "python")
    for cell in nb.get("cells", []):
        source = _text(cell.get("source", ""))
        if cell.get("cell_type") == "markdown":
            parts.append(source.strip())
            continue
        if cell.get("cell_type") != "code" or not source.strip():
            continue
        parts.append(_fenced(source, lang))
        for out in cell.get("outputs", []):
            kind = out.get("output_type")
            if kind == "stream":
                parts.append(_fenced(ANSI.sub("", _text(out.get("text", ""))), "text"))
            elif kind in ("execute_result", "display_data"):
                data = out.get("data", {})
                if "image/png" in data:
                    name = f"{stem}-{len(images) + 1}.png"
                    images[name] = base64.b64decode(_text(data["image/png"]))
                    parts.append(f"![output {len(images)}]({name})")
                elif "image/svg+xml" in data:
                    name = f"{stem}-{len(images) + 1}.svg"
                    images[name] = _text(data["image/svg+xml"]).encode()
                    parts.append(f"![output {len(images)}]({name})")
                elif "text/html" in data:
                    parts.append('<div class="nb-output">\n'
                                 f"{_text(data['text/html']).strip()}\n</div>")
                elif "text/plain" in data:
                    parts.append(_fenced(_text(data["text/plain"]), "text"))
            elif kind == "error":
                parts.append(_fenced(f"{out.get('ename', 'Error')}: {out.get('evalue', '')}",
                                     "text"))
    return "\n\n".join(p for p in parts if p) + "\n", images


def render_file(path: Path) -> tuple[str, dict[str, bytes]]:
    """:func:`render` of a ``.ipynb`` file; a note on top says where it comes from."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    text, images = render(nb, path.stem)
    pair = path.with_suffix(".py")
    note = (f"*The notebook `notebooks/{path.name}`"
            + (f", paired with `notebooks/{pair.name}`" if pair.exists() else "")
            + ", with the outputs it was committed with.*\n\n")
    return note + text, images
