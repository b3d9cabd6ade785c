"""Run time against error: protocol settings measured against a slow, fine reference.

The scene is the shipped ``accuracy`` config (the chapter's protocol scaled to N = 400: gas,
relax, approach to phi = 0.58, load through jamming to p_z, checkpoint, window to
p_z + 0.004 at a fixed 3e-5). A *setting* changes the time step (a multiple of the chapter's
dt), the approach and load rates, and N; every setting runs for several seeds, as a sweep
(so finished runs are reused by the next invocation). The reference is the slowest rate at
the chapter's dt, averaged over the same seeds; its seed-to-seed spread is the statistical
floor.

Errors of a setting (mean over seeds, against the reference mean):

* ``phi_J``, ``C_J``, ``phi_z``: absolute differences (``phi_J`` is the chapter's energy
  criterion 1e-5; a setting whose loading never falls below it has an infinite error);
* ``p_curve``: mean |p - p_ref| / p_z on the loading branch for phi_J,ref + 0.01 <= phi <=
  phi_z,ref (curves interpolated in phi);
* ``baseline``: |log10| of the ratio of the median E_k/E_p baseline in the window;
* ``events``: |mean events in the window - reference mean|.

Cost: the CPU seconds the runs took (from ``sweep.json``) and the atom-steps (steps x N),
both per seed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import sweep
from .analyse import RunAnalysis, analyse_run

CHAPTER_DT = 0.0037


@dataclass(frozen=True)
class Setting:
    label: str
    dt_factor: float = 1.0
    approach_rate: float = 1e-4
    load_rate: float = 1e-4
    n: int = 400

    def overrides(self) -> dict[str, Any]:
        return {"integration.dt": CHAPTER_DT * self.dt_factor,
                "stages.approach.strain_rate": self.approach_rate,
                "stages.load.strain_rate": self.load_rate, "particles.n": self.n}


REFERENCE = Setting("reference", load_rate=3e-5, approach_rate=3e-5)
SETTINGS = (
    Setting("rate 1e-4"),
    Setting("rate 3e-4", approach_rate=3e-4, load_rate=3e-4),
    Setting("rate 1e-3", approach_rate=1e-3, load_rate=1e-3),
    Setting("rate 1e-4, dt x2", dt_factor=2.0),
    Setting("rate 1e-4, dt x4", dt_factor=4.0),
    Setting("rate 3e-4, dt x4", dt_factor=4.0, approach_rate=3e-4, load_rate=3e-4),
    Setting("two-rate 1e-3/1e-4", approach_rate=1e-3),
    Setting("two-rate 1e-3/1e-4, dt x4", dt_factor=4.0, approach_rate=1e-3),
    Setting("rate 1e-4, N 200", n=200),
)


def spec(settings: tuple[Setting, ...], seeds: tuple[int, ...], workers: int | None = None
         ) -> dict[str, Any]:
    """A zip-mode sweep over (setting, seed) pairs on the ``accuracy`` config."""
    rows = [(s, seed) for s in (REFERENCE, *settings) for seed in seeds]
    axes: dict[str, list[Any]] = {k: [s.overrides()[k] for s, _ in rows]
                                  for k in REFERENCE.overrides()}
    axes["particles.seed"] = [seed for _, seed in rows]
    out: dict[str, Any] = {"name": "accuracy", "base": "accuracy", "mode": "zip", "axes": axes}
    if workers:
        out["execution"] = {"workers": workers}
    return out


def _label(params: dict[str, Any], settings: tuple[Setting, ...]) -> str:
    for s in (REFERENCE, *settings):
        if all(params.get(k) == v for k, v in s.overrides().items()):
            return s.label
    return "?"


def _p_on(a: RunAnalysis, grid: np.ndarray) -> np.ndarray:
    """The loading branch's p(phi) interpolated onto ``grid``."""
    ld = a.loading.sort_values("phi")
    return np.interp(grid, ld["phi"], ld["p"])


