"""Presets: cost/accuracy trade-offs picked from ``lmpflow bench accuracy`` (BENCHMARKS.md).

A preset file ``inputs/presets/NAME.toml`` holds a ``dt_factor`` (the time step as a multiple
of the chapter's 0.0037), ``[rates]``, the true volumetric strain rate of stages by name, and
``[stages.NAME]`` tables of other stage keys (the relaxation the bench used).
:func:`overrides` turns it into ``--set`` overrides for a config: rates apply to the stages
the config has (``load``, ``approach``, ...) and are ignored for the others. User overrides
given with ``--set`` are applied after the preset.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.model.physics import CHAPTER_DT


def preset_dir() -> Path:
    """``inputs/presets`` (inside the wheel: ``lmpflow/inputs/presets``)."""
    from lmpflow.resources import inputs_dir

    return inputs_dir() / "presets"


def names() -> list[str]:
    """Shipped preset names."""
    return sorted(p.stem for p in preset_dir().glob("*.toml"))


def read(name: str) -> dict[str, Any]:
    """The preset file as a dict; ConfigError naming the allowed presets if unknown."""
    if name not in names():  # a name, never a path (../configs/default)
        raise ConfigError(f"preset {name!r}: unknown; allowed: {names()}")
    path = preset_dir() / f"{name}.toml"
    return tomllib.loads(path.read_text())


def overrides(name: str, stage_names: list[str | None] | None = None) -> dict[str, Any]:
    """Typed ``{key: value}`` overrides of preset ``name`` (rates only for ``stage_names``
    if given)."""
    p = read(name)
    out: dict[str, Any] = {"integration.dt": CHAPTER_DT * float(p.get("dt_factor", 1.0))}
    for stage, rate in p.get("rates", {}).items():
        if stage_names is None or stage in stage_names:
            out[f"stages.{stage}.strain_rate"] = float(rate)
    for stage, keys in p.get("stages", {}).items():
        if stage_names is None or stage in stage_names:
            out.update({f"stages.{stage}.{k}": v for k, v in keys.items()})
    return out


def changes(name: str, raw: dict[str, Any]) -> tuple[list[tuple[str, Any, Any]], list[str]]:
    """What preset ``name`` does to the raw config ``raw``: ``(key, before, after)`` for
    each key it sets (``before`` None where the config leaves the key to its default), and
    the stages it names that ``raw`` lacks (their keys are not applied)."""
    stages = raw.get("stages", []) if isinstance(raw.get("stages"), list) else []
    by_name = {s.get("name", s.get("type")): s for s in stages if isinstance(s, dict)}
    done: list[tuple[str, Any, Any]] = []
    applied = overrides(name, list(by_name))
    for key, after in applied.items():
        parts = key.split(".")
        node: Any = by_name.get(parts[1], {}) if parts[0] == "stages" else raw
        for p in parts[2:] if parts[0] == "stages" else parts:
            node = node.get(p) if isinstance(node, dict) else None
        done.append((key, node, after))
    skipped = [key.split(".")[1] for key in overrides(name).keys() - applied.keys()]
    return done, sorted(set(skipped))
