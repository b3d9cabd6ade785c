"""Presets: cost/accuracy trade-offs picked from ``lmpflow bench accuracy`` (BENCHMARKS.md).

A preset file ``inputs/presets/NAME.toml`` holds a ``dt_factor`` (the time step as a multiple
of the chapter's 0.0037), ``[rates]``, the true volumetric strain rate of stages by name, and
``[stages.NAME]`` tables of other stage keys (the relaxation the bench used).
:func:`overrides` turns it into ``--set`` overrides for a config: rates apply to the stages
the config has (``load``, ``approach``, ...) and are ignored for the others. User overrides
given with ``--set`` are applied after the preset.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.model.loading import read_raw
from lmpflow.model.overrides import apply_overrides, stage_names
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


def same_as(name: str) -> list[str]:
    """The other shipped presets that set exactly what preset ``name`` sets (time step, rates
    and stage keys): one protocol under two names, as when the accuracy front picks the same
    cheapest protocol for two tolerance bands."""
    mine = read(name)
    return [other for other in names() if other != name and read(other) == mine]


def identity_note(name: str) -> str:
    """What ``lmpflow info --preset NAME`` says of a preset that is another one's protocol
    (:func:`same_as`), and why; '' for a preset of its own."""
    twins = same_as(name)
    if not twins:
        return ""
    tol = {k: TOLERANCES.get(k, (math.inf, math.inf)) for k in (name, *twins)}
    tight = min(tol, key=lambda k: tol[k])
    loose = max(tol, key=lambda k: tol[k])
    band = ", ".join(f"{k} {tol[k][0]:g} in phi / {tol[k][1]:g} in C" for k in tol)
    return (f"the same protocol as {', '.join(repr(t) for t in twins)} (time step, rates and "
            f"stage keys alike): the accuracy front (`lmpflow bench accuracy`, BENCHMARKS.md "
            f"'Run time against error: presets') picked one protocol for the tolerance bands "
            f"({band}): no complete protocol cheaper than {tight}'s lies inside {loose}'s "
            "looser band (the cheaper ones have no quasi-static C_J: their unloading is "
            "dynamic next to p = 0); both names stay, so that a re-measured front can tell "
            "them apart")


ADAPTIVE_KEYS = ("max_inertial", "slow_below_p", "slow_max_inertial")
"""Stage keys of an adaptive (de)compression (one with ``max_rate``): a preset sets them only
on a stage that is adaptive in the scene (on a plain one they would make it invalid)."""


def plain_stages(raw: dict[str, Any]) -> list[str]:
    """Names of the raw config's stages that are not adaptive (neither ``max_rate`` nor
    ``max_inertial`` set)."""
    stages = raw.get("stages", []) if isinstance(raw.get("stages"), list) else []
    return [str(s.get("name", s.get("type"))) for s in stages if isinstance(s, dict)
            and "max_rate" not in s and "max_inertial" not in s]


def overrides(name: str, stage_names: list[str | None] | None = None,
              plain: list[str] | tuple[str, ...] = ()) -> dict[str, Any]:
    """Typed ``{key: value}`` overrides of preset ``name`` (stage keys only for
    ``stage_names`` if given; none of :data:`ADAPTIVE_KEYS` for the ``plain`` stages)."""
    p = read(name)
    out: dict[str, Any] = {"integration.dt": CHAPTER_DT * float(p.get("dt_factor", 1.0))}
    for stage, rate in p.get("rates", {}).items():
        if stage_names is None or stage in stage_names:
            out[f"stages.{stage}.strain_rate"] = float(rate)
    for stage, keys in p.get("stages", {}).items():
        if stage_names is None or stage in stage_names:
            out.update({f"stages.{stage}.{k}": v for k, v in keys.items()
                        if not (stage in plain and k in ADAPTIVE_KEYS)})
    return out


def unapplied(name: str, raw: dict[str, Any]) -> list[str]:
    """Why keys of preset ``name`` are not applied to the raw config ``raw``, one sentence
    a stage: a stage it names that ``raw`` lacks, or adaptive keys for a plain stage."""
    stages = raw.get("stages", []) if isinstance(raw.get("stages"), list) else []
    names = {s.get("name", s.get("type")) for s in stages if isinstance(s, dict)}
    p, plain, out = read(name), plain_stages(raw), []
    for stage in sorted(set(p.get("rates", {})) | set(p.get("stages", {}))):
        if stage not in names:
            out.append(f"not applied: no stage {stage!r} here")
        elif stage in plain:
            keys = [k for k in p.get("stages", {}).get(stage, {}) if k in ADAPTIVE_KEYS]
            if keys:
                out.append(f"not applied to stage {stage!r}: {', '.join(keys)} (it is not "
                           "adaptive here: no max_rate; give it max_rate to adapt its rate)")
    return out


def changes(name: str, raw: dict[str, Any]) -> tuple[list[tuple[str, Any, Any]], list[str]]:
    """What preset ``name`` does to the raw config ``raw``: ``(key, before, after)`` for
    each key it sets (``before`` None where the config leaves the key to its default), and
    the stages it names that ``raw`` lacks (their keys are not applied)."""
    stages = raw.get("stages", []) if isinstance(raw.get("stages"), list) else []
    by_name = {s.get("name", s.get("type")): s for s in stages if isinstance(s, dict)}
    done: list[tuple[str, Any, Any]] = []
    applied = overrides(name, list(by_name), plain_stages(raw))
    for key, after in applied.items():
        parts = key.split(".")
        node: Any = by_name.get(parts[1], {}) if parts[0] == "stages" else raw
        for p in parts[2:] if parts[0] == "stages" else parts:
            node = node.get(p) if isinstance(node, dict) else None
        done.append((key, node, after))
    skipped = [key.split(".")[1] for key in overrides(name).keys() - applied.keys()]
    return done, sorted(set(skipped) - set(by_name))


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


SHOWN_DIFFERENCES = 6
"""At most this many differences are listed in a caveat, then ``and K more``."""

RUNG_STAGES = ("window", "unload")
"""Stages the ladder's rungs add to its scene (:mod:`lmpflow.bench.ladder_protocol`): not in
``inputs/configs/ladder.toml``, so only the keys the preset sets on them are compared."""


def _show(value: Any) -> str:
    """A config value as a message shows it (floats to 6 significant digits)."""
    if isinstance(value, float):
        return f"{value:.6g}"
    return repr(value) if isinstance(value, str) else str(value)


def _same(a: Any, b: Any) -> bool:
    """Equal config values; floats to a relative 1e-9 (the preset's ``dt_factor x 0.0037``
    computed on both sides)."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0)
    return bool(a == b)