def evaluate(sweep_dir: str | Path, settings: tuple[Setting, ...] = SETTINGS) -> pd.DataFrame:
    """One row per setting: errors (see module doc), spreads and costs."""
    sweep_dir = Path(sweep_dir)
    data = json.loads((sweep_dir / "sweep.json").read_text())
    runs = []
    for jid in data["leaves"]:
        job = data["jobs"][jid]
        if job["status"] not in ("done", "cached"):
            continue
        parent = data["jobs"][job["parent"]]
        a = analyse_run(sweep_dir / job["folder"])
        runs.append({"label": _label(job["params"], settings), "a": a,
                     "seed": job["params"]["particles.seed"],
                     "cpu_s": (job["wall_seconds"] or 0.0) + (parent["wall_seconds"] or 0.0)})
    df = pd.DataFrame([{"label": r["label"], "seed": r["seed"], "cpu_s": r["cpu_s"],
                        "atom_steps": _atom_steps(r["a"]),
                        "phi_J": r["a"].summary.get("phi_J"), "C_J": r["a"].summary.get("C_J"),
                        "phi_z": r["a"].summary.get("phi_z"),
                        "baseline": float(np.nanmedian(r["a"].transitions.baseline))
                        if len(r["a"].window) else np.nan,
                        "events": r["a"].transitions.n_events} for r in runs])
    df = df.astype({"phi_J": float, "C_J": float, "phi_z": float})
    ref = df[df["label"] == "reference"]
    if ref.empty:
        raise ValueError(f"{sweep_dir}: the reference runs are not finished")
    refm = ref.mean(numeric_only=True)
    ref_runs = [r["a"] for r in runs if r["label"] == "reference"]
    p_z = float(ref_runs[0].summary["p_z"])
    grid = np.linspace(refm["phi_J"] + 0.01, refm["phi_z"], 50)
    ref_curve = np.mean([_p_on(a, grid) for a in ref_runs], axis=0)
    df["p_curve"] = [float(np.mean(np.abs(_p_on(r["a"], grid) - ref_curve))) / p_z for r in runs]
    rows = []
    for label, g in df.groupby("label", sort=False):
        m = g.mean(numeric_only=True)
        nan_j = g["phi_J"].isna().any()
        rows.append({
            "setting": label, "seeds": len(g),
            "cpu_s": m["cpu_s"], "atom_steps": m["atom_steps"],
            "err_phi_J": math.inf if nan_j else abs(m["phi_J"] - refm["phi_J"]),
            "err_C_J": math.inf if nan_j else abs(m["C_J"] - refm["C_J"]),
            "err_phi_z": abs(m["phi_z"] - refm["phi_z"]),
            "err_p_curve": m["p_curve"],
            "err_baseline": abs(math.log10(m["baseline"] / refm["baseline"])),
            "err_events": abs(m["events"] - refm["events"]),
            "spread_phi_J": g["phi_J"].std(), "spread_C_J": g["C_J"].std(),
            # standard error of the difference of two means of len(g) seeds
            "se_phi_J": math.hypot(g["phi_J"].std(), ref["phi_J"].std()) / math.sqrt(len(g)),
            "se_C_J": math.hypot(g["C_J"].std(), ref["C_J"].std()) / math.sqrt(len(g)),
            "phi_J": m["phi_J"], "C_J": m["C_J"], "phi_z": m["phi_z"],
            "events": m["events"]})
    out = pd.DataFrame(rows)
    ref_row = out["setting"] == "reference"
    out["cost_vs_reference"] = out["atom_steps"] / float(out.loc[ref_row, "atom_steps"].iloc[0])
    return out.sort_values("atom_steps").reset_index(drop=True)


def _atom_steps(a: RunAnalysis) -> float:
    """Steps actually run (prepare loading + window) times N."""
    steps = float(a.loading["step"].max() - a.loading["step"].min()) if len(a.loading) else 0.0
    steps += float(a.window["step"].max() - a.window["step"].min()) if len(a.window) else 0.0
    return steps * a.params["n"]


def pareto(df: pd.DataFrame, cost: str = "atom_steps", error: str = "err_phi_J") -> pd.DataFrame:
    """Settings not beaten by a cheaper one with a smaller or equal error."""
    best, keep = math.inf, []
    for _, r in df.sort_values(cost).iterrows():
        if r[error] < best:
            best = r[error]
            keep.append(r["setting"])
    return df[df["setting"].isin(keep)]


def pick_presets(df: pd.DataFrame) -> dict[str, str]:
    """fast: cheapest with |d phi_z| <= 0.001 and a finite phi_J; balanced: that, and
    |d phi_J| <= 0.015; accurate: cheapest with |d phi_J| <= 0.01 and |d C_J| <= 0.1 (the
    issue's tolerance), else the reference itself."""
    rules = {
        "fast": (df["err_phi_z"] <= 1e-3) & np.isfinite(df["err_phi_J"]),
        "balanced": (df["err_phi_z"] <= 1e-3) & (df["err_phi_J"] <= 0.015),
        "accurate": (df["err_phi_J"] <= 0.01) & (df["err_C_J"] <= 0.1),
    }
    out = {}
    for name, ok in rules.items():
        cand = df[ok].sort_values("atom_steps")
        out[name] = str(cand["setting"].iloc[0]) if len(cand) else "reference"
    return out


def run(out: str | Path, seeds: tuple[int, ...] = (1, 2, 3),
        settings: tuple[Setting, ...] = SETTINGS, workers: int | None = None,
        progress: bool = True) -> pd.DataFrame:
    """Run (or reuse) the bench sweep in ``out`` and evaluate it."""
    plan = sweep.expand(spec(settings, seeds, workers), out, Path(out) / "store")
    sweep.run_sweep(plan, progress=progress)
    return evaluate(out, settings)


