"""Stress tests of the integration: where velocity-Verlet with this contact model breaks.

All trials start from one dense packing (N spheres compressed to phi ~ 0.66 with the base
material, then frozen in a restart file) and run LAMMPS in-process with one setting changed:

* ``dt``: undamped, frictionless elastic packing, dt/t_c,min from 0.02 to 0.6; the relative
  drift of the total energy :math:`E = E_k + E_r + \\tfrac12 k_n\\sum\\delta^2` over
  20 t_c,min. Velocity-Verlet keeps it bounded, O((omega dt)^2), below the stability limit
  and lets it grow without bound above it.
* ``kt``: the same with sticking friction (mu = 1e3, k_t/k_n = 0.2, 0.5, 0.8): the
  tangential-rotational mode is :math:`\\sqrt{3.5 k_t/k_n}` times faster than the normal one,
  so the limit in the normal dt/t_c moves down by that factor. E includes
  :math:`\\tfrac12 k_t\\sum|\\xi|^2` (exact with gamma_t = 0).
* ``gamma_b``, ``gamma_n``: a damping term alone, at gamma*dt/m (smallest particle, smallest
  pair) from 0.1 to 3: the kinetic energy must decay; an explicit update overshoots (the
  velocity changes sign each step) above gamma*dt/m ~ 1 and grows above ~ 2.
* ``rate``: compression of the packing by 5% in volume at true strain rates up to 0.1: the
  largest overlap (fraction of the smaller diameter) and the inertial number at the end.

A trial is *unstable* when the energy grows by more than 100% (or LAMMPS fails: lost atoms,
NaN), *inaccurate* above 1% energy drift (or, for damping, when the kinetic energy is not
monotonic), else *stable*. :func:`run_map` returns one row per trial.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.deck.render import deform_line, restart_block
from lmpflow.io.folder import checkpoint
from lmpflow.model import physics
from lmpflow.model.config import Scene, from_dict
from lmpflow.simulate import session
from lmpflow.simulate.inputs import resolve
from lmpflow.simulate.observe import local_contacts

UNSTABLE_DRIFT = 1.0
INACCURATE_DRIFT = 1e-2
MAX_OVERLAP_BAD = 0.10
QUASI_STATIC_I = 1e-3
STABILITY_N = 200


def packing(folder: Path, n: int = STABILITY_N, seed: int = 7) -> tuple[Scene, Path]:
    """The base scene and a restart file of its dense packing (made once per folder)."""
    from lmpflow.simulate.runner import run

    raw = {"name": "stability", "particles": {"n": n, "seed": seed},
           "output": {"sample_every": 2000, "checkpoint_every": 0},
           "stages": [{"type": "generate", "phi": 0.3, "velocity": 0.01},
                      {"type": "compress", "name": "pack", "strain_rate": 1e-2,
                       "until_phi": 0.66},
                      {"type": "relax", "name": "settle", "max_steps": 4000},
                      {"type": "checkpoint", "name": "packed"}]}
    scene = from_dict(raw)
    path = folder / "pack" / checkpoint("packed")
    if not path.exists():
        run(scene, folder / "pack", progress=False)
    return scene, path


def _open(scene: Scene, restart: Path, **model: Any) -> Any:
    """LAMMPS continuing from ``restart`` through the deck's restart block, with the contact
    law's variables ``model`` changed (:func:`lmpflow.deck.render.restart_block`: the trials'
    settings, mu = 1e3 or a background damping alone, lie outside a scene's ranges)."""
    lmp = session.open_lammps(None)
    lmp.commands_string(restart_block(scene, resolve(scene), "trial", str(restart), **model))
    return lmp


def _energy(lmp: Any, scene: Scene, kn: float, kt: float) -> tuple[float, float, float]:
    """(total energy, kinetic energy, max overlap / smaller diameter)."""
    mat = scene.material.model_copy(update={"kn": kn, "kt_over_kn": kt / kn,
                                            "gamma_n": 0.0, "mu": 1.0 if kt > 0 else 0.0})
    c = local_contacts(lmp, mat)
    ek = float(lmp.extract_compute("lf_ke", 0, 0))
    er = float(lmp.extract_compute("lf_erot", 0, 0))
    e = ek + er + 0.5 * kn * float(np.sum(c.delta**2)) + float(np.sum(c.et))
    return e, ek, c.max_overlap


def undamped_tc(scene: Scene) -> float:
    """t_c of the smallest pair without damping, pi sqrt(m_r/k_n): the dt scale of the map."""
    return physics.collision_time(scene.material.kn, 0.0, scene.derived().smallest_pair.m_r)


def _verdict(drift: float, failed: bool) -> str:
    if failed or not math.isfinite(drift) or drift > UNSTABLE_DRIFT:
        return "unstable"
    return "inaccurate" if drift > INACCURATE_DRIFT else "stable"