def _value(scene: Any, key: str) -> Any:
    """The value of dotted ``key`` (``integration.dt``, ``stages.NAME.KEY``) in ``scene``;
    None where the scene lacks the stage or the key."""
    parts = key.split(".")
    if parts[0] == "stages":
        stage = next((s for s in scene.stages if s.name == parts[1]), None)
        return getattr(stage, parts[2], None) if stage is not None else None
    node = scene
    for part in parts:
        node = getattr(node, part, None)
    return node


def measured_scene(name: str, scene_type: Any) -> Any:
    """The scene preset ``name`` was measured on: ``inputs/configs/ladder.toml`` with the
    preset applied, as ``lmpflow.model.config.load('ladder', preset=name)`` gives it, validated
    by ``scene_type`` (the :class:`~lmpflow.model.config.Scene` class; passed in, since config
    imports this module)."""
    raw = read_raw(MEASURED_ON["config"])
    return scene_type.model_validate(apply_overrides(raw, overrides(name, stage_names(raw))))


def differences(name: str, scene: Any) -> list[str]:
    """Each way ``scene`` (validated, loaded with preset ``name``) differs from the protocol
    preset ``name`` was measured on: the ``ladder`` scene with the same preset, compared key
    by key (material, integration, particles but N and seed, each stage's keys by stage
    name), N and mu against the measured sizes and frictions, a preparation with friction on,
    and first every preset key a ``--set`` overrode. One line each, naming the key, this
    scene's value and the measured one."""
    p, m = read(name), MEASURED_ON
    measured = measured_scene(name, type(scene))
    have = [s.name for s in scene.stages]
    out = []
    preset_keys = overrides(name, list(have))
    for key, value in preset_keys.items():
        got = _value(scene, key)
        if not _same(got, value):
            out.append(f"--set {key}={_show(got)} overrides the preset's {_show(value)}")
    n, mu = scene.particles.n, scene.material.mu
    if n not in m["sizes"]:
        out.append(f"N = {n} (measured at {' and '.join(map(str, m['sizes']))}: its "
                   "seed-to-seed spread and finite-size shift there are not this N's)")
    if not any(abs(mu - x) <= 1e-12 for x in m["mu"]):
        out.append(f"mu = {mu:g} (measured at {', '.join(f'{x:g}' for x in m['mu'])})")
    if mu > FRICTIONLESS_MU and scene.stages[0].type == "generate":
        out.append(f"the preparation runs with friction on (mu = {mu:g} from the gas): the "
                   "measured one is frictionless, and at mu = 1, N = 1000 the friction-on "
                   "gas at 1e-2 alone gives phi_z and phi_J 0.010 lower "
                   "(benchmarks/mercury/causes.md)")
    missing = [s for s in m["stages"] if s not in have]
    if missing:
        skipped = [s for s in missing if s in p.get("rates", {})]
        out.append(f"stages {', '.join(missing)} absent"
                   + (f" (the preset's rate for {', '.join(skipped)} is not applied)"
                      if skipped else ""))
    extra = [s for s in have if s is not None and s not in m["stages"] and s not in RUNG_STAGES]
    if extra:
        out.append(f"stages {', '.join(extra)} not in the measured protocol")
    shared = [s for s in have if s in m["stages"]]
    if shared != [s for s in m["stages"] if s in shared]:
        out.append(f"stage order {', '.join(map(str, shared))} (measured: "
                   f"{', '.join(s for s in m['stages'] if s in shared)})")

    def compare(prefix: str, mine: dict[str, Any], theirs: dict[str, Any]) -> None:
        for k, v in theirs.items():
            key = f"{prefix}.{k}"
            if key not in preset_keys and not _same(mine.get(k), v):  # overrides: above
                out.append(f"{key} = {_show(mine.get(k))} (measured: {_show(v)})")

    compare("material", {**scene.material.model_dump(), "mu": None},
            {**measured.material.model_dump(), "mu": None})  # mu: against m["mu"], above
    compare("particles", scene.particles.model_dump(),
            {k: v for k, v in measured.particles.model_dump().items() if k not in ("n", "seed")})
    compare("integration", scene.integration.model_dump(), measured.integration.model_dump())
    for stage in scene.stages:
        if stage.name not in m["stages"]:
            continue
        ref = measured.stage(stage.name)
        if stage.type != ref.type:
            out.append(f"stages.{stage.name}.type = {stage.type!r} (measured: {ref.type!r})")
        else:
            compare(f"stages.{stage.name}", stage.model_dump(), ref.model_dump())
    return out


