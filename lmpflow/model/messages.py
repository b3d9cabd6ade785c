"""Error messages of a scene description: a pydantic validation error as lines that name
each key (``stages.NAME.key``, not ``stages.2.compress.key``), its value (cut short) and the
allowed range, and the closest key or name a misspelt one may have meant.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ValidationError

from lmpflow.model.stages import STAGE_MODELS, STAGE_NAME


def format_errors(err: ValidationError, raw: dict[str, Any], root: type[BaseModel],
                  shipped: Sequence[str]) -> str:
    """The lines of ``err``, raised validating ``raw`` as the model ``root``, under
    "invalid config:"; ``shipped``: the shipped config names (a scene without stages is told
    to name one as its base)."""
    stages = raw.get("stages", []) if isinstance(raw, dict) else []
    lines = []
    for e in err.errors():
        loc: list[int | str] = list(e["loc"])
        if loc and loc[0] == "stages" and len(loc) > 1 and isinstance(loc[1], int):
            idx = loc[1]
            name = stages[idx].get("name", f"#{idx}") if idx < len(stages) and isinstance(
                stages[idx], dict) else f"#{idx}"
            if not (isinstance(name, str) and re.match(STAGE_NAME, name)):
                name = f"#{idx}"  # an invalid name is not repeated in the key
            loc = ["stages", name, *(x for x in loc[2:] if x not in (
                "generate", "compress", "decompress", "relax", "checkpoint", "restart"))]
        key = ".".join(str(x) for x in loc)
        ctx = e.get("ctx") or {}
        bound = ", ".join(f"{k} {v}" for k, v in ctx.items()
                          if k in ("gt", "ge", "lt", "le", "min_length", "expected"))
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key" + did_you_mean(e["loc"][-1], keys_at(e["loc"], root))
        if e["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            msg = "out of range"  # pydantic writes 1e-100 out in full; the range follows
        if e["type"] == "string_pattern_mismatch":
            msg = ("not a valid name; allowed: letters, digits and '_', starting with a "
                   "letter, at most 48 characters" if loc[-1:] == ["name"] and loc[:1] ==
                   ["stages"] else "not a valid name; allowed: letters, digits, '_', '.', "
                   "'-', starting with a letter or digit, at most 80 characters")
        value = e.get("input")
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):  # a stage's type
            ctx = e.get("ctx") or {}
            key = f"{key}.type"
            value = ctx.get("tag") if e["type"] == "union_tag_invalid" else None
            allowed = ctx.get("expected_tags", "")
            msg = ("unknown stage type" if value is not None else "missing") + \
                f"; allowed: {allowed}" + did_you_mean(value, STAGE_MODELS)
            lines.append(f"  {key}" + (f" = {short(value)}" if value is not None else "") +
                         f": {msg}")
            continue
        # a table is shown where a value belonged (material.kn = {'x': 1}), not for the
        # errors of a table itself
        table = isinstance(value, dict) and not (e["type"].endswith("_type")
                                                 or e["type"] == "extra_forbidden")
        shown = "" if table or e["type"] == "missing" else f" = {short(value)}"
        rng = f" (allowed: {bound})" if bound else ""
        if key == "stages" and e["type"] == "missing":  # a partial scene: say how to inherit
            msg += ("; a scene that changes a few keys of another names it: base = "
                    f"\"default\" (shipped: {list(shipped)}, or a path)")
        # a check across keys (loc empty) names its keys in the message itself
        lines.append(f"  {key}{shown}: {msg}{rng}" if key else f"  {msg}{rng}")
    return "invalid config:\n" + "\n".join(lines)



def did_you_mean(word: Any, options: Any) -> str:
    """``"; did you mean 'x'?"`` for the option closest to a misspelt ``word`` (difflib's
    ratio at least 0.6), else ``""``."""
    import difflib

    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, [o for o in options if isinstance(o, str)], 1)
    return f"; did you mean {close[0]!r}?" if close else ""


def keys_at(loc: Sequence[int | str], root: type[BaseModel]) -> list[str]:
    """The keys allowed beside the last key of a validation error's ``loc`` (the fields of
    the model below ``root`` that holds it; a stage's by its type, the tag in ``loc``)."""
    model: Any = root
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if model is None and part in STAGE_MODELS:
            model = STAGE_MODELS[part]
            continue
        field = model.model_fields.get(part) if model is not None else None
        ann = field.annotation if field is not None else None
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return list(model.model_fields) if model is not None else []


def short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 5000-digit number is not repeated)."""
    try:
        text = repr(value)
    except ValueError:  # an int too long for str()
        return f"<an integer of more than {limit} digits>"
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"
