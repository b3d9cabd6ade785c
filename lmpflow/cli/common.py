"""What every command of the CLI shares: the one error path (a line on stderr, an exit code),
loading a scene from CONFIG, --set and --preset, and the check of an --out path.

Exit codes: 0 ok, 1 run failed, 2 bad input (nothing written).
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import NoReturn

import click

from lmpflow.errors import ConfigError
from lmpflow.model import config

BAD_INPUT = 2
"""Exit code of a bad input: nothing was written."""


def fail(message: str, code: int = BAD_INPUT, prefix: str = "lmpflow: ") -> NoReturn:
    """End the command: ``message`` on stderr, one line after ``prefix``, and exit ``code``
    (2, a bad input, unless told)."""
    click.echo(f"{prefix}{message}", err=True)
    sys.exit(code)


@contextlib.contextmanager
def clear_errors() -> Iterator[None]:
    """A bad input or a damaged run file (:class:`ConfigError`) ends the command with one line
    naming it and exit code 2, not a traceback."""
    try:
        yield
    except ConfigError as err:
        fail(str(err))


def warn(message: str) -> None:
    """A warning on stderr, one line after ``lmpflow: warning:``."""
    click.echo(f"lmpflow: warning: {message}", err=True)


def nonempty(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    """``--out ""`` would be the current folder: refused (a click callback); so is a path the
    file system cannot hold (a component over its NAME_MAX bytes, a NUL byte), with one line
    and exit code 2 before any work."""
    from lmpflow.io.output import check_target

    if value is not None and str(value) in ("", "."):
        raise click.BadParameter(f"{str(value)!r}: a run folder must be named (not the current "
                                 "folder); allowed: a path such as runs/NAME")
    if value is not None:
        with clear_errors():
            check_target(value, "--out")
    return value


def load_scene(cfg: str, sets: tuple[str, ...], preset: str | None = None) -> config.Scene:
    """The scene of CONFIG with its --preset and --set applied, its warnings printed; a bad
    one ends the command (exit code 2)."""
    with clear_errors():
        scene = config.load(cfg, list(sets), preset)
    for w in scene.warnings():
        warn(w)
    if preset is not None:  # where the preset was not measured: what it cannot promise
        from lmpflow.model import presets

        for w in presets.caveats(preset, scene):
            warn(w)
    return scene


def brief(summary: dict) -> str:
    """A run's summary as JSON without the per-window fit details."""
    est = {k: {kk: vv for kk, vv in e.items() if kk != "details"}
           for k, e in summary.get("estimators", {}).items()}
    return json.dumps({**summary, "estimators": est}, indent=1)


PRESET_HELP = ("a preset is a named protocol, fast | balanced | accurate: the time step and "
               "stage rates picked from the accuracy bench's front (BENCHMARKS.md), applied "
               "before --set; `lmpflow info CONFIG --preset NAME` lists what it changes")

set_option = click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                          help="override a config key, e.g. material.mu=0.1 or "
                               "stages.window.strain_rate=1e-6")
preset_option = click.option("--preset", default=None, metavar="NAME", help=PRESET_HELP)
