"""Append committed result sections (markdown files) to BENCHMARKS.md, each once.

    .venv/bin/python analysis/sections.py --append BENCHMARKS.md FILE.md ...

Each FILE.md is written by its own script, which it names with its command (long runs:
the cross-engine check, the multi-rate window, the gas and resource measurements); `make
bench` gathers them so that BENCHMARKS.md holds every measured section. A section already
in the target (same first line) is replaced, not repeated, up to the next heading of its level
or a subheading it does not have (another script's, which stays). Links relative to a
section's own folder (``![front](front.png)``) are rewritten relative to the target's folder.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s#]+)(#[^)\s]*)?\)")


def relink(section: str, source: Path, target: Path) -> str:
    """``section`` (read from ``source``) with each relative link to a file that exists beside
    ``source`` rewritten relative to ``target``'s folder; other links are left as they are."""
    def fix(m: re.Match[str]) -> str:
        href = m.group(2)
        here = source.parent / href
        if "://" in href or href.startswith("/") or not here.exists():
            return m.group(0)
        rel = os.path.relpath(here, target.parent).replace(os.sep, "/")
        return f"{m.group(1)}{rel}{m.group(3) or ''})"
    return LINK.sub(fix, section)


def merge(text: str, section: str) -> str:
    """``text`` with ``section`` appended, or in place of the section with its heading."""
    head = section.splitlines()[0]
    lines = text.splitlines(keepends=True)
    starts = [i for i, ln in enumerate(lines) if ln.rstrip("\n") == head]
    if not starts:
        return text.rstrip("\n") + "\n\n" + section.rstrip("\n") + "\n"
    i = starts[0]
    level = len(head) - len(head.lstrip("#"))
    own = {ln for ln in section.splitlines() if ln.startswith("#")}
    # the old section ends at the next heading of its level or above, or at a subheading the
    # new one lacks (appended there by another script)
    j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("#") and (
        len(lines[k]) - len(lines[k].lstrip("#")) <= level or
        lines[k].rstrip("\n") not in own)), len(lines))
    return "".join(lines[:i]) + section.rstrip("\n") + "\n\n" + "".join(lines[j:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--append", type=Path, required=True, help="the target (BENCHMARKS.md)")
    ap.add_argument("sections", type=Path, nargs="+")
    args = ap.parse_args()
    text = args.append.read_text()
    for s in args.sections:
        text = merge(text, relink(s.read_text(), s, args.append))
    args.append.write_text(text.rstrip("\n") + "\n")


if __name__ == "__main__":
    main()
