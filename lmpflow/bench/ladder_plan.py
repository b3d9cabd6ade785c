"""Planning the rate ladder (``lmpflow bench convergence --phase``): the rungs of each phase
as one sweep.

Every rung is one branch of the shipped ``ladder`` config: a frictionless packing relaxed at
phi_1 = 0.5 (shared by every mu, as in the chapter: "all starting from the same initial
configuration at phi_0, which originates from mu = 0"), friction switched on at the restart,
then

* ``approach``: compression at max(rate, 1e-4) up to ``phi_a``, a volume fraction below
  jamming (for the fast rungs phi_a = 0.51: the whole loading runs at the rung's rate);
* ``jam``: compression at the rung's rate through jamming, until p = 2e-3;
* ``load``: compression at max(rate, 1e-5) until p_z = 0.022, then the checkpoint ``pz``.

``phi_a`` of the slow rungs is chosen from data: the phi where p first reaches 1e-4 at the
1e-4 rung of the same mu and seed, less :data:`APPROACH_MARGIN` (rounded down to 0.005). A
faster compression builds pressure earlier (dynamic pressure), so this is below the slower
rungs' jamming point; each row records the pressure at the start of ``jam``
(``p_jam_start``, :func:`lmpflow.bench.ladder_rows.row_of`) so that a start inside the
jammed state would show.

The runs are one sweep (content-addressed in the shared store, so a rerun reuses and resumes
them); phases are run in order of cost: ``fast`` (1e-3, 1e-4), ``mid`` (1e-5), ``slow``
(1e-6), ``finite`` (N = 4096 at 1e-3 and 1e-4), ``front`` (the accuracy front's 1e-4 at dt x 2)
and ``front4096`` (the same at N = 4096). A rung's unloadings run in folders of their own
(:func:`unload_folder`; :mod:`lmpflow.bench.ladder_unload` runs them).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from lmpflow.bench.ladder_protocol import (
    MUS,
    PHASES,
    SEEDS,
    UNLOAD_MAX_INERTIAL,
    Rung,
    rung_key,
    with_defaults,
)
from lmpflow.errors import ConfigError
from lmpflow.io.store import read_series
from lmpflow.model.physics import CHAPTER_DT as DT
from lmpflow.studies import sweep

APPROACH_MARGIN = 0.015
ONSET_P = 1e-4
SCOUT_RATE = 1e-4


def phase_rungs(phase: str, phi_a: dict[tuple[float, int, int], float],
                mus: tuple[float, ...] | None = None, seeds: tuple[int, ...] | None = None,
                partial: bool = False) -> list[Rung]:
    """The rungs of a phase (only those of ``mus`` and ``seeds`` if given); ``phi_a[(mu,
    seed, n)]`` for the slow phases (from the scouts; KeyError if a rung's is missing, or
    the rung is left out if ``partial``)."""
    if phase == "fast":
        rungs = [Rung(mu, r, s) for r in (1e-3, 1e-4) for mu in MUS for s in SEEDS]
    elif phase == "mid":
        rungs = [Rung(mu, 1e-5, s) for mu in MUS for s in SEEDS]
    elif phase == "slow":
        rungs = [Rung(mu, 1e-6, 1) for mu in (1.0, 0.1, 0.0, 1e-4)]
    elif phase == "finite":
        rungs = ([Rung(mu, 1e-3, 1, n=4096) for mu in MUS] +
                 [Rung(mu, 1e-4, 1, n=4096) for mu in (1.0, 0.1, 0.0, 1e-4)])
    elif phase == "front":
        rungs = [Rung(mu, 1e-4, s, dt_factor=2.0) for mu in MUS for s in SEEDS]
    elif phase == "front4096":  # the fast preset's protocol at N = 4096 (Table 12.2's cost)
        rungs = [Rung(mu, 1e-4, s, n=4096, dt_factor=2.0) for mu in MUS for s in SEEDS]
    else:
        raise ValueError(f"phase {phase!r}: allowed {PHASES}")
    rungs = [r for r in rungs if (mus is None or r.mu in mus) and
             (seeds is None or r.seed in seeds)]
    if phase in ("mid", "slow"):
        if partial:
            rungs = [r for r in rungs if (r.mu, r.seed, r.n) in phi_a]
        rungs = [replace(r, phi_a=phi_a[(r.mu, r.seed, r.n)]) for r in rungs]
    return rungs


def spec(rungs: list[Rung], workers: int | None = None) -> dict[str, Any]:
    """A zip-mode sweep over the rungs on the ``ladder`` config (prepare shared across mu)."""
    keys = list(rungs[0].overrides())
    axes = {k: [r.overrides()[k] for r in rungs] for k in keys}
    out: dict[str, Any] = {"name": "convergence", "base": "ladder", "mode": "zip", "axes": axes,
                           "reuse_prepared": ["material.mu", "output.sample_every"]}
    if workers:
        out["execution"] = {"workers": workers}
    return out


def approach_end(phi_onset: float) -> float:
    """phi_a = onset - margin, rounded down to 0.005 (and at least 0.51)."""
    return max(0.51, math.floor((phi_onset - APPROACH_MARGIN) / 0.005) * 0.005)


def scout_onsets(runs: list[tuple[Rung, Path]]) -> dict[tuple[float, int, int], float]:
    """phi_a per (mu, seed, n) from the scout-rate runs: phi where p first reaches ONSET_P."""


    out: dict[tuple[float, int, int], float] = {}
    for rung, folder in runs:
        if rung.rate != SCOUT_RATE:
            continue
        df = read_series(folder)
        df = df[df["branch"] == df["branch"].max()]
        hit = np.flatnonzero(df["p"].to_numpy() >= ONSET_P)
        if len(hit):
            out[(rung.mu, rung.seed, rung.n)] = approach_end(float(df["phi"].iloc[hit[0]]))
    return out


def folders(rungs: list[Rung], out: Path, store: Path | None = None) -> list[tuple[Rung, Path]]:
    """(rung, branch folder) of every rung, finished or not."""
    sw = sweep.expand(spec(rungs), out, store)
    return [(r, leaf_folder(sw, r)) for r in rungs]


def leaf_folder(sw: Any, rung: Rung) -> Path:
    """The branch folder of ``rung`` in an expanded ladder sweep."""
    want = rung.overrides()
    return next(sw.jobs[j].folder for j in sw.leaves if sw.jobs[j].params == want)


def _scouts(phase: str) -> list[Rung]:
    return [Rung(mu, SCOUT_RATE, s) for mu in MUS for s in SEEDS]


def rungs_of(sw: Any) -> list[Rung]:
    out = []
    for j in sw.leaves:
        p = sw.jobs[j].params
        out.append(Rung(p["material.mu"], p["stages.jam.strain_rate"], p["particles.seed"],
                        p["particles.n"], p["stages.approach.until_phi"],
                        p.get("integration.dt", DT) / DT))
    return out


def recorded_phi_a(known: "Any") -> dict[tuple[float, int, int], float]:
    """phi_a per (mu, seed, n) as the recorded slow rungs of ``ladder.csv`` used it (the same
    scout gave it, so a new rung of that (mu, seed, n) needs no scout rerun)."""
    if known is None or known.empty:
        return {}
    slow = known[known["rate"] < SCOUT_RATE]
    return {(float(r.mu), int(r.seed), int(r.n)): float(r.phi_a) for r in slow.itertuples()}


def recorded(known: "Any") -> set[tuple[float, float, int, int, float]]:
    """The rungs ``ladder.csv`` already holds."""
    if known is None or known.empty:
        return set()
    k = with_defaults(known)
    return {(float(r.mu), float(r.rate), int(r.seed), int(r.n), float(r.dt_factor))
            for r in k.itertuples()}


def plan(phase: str, out: Path, store: Path | None = None, workers: int | None = None,
         known: "Any" = None, skip_known: bool = False, mus: tuple[float, ...] | None = None,
         seeds: tuple[int, ...] | None = None, partial: bool = False) -> "Any":
    """The sweep of one phase, with phi_a from the finished scout runs or, failing them, from
    the rungs recorded in ``known`` (``ladder.csv``); ConfigError if neither has it.
    ``skip_known`` leaves out the rungs ``known`` already holds, ``mus``/``seeds`` the others
    (None if no rung is left)."""
    phi_a: dict[tuple[float, int, int], float] = {}
    if phase in ("mid", "slow"):
        done = [(r, f) for r, f in folders(_scouts(phase), out, store)
                if sweep.run_status(f) == "done"]
        phi_a = {**recorded_phi_a(known), **scout_onsets(done)}
    try:
        rungs = phase_rungs(phase, phi_a, mus, seeds, partial)
    except KeyError as err:
        raise ConfigError(f"phase {phase!r} needs the scout run (rate {SCOUT_RATE:g}) of "
                          f"(mu, seed, n) = {err}: run phase 'fast' first") from None
    if skip_known:
        have = recorded(known)
        rungs = [r for r in rungs if rung_key(r) not in have]
    if not rungs:
        return None
    return sweep.expand(spec(rungs, workers), out, store)


def plans(out: Path, store: Path | None = None, known: "Any" = None
          ) -> list[tuple[str, Any]]:
    """(phase, sweep) of every phase, with the rungs that can be planned (a rung whose scout
    has not run and that ``known`` does not record is left out)."""
    out_ = []
    for phase in PHASES:
        sw = plan(phase, out / phase, store, known=known, partial=True)
        if sw is not None:
            out_.append((phase, sw))
    return out_


def unload_folder(out: Path, rung_folder: Path,
                  max_inertial: float = UNLOAD_MAX_INERTIAL) -> Path:
    return out / "unload" / f"{rung_folder.name}-I{max_inertial:g}"
