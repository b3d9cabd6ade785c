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


MEASURED_ON: dict[str, Any] = {
    "config": "ladder",
    "sizes": (1000, 4096),
    "mu": (0.0, 1e-4, 0.1, 1.0),
    "stages": ("generate", "gas", "relax", "phi0", "branch", "approach", "jam", "load", "pz"),
    "text": "the rate ladder (`lmpflow bench convergence`, inputs/configs/ladder.toml): "
            "N = 1000 (4096 for the finite-size rows), mu = 0, 1e-4, 0.1, 1, one frictionless "
            "preparation to phi = 0.5 shared by every mu (reuse_prepared), an approach at 1e-4 "
            "to phi = 0.55, the rung's rate through jamming to p_z, unloaded from p_z",
}
"""The protocol every shipped preset was measured on: :mod:`lmpflow.bench.accuracy` picks them
from the rate ladder's front, so their tolerances hold there and nowhere else measured."""

TOLERANCES: dict[str, tuple[float, float]] = {
    "accurate": (0.005, 0.1), "balanced": (0.01, 0.3), "fast": (0.02, float("inf"))}
"""Each preset's promise on its measured protocol, (phi, C) against the chapter-protocol
estimates: :data:`lmpflow.bench.accuracy.PRESET_RULES`, which picked it (the same numbers,
tested; kept here so that the model layer does not import the bench)."""

FRICTIONLESS_MU = 1e-4
"""Largest mu whose own preparation counts as the ladder's frictionless one (the chapter's
and lmpflow's mu = 1e-4 rows equal the mu = 0 rows within their errors)."""

DEFAULT_SCENE_FINDING = (
    "measured on `default` at N = 1000 (issue 29, preset accurate, seed 5): phi_z 4 of 4 and "
    "phi_J 3 of 4 inside the chapter's bands, but the unloading is not quasi-static next to "
    "p = 0 for mu <= 1e-4 (median E_k/E_p 0.032), so C_J falls back to C_J_at_phi there")
"""What the presets gave on the shipped ``default`` scene, the one measurement off the ladder."""


def caveats(name: str, scene: Any) -> list[str]:
    """What preset ``name`` cannot promise on ``scene`` (a validated
    :class:`lmpflow.model.config.Scene`): one warning naming the scene, the protocol the preset
    was measured on (:data:`MEASURED_ON`) and each difference found (stages, N, mu, a
    preparation with friction on); empty on the protocol it was measured on."""
    read(name)  # an unknown preset: the ConfigError naming the allowed ones
    m = MEASURED_ON
    have = [s.name for s in scene.stages]
    diffs = []
    missing = [s for s in m["stages"] if s not in have]
    extra = [s for s in have if s is not None and s not in m["stages"]
             and s not in ("window", "unload")]  # the ladder's rungs add these too
    if missing:
        skipped = [s for s in missing if s in read(name).get("rates", {})]
        diffs.append(f"stages {', '.join(missing)} absent"
                     + (f" (the preset's rate for {', '.join(skipped)} is not applied)"
                        if skipped else ""))
    if extra:
        diffs.append(f"stages {', '.join(extra)} not in the measured protocol")
    n, mu = scene.particles.n, scene.material.mu
    if n not in m["sizes"]:
        diffs.append(f"N = {n} (measured at {' and '.join(map(str, m['sizes']))}: its "
                     "seed-to-seed spread and finite-size shift there are not this N's)")
    if not any(abs(mu - x) <= 1e-12 for x in m["mu"]):
        diffs.append(f"mu = {mu:g} (measured at {', '.join(f'{x:g}' for x in m['mu'])})")
    if mu > FRICTIONLESS_MU and scene.stages[0].type == "generate":
        diffs.append(f"the preparation runs with friction on (mu = {mu:g} from the gas): the "
                     "measured one is frictionless, and at mu = 1, N = 1000 the friction-on "
                     "gas at 1e-2 alone gives phi_z and phi_J 0.010 lower "
                     "(benchmarks/mercury/causes.md)")
    if not diffs:
        return []
    tol_phi, tol_c = TOLERANCES.get(name, (float("inf"), float("inf")))
    promise = (f"phi_J and phi_z within {tol_phi:g}" + (f" and C_J within {tol_c:g}"
                                                         if tol_c != float("inf") else "")
               + " of the chapter-protocol estimates, at its quoted cost")
    out = (f"preset {name!r} on scene {scene.name!r}: measured on {m['text']}; not on this "
           f"scene, so it cannot promise {promise}. What differs: " + "; ".join(diffs) + ".")
    if scene.name == "default":
        out += f" Known: {DEFAULT_SCENE_FINDING}."
    return [out]