def caveats(name: str, scene: Any) -> list[str]:
    """What preset ``name`` cannot promise on ``scene`` (a validated
    :class:`lmpflow.model.config.Scene` loaded with that preset): one warning naming the
    scene, what the preset promises on its measured protocol (:data:`TOLERANCES`), the
    protocol it was measured on (:data:`MEASURED_ON`) and the first
    :data:`SHOWN_DIFFERENCES` of its :func:`differences` (then ``and K more``), one a line;
    empty on the protocol it was measured on."""
    read(name)  # an unknown preset: the ConfigError naming the allowed ones
    diffs = differences(name, scene)
    if not diffs:
        return []
    tol_phi, tol_c = TOLERANCES.get(name, (float("inf"), float("inf")))
    promise = (f"phi_J and phi_z within {tol_phi:g}" + (f" and C_J within {tol_c:g}"
                                                         if tol_c != float("inf") else "")
               + " of the chapter-protocol estimates, at its quoted cost")
    lines = [f"preset {name!r} on scene {scene.name!r}: not the protocol it was measured on, "
             f"so it cannot promise {promise}.",
             f"  measured on {MEASURED_ON['text']}. What differs:"]
    lines += [f"  - {d}" for d in diffs[:SHOWN_DIFFERENCES]]
    if len(diffs) > SHOWN_DIFFERENCES:
        lines.append(f"  - and {len(diffs) - SHOWN_DIFFERENCES} more (`lmpflow info "
                     f"{MEASURED_ON['config']} --preset {name}` shows the measured scene)")
    if scene.name == "default":
        lines.append(f"  Known: {DEFAULT_SCENE_FINDING}.")
    return ["\n".join(lines)]
