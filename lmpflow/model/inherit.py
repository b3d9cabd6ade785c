"""Scenes that inherit: ``base = "default"`` (a shipped name or a path) in a scene file.

The scene file then holds only what differs from its base::

    base = "default"
    name = "soft"
    [material]
    mu = 0.3                       # tables: keys replace the base's, others are kept

    [[stages]]
    name = "window"                # an existing stage, without `type`: its keys are updated
    strain_rate = 1e-6

    [[stages]]
    name = "unload"
    remove = true                  # removed

    [[stages]]
    name = "hold"                  # a new name: added, after `after` (or before `before`,
    type = "relax"                 # or at the end)
    after = "window"
    max_steps = 20000

An existing stage given with its ``type`` is replaced whole. A stage without a name goes by
its type, as everywhere (:func:`lmpflow.model.config.stage_names`). Pure functions on dicts:
reading the base's file is the caller's (``config.read_raw``).
"""

from __future__ import annotations

import copy
from typing import Any

from lmpflow.errors import ConfigError

_PLACE = ("after", "before")


def _name(stage: dict[str, Any]) -> Any:
    return stage.get("name", stage.get("type"))


def merge(base: dict[str, Any], child: dict[str, Any], base_ref: str) -> dict[str, Any]:
    """``child`` laid over ``base`` (neither is changed): tables merged key by key (the
    child's win), stages by name as the module says; ``base`` removed from the result.

    Raises
    ------
    ConfigError
        Naming the base and the stage: a stage to update, remove or place next to that the
        base lacks; ``remove`` with other keys; a new stage without ``type``.
    """
    out = copy.deepcopy(base)
    for key, value in child.items():
        if key in ("base", "stages"):
            continue
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **copy.deepcopy(value)}
        else:
            out[key] = copy.deepcopy(value)
    if "stages" in child:
        out["stages"] = _stages(out.get("stages", []), child["stages"], base_ref)
    out.pop("base", None)
    return out


def _stages(base: Any, child: Any, base_ref: str) -> list[Any]:
    if not isinstance(child, list) or not all(isinstance(s, dict) for s in child):
        raise ConfigError(f"stages: with base = {base_ref!r}, a list of stage tables "
                          "([[stages]]) that update, replace, remove or add stages by name")
    stages = copy.deepcopy(base) if isinstance(base, list) else []
    for k, entry in enumerate(child):
        entry = copy.deepcopy(entry)
        name = _name(entry)
        where = f"stages[{k}] ({name!r}) of a scene with base = {base_ref!r}"
        names = [_name(s) if isinstance(s, dict) else None for s in stages]
        if name is None:
            raise ConfigError(f"{where}: needs a name (or a type)")
        remove = entry.pop("remove", False)
        if remove is not False and remove is not True:
            raise ConfigError(f"{where}: remove = {remove!r}; allowed: true or false")
        place = {p: entry.pop(p) for p in _PLACE if p in entry}
        if name in names:
            i = names.index(name)
            if remove:
                if set(entry) - {"name", "type"} or place:
                    raise ConfigError(f"{where}: remove = true with other keys "
                                      f"({sorted(set(entry) - {'name', 'type'} | set(place))}); "
                                      "allowed: name and remove only")
                del stages[i]
                continue
            if place:
                raise ConfigError(f"{where}: {sorted(place)} moves no existing stage; "
                                  "allowed on a new stage only (remove it and add it anew)")
            stages[i] = entry if "type" in entry else {**stages[i], **entry}
            continue
        known = [n for n in names if n is not None]
        if remove:
            raise ConfigError(f"{where}: remove = true, but the base has no stage {name!r}; "
                              f"allowed: {known}")
        if "type" not in entry:
            raise ConfigError(f"{where}: the base has no stage {name!r} to update; allowed: "
                              f"{known}, or a new stage with its type")
        if len(place) > 1:
            raise ConfigError(f"{where}: both after and before; allowed: one of them")
        if not place:
            stages.append(entry)
            continue
        (how, ref), = place.items()
        if ref not in names:
            raise ConfigError(f"{where}: {how} = {ref!r}: no such stage; allowed: {known}")
        stages.insert(names.index(ref) + (how == "after"), entry)
    return stages