def energy_trial(scene: Scene, restart: Path, *, dt: float, kt_over_kn: float = 0.0,
                 periods: float = 20.0, samples: int = 40) -> dict[str, Any]:
    """Undamped elastic run: relative energy drift over ``periods`` t_c,min."""
    m = scene.material
    kt = kt_over_kn * m.kn
    t_c = undamped_tc(scene)
    steps = max(samples, int(periods * t_c / dt))
    every = max(1, steps // samples)
    lmp = _open(scene, restart, dt=dt, gamma_n=0.0, x_gamma_t=0.0, gamma_b=0.0, gamma_br=0.0,
                kt=kt, mu=1e3 if kt > 0 else 0.0)
    failed, msg = False, ""
    try:
        e0, _, _ = _energy(lmp, scene, m.kn, kt)
        drift, over = 0.0, 0.0
        for _ in range(samples):
            lmp.command(f"run {every} pre no post no")
            e, _, ov = _energy(lmp, scene, m.kn, kt)
            drift, over = max(drift, abs(e - e0) / e0), max(over, ov)
            if not math.isfinite(e) or drift > 1e3:
                break
    except Exception as err:  # noqa: BLE001 - LAMMPS errors (lost atoms) are the result
        failed, msg, drift = True, str(err).strip()[:120], math.inf
    finally:
        lmp.close()
    ratio = physics.tangential_frequency_ratio(kt_over_kn)
    return {"dt_over_tc": dt / t_c, "dt_over_tc_eff": dt / t_c * max(1.0, ratio),
            "kt_over_kn": kt_over_kn, "energy_drift": drift, "max_overlap": over,
            "verdict": _verdict(drift, failed), "error": msg}


def damping_trial(scene: Scene, restart: Path, *, which: str, x: float,
                  steps: int = 400) -> dict[str, Any]:
    """One damping term alone at gamma*dt/m = ``x`` on the frictionless packing: the total
    mechanical energy E_k + E_r + E_n must not grow; it decays monotonically when stable."""
    m, d = scene.material, scene.derived()
    dt = scene.integration.dt
    mass = d.m_min if which == "gamma_b" else d.smallest_pair.m_r
    gamma = x * mass / dt
    change = {"gamma_b": gamma, "gamma_n": 0.0} if which == "gamma_b" else {"gamma_n": gamma,
                                                                           "gamma_b": 0.0}
    lmp = _open(scene, restart, gamma_br=0.0, x_gamma_t=0.0, mu=0.0, **change)
    failed, msg = False, ""
    es = []
    try:
        lmp.command("velocity all create 1e-3 4 dist gaussian mom yes rot no")
        es.append(_energy(lmp, scene, m.kn, 0.0)[0])
        for _ in range(steps // 10):
            lmp.command("run 10 pre no post no")
            es.append(_energy(lmp, scene, m.kn, 0.0)[0])
            if not math.isfinite(es[-1]):
                break
    except Exception as err:  # noqa: BLE001
        failed, msg = True, str(err).strip()[:120]
    finally:
        lmp.close()
    e = np.asarray(es)
    growth = float(e.max() / e[0]) if len(e) and e[0] > 0 else math.inf
    mono = bool(len(e) > 1 and np.all(np.diff(e) <= 1e-9 * e[0]))
    verdict = ("unstable" if failed or not np.all(np.isfinite(e)) or growth > 2.0
               else "stable" if mono else "inaccurate")
    return {"term": which, "gamma_dt_over_m": x, "gamma": gamma, "energy_growth": growth,
            "monotonic": mono, "verdict": verdict, "error": msg}


def rate_trial(scene: Scene, restart: Path, *, rate: float, strain: float = 0.05
               ) -> dict[str, Any]:
    """Compress the packing by ``strain`` (true volumetric) at ``rate``: largest overlap."""
    dt = scene.integration.dt
    lmp = _open(scene, restart)
    steps = max(10, int(strain / (rate * dt)))
    every = max(1, steps // 50)
    lmp.command(deform_line(-rate))  # the decks' own compression
    over, failed, msg = 0.0, False, ""
    try:
        s0 = int(lmp.get_thermo("step"))
        done = 0
        while done < steps:
            n = min(every, steps - done)
            lmp.command(f"run {n} start {s0} stop {s0 + steps} pre {'yes' if not done else 'no'}"
                        " post no")
            done += n
            over = max(over, local_contacts(lmp, scene.material).max_overlap)
        press = float(lmp.extract_compute("lf_press", 0, 0))
    except Exception as err:  # noqa: BLE001
        failed, msg, press = True, str(err).strip()[:120], math.nan
    finally:
        lmp.close()
    d, rho, kn = scene.particles.d, scene.material.density, scene.material.kn
    inertial = physics.inertial_number(rate, d, rho, press * d / kn, kn) if press > 0 else math.nan
    verdict = ("unstable" if failed or over > MAX_OVERLAP_BAD else
               "inaccurate" if not inertial < QUASI_STATIC_I else "stable")
    return {"strain_rate": rate, "max_overlap": over, "inertial_number": inertial,
            "p": press * d / kn, "verdict": verdict, "error": msg}


def run_map(folder: str | Path, n: int = STABILITY_N,
            progress: Callable[[str], None] | None = None) -> dict[str, pd.DataFrame]:
    """All trials (see module doc); returns one DataFrame per axis."""
    folder = Path(folder)
    scene, restart = packing(folder, n)
    t_c = undamped_tc(scene)
    say = progress or (lambda s: None)
    out: dict[str, list[dict[str, Any]]] = {"dt": [], "kt": [], "damping": [], "rate": []}
    for x in (0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.62, 0.64, 0.66, 0.7, 0.8):
        out["dt"].append(energy_trial(scene, restart, dt=x * t_c))
        say(f"dt/t_c = {x}: {out['dt'][-1]['verdict']}")
    for kt in (0.2, 0.5, 0.8):
        for x in (0.05, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6):
            out["kt"].append(energy_trial(scene, restart, dt=x * t_c, kt_over_kn=kt))
            say(f"k_t/k_n = {kt}, dt/t_c = {x}: {out['kt'][-1]['verdict']}")
    for which in ("gamma_b", "gamma_n"):
        for x in (0.1, 0.3, 0.5, 0.7, 0.9, 1.1, 1.5, 1.9, 2.1, 3.0):
            out["damping"].append(damping_trial(scene, restart, which=which, x=x))
            say(f"{which} dt/m = {x}: {out['damping'][-1]['verdict']}")
    for rate in (1e-4, 1e-3, 1e-2, 1e-1, 0.3, 1.0):
        out["rate"].append(rate_trial(scene, restart, rate=rate))
        say(f"rate {rate:g}: {out['rate'][-1]['verdict']}")
    return {k: pd.DataFrame(v) for k, v in out.items()}


def markdown(res: dict[str, pd.DataFrame]) -> str:
    """The stability map as Markdown tables, with the bounds the config checker uses."""
    def table(df: pd.DataFrame, cols: list[str]) -> str:
        return df[cols].to_markdown(index=False, floatfmt=".3g")

    first = {k: _first_bad(v) for k, v in res.items() if k != "damping"}
    for term, g in res["damping"].groupby("term"):
        first[term] = _first_bad(g)
    lines = [
        "## Stability map", "",
        f"Produced by `lmpflow bench stability` (N = {STABILITY_N} packing at phi ~ 0.66; "
        "undamped energy drift over 20 t_c,min; damping alone; 5% compression). Verdicts: "
        f"unstable = energy grows > {UNSTABLE_DRIFT:.0%} or LAMMPS fails, inaccurate = drift > "
        f"{INACCURATE_DRIFT:.0%} (damping: energy not monotonic; rate: I_v > "
        f"{QUASI_STATIC_I:g}; overlap > {MAX_OVERLAP_BAD:.0%} of d is unstable).", "",
        "Time step, frictionless (t_c = pi sqrt(m_r/k_n) of the smallest pair):", "",
        table(res["dt"], ["dt_over_tc", "energy_drift", "max_overlap", "verdict"]), "",
        "Time step with sticking friction (tangential-rotational mode sqrt(3.5 k_t/k_n) "
        "faster):", "",
        table(res["kt"], ["kt_over_kn", "dt_over_tc", "dt_over_tc_eff", "energy_drift",
                          "verdict"]), "",
        "Damping alone (gamma dt/m for the smallest sphere, or the smallest pair):", "",
        table(res["damping"], ["term", "gamma_dt_over_m", "energy_growth", "monotonic",
                               "verdict"]), "",
        "Strain rate (5% volumetric compression of the packing):", "",
        table(res["rate"], ["strain_rate", "max_overlap", "inertial_number", "p", "verdict"]),
        "", "First non-stable setting per axis: " + "; ".join(
            f"{k}: {v}" for k, v in first.items()) + ".", "",
        f"The config checker (`lmpflow/model/physics.py`) refuses dt/t_c,eff >= "
        f"{physics.DT_OVER_TC_UNSTABLE:g} and gamma dt/m >= "
        f"{physics.DAMPING_DT_OVER_M_UNSTABLE:g} unless `integration.force_unstable`, and warns "
        f"above dt/t_c,eff = {physics.DT_OVER_TC_INACCURATE:g}, gamma dt/m = "
        f"{physics.DAMPING_DT_OVER_M_INACCURATE:g} and for compressions that end above I_v = "
        f"{physics.QUASI_STATIC_INERTIAL_NUMBER:g}.", ""]
    return "\n".join(lines)


def _first_bad(df: pd.DataFrame) -> str:
    bad = df[df["verdict"] != "stable"]
    if bad.empty:
        return "none"
    r = bad.iloc[0]
    key = next(c for c in ("dt_over_tc_eff", "dt_over_tc", "gamma_dt_over_m", "strain_rate")
               if c in r)
    extra = f" (k_t/k_n = {r['kt_over_kn']:g})" if "kt_over_kn" in r and r["kt_over_kn"] else ""
    extra += f" ({r['term']})" if "term" in r else ""
    return f"{key} = {r[key]:.3g}{extra} {r['verdict']}"
