"""Run time against error: protocols measured against the chapter-protocol estimates, and the
presets picked from that front (``lmpflow bench accuracy``).

A *protocol* is a row setting of the rate ladder (:mod:`lmpflow.bench.convergence`): the loading
rate through jamming, the time step, and the unloading that gives phi_J. Its error is the
worst distance, over mu, of its seed means of phi_J (unloading, p -> 0), C_J (a
quasi-static unloading's z* -> p = 0; over the mu whose estimate has one) and phi_z from the
chapter-protocol estimate (the ladder extrapolated to the chapter's 1e-7), with that
distance's own error (seed spread and the estimate's error in quadrature: the statistical
floor); its cost is the CPU time of a Table 12.2 (4 mu x 3 seeds,
loading plus unloading), measured. No run of its own: it reads the ladder's records
(``benchmarks/convergence/ladder.csv``).

Presets are the cheapest complete protocols inside the tolerances of :data:`PRESET_RULES`;
:func:`preset_of` gives the preset file that runs a protocol, so the shipped presets can be
checked against the front they were picked from.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.bench import convergence as cv
from lmpflow.studies import sweep

PRESET_RULES: dict[str, tuple[float, float]] = {
    "accurate": (cv.TOL_PHI, cv.TOL_C),
    "balanced": (0.01, 0.3),
    "fast": (0.02, math.inf),
}
"""Preset -> (tolerance on phi_J and phi_z, tolerance on C_J) against the estimates."""


def front(rows: pd.DataFrame, n: int = 1000) -> tuple[list[dict[str, Any]], str]:
    """(protocols cheapest first, the phi_J estimator they are measured on) from the
    ladder's rows."""
    means = cv.seed_means(cv.usable(rows))
    h = cv.headline(rows, means, cv.chapter_estimates(means, n), n)
    return h["rates"], h["phi_key"]


def _within(v: dict[str, Any], tol_phi: float, tol_c: float) -> bool:
    errs = {k[len("max_err_"):]: x for k, x in v.items() if k.startswith("max_err_")}
    return all(x <= (tol_c if k.startswith("C_J") else tol_phi) for k, x in errs.items())


def _worst_phi(v: dict[str, Any]) -> float:
    return max(x for k, x in v.items() if k.startswith("max_err_") and "C_J" not in k)


def pick_presets(protocols: list[dict[str, Any]]) -> dict[str, dict[str, Any] | None]:
    """The cheapest complete protocol inside each preset's tolerances; where none is, the
    complete protocol closest in phi (``inside`` False); None if no protocol is complete."""
    done = [v for v in protocols if v["complete"]]
    out: dict[str, dict[str, Any] | None] = {}
    for name, (tol_phi, tol_c) in PRESET_RULES.items():
        ok = [v for v in done if _within(v, tol_phi, tol_c)]
        if ok:
            out[name] = {**min(ok, key=lambda v: v["cpu_hours"]), "inside": True}
        elif done:
            out[name] = {**min(done, key=_worst_phi), "inside": False}
        else:
            out[name] = None
    return out


def preset_of(protocol: dict[str, Any]) -> dict[str, Any]:
    """The preset (file contents as a dict) that runs ``protocol`` on the shipped configs:
    its time step, the rate through jamming for ``load`` (the approach at max(rate, 1e-4) as
    the ladder's), and its unloading's inertial-number bound."""
    dt = float(protocol.get("dt_factor", 1.0))
    imax = protocol.get("unload_imax") or cv.UNLOAD_MAX_INERTIAL  # no unloading: the ladder's
    r = float(protocol["rate"])
    stage = cv.unload_stage(float(imax), dt)
    # both bounds always: a shipped config's own slow part (chapter's) must not survive
    # under a protocol measured without one (equal bounds: no slower part)
    unload = {"max_inertial": stage["max_inertial"],
              "slow_below_p": stage.get("slow_below_p", cv.HYBRID_P),
              "slow_max_inertial": stage.get("slow_max_inertial", stage["max_inertial"])}
    if stage["strain_rate"] != cv.UNLOAD_MIN_RATE:  # a slow unloading's floor: 1e-7, not 1e-6
        unload = {"strain_rate": stage["strain_rate"], **unload}
    return {"dt_factor": dt,
            "rates": {"gas": 1e-2, "approach": max(r, 1e-4), "load": r, "load_max": r},
            "stages": {"relax": {"max_steps": 50000, "until_ke": 1e-8}, "unload": unload}}


def preset_toml(name: str, v: dict[str, Any]) -> str:
    """The preset file of ``name`` that runs protocol ``v``, with where it came from."""
    p = preset_of(v)
    tol_phi, tol_c = PRESET_RULES[name]
    why = ("inside" if v["inside"] else "closest in phi to (none is inside)")
    lines = [f"# Preset '{name}', picked by `lmpflow bench accuracy --write-presets` from the rate",
             f"# ladder's front: protocol '{label(v)}', the cheapest {why} {tol_phi:g} in phi and",
             f"# {tol_c:g} in C of the chapter-protocol estimates (BENCHMARKS.md); Table 12.2 at",
             f"# N = 1000 in {v['cpu_hours']:.2f} CPU-h.",
             f"dt_factor = {p['dt_factor']!r}", "[rates]"]
    lines += [f"{k} = {x!r}" for k, x in p["rates"].items()]
    for stage, keys in p["stages"].items():
        lines.append(f"[stages.{stage}]")
        lines += [f"{k} = {x!r}" for k, x in keys.items()]
    return "\n".join(lines) + "\n"


