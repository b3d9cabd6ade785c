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
    return json.dumps({**{k: v for k, v in summary.items() if k != "provenance"},
                       "estimators": est}, indent=1)


SUMMARY_DIGITS = {"phi": 4, "C": 2}
"""Decimals of a value whose error is unknown, by its kind (phi_*, C_J_*)."""


def summary_text(summary: dict, run_dir: Path) -> str:
    """A run's summary as a reader wants it: the run named by its parameters, phi_J and C_J
    (value ± fit error, ± the total with the realisation noise where measured, the
    estimator, any flag and note), the state at p_z, the pressure law, then every estimator
    one a line; what ``summary --json`` prints in full is in RUN_DIR/summary.json."""
    from lmpflow.figures.format import value_error
    from lmpflow.io.folder import RunFolder

    def digits(key: str) -> int:
        return SUMMARY_DIGITS["C" if key.startswith("C_J") else "phi"]

    s = summary
    lines = [f"run {s.get('run_name') or RunFolder(run_dir).path.name}  ({run_dir})"]
    if s.get("loading_from"):
        lines.append(f"  loading branch (phi_z, phi_J on loading, C_J on loading) from the run "
                     f"it was prepared from: {s['loading_from']}")
    if s.get("unfinished"):
        lines.append(f"  UNFINISHED: {s['unfinished']}")
    for w in s.get("loading_warnings") or []:
        lines.append(f"  loading not quasi-static: {w}")
    rows: list[tuple[str, str, str]] = []
    for key in ("phi_J", "C_J"):
        flag = s.get(f"{key}_flag") or ""
        text = value_error(s.get(key), s.get(f"{key}_err"), digits(key), flag)
        total = s.get(f"{key}_err_total")
        if s.get(key) is not None and total is not None:
            text += f" (fit); ± {total:.2g} with the seed-to-seed noise"
        elif s.get(key) is not None and s.get(f"{key}_noise_note"):
            text += " (the fit's error only)"
        rows.append((key, text, s.get(f"{key}_estimator") or "–"))
        if flag and s.get(key) is not None:
            rows.append(("", f"flag: {flag}", ""))
        if s.get(f"{key}_note"):
            rows.append(("", f"note: {s[f'{key}_note']}", ""))
        if s.get(key) is not None and total is None and s.get(f"{key}_noise_note"):
            rows.append(("", f"seed noise: {s[f'{key}_noise_note']}", ""))
    rows.append(("phi_z", value_error(s.get("phi_z"), s.get("phi_z_err"), 4),
                 f"p_z = {s.get('p_z', float('nan')):g}"))
    rows.append(("E_k/E_p at p_z", value_error(s.get("ek_ep_z"), s.get("ek_ep_z_err"), 3),
                 "16-84 % half-range"))
    if s.get("lambda") is not None:
        rows.append(("lambda, gamma_p", value_error(s["lambda"], s.get("lambda_err"), 3) + ", "
                     + value_error(s.get("gamma_p"), s.get("gamma_p_err"), 3), "eq. (12.7)"))
    rows.append(("estimators", "", ""))
    for name, e in s.get("estimators", {}).items():
        shown = value_error(e.get("value"), e.get("err"), digits(name), e.get("flag"))
        flag = e.get("flag") if e.get("value") is not None else ""
        rows.append((f"  {name}", shown + (f"  flagged: {flag}" if flag else ""), ""))
    width = max(len(r[0]) for r in rows)
    lines += [(f"{a:<{width}}  {b}" + (f"  [{c}]" if c else "")).rstrip() for a, b, c in rows]
    lines.append(f"rattler rule: {s.get('rattler_rule')}; threshold {s.get('threshold'):g}; "
                 f"every field: {RunFolder(run_dir).summary} (or --json)")
    return "\n".join(lines)


PRESET_HELP = ("a preset is a named protocol, fast | balanced | accurate: the time step and "
               "stage rates picked from the accuracy bench's front (BENCHMARKS.md), applied "
               "before --set; `lmpflow info CONFIG --preset NAME` lists what it changes and "
               "says when two names are one protocol (balanced is accurate's now)")

set_option = click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                          help="override a config key, e.g. material.mu=0.1 or "
                               "stages.window.strain_rate=1e-6")
preset_option = click.option("--preset", default=None, metavar="NAME", help=PRESET_HELP)