def pareto_plot(df: pd.DataFrame, path: str | Path) -> Path:
    """Cost (atom-steps per seed) against the errors on phi_J, C_J and phi_z: the Pareto
    front, the issue's tolerances and the statistical floor (the reference, at zero error by
    definition, is drawn at 1e-5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    for ax, err, tol in zip(axes, ("err_phi_J", "err_C_J", "err_phi_z"), (0.01, 0.1, 0.01)):
        finite = df[np.isfinite(df[err])]
        ax.scatter(finite["atom_steps"], finite[err].clip(lower=1e-5), color="tab:blue")
        for _, r in finite.iterrows():
            ax.annotate(r["setting"], (r["atom_steps"], max(r[err], 1e-5)), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
        front = pareto(finite, error=err).sort_values("atom_steps")
        ax.step(front["atom_steps"], front[err].clip(lower=1e-5), where="post",
                color="tab:red", lw=1, label="Pareto front")
        ax.axhline(tol, ls="--", color="k", lw=0.8, label=f"tolerance {tol:g}")
        se = "se_" + err[4:]
        if se in df:
            floor = float(df.loc[df["setting"] == "reference", se].iloc[0])
            ax.axhline(floor, ls=":", color="grey", lw=1,
                       label=f"statistical floor (seed s.e. {floor:.2g})")
        ax.set(xscale="log", yscale="log", xlabel="cost [atom-steps per run]",
               ylabel=f"|{err[4:]} - reference|")
        ax.legend(fontsize=7)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def markdown(df: pd.DataFrame, presets: dict[str, str], chapter_steps: float,
             steps_per_second: float | None = None) -> str:
    """The accuracy table, the presets picked from it and their cost against the chapter;
    hours at ``steps_per_second`` (lmpflow's serial rate at N = 4096 from ``bench speed``,
    else :data:`STEPS_PER_SECOND_4096`)."""
    rate = steps_per_second or STEPS_PER_SECOND_4096
    source = ("measured by `lmpflow bench speed` in this run" if steps_per_second
              else "from an earlier `lmpflow bench speed`")
    show = df[["setting", "seeds", "atom_steps", "cost_vs_reference", "err_phi_J", "se_phi_J",
               "err_C_J", "se_C_J", "err_phi_z", "err_p_curve", "err_baseline", "err_events"]]
    ref = df[df["setting"] == "reference"].iloc[0]
    lines = ["## Run time against error", "",
             "Produced by `lmpflow bench accuracy` (config `accuracy`, N = 400 unless the "
             f"setting says otherwise, {int(ref['seeds'])} seeds per setting, means over seeds; "
             "cost in atom-steps of one seed's runs, exact; `se_*` is the standard error of "
             "the difference, from the seed spreads). Reference: approach and load at 3e-5, "
             "the chapter's dt; "
             f"phi_J = {ref['phi_J']:.4f} ± {ref['spread_phi_J']:.4f}, C_J = "
             f"{ref['C_J']:.3f} ± {ref['spread_C_J']:.3f} (seed spread).", "",
             show.to_markdown(index=False, floatfmt=".3g"), "",
             "![Pareto front](benchmarks/accuracy_pareto.png)", "", "Presets (`lmpflow run CONFIG "
             "--preset NAME`), picked from this table by `lmpflow.accuracy.pick_presets`:", "",
             "| preset | setting | err φ_J | err C_J | err φ_z | cost vs reference | "
             "steps of the `chapter` config with it, vs without | Table 12.2 quantities at "
             "N = 4096 (loading to p_z), serial |",
             "|---|---|---|---|---|---|---|---|"]
    def hours(name: str | None) -> str:
        return f"{preset_steps(name, 'pz') / rate / 3600:.3g} h"

    for name, label in presets.items():
        r = df[df["setting"] == label].iloc[0]
        lines.append(f"| {name} | {label} | {r['err_phi_J']:.3g} | {r['err_C_J']:.3g} | "
                     f"{r['err_phi_z']:.3g} | {r['cost_vs_reference']:.3g} | "
                     f"{preset_steps(name) / chapter_steps:.3g} | {hours(name)} |")
    lines += ["", f"The `chapter` config as shipped needs {hours(None)} for the same loading "
              f"(serial, at {rate:.0f} steps/s, lmpflow's default run at N = 4096 {source}; "
              "2 ranks are 1.8x faster). Presets leave the window rate alone: it is the "
              "studied variable (Figure 12.3), and at the chapter's 1e-8 the window dominates "
              "a full run."]
    return "\n".join(lines + [""])


def preset_steps(name: str | None, until: str | None = None) -> float:
    """Estimated steps of the ``chapter`` config with preset ``name`` applied (None: as
    shipped), over all its stages or those before the stage named ``until``."""
    from .config import load

    raw = load("chapter", preset=name).to_dict()
    if until is not None:
        names = [st["name"] for st in raw["stages"]]
        raw["stages"] = raw["stages"][:names.index(until)]
    return sweep.estimate_steps(raw)


#: lmpflow's serial steps/s at N = 4096 when no ``bench speed`` result is at hand (its median
#: for the default run with the plugin, BENCHMARKS.md).
STEPS_PER_SECOND_4096 = 1575.0
