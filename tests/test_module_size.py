"""One concept per module: no module of the package or of its plugin grows past ~500 lines
unless its docstring (or, for C++, its header comment) says why.

The reason is a sentence containing "over 500 lines" in the module's docstring, so that a
reader meets it before the code; a long module without one fails here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import lmpflow

PACKAGE = Path(lmpflow.__file__).parent
LIMIT = 500
REASON = "over 500 lines"


def _too_long(paths: list[Path], reason_of, root: Path = PACKAGE.parent) -> list[str]:
    out = []
    for p in paths:
        text = p.read_text()
        n = text.count("\n")
        if n > LIMIT and REASON not in " ".join((reason_of(text) or "").lower().split()):
            out.append(f"{p.relative_to(root)}: {n} lines, no reason in its docstring")
    return out


def _cpp_header(text: str) -> str:
    """The leading comment block of a C++ file (``//`` lines or one ``/* */``), after its
    include guard."""
    lines = []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith(("#ifndef", "#define")) and not lines:  # an include guard first
            continue
        if s.startswith("//") or s.startswith("/*") or s.startswith("*") or not s:
            lines.append(s)
        else:
            break
    return " ".join(lines)


def test_python_modules_stay_short_or_say_why() -> None:
    bad = _too_long(sorted(PACKAGE.rglob("*.py")), lambda t: ast.get_docstring(ast.parse(t)))
    assert not bad, "\n".join(bad)


def test_plugin_sources_stay_short_or_say_why() -> None:
    sources = sorted((PACKAGE / "simulate" / "plugin").glob("*.[ch]*"))
    assert sources, "no plugin sources found"
    bad = _too_long(sources, _cpp_header)
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("doc,ok", [
    ('"""A module.\n\nOver 500 lines because it holds one grammar."""\n', True),
    ('"""A module, short on reasons."""\n', False),
])
def test_the_rule_itself(tmp_path: Path, doc: str, ok: bool) -> None:
    p = tmp_path / "m.py"
    p.write_text(doc + "x = 1\n" * (LIMIT + 1))
    bad = _too_long([p], lambda t: ast.get_docstring(ast.parse(t)), root=tmp_path)
    assert (not bad) == ok
