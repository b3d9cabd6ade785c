"""Locate the packaged ``inputs/`` folder and render its Jinja templates strictly.

A missing value fails at render time (``StrictUndefined``); nothing here touches files other than
reading templates.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import jinja2

from lmpflow.resources import inputs_dir


def lmp_quote(value: Any) -> str:
    """Quote a path or word for a LAMMPS command line (handles spaces and quotes)."""
    text = str(value)
    if ('"""' in text or "\n" in text or "\r" in text or not text.isascii()
            or text.startswith('"') or text.endswith('"')):  # """"x""": LAMMPS misreads it
        raise ValueError(f"cannot quote {text!r} for LAMMPS: a line break would end the "
                         "command, and LAMMPS refuses non-ASCII bytes and triple quotes")
    if text and not any(c in text for c in " \t'\"#$&"):
        return text
    return f'"""{text}"""' if '"' in text else f'"{text}"'


def number(value: float) -> str:
    """Full-precision float for a deck (repr round-trips exactly)."""
    return repr(float(value))


@cache
def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(inputs_dir() / "templates")),
        undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
        trim_blocks=True, lstrip_blocks=True, autoescape=False,
    )
    env.filters["q"] = lmp_quote
    env.filters["num"] = number
    return env


def render(template: str, /, **context: Any) -> str:
    """Render ``inputs/templates/<template>`` with ``context``; undefined names raise."""
    return environment().get_template(template).render(**context)
