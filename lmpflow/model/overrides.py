"""The override grammar: ``KEY=VALUE`` strings (``--set``, a sweep's ``set``) or typed
``{key: value}`` pairs applied, in order, to a raw config; ``stages.NAME.key`` addresses a
stage by its name. A VALUE is read as TOML, or is the text itself where it is not TOML (a
bare word such as ``granular``).
"""

from __future__ import annotations

import copy
import json
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.model.messages import did_you_mean


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (ValueError, RecursionError):  # not TOML, too deep, or a too long integer:
        return text                       # the text itself, refused where a number belongs


def stage_names(raw: dict[str, Any]) -> list[str | None]:
    """Names of a raw config's stages (a stage without a name goes by its type; an entry
    that is not a table has none)."""
    stages = raw.get("stages", [])
    return [s.get("name", s.get("type")) if isinstance(s, dict) else None
            for s in (stages if isinstance(stages, list) else [])]


Overrides = Mapping[str, Any] | Sequence[tuple[str, Any]] | Sequence[str]
"""Typed ``{key: value}`` (or ``(key, value)`` pairs, in order), or ``KEY=VALUE`` strings."""


def parse_overrides(items: Sequence[str]) -> list[tuple[str, Any]]:
    """``KEY=VALUE`` strings (``--set``) as typed ``(key, value)`` pairs, in order: VALUE read
    as TOML, or, where it is not TOML (a bare word such as ``granular``), the text itself."""
    out: list[tuple[str, Any]] = []
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected key=value")
        key, text = item.split("=", 1)
        out.append((key.strip(), _parse_value(text.strip())))
    return out


def typed(overrides: Overrides | None) -> list[tuple[str, Any]]:
    """Overrides as typed ``(key, value)`` pairs in the order they apply (a later one wins,
    also over a table set before it); strings parsed by :func:`parse_overrides`; values are
    copied, so applying them never edits the caller's."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        raise ConfigError(f"overrides {overrides!r}: a single string; allowed: a list of "
                          "KEY=VALUE strings or a {key: value} mapping")
    if isinstance(overrides, Mapping):
        pairs = list(overrides.items())
    else:
        items = list(overrides)
        pairs = [p for p in items if isinstance(p, tuple)]
        if len(pairs) < len(items):
            pairs = parse_overrides(items)  # type: ignore[arg-type]
    return [(k, copy.deepcopy(v)) for k, v in pairs]


def apply_overrides(raw: dict[str, Any], overrides: Overrides) -> dict[str, Any]:
    """Apply overrides (typed, or ``KEY=VALUE`` strings with TOML values) to a copy of
    ``raw``; ``stages.NAME.key`` addresses a stage."""
    raw = json.loads(json.dumps(raw))
    for key, value in typed(overrides):
        parts = key.split(".")
        if not all(parts):
            raise ConfigError(f"override {key!r}: the key has an empty part; allowed: "
                              "KEY=VALUE, KEY such as material.mu or stages.NAME.strain_rate")
        node: Any = raw
        if parts[0] == "stages":
            if len(parts) < 3:
                raise ConfigError(f"override {key!r}: expected stages.NAME.key")
            names = stage_names(raw)
            if parts[1] not in names:
                raise ConfigError(f"override {key!r}: no stage named {parts[1]!r}; "
                                  f"allowed: {[n for n in names if n is not None]}"
                                  + did_you_mean(parts[1], names))
            node = raw["stages"][names.index(parts[1])]
            parts = parts[2:]
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {key!r}: {p!r} is not a table")
        node[parts[-1]] = value
    return raw