def pareto_plot(protocols: list[dict[str, Any]], phi_key: str, path: str | Path) -> Path:
    """Table 12.2 CPU time against each protocol's worst distance from the estimates
    (phi_J, C_J, phi_z), error bars from the floor, the tolerances dashed."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 4.2), constrained_layout=True)
    axes = fig.subplots(1, 3)
    for ax, key, tol in zip(axes, (phi_key, cv.TABLE_C, "phi_z"),
                            (cv.TOL_PHI, cv.TOL_C, cv.TOL_PHI)):
        for v in protocols:
            d, s = v.get(f"max_err_{key}", np.inf), v.get(f"sigma_{key}", np.nan)
            if not np.isfinite(d):
                continue
            ax.errorbar([v["cpu_hours"]], [max(d, 1e-5)], yerr=[s if np.isfinite(s) else 0],
                        fmt="o" if v["complete"] else "s", mfc="white" if not v["complete"]
                        else None, capsize=3, color="tab:blue")
            ax.annotate(label(v), (v["cpu_hours"], max(d, 1e-5)), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
        ax.axhline(tol, ls="--", color="k", lw=0.8, label=f"tolerance {tol:g}")
        ax.set(xscale="log", yscale="log", xlabel="Table 12.2 CPU-h (N = 1000, 4 μ × 3 seeds)",
               ylabel=f"worst |{key} − chapter-protocol estimate|")
        ax.legend(fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def label(v: dict[str, Any]) -> str:
    return f"ladder, rate {v['rate']:g}" if v["setting"] == "ladder" else v["setting"]


def markdown(protocols: list[dict[str, Any]], picks: dict[str, dict[str, Any] | None],
             figure: str, steps_per_second: float | None = None) -> str:
    """The presets picked from the front, and their cost on the chapter's config (hours at
    ``steps_per_second``, lmpflow's serial rate at N = 4096 from ``bench speed``, else
    :data:`STEPS_PER_SECOND_4096`)."""
    rate = steps_per_second or STEPS_PER_SECOND_4096
    lines = ["## Run time against error: presets", "",
             "Produced by `lmpflow bench accuracy` from the rate ladder's records "
             "(`benchmarks/convergence/ladder.csv`; the front itself is the table 'Accuracy "
             "front' of the rate-ladder section below, errors against the chapter-protocol "
             "estimates, with the statistical floor from the seeds). A preset is the cheapest "
             "complete protocol (4 μ × 3 seeds measured) whose worst distances are inside its "
             "tolerances (`lmpflow.bench.accuracy.PRESET_RULES`); "
             "`lmpflow.bench.accuracy.preset_of` writes the preset that runs it (tested "
             "against `inputs/presets/`).", "",
             f"![accuracy front]({figure})", "",
             "| preset | tolerance φ / C | protocol | Table 12.2 CPU-h (N = 1000) | steps of the "
             "`chapter` config with it, vs without | its loading to p_z at N = 4096, serial |",
             "|---|---|---|---|---|---|"]
    base = preset_steps(None)
    for name, v in picks.items():
        tol_phi, tol_c = PRESET_RULES[name]
        tol = f"{tol_phi:g} / {tol_c:g}"
        if v is None:
            lines.append(f"| {name} | {tol} | no complete protocol measured | – | – | – |")
            continue
        what = label(v) if v["inside"] else f"none inside; closest in φ: {label(v)}"
        lines.append(f"| {name} | {tol} | {what} | {v['cpu_hours']:.2f} | "
                     f"{preset_steps(name) / base:.3g} | "
                     f"{preset_steps(name, 'pz') / rate / 3600:.3g} h |")
    hours = preset_steps(None, "pz") / rate / 3600
    lines += ["", f"The `chapter` config as shipped needs {hours:.3g}"
              f" h for the same loading (serial, at {rate:.0f} steps/s). Presets leave the "
              "window rate alone: it is the studied variable (Figure 12.3).", ""]
    return "\n".join(lines)


def preset_steps(name: str | None, until: str | None = None) -> float:
    """Estimated steps of the ``chapter`` config with preset ``name`` applied (None: as
    shipped), over all its stages or those before the stage named ``until``."""
    from lmpflow.model.config import load

    raw = load("chapter", preset=name).to_dict()
    if until is not None:
        names = [st["name"] for st in raw["stages"]]
        raw["stages"] = raw["stages"][:names.index(until)]
    return sweep.estimate_steps(raw)


#: lmpflow's serial steps/s at N = 4096 when no ``bench speed`` result is at hand (its median
#: for the default run with the plugin, BENCHMARKS.md).
STEPS_PER_SECOND_4096 = 1575.0
