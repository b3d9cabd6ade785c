"""Check that what an earlier README said is still said somewhere in the documentation.

The README was cut to a first page in December 2026 and the rest moved to ``docs/guide/``.
This takes the README of a revision (default: the last one before the move), splits it into
its code spans and its numbers (the facts most easily lost: ``material.kn``, ``2.38×``,
``1e-5``, ``0.0009 ± 0.0019``), and prints those that appear neither in today's README nor in
any page of ``docs/guide/`` (the generated reference included, whose group tables name
``kn`` under ``[material]``). Exit 1 if any is missing.

Usage: ``python docs/check_moved.py [REVISION]``.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "2757261"
"""The last commit with the long README."""


def facts(text: str) -> list[str]:
    """Code spans and numbers of a Markdown text, each once, in order."""
    text = re.sub(r"^```.*?^```", lambda m: "\n".join(
        f"`{line.strip()}`" for line in m.group(0).splitlines()[1:-1] if line.strip()),
        text, flags=re.S | re.M)
    spans = re.findall(r"`([^`\n]+)`", text)
    prose = re.sub(r"`[^`\n]+`", " ", text)
    numbers = re.findall(r"(?<![\w.])\d[\d,.]*(?:e[-+]?\d+)?(?:\s?(?:×|%|ns|s|min|h|MB|GB))?",
                         prose)
    out: list[str] = []
    for f in spans + [n.rstrip(".,") for n in numbers]:
        if f and f not in out:
            out.append(f)
    return out


def corpus() -> str:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs" / "guide").rglob("*.md")),
             *sorted((ROOT / "docs" / "guide").rglob("*.toml"))]
    text = "\n".join(p.read_text() for p in pages)
    # the config reference writes `kn` under `[material]`: count `material.kn` as said
    sys.path.insert(0, str(ROOT / "docs"))
    import gen_reference

    text += " ".join(key for key, _ in gen_reference.scene_fields())
    return re.sub(r"\s+", " ", text.replace("\\|", "|"))


def main(argv: list[str]) -> int:
    rev = argv[0] if argv else BEFORE
    old = subprocess.run(["git", "show", f"{rev}:README.md"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    now = corpus()
    missing = [f for f in facts(old) if re.sub(r"\s+", " ", f) not in now]
    for f in missing:
        print(f"missing: {f}")
    print(f"{len(facts(old)) - len(missing)} of {len(facts(old))} facts of README.md at {rev} "
          "are in the README or docs/guide")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
