"""Append committed result sections (markdown files) to BENCHMARKS.md, each once.

    .venv/bin/python analysis/sections.py --append BENCHMARKS.md FILE.md ...

Each FILE.md is written by its own script, which it names with its command (long runs:
the cross-engine check, the multi-rate window, the gas and resource measurements); `make
bench` gathers them so that BENCHMARKS.md holds every measured section. A section already
in the target (same first line) is replaced, not repeated, up to the next heading of its level
or a subheading it does not have (another script's, which stays).
"""

from __future__ import annotations

import argparse
from pathlib import Path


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
        text = merge(text, s.read_text())
    args.append.write_text(text.rstrip("\n") + "\n")


if __name__ == "__main__":
    main()
