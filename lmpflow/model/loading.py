"""Reading a config file: a path or the name of a shipped config, TOML or scene JSON, laid
over the config its ``base`` names (:func:`lmpflow.model.inherit.merge`), with the relative
restart paths of its stages resolved against its folder. The only file reading of a scene's
description; the result is an unvalidated mapping (:func:`lmpflow.model.config.load`
validates it).
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.model import inherit
from lmpflow.model.messages import did_you_mean, short


def builtin_configs() -> dict[str, Path]:
    """Shipped configs by name (``default``, ``chapter``, ...)."""
    from lmpflow.resources import inputs_dir

    return {p.stem: p for p in sorted((inputs_dir() / "configs").glob("*.toml"))}


def resolve_path(config: str | Path) -> Path:
    """A config path, or the name of a shipped config."""
    p = Path(config)
    try:
        if p.exists():
            return p
    except (OSError, ValueError):  # a NUL byte, a name too long for the file system
        pass
    shipped = builtin_configs()
    if str(config) in shipped:
        return shipped[str(config)]
    raise ConfigError(f"config {str(config)!r}: no such file; shipped configs: {sorted(shipped)}"
                      + did_you_mean(str(config), shipped))



def read_raw(config: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The unvalidated mapping of a TOML (or scene JSON) config, a path or a shipped name,
    with relative restart paths resolved against the file's folder, laid over its ``base``
    (a shipped name, or a path relative to the file) if it names one
    (:func:`lmpflow.model.inherit.merge`)."""
    path = resolve_path(config)
    kind = "JSON" if path.suffix == ".json" else "TOML"
    if path.is_dir():
        raise ConfigError(f"config {str(config)!r}: a folder; allowed: a {kind} file or a "
                          f"shipped name {sorted(builtin_configs())}")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (not UTF-8); allowed: a TOML or JSON "
                          "config") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot be read ({err.strerror or err})") from None
    _refuse_long_integers(path, text)
    try:
        raw = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except ValueError as err:  # TOMLDecodeError, JSONDecodeError
        raise ConfigError(f"{path}: not valid {kind}: {err}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a config") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a {type(raw).__name__}, not a table of keys; allowed: "
                          "a config with [material], [particles], ... and [[stages]]")
    raw = _resolve_relative(raw, path.parent)
    if "base" not in raw:
        return raw
    ref = raw["base"]
    if not isinstance(ref, str) or not ref:
        raise ConfigError(f"{path}: base = {short(ref)}: allowed: a shipped config name "
                          f"{sorted(builtin_configs())} or a path to a TOML file")
    beside = path.parent / ref  # a path is relative to this file, never to the working folder
    chain = (*_seen, path.resolve())
    if "/" in ref or Path(ref).suffix:
        if not beside.is_file():
            raise ConfigError(f"{path}: base = {ref!r}: no such file beside it ({beside}); "
                              f"allowed: a path relative to {path.parent}, or a shipped "
                              f"name {sorted(builtin_configs())}")
        target = beside
    else:
        try:
            target = resolve_path(ref) if ref in builtin_configs() else resolve_path(beside)
        except ConfigError as err:
            raise ConfigError(f"{path}: base = {ref!r}: {err}") from None
    if target.resolve() in chain:
        raise ConfigError(f"{path}: base = {ref!r}: a cycle "
                          f"({' -> '.join(p.name for p in (*chain, target))})")
    return inherit.merge(read_raw(target, chain), raw, ref)


_LONG_INTEGER = re.compile(r'^\s*"?([A-Za-z0-9_.-]+)"?\s*[=:]\s*[+-]?([0-9_]{300,})', re.M)


def _refuse_long_integers(path: Path, text: str) -> None:
    """A key set to an integer of hundreds of digits: refused naming the key (the parser
    would fail on it without saying where, above 4300 digits)."""
    m = _LONG_INTEGER.search(text)
    if m:
        raise ConfigError(f"{path}: {m.group(1)} = an integer of {len(m.group(2))} digits; "
                          "allowed: the key's range (integers here have at most 13 digits)")


def _resolve_relative(raw: dict[str, Any], base: Path) -> dict[str, Any]:
    stages = raw.get("stages", [])
    for s in stages if isinstance(stages, list) else []:
        if isinstance(s, dict) and isinstance(s.get("path"), str):
            p = Path(s["path"])
            if not p.is_absolute():
                s["path"] = str((base / p).resolve())
    return raw
