"""The rate ladder (``lmpflow bench convergence``): jamming and p_z numbers against the rate.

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
rungs' jamming point; :func:`lmpflow.estimators` reports the pressure at the start of ``jam``
so that a start inside the jammed state would show.

The runs are one sweep (content-addressed in the shared store, so a rerun reuses and resumes
them); phases are run in order of cost: ``fast`` (1e-3, 1e-4), ``mid`` (1e-5), ``slow``
(1e-6), ``finite`` (N = 4096 at 1e-3 and 1e-4), ``front`` (the accuracy front's 1e-4 at dt x 2)
and ``front4096`` (the same at N = 4096).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.errors import ConfigError
from lmpflow.io.folder import RunFolder
from lmpflow.io.store import read_series
from lmpflow.model.physics import CHAPTER_DT as DT
from lmpflow.post import jamming
from lmpflow.post.summary import summarize
from lmpflow.studies import sweep
from lmpflow.version import ESTIMATOR_VERSION

MUS = (0.0, 1e-4, 0.1, 1.0)
SEEDS = (1, 2, 3)
APPROACH_MARGIN = 0.015
ONSET_P = 1e-4
SCOUT_RATE = 1e-4
PHASES = ("fast", "mid", "slow", "finite", "front", "front4096")


@dataclass(frozen=True)
class Rung:
    """One run of the ladder: friction, rate through jamming, seed, size, approach end."""
    mu: float
    rate: float
    seed: int
    n: int = 1000
    phi_a: float = 0.51
    dt_factor: float = 1.0
    """Time step as a multiple of the chapter's (the accuracy front's cheaper settings)."""

    @property
    def approach_rate(self) -> float:
        return max(self.rate, 1e-4)

    @property
    def load_rate(self) -> float:
        return max(self.rate, 1e-5)

    @property
    def sample_every(self) -> int:
        """About 2e-5 of volumetric strain per sample through jamming, 10 to 1000 steps."""
        return int(min(1000, max(10, round(2e-5 / (self.rate * DT * self.dt_factor), -1))))

    def overrides(self) -> dict[str, Any]:
        out = {"material.mu": self.mu, "particles.seed": self.seed, "particles.n": self.n,
               "stages.approach.until_phi": self.phi_a,
               "stages.approach.strain_rate": self.approach_rate,
               "stages.jam.strain_rate": self.rate,
               "stages.load.strain_rate": self.load_rate,
               "output.sample_every": self.sample_every}
        if self.dt_factor != 1.0:  # the ladder's own rungs keep their keys (and hashes)
            out["integration.dt"] = DT * self.dt_factor
        return out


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
    return [(r, _leaf_folder(sw, r)) for r in rungs]


def _leaf_folder(sw: Any, rung: Rung) -> Path:
    """The branch folder of ``rung`` in an expanded ladder sweep."""
    want = rung.overrides()
    return next(sw.jobs[j].folder for j in sw.leaves if sw.jobs[j].params == want)


def _scouts(phase: str) -> list[Rung]:
    return [Rung(mu, SCOUT_RATE, s) for mu in MUS for s in SEEDS]


KEY = ("mu", "rate", "seed", "n", "setting")
"""Columns that name a row of ``ladder.csv`` (a rung under one protocol setting)."""


def rung_key(rung: Rung) -> tuple[float, float, int, int, float]:
    return (rung.mu, rung.rate, rung.seed, rung.n, rung.dt_factor)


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


# --------------------------------------------------------------------------------------------
# Unloading: the chapter's phi_J, from each rung's p_z packing

UNLOAD_MAX_INERTIAL = 3e-4
UNLOAD_MIN_RATE = 1e-6
UNLOAD_SLOW_IMAX = 3e-5
"""I_max of the slow unloading that checks C_J against the unloading's own rate (near p -> 0
the ladder's unloading at 3e-4 is dynamic: E_k/E_p ~ 1e-2 at p ~ 1e-4)."""


SLOW_UNLOAD_MUS = (0.0, 1e-4, 0.1)
"""mu of the rungs that get the slow unloading (C_J's reference). At mu = 1 the packing
collapses from p ~ 1e-4 to 0 within a few samples even there: no C_J (seed 1, measured)."""
SLOW_UNLOAD_RUNGS = {1e-4: (1, 2, 3), 1e-5: (1, 2, 3), 1e-6: (1,)}
"""Loading rate -> seeds whose ladder rung (N = 1000, the chapter's dt) gets the slow
unloading: the loading-rate dependence of the quasi-static C_J (a rung whose run folder is
gone is not unloaded: the table's seed counts say what ran). The ladder has one seed at 1e-6
(mu = 0, 1e-4 unloaded; the mu = 0.1 rung is gone), so mu <= 1e-4 is extrapolated over three
loading rates and mu = 0.1 over two."""
SLOW_SETTING = f"ladder, unload I_v <= {UNLOAD_SLOW_IMAX:g}"
"""Label of the ladder's rows unloaded slowly (the reference of C_J)."""
HYBRID_P = 2e-3
"""The front's slow unloading is fast (I_v <= FRONT_UNLOAD_IMAX) down to this pressure and
slow (I_v <= UNLOAD_SLOW_IMAX) below it: z* at p <= 3e-4, which C_J reads, recovered the
fully slow unloading's (seed 1, mu = 0: 6.00 against 5.97 at p ~ 2e-5) in 44 % of its steps."""


def unload_min_rate(max_inertial: float) -> float:
    """The rate floor of an unloading: 1e-6, or the chapter's 1e-7 for the slow one (whose
    bound on I_v would otherwise be capped by the floor near p -> 0)."""
    return CHAPTER_RATE if max_inertial <= UNLOAD_SLOW_IMAX else UNLOAD_MIN_RATE
UNLOAD_MAX_RATE = 1e-4


def hybrid(dt_factor: float, max_inertial: float) -> bool:
    """Whether an unloading is the front's hybrid (:data:`HYBRID_P`): the slow one of a rung
    at a larger time step (the ladder's own rungs get the fully slow one)."""
    return dt_factor != 1.0 and max_inertial == UNLOAD_SLOW_IMAX


def unload_stage(max_inertial: float, dt_factor: float = 1.0) -> dict[str, Any]:
    """The decompress stage (``unload``) of an unloading at ``max_inertial``."""
    stage = {"type": "decompress", "name": "unload",
             "strain_rate": unload_min_rate(max_inertial), "max_inertial": max_inertial,
             "max_rate": UNLOAD_MAX_RATE, "until_p": 1e-7, "min_phi": 0.5}
    if hybrid(dt_factor, max_inertial):
        stage.update(max_inertial=FRONT_UNLOAD_IMAX, slow_below_p=HYBRID_P,
                     slow_max_inertial=max_inertial)
    return stage


def unload_scene(rung_folder: Path, max_inertial: float = UNLOAD_MAX_INERTIAL) -> dict[str, Any]:
    """Decompression of a rung's p_z packing at an adaptive rate (I_v <= max_inertial, at
    least :func:`unload_min_rate`; the front's hybrid, :func:`hybrid`, for a slow unloading
    at a larger dt) until p <= 1e-7: the packing unjams where p -> 0."""
    cfg = RunFolder(rung_folder).read_scene()
    dt_factor = round(float(cfg["integration"].get("dt", DT)) / DT, 9)
    return {"name": f"unload-{rung_folder.name[:8]}", "material": cfg["material"],
            "particles": cfg["particles"], "integration": cfg["integration"],
            "output": {**cfg["output"], "sample_every": 500, "checkpoint_every": 2_000_000},
            "stages": [{"type": "restart", "name": "pz",
                        "path": str(RunFolder(rung_folder).checkpoint("pz"))},
                       unload_stage(max_inertial, dt_factor)]}


def unload_folder(out: Path, rung_folder: Path,
                  max_inertial: float = UNLOAD_MAX_INERTIAL) -> Path:
    return out / "unload" / f"{rung_folder.name}-I{max_inertial:g}"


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


FRONT_UNLOAD_IMAX = 1e-3
"""I_max of the accuracy front's unloadings (the rate ladder found phi_J unchanged to 1e-4
between 1e-4 and 1e-3)."""


def unloads_of(rung: Rung) -> tuple[float, ...]:
    """I_max of the unloadings a rung's p_z packing gets: the ladder's (the chapter's dt, rate
    at most FIT_MAX_RATE: 1e-3 is a dense flow, shown without one) and the accuracy front's
    (the 1e-3 rungs at N = 1000 and the larger-dt rungs)."""
    out = []
    if rung.dt_factor == 1.0 and rung.rate <= FIT_MAX_RATE:
        out.append(UNLOAD_MAX_INERTIAL)
    if rung.dt_factor != 1.0 or (rung.n == 1000 and rung.rate == 1e-3):
        out.append(FRONT_UNLOAD_IMAX)
    slow_ladder = (rung.dt_factor == 1.0 and rung.n == 1000 and rung.mu in SLOW_UNLOAD_MUS
                   and rung.seed in SLOW_UNLOAD_RUNGS.get(rung.rate, ()))
    if slow_ladder or rung.dt_factor != 1.0:
        out.append(UNLOAD_SLOW_IMAX)  # C_J's reference, or the front's hybrid
    return tuple(out)


def setting(rung: Rung, imax: float | None) -> str:
    """Label of the protocol a row measures: ``ladder`` (the chapter's dt; unloaded at
    UNLOAD_MAX_INERTIAL if at all) or the front's cheaper variant."""
    if rung.dt_factor == 1.0 and imax in (None, UNLOAD_MAX_INERTIAL):
        return "ladder"
    if rung.dt_factor == 1.0 and imax == UNLOAD_SLOW_IMAX:
        return SLOW_SETTING
    dt = "" if rung.dt_factor == 1.0 else f", dt x{rung.dt_factor:g}"
    if imax is not None and hybrid(rung.dt_factor, imax):
        return (f"rate {rung.rate:g}{dt}, unload I_v <= {FRONT_UNLOAD_IMAX:g}, "
                f"{imax:g} below p = {HYBRID_P:g}")
    return f"rate {rung.rate:g}{dt}, unload I_v <= {imax:g}"


def unloadable(out: Path, store: Path | None = None, known: "Any" = None,
               phases: tuple[str, ...] | None = None, mus: tuple[float, ...] | None = None,
               seeds: tuple[int, ...] | None = None) -> list[tuple[Path, float]]:
    """(branch folder, I_max) of every unloading the planned rungs get (:func:`unloads_of`),
    of ``phases``, ``mus`` and ``seeds`` only if given."""
    return [(f, imax) for ph, sw in plans(out, store, known) if phases is None or ph in phases
            for r in _phase_rungs_of(sw)
            if (mus is None or r.mu in mus) and (seeds is None or r.seed in seeds)
            for f in [_leaf_folder(sw, r)] for imax in unloads_of(r)]


def run_unloads(out: Path, targets: list[tuple[Path, float]], workers: int = 2
                ) -> list[tuple[Path, int]]:
    """Run (or resume) the unloading of every finished rung folder at its I_max; (folder,
    return code) each."""

    def one(target: tuple[Path, float]) -> tuple[Path, int]:
        rf, max_inertial = target
        f = unload_folder(out, rf, max_inertial)
        status = sweep.run_status(f)
        if status == "done":
            return f, 0
        exe = [sys.executable, "-m", "lmpflow", "run"]
        if status == "resume":
            args = exe + ["--resume", "--out", str(f), "--no-progress"]
        else:
            f.parent.mkdir(parents=True, exist_ok=True)
            cfg = RunFolder(f).job_scene
            cfg.write_text(json.dumps(unload_scene(rf, max_inertial), indent=1))
            args = exe + [str(cfg), "--out", str(f), "--no-progress"]
        return f, subprocess.run(args, capture_output=True).returncode

    todo = [t for t in targets if sweep.run_status(t[0]) == "done"]
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(one, todo))


# --------------------------------------------------------------------------------------------
# Analysis: one row per rung, means over seeds, the extrapolation to the chapter's rate

CHAPTER_RATE = 1e-7
ESTIMATORS = ("phi_J_energy", "phi_J_p0", "phi_J_unload", "phi_J_unload_cross", "C_J_p0",
              "C_J_p0_unload", "C_J_p0_unload_rule2", "C_J_p0_unload_rule4",
              "C_J_p0_unload_rule4_once", "C_J_p0_unload_low", "C_J_p0_unload_low_rule2",
              "C_J_p0_unload_low_rule4",
              "C_J_p0_rule2", "C_J_p0_rule4", "C_J_p0_rule4_once", "C_J_at_phi")
"""Columns (each with ``_err`` and ``_flag``) of a rung's row."""

CHANGED = tuple(c for c in ESTIMATORS if c.startswith("C_J_p0"))
"""Columns whose estimator (:func:`lmpflow.post.jamming.coordination_at_jamming`: a free beta on
its bound no longer counts) changed after rows without an archived series were recorded:
such rows (``estimators`` column empty) do not enter the statistics for these columns."""


def usable(rows: "Any") -> "Any":
    """``rows`` with the :data:`CHANGED` columns of rows made before the change (no
    ``estimators`` recorded) set to NaN (their values came from the older estimator), and
    every estimator column present."""
    if rows.empty:
        return rows
    old = rows["estimators"].isna() if "estimators" in rows else pd.Series(True, rows.index)
    out = with_defaults(rows)
    for c in ESTIMATORS:  # columns added after a row was recorded
        for col in (c, f"{c}_err"):
            if col not in out:
                out[col] = np.nan
    for c in CHANGED:
        for col in (c, f"{c}_err"):
            if col in out:
                out.loc[old, col] = np.nan
    return out




def estimator_version() -> str:
    """The estimators' version (:data:`lmpflow.version.ESTIMATOR_VERSION`): a row computed
    by other estimator code is recomputed from its run or archive, and ``ladder.csv`` says
    which version made each row (column ``estimators``)."""
    return ESTIMATOR_VERSION


def rung_row(rung: Rung, folder: Path, unload: Path | None = None,
             archive: Path | None = None, imax: float | None = None) -> dict[str, Any]:
    """Every estimator of one finished rung (and its unloading at ``imax``, if it ran);
    cached in the rung's folder (``ladder_row*.json``) until its series, its unloading or
    the estimators' code change. Its series go to ``archive`` (:func:`write_archive`)."""
    done = unload is not None and sweep.run_status(unload) == "done"
    sources = [RunFolder(folder).h5] + ([RunFolder(unload).h5] if unload and done else [])
    if not done:
        unload = imax = None
    cache = RunFolder(folder).ladder_row(None if setting(rung, imax) == "ladder" else imax)
    key = [estimator_version()] + [f.stat().st_mtime_ns for f in sources]
    path = None if archive is None else archive_path(archive, rung, imax)
    if cache.exists():
        stored = json.loads(cache.read_text())
        if stored.get("key") == key:
            if path is not None and not path.exists():
                write_archive(path, read_rung(folder, unload))
            return stored["row"]
    rs = read_rung(folder, unload)
    if path is not None:
        write_archive(path, rs)
    row = row_of(rung, rs, folder.name, imax)
    cache.write_text(json.dumps({"key": key, "row": row}, default=float))
    return row


SERIES = ("phi", "p", "ek_ep", "z", "z_star", "z_star_2", "z_star_4", "z_star_4_once",
          "strain_rate", "stage")
"""Columns of a rung's series that the estimators read (and the archive keeps)."""


@dataclass
class RungSeries:
    """What a rung's estimators read: its loading branch, its unloading (or None), the
    stage types and names of its scene, and its cost."""
    load: pd.DataFrame
    unload: pd.DataFrame | None
    types: list[str]
    names: list[str]
    cpu_seconds: float
    steps: int
    unload_cpu_seconds: float | None = None
    unload_steps: int | None = None


def read_rung(folder: Path, unload: Path | None) -> RungSeries:
    """A finished rung's series from its run folder (and its unloading's, if it ran)."""
    cfg = RunFolder(folder).read_scene()
    df = read_series(folder)
    df = df[df["branch"] == df["branch"].max()].assign(branch=0)
    state = RunFolder(folder).read_state() or {}
    out = RungSeries(df, None, [s["type"] for s in cfg["stages"]],
                     [s["name"] for s in cfg["stages"]], _cost(state),
                     int(state.get("steps_run", 0)))
    if unload is not None and sweep.run_status(unload) == "done":
        u = read_series(unload)
        ust = RunFolder(unload).read_state() or {}
        out.unload = u[u["strain_rate"] < 0]
        out.unload_cpu_seconds = _cost(ust)
        out.unload_steps = int(ust.get("steps_run", 0))
    return out


def _cost(state: dict[str, Any]) -> float:
    """A finished run's CPU seconds (its wall seconds where the run predates CPU timing)."""
    return float(state.get("cpu_seconds", state.get("wall_seconds", 0.0)))


def archive_path(archive: Path, rung: Rung, imax: float | None = None) -> Path:
    """``mu<mu>_rate<rate>_seed<s>_n<N>[_dt<f>_I<imax>].npz`` (the tail for front rows: a
    rung unloaded at ``imax`` under a setting other than the ladder's)."""
    tail = ""
    if setting(rung, imax) != "ladder":
        tail = (f"_dt{rung.dt_factor:g}" if rung.dt_factor != 1.0 else "") + f"_I{imax:g}"
    return archive / f"mu{rung.mu:g}_rate{rung.rate:g}_seed{rung.seed}_n{rung.n}{tail}.npz"


def write_archive(path: Path, rs: RungSeries) -> Path:
    """The series a rung's row is computed from, compressed, at full precision (float32
    would tie samples that differ and reorder the fits' thinning): the estimators can be
    rerun on it when the run folders are gone (about 0.4 MB a row)."""
    arrays: dict[str, Any] = {"types": np.array(rs.types), "names": np.array(rs.names),
                              "cost": np.array([rs.cpu_seconds, rs.steps,
                                                np.nan if rs.unload_cpu_seconds is None
                                                else rs.unload_cpu_seconds,
                                                np.nan if rs.unload_steps is None
                                                else rs.unload_steps])}
    for part, df in (("load", rs.load), ("unload", rs.unload)):
        if df is None:
            continue
        for c in SERIES:
            if c in df:
                dtype = np.int16 if c == "stage" else np.float64  # float32 ties reorder fits
                arrays[f"{part}/{c}"] = df[c].to_numpy().astype(dtype)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)
    return path


def read_archive(path: Path) -> RungSeries:
    with np.load(path) as z:
        parts = {part: pd.DataFrame({c: z[f"{part}/{c}"].astype(float if c != "stage" else int)
                                     for c in SERIES if f"{part}/{c}" in z})
                 for part in ("load", "unload")}
        cost = z["cost"]
        types, names = [str(t) for t in z["types"]], [str(n) for n in z["names"]]
    un = parts["unload"] if len(parts["unload"].columns) else None
    return RungSeries(parts["load"].assign(branch=0), un, types, names, float(cost[0]),
                      int(cost[1]), None if np.isnan(cost[2]) else float(cost[2]),
                      None if np.isnan(cost[3]) else int(cost[3]))


def row_of(rung: Rung, rs: RungSeries, run: str = "", imax: float | None = None
           ) -> dict[str, Any]:
    """Every estimator of one rung (unloaded at ``imax``), from its series (pure: no I/O)."""
    s = summarize(rs.load, rs.types, p_z=0.022, mu=rung.mu, unload=rs.unload)
    jam = rs.load[rs.load["stage"] == rs.names.index("jam")]
    row: dict[str, Any] = {"mu": rung.mu, "rate": rung.rate, "seed": rung.seed, "n": rung.n,
                           "setting": setting(rung, imax), "dt_factor": rung.dt_factor,
                           "unload_imax": np.nan if imax is None else imax,
                           "phi_a": rung.phi_a, "load_rate": rung.load_rate,
                           "p_jam_start": float(jam["p"].iloc[0]) if len(jam) else None,
                           "cpu_seconds": rs.cpu_seconds, "steps": rs.steps, "run": run,
                           "estimators": estimator_version()}
    for name in ESTIMATORS:
        e = s["estimators"].get(name, {})
        row[name], row[f"{name}_err"] = e.get("value"), e.get("err")
        row[f"{name}_flag"] = e.get("flag", "not run")
    for k in ("phi_z", "phi_z_err", "ek_ep_z", "ek_ep_z_err", "phi_J", "phi_J_estimator",
              "C_J", "C_J_estimator"):
        row[k] = s.get(k)
    if rs.unload is not None:
        row["unload_cpu_seconds"] = rs.unload_cpu_seconds
        row["unload_steps"] = rs.unload_steps
    return row


def refresh(rows: "Any", archive: Path) -> "Any":
    """Rows made by other estimator code, recomputed from their archived series (rows
    without an archive stay as recorded: their ``estimators`` column says so)."""
    if rows.empty:
        return rows
    now = estimator_version()
    out = []
    for r in with_defaults(rows).to_dict("records"):
        rung = Rung(float(r["mu"]), float(r["rate"]), int(r["seed"]), int(r["n"]),
                    float(r["phi_a"]), float(r["dt_factor"]))
        imax = None if not np.isfinite(r["unload_imax"]) else float(r["unload_imax"])
        path = archive_path(archive, rung, imax)
        if r.get("estimators") != now and path.exists():
            r = {"phase": r.get("phase"),
                 **row_of(rung, read_archive(path), r.get("run", ""), imax)}
        out.append(r)
    return pd.DataFrame(out)


def ladder_table(out: Path, store: Path | None = None, known: "Any" = None,
                 archive: Path | None = None) -> "Any":
    """One row per finished rung of every phase (pandas DataFrame), merged into the rows
    recorded in ``known`` (``ladder.csv``): a rung's new row replaces its recorded one, and a
    recorded rung whose run folder is gone (another machine, a cleaned store) keeps its row."""
    rows = []
    for phase, sw in plans(out, store, known):
        for r in _phase_rungs_of(sw):
            f = _leaf_folder(sw, r)
            if sweep.run_status(f) != "done":
                continue
            imaxes: list[float | None] = list(unloads_of(r))
            if r.dt_factor == 1.0 and r.rate > FIT_MAX_RATE:
                imaxes.insert(0, None)  # the ladder's row of a rung it does not unload
            for imax in imaxes:
                u = None if imax is None else unload_folder(out, f, imax)
                if setting(r, imax) != "ladder" and (u is None or
                                                     sweep.run_status(u) != "done"):
                    continue  # a front row is its unloading
                rows.append({"phase": phase, **rung_row(r, f, u, archive, imax)})
    merged = merge_rows(known, pd.DataFrame(rows))
    return merged if archive is None else refresh(merged, archive)


def merge_rows(known: "Any", new: "Any") -> "Any":
    """``known`` with every rung of ``new`` replaced or added (rows keyed by :data:`KEY`)."""
    if known is None or known.empty:
        return new.reset_index(drop=True)
    if new.empty:
        return known.reset_index(drop=True)
    known, new = with_defaults(known), with_defaults(new)
    have = set(new[list(KEY)].itertuples(index=False))
    keep = [k not in have for k in known[list(KEY)].itertuples(index=False)]
    return pd.concat([known[keep], least_cost(new, known)], ignore_index=True)


COST = ("cpu_seconds", "unload_cpu_seconds")


def least_cost(new: "Any", known: "Any") -> "Any":
    """``new`` with each cost the smallest recorded for the same run (same ``run`` folder: the
    same content-addressed computation). Wall times of runs before CPU timing include the
    waits of a shared machine; the least of several measurements is the least perturbed."""
    if "run" not in known or "run" not in new:
        return new
    out = new.copy()
    old = known.drop_duplicates(subset=list(KEY) + ["run"]).set_index(list(KEY) + ["run"])
    for i, r in out.iterrows():
        k = tuple(r[c] for c in KEY) + (r["run"],)
        if k not in old.index:
            continue
        for c in COST:
            if c in out and c in old and np.isfinite(old.loc[k, c]):
                out.at[i, c] = float(np.nanmin([r[c], old.loc[k, c]]))
    return out


def with_defaults(rows: "Any") -> "Any":
    """Rows recorded before the accuracy front have no ``setting``/``dt_factor``/
    ``unload_imax``: they are ladder rows at the chapter's dt, unloaded at
    UNLOAD_MAX_INERTIAL where they have an unloading."""
    out = rows.copy()
    if "dt_factor" not in out:
        out["dt_factor"] = 1.0
    if "unload_imax" not in out:
        unl = out["unload_cpu_seconds"].notna() if "unload_cpu_seconds" in out else False
        out["unload_imax"] = np.where(unl, UNLOAD_MAX_INERTIAL, np.nan)
    if "setting" not in out:
        out["setting"] = "ladder"
    out["dt_factor"] = out["dt_factor"].fillna(1.0).astype(float)
    out["setting"] = out["setting"].fillna("ladder")
    for c in ("mu", "rate"):
        out[c] = out[c].astype(float)
    for c in ("seed", "n"):
        out[c] = out[c].astype(int)
    return out


def _phase_rungs_of(sw: Any) -> list[Rung]:
    out = []
    for j in sw.leaves:
        p = sw.jobs[j].params
        out.append(Rung(p["material.mu"], p["stages.jam.strain_rate"], p["particles.seed"],
                        p["particles.n"], p["stages.approach.until_phi"],
                        p.get("integration.dt", DT) / DT))
    return out


def seed_means(rows: "Any", columns: tuple[str, ...] = ESTIMATORS + ("phi_z",)) -> "Any":
    """Mean over seeds per (mu, rate, n) and column; ``_err`` combines the standard error of
    the seed mean with the runs' own errors: sqrt(sd^2/k + mean(err_i^2)/k). A single seed
    takes the largest seed spread measured at the same mu (same n first, else any n) at
    other rates (the statistical floor) as its sd; NaN when there is none.
    ``log10_ek_ep_z_err`` is the seed part alone (sd/sqrt(k)) of log10 E_k/E_p at p_z."""
    out = []
    for (mu, rate, n, label), g in with_defaults(rows).groupby(["mu", "rate", "n", "setting"]):
        rec: dict[str, Any] = {"mu": mu, "rate": rate, "n": n, "setting": label,
                               "seeds": len(g)}
        for c in columns:
            v = g[c].astype(float).dropna()
            e = g.loc[v.index, f"{c}_err"].astype(float).fillna(0.0)
            k = len(v)
            if k == 0:
                rec[c], rec[f"{c}_err"] = np.nan, np.nan
                continue
            sd = float(v.std(ddof=1)) if k > 1 else _floor(rows, mu, n, c)
            rec[c] = float(v.mean())
            rec[f"{c}_err"] = float(np.sqrt(sd**2 / k + np.mean(e**2) / k))
            rec[f"{c}_sd"] = sd
        if "ek_ep_z" in g:
            lr = np.log10(g["ek_ep_z"].astype(float).dropna())
            sd = float(lr.std(ddof=1)) if len(lr) > 1 else _floor(
                rows.assign(log10_ek=np.log10(rows["ek_ep_z"].astype(float))), mu, n, "log10_ek")
            rec["log10_ek_ep_z"] = float(lr.mean()) if len(lr) else np.nan
            rec["log10_ek_ep_z_err"] = sd / np.sqrt(len(lr)) if len(lr) else np.nan
            rec["load_rate"] = float(g["load_rate"].iloc[0])
        rec["cpu_seconds"] = float(g["cpu_seconds"].mean())
        if "unload_cpu_seconds" in g:
            rec["unload_cpu_seconds"] = float(g["unload_cpu_seconds"].mean())
        out.append(rec)
    return pd.DataFrame(out)


def _floor(rows: "Any", mu: float, n: int, c: str) -> float:
    for same_n in (True, False):  # N = 4096 has one seed: borrow N = 1000's spread
        sel = with_defaults(rows)
        sel = sel[(sel["mu"] == mu) & ((sel["n"] == n) if same_n else True)]
        sds = [g[c].astype(float).dropna().std(ddof=1)  # one protocol's seeds: one group
               for _, g in sel.groupby(["rate", "n", "setting"]) if g[c].notna().sum() > 1]
        if sds:
            return float(np.nanmax(sds))
    return float("nan")


def extrapolate(rate: "Any", value: "Any", err: "Any", to: float = CHAPTER_RATE,
                kappas: tuple[float, ...] = (0.5, 1.0)) -> dict[str, Any]:
    """v(rate) = v_inf + c rate^kappa, weighted least squares for each kappa, evaluated at
    ``to``: the value is the mean over kappas, the error the fit's (covariance scaled by
    max(1, chi^2/dof)) combined with half the spread over kappas. Needs >= 2 rates."""
    r, v, e = (np.asarray(a, dtype=float) for a in (rate, value, err))
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
    r, v, e = r[ok], v[ok], e[ok]
    if len(np.unique(r)) < 2:
        return {"value": None, "err": None, "note": "fewer than 2 rates"}
    preds, sigs, fits = [], [], []
    for kap in kappas:
        a = np.column_stack([np.ones_like(r), r**kap]) / e[:, None]
        coef, *_ = np.linalg.lstsq(a, v / e, rcond=None)
        cov = np.linalg.inv(a.T @ a)
        dof = len(r) - 2
        chi2 = float(np.sum((a @ coef - v / e) ** 2))
        cov = cov * max(1.0, chi2 / dof) if dof > 0 else cov
        g = np.array([1.0, to**kap])
        preds.append(float(g @ coef))
        sigs.append(float(np.sqrt(g @ cov @ g)))
        fits.append({"kappa": kap, "v_inf": float(coef[0]), "c": float(coef[1]),
                     "chi2_dof": chi2 / dof if dof > 0 else None})
    spread = max(preds) - min(preds)
    return {"value": float(np.mean(preds)), "err": float(np.hypot(max(sigs), spread / 2)),
            "fits": fits, "rates": sorted(set(r.tolist())),
            "note": "two rates only: no check of the form" if len(np.unique(r)) == 2 else ""}


def extrapolate_ek_ep(load_rate: "Any", log10_value: "Any", log10_err: "Any",
                      to: float = CHAPTER_RATE) -> dict[str, Any]:
    """log10(E_k/E_p at p_z) = a + beta log10(rate), weighted fit; beta measured, the value
    at ``to`` with the fit's error (covariance scaled by max(1, chi^2/dof))."""
    x, y, e = (np.asarray(a, dtype=float) for a in (load_rate, log10_value, log10_err))
    ok = np.isfinite(y) & np.isfinite(e) & (e > 0)
    x, y, e = np.log10(x[ok]), y[ok], e[ok]
    if len(np.unique(x)) < 2:
        return {"value": None, "err_log10": None, "beta": None}
    a = np.column_stack([np.ones_like(x), x]) / e[:, None]
    coef, *_ = np.linalg.lstsq(a, y / e, rcond=None)
    cov = np.linalg.inv(a.T @ a)
    dof = len(x) - 2
    chi2 = float(np.sum((a @ coef - y / e) ** 2))
    cov = cov * max(1.0, chi2 / dof) if dof > 0 else cov
    g = np.array([1.0, np.log10(to)])
    return {"value": float(10 ** (g @ coef)), "err_log10": float(np.sqrt(g @ cov @ g)),
            "beta": float(coef[1]), "beta_err": float(np.sqrt(cov[1, 1]))}


FIT_MAX_RATE = 1e-4
"""Rungs at or below this rate enter the extrapolation (1e-3 is a dense flow: shown, not fitted)."""
TABLE_C = "C_J_p0_unload_low"
"""Table 12.2's C_J: z* of a quasi-static unloading taken to p = 0 from the windows next to
it (:func:`lmpflow.post.jamming.coordination_quasistatic`; C at the chapter's phi_J)."""
SLOW_QUANTITIES = (TABLE_C, f"{TABLE_C}_rule2", f"{TABLE_C}_rule4")
"""Quantities whose chapter-protocol estimate comes from the slowly unloaded rungs
(:data:`SLOW_SETTING`): the ladder's own unloading is dynamic next to p = 0."""
TABLE_QUANTITIES = ("phi_J_unload", "phi_J_p0", "phi_J_energy", "C_J_p0_unload",
                    "C_J_p0_unload_rule4", "C_J_p0_unload_rule2", "C_J_p0", "C_J_at_phi",
                    "phi_z") + SLOW_QUANTITIES


def chapter_estimates(means: "Any", n: int = 1000) -> "Any":
    """The chapter-protocol estimate (at 1e-7) of each Table 12.2 quantity and mu: the ladder
    extrapolated over its rates, the :data:`SLOW_QUANTITIES` over the rates of the slowly
    unloaded rungs."""
    rows = []
    slow = means[(means["setting"] == SLOW_SETTING) & (means["n"] == n)]
    means = means[means["setting"] == "ladder"]
    for mu, g in means[(means["n"] == n) & (means["rate"] <= FIT_MAX_RATE)].groupby("mu"):
        rec: dict[str, Any] = {"mu": mu}
        for c in TABLE_QUANTITIES:
            src = slow[slow["mu"] == mu] if c in SLOW_QUANTITIES else g
            if c not in src:
                rec[c], rec[f"{c}_err"], rec[f"{c}_rates"] = np.nan, np.nan, 0
                continue
            x = extrapolate(src["rate"], src[c], src[f"{c}_err"])
            rec[c], rec[f"{c}_err"] = x["value"], x["err"]
            rec[f"{c}_rates"] = len(x.get("rates", []))
        every = means[(means["n"] == n) & (means["mu"] == mu)]  # the scaling: every rate
        ek = extrapolate_ek_ep(every["load_rate"], every["log10_ek_ep_z"],
                               every["log10_ek_ep_z_err"])
        rec["ek_ep_z"], rec["ek_ep_z_err_log10"] = ek["value"], ek["err_log10"]
        rec["ek_ep_beta"], rec["ek_ep_beta_err"] = ek.get("beta"), ek.get("beta_err")
        rows.append(rec)
    return pd.DataFrame(rows)


SHIFT_RATE = 1e-4
"""The rate at which the finite-size shift is measured (both sizes at the chapter's dt)."""
BASE_N = 1000


def finite_size_shift(means: "Any", n: int, rate: float = SHIFT_RATE,
                      setting: str = "ladder") -> "Any":
    """Per mu and Table 12.2 quantity, the shift from N = 1000 to ``n`` of the seed means at
    one protocol (``setting`` at ``rate``): d = m_n - m_1000, error in quadrature."""
    rows = []
    for mu in MUS:
        a = means[(means["mu"] == mu) & (means["n"] == BASE_N) & (means["rate"] == rate) &
                  (means["setting"] == setting)]
        b = means[(means["mu"] == mu) & (means["n"] == n) & (means["rate"] == rate) &
                  (means["setting"] == setting)]
        if a.empty or b.empty:
            continue
        rec: dict[str, Any] = {"mu": mu, "rate": rate, "setting": setting,
                               "seeds": int(b.iloc[0]["seeds"]),
                               "seeds_base": int(a.iloc[0]["seeds"])}
        for c in TABLE_QUANTITIES:
            rec[c] = float(b.iloc[0][c]) - float(a.iloc[0][c])
            rec[f"{c}_err"] = float(np.hypot(b.iloc[0][f"{c}_err"], a.iloc[0][f"{c}_err"]))
        rows.append(rec)
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=["mu"])


FRONT_SETTING = "rate 0.0001, dt x2, unload I_v <= 0.001"
"""The accuracy front's fast protocol, run at both sizes with 3 seeds each."""
HYBRID_SETTING = (f"rate 0.0001, dt x2, unload I_v <= {FRONT_UNLOAD_IMAX:g}, "
                  f"{UNLOAD_SLOW_IMAX:g} below p = {HYBRID_P:g}")
"""The same loading with the hybrid unloading (:func:`hybrid`): C_J's cheap protocol."""


def chapter_estimates_at(means: "Any", n: int) -> "Any":
    """The chapter-protocol estimate at size ``n``: the N = 1000 estimate (the ladder's
    extrapolation to 1e-7) plus the finite-size shift measured at :data:`SHIFT_RATE` with the
    chapter's dt, errors in quadrature; where the ladder's shift is missing (a quantity whose
    N = ``n`` ladder rows predate its estimator), the shift measured under
    :data:`FRONT_SETTING` (column ``<q>_shift``: which). Assumes the shift does not depend on
    the rate below 1e-4 (the shift at 1e-3 is reported beside it as a check); E_k/E_p at p_z
    from the size's own rates."""
    if not (means["n"] == n).any():
        return pd.DataFrame(columns=["mu"])
    base = chapter_estimates(means, BASE_N).set_index("mu")
    base = base.apply(pd.to_numeric, errors="coerce")  # an estimate that failed is None
    shifts = [("ladder", finite_size_shift(means, n).set_index("mu")),
              ("hybrid", finite_size_shift(means, n, setting=HYBRID_SETTING).set_index("mu")),
              ("front", finite_size_shift(means, n, setting=FRONT_SETTING).set_index("mu"))]
    own = chapter_estimates(means, n).set_index("mu") if (means["n"] == n).any() else None
    rows = []
    for mu in base.index:
        if not any(mu in sh.index for _, sh in shifts):
            continue
        rec: dict[str, Any] = {"mu": mu}
        for c in TABLE_QUANTITIES:
            rec[c], rec[f"{c}_err"], rec[f"{c}_shift"] = np.nan, np.nan, ""
            for name, sh in shifts:
                if mu in sh.index and np.isfinite(sh.loc[mu, c]):
                    rec[c] = base.loc[mu, c] + sh.loc[mu, c]
                    rec[f"{c}_err"] = float(np.hypot(base.loc[mu, f"{c}_err"],
                                                     sh.loc[mu, f"{c}_err"]))
                    rec[f"{c}_shift"] = name
                    break
            rec[f"{c}_rates"] = base.loc[mu, f"{c}_rates"]
        for c in ("ek_ep_z", "ek_ep_z_err_log10", "ek_ep_beta", "ek_ep_beta_err"):
            rec[c] = own.loc[mu, c] if own is not None and mu in own.index else np.nan
        rows.append(rec)
    return pd.DataFrame(rows)


PANELS = (("phi_J_p0", r"$\phi_J$ ($p \to 0$, loading)"),
          ("phi_J_unload", r"$\phi_J$ ($p \to 0$, unloading)"),
          ("phi_J_energy", r"$\phi_J$ ($E_k/E_p < 10^{-5}$)"),
          ("C_J_p0_unload", r"$C_J$ ($z^* \to p = 0$, unloading)"), ("phi_z", r"$\phi_z$"),
          ("log10_ek_ep_z", r"$\log_{10} E_k/E_p$ at $p_z$"))


def figure(means: "Any", est: "Any", path: Path) -> Path:
    """Each estimator against the rate (log axis), error bars, one colour per mu; the
    chapter-protocol estimate at 1e-7 as an open marker; N = 4096 as squares."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 7.5), constrained_layout=True)
    axes = fig.subplots(2, 3)
    colours = dict(zip(MUS, ("C0", "C1", "C2", "C3")))
    for ax, (col, label) in zip(axes.flat, PANELS):
        for (mu, n), g in means[means["setting"] == "ladder"].groupby(["mu", "n"]):
            if col not in g or g[col].isna().all():
                continue
            x = g["load_rate"] if col == "log10_ek_ep_z" else g["rate"]
            shift = 1.0 + 0.06 * MUS.index(mu) if mu in MUS else 1.0
            ax.errorbar(x * shift, g[col], yerr=g[f"{col}_err"], fmt="o-" if n == 1000
                        else "s--", ms=4, lw=0.8, capsize=2, color=colours.get(mu, "k"),
                        label=f"μ = {mu:g}" + ("" if n == 1000 else f", N = {n}"))
        for _, r in est.iterrows():
            key = "ek_ep_z" if col == "log10_ek_ep_z" else col
            v = r.get(key)
            if v is None or not np.isfinite(v):
                continue
            if col == "log10_ek_ep_z":
                v, e = np.log10(v), r["ek_ep_z_err_log10"]
            else:
                e = r[f"{col}_err"]
            ax.errorbar([CHAPTER_RATE], [v], yerr=[e], fmt="o", mfc="white", ms=6,
                        capsize=3, color=colours.get(r["mu"], "k"))
        ax.axvline(CHAPTER_RATE, color="gray", ls=":", lw=0.8)
        ax.set(xscale="log", xlabel=r"rate $\dot\varepsilon_v$ through jamming"
               if col != "log10_ek_ep_z" else r"load rate $\dot\varepsilon_v$", ylabel=label)
    axes.flat[0].legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


TOL_PHI, TOL_C = 0.005, 0.1
"""The headline's tolerances against the chapter-protocol estimate."""


def headline(rows: "Any", means: "Any", est: "Any", n: int = 1000) -> dict[str, Any]:
    """The accuracy front at size ``n``: for every protocol (setting and rate), the worst
    distance over mu of its seed means of phi_J (the table's estimator), C_J (TABLE_C) and
    phi_z from the chapter-protocol estimate, with that distance's error (the seed mean's and
    the estimate's, in quadrature), whether every distance is within TOL_PHI / TOL_C, and the
    CPU time of its Table 12.2 (every mu and seed: loading plus unloading). ``best`` is the
    cheapest protocol within the tolerances."""
    phi_key = "phi_J_unload" if est["phi_J_unload"].notna().all() else "phi_J_p0"
    verdicts = []
    rows = with_defaults(rows)
    for (label, rate), g in means[means["n"] == n].groupby(["setting", "rate"]):
        ok = True
        worst: dict[Any, Any] = {}
        sigma: dict[Any, Any] = {}
        for _, e in est.iterrows():
            m = g[g["mu"] == e["mu"]]
            for key, tol in ((phi_key, TOL_PHI), (TABLE_C, TOL_C), ("phi_z", TOL_PHI)):
                if key == TABLE_C and not _finite(e[key]):
                    continue  # no estimate to compare with (the frictional collapse: mu = 1)
                have = not m.empty and np.isfinite(m.iloc[0][key]) and _finite(e[key])
                d = abs(float(m.iloc[0][key]) - float(e[key])) if have else np.inf
                if d >= worst.get(key, -1.0):
                    worst[key] = d
                    sigma[key] = float(np.hypot(m.iloc[0][f"{key}_err"], e[f"{key}_err"])
                                       ) if have else np.nan
                ok &= d <= tol
        if TABLE_C not in worst:  # no mu to compare C_J at: not certified in C
            ok, worst[TABLE_C], sigma[TABLE_C] = False, np.inf, np.nan
        sel = rows[(rows["rate"] == rate) & (rows["n"] == n) & (rows["setting"] == label)]
        unload_cpu = (float(sel["unload_cpu_seconds"].fillna(0).sum())
                      if "unload_cpu_seconds" in sel else 0.0)
        cpu = float(sel["cpu_seconds"].sum()) + unload_cpu
        complete = len(sel) >= len(MUS) * len(SEEDS)
        imaxes = sel["unload_imax"].dropna()
        verdicts.append({"setting": label, "rate": rate, "within": bool(ok),
                         "dt_factor": float(sel["dt_factor"].iloc[0]) if len(sel) else 1.0,
                         "unload_imax": float(imaxes.iloc[0]) if len(imaxes) else None,
                         "complete": complete, "runs": len(sel), "cpu_hours": cpu / 3600,
                         **{f"max_err_{k}": v for k, v in worst.items()},
                         **{f"sigma_{k}": v for k, v in sigma.items()}})
    good = [v for v in verdicts if v["within"] and v["complete"]]
    best = min(good, key=lambda v: v["cpu_hours"]) if good else None
    errs = {key: est[f"{key}_err"].astype(float).dropna() for key in (phi_key, TABLE_C, "phi_z")}
    own = {key: float(e.max()) if len(e) else np.nan for key, e in errs.items()}
    return {"phi_key": phi_key, "rates": sorted(verdicts, key=lambda v: v["cpu_hours"]),
            "best": best, "estimate_errors": own}


def _finite(v: Any) -> bool:
    return v is not None and bool(np.isfinite(float(v)))


def c_compared(est: "Any") -> list[float]:
    """The mu whose chapter-protocol estimate has a C_J (the front compares C_J there)."""
    return [float(m) for m, v in zip(est["mu"], est[TABLE_C]) if _finite(v)]


def other_rule(mu: float, column: str = TABLE_C) -> str:
    """The ``column`` of the rattler rule the scene does not use (2 if mu = 0, else 4)."""
    return f"{column}_rule2" if mu == 0 else f"{column}_rule4"


def slow_lines(means: "Any") -> list[str]:
    """The table of the slowly unloaded rungs (:data:`SLOW_SETTING`): C_J's reference."""
    slow = means[means["setting"] == SLOW_SETTING]
    if slow.empty:
        return []
    lines = ["", f"Slow unloadings (C_J's reference): the p_z packings of the rungs above "
             "(N = 1000, loaded at 1e-4, 1e-5 and 1e-6; 'seeds': how many were unloaded) "
             f"decompressed at I_v <= "
             f"{UNLOAD_SLOW_IMAX:g} (rate >= 1e-7), μ = "
             f"{', '.join(f'{m:g}' for m in SLOW_UNLOAD_MUS)} (at μ = 1 the packing collapses "
             "from p ~ 1e-4 to 0 within a few samples: no C_J). CPU s: the unloading's.", "",
             "| μ | rate | seeds | φ_J unload | C_J quasi-static | C_J quasi-static, other "
             "rule | C_J unload (windows from 1e-4) | CPU s/unloading |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in slow.sort_values(["mu", "rate"], ascending=[True, False]).iterrows():
        other = other_rule(r["mu"])
        lines.append(
            f"| {r['mu']:g} | {r['rate']:g} | {int(r['seeds'])} | "
            f"{_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
            f"{_fmt(r[TABLE_C], r[f'{TABLE_C}_err'], 2)} | "
            f"{_fmt(r[other], r[f'{other}_err'], 2)} | "
            f"{_fmt(r['C_J_p0_unload'], r['C_J_p0_unload_err'], 2)} | "
            f"{r.get('unload_cpu_seconds', np.nan):.0f} |")
    return lines


def _fmt(v: Any, e: Any, digits: int) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.{digits}f} ± {e:.{digits}f}" if e is not None and np.isfinite(e) else \
        f"{v:.{digits}f}"


def unload_rate_row(u: "Any") -> dict[str, Any]:
    """phi_J and C_J of one unloading branch (pure): the p -> 0 fits, the crossing, and z*
    read directly at 1e-5 <= p <= 3e-5 (median, with the 16-84 % half-range)."""
    phi, p, z = (u[c].to_numpy() for c in ("phi", "p", "z_star"))
    e = jamming.phi_j_from_pressure(phi, p)
    c = jamming.unloading_crossing(phi, p)
    cj = jamming.coordination_at_jamming(p, z, name="C_J_p0_unload")
    qs = jamming.coordination_quasistatic(p, z, u["ek_ep"].to_numpy())
    low = z[(p >= 1e-5) & (p <= 3e-5)]
    q = np.percentile(low, [16, 50, 84]) if len(low) >= 5 else [np.nan] * 3
    return {"phi_J_unload": e.value, "phi_J_unload_err": e.err, "phi_J_unload_cross": c.value,
            "C_J_p0_unload": cj.value, "C_J_p0_unload_err": cj.err,
            "C_J_p0_unload_flag": cj.flag, TABLE_C: qs.value, f"{TABLE_C}_err": qs.err,
            f"{TABLE_C}_flag": qs.flag, "z_star_low_p": q[1],
            "z_star_low_p_err": (q[2] - q[0]) / 2, "ek_ep_low_p": float(np.median(
                u["ek_ep"].to_numpy()[(p >= 1e-5) & (p <= 3e-5)])) if len(low) else np.nan}


def _cost_of(folder: Path) -> dict[str, Any]:
    """mu, cost, and the loading (rate through jamming, dt factor) of an unloading run."""
    st = RunFolder(folder).read_state() or {}
    cfg = st["config"]
    rung = Path(cfg["stages"][0]["path"]).parent.parent  # RUNG/checkpoints/pz.restart
    load = RunFolder(rung).read_scene() if RunFolder(rung).scene.exists() else None
    jam = None if load is None else next((x for x in load["stages"] if x["name"] == "jam"), None)
    return {"mu": cfg["material"]["mu"], "steps": st.get("steps_run"),
            "cpu_seconds": st.get("cpu_seconds", st.get("wall_seconds")),
            "rate": np.nan if jam is None else float(jam["strain_rate"]),
            "dt_factor": round(float(cfg["integration"].get("dt", DT)) / DT, 9)}


def unload_rate_check(out: Path) -> "Any":
    """phi_J on unloading of the same p_z packings at several I_max (the unloading's own
    rate convergence): one row per unloading run of a rung that ran at more than one."""
    rows = []
    for f in sorted((out / "unload").glob("*-I*")):
        if not f.is_dir() or sweep.run_status(f) != "done":
            continue
        rung, imax = f.name.rsplit("-I", 1)
        u = read_series(f)
        rows.append({"rung": rung, **unload_rate_row(u[u["strain_rate"] < 0]),
                     "max_inertial": float(imax), **_cost_of(f)})
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    multi = df.groupby("rung")["max_inertial"].transform("nunique") > 1
    return df[multi].sort_values(["mu", "rung", "max_inertial"]).reset_index(drop=True)


def unload_rate_defaults(rows: "Any") -> "Any":
    """unload_rate.csv rows recorded before the loading columns: rungs loaded at 1e-4 with
    the chapter's dt (the only ones unloaded at several I_max then)."""
    out = rows.copy()
    for c, v in (("rate", 1e-4), ("dt_factor", 1.0)):
        if c not in out:  # a row with the column and no value is not guessed: it stays NaN
            out[c] = v
    return out


def merge_unload_rates(recorded: "Any", measured: "Any") -> "Any":
    """unload_rate.csv rows: the measured ones, and the recorded ones of (rung, I_max) pairs
    not measured again (their run folders may be gone)."""
    if measured.empty:
        return recorded
    key = ["rung", "max_inertial"]
    old = recorded.merge(measured[key], on=key, how="left", indicator=True)
    keep = recorded[(old["_merge"] == "left_only").to_numpy()]
    return pd.concat([keep, measured], ignore_index=True).sort_values(
        ["mu", "rung", "max_inertial"]).reset_index(drop=True)


def finite_size_lines(rows: "Any", means: "Any", n: int = 4096) -> list[str]:
    """The section of Table 12.2 at size ``n``: the finite-size shift, the chapter-protocol
    estimate at ``n`` and the accuracy front there (empty if ``n`` was not run)."""
    shift = finite_size_shift(means, n)
    est = chapter_estimates_at(means, n)
    if shift.empty or est.empty:
        return []
    check = finite_size_shift(means, n, rate=1e-3)
    fast = finite_size_shift(means, n, setting=FRONT_SETTING)
    hyb = finite_size_shift(means, n, setting=HYBRID_SETTING)
    lines = ["", f"**Table 12.2 at N = {n}.** The chapter-protocol estimate at N = {n} is the "
             f"N = 1000 estimate plus the finite-size shift m({n}) - m(1000) measured at "
             f"rate {SHIFT_RATE:g} with the chapter's dt (errors in quadrature). That assumes "
             "the shift does not change with the rate below 1e-4; the same shift at 1e-3 and "
             "under the fast protocol (dt x 2, unload I_v <= 1e-3; 3 seeds at each size) is "
             "shown as the check. C_J (quasi-static) needs a slow unloading, which the "
             f"N = {n} ladder rungs did not get: its shift is the hybrid protocol's (dt x 2, "
             "unload I_v <= 1e-3, 3e-5 below p = 2e-3; marked †), measured on the seeds "
             "shown.", "",
             f"| μ | protocol | seeds (N = 1000 / N = {n}) | Δφ_J unload | ΔC_J unload "
             "| Δφ_z |",
             "|---|---|---|---|---|---|"]
    for name, tab in ((f"ladder, {SHIFT_RATE:g}", shift), ("ladder, 0.001", check),
                      ("fast (dt x2, 1e-4)", fast), ("hybrid (dt x2, 1e-4)", hyb)):
        for _, r in tab.iterrows():
            lines.append(f"| {r['mu']:g} | {name} | {int(r['seeds_base'])} / {int(r['seeds'])} "
                         f"| {_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
                         f"{_fmt(r[TABLE_C], r[f'{TABLE_C}_err'], 2)} | "
                         f"{_fmt(r['phi_z'], r['phi_z_err'], 4)} |")
    lines += ["", f"| μ | φ_J unload | C_J unload | φ_z (chapter-protocol estimate, N = {n}) |",
              "|---|---|---|---|"]
    for _, e in est.iterrows():
        star = {c: {"front": "*", "hybrid": "†"}.get(e[f"{c}_shift"], "") if np.isfinite(e[c])
                else "" for c in ("phi_J_unload", TABLE_C, "phi_z")}
        lines.append(f"| {e['mu']:g} | {_fmt(e['phi_J_unload'], e['phi_J_unload_err'], 4)}"
                     f"{star['phi_J_unload']} | {_fmt(e[TABLE_C], e[f'{TABLE_C}_err'], 2)}"
                     f"{star[TABLE_C]} | {_fmt(e['phi_z'], e['phi_z_err'], 4)}{star['phi_z']} |")
    h = headline(rows, means, est, n)
    lines += ["", f"Accuracy front at N = {n} (as above, against these estimates):", ""]
    lines += _front_table(h)
    done = [v for v in h["rates"] if v["complete"]]
    best_phi = [v for v in done if all(v.get(f"max_err_{k}", np.inf) <= TOL_PHI
                                       for k in (h["phi_key"], "phi_z"))]
    hybrid_runs = max((v["runs"] for v in h["rates"] if v["setting"] == HYBRID_SETTING),
                      default=0)
    lines += ["", f"Headline at N = {n}: " + (
        "no complete protocol yet." if not done else
        ("; ".join(f"{v['setting']}: Table 12.2 in {v['cpu_hours']:.2f} CPU-h, "
                   f"within {TOL_PHI:g} in φ_J and φ_z" for v in best_phi) or
         "no complete protocol within the φ tolerance") +
        (f"; all of Table 12.2, C_J within {TOL_C:g} included (compared at μ = "
         f"{', '.join(f'{m:g}' for m in c_compared(est))}; the estimate's own C_J error is up "
         f"to {h['estimate_errors'][TABLE_C]:.2f}): {h['best']['setting']}, in "
         f"{h['best']['cpu_hours']:.2f} CPU-h" if h["best"] else
         f"; none is certified within {TOL_C:g} in C_J (the estimate's "
         f"own C_J error is up to {h['estimate_errors'][TABLE_C]:.2f}; "
         "only a protocol with a quasi-static unloading has a C_J, and "
         f"at this size it has {hybrid_runs} of its "
         f"{len(MUS) * len(SEEDS)} runs)")
        + ".")]
    return lines


def _front_table(h: dict[str, Any]) -> list[str]:
    """The accuracy front of :func:`headline` as a Markdown table, cheapest first."""
    out = ["| protocol | runs | Table 12.2 CPU-h | worst Δφ_J | worst ΔC_J | worst Δφ_z | "
           f"within {TOL_PHI:g} / {TOL_C:g} |", "|---|---|---|---|---|---|---|"]
    for v in h["rates"]:
        cells = []
        for key in (h["phi_key"], TABLE_C, "phi_z"):
            d, sg = v.get(f"max_err_{key}", np.inf), v.get(f"sigma_{key}", np.nan)
            cells.append("–" if not np.isfinite(d) else _fmt(d, sg, 2 if key == TABLE_C
                                                             else 4))
        name = (f"{v['setting']}, rate {v['rate']:g}" if v["setting"] in ("ladder", SLOW_SETTING)
                else v["setting"])
        out.append(f"| {name} | {v['runs']} | {v['cpu_hours']:.2f} | " + " | ".join(cells)
                   + f" | {'yes' if v['within'] else 'no'} |")
    return out


def markdown(rows: "Any", means: "Any", est: "Any", figure_path: str, command: str,
             imax: "Any" = None) -> str:
    """The BENCHMARKS.md section of the rate ladder."""
    lines = ["## Rate ladder: convergence to the chapter's protocol", "",
             f"Produced by `{command}` (lmpflow/bench/convergence.py; runs are a sweep in the "
             "shared store, so a rerun reuses and resumes them; per-run rows in "
             "`benchmarks/convergence/ladder.csv`). Protocol: one frictionless packing "
             "relaxed at phi = 0.5 per seed (shared by every mu, as in the chapter), friction "
             "switched on there, approach at max(rate, 1e-4) to phi_a (below jamming: the phi "
             "where the 1e-4 rung of the same mu and seed first reaches p = 1e-4, less 0.015), "
             "the passage through jamming at the rung's rate until p = 2e-3, the load to p_z at "
             "max(rate, 1e-5); then a decompression of the p_z packing at an adaptive rate "
             f"(I_v <= {UNLOAD_MAX_INERTIAL:g}, 1e-6 to 1e-4) until p <= 1e-7. N = 1000 unless "
             "stated, the chapter's dt and Table 12.1. Every number is measured against the "
             "chapter's protocol: its rate taken to 1e-7. Cost: CPU seconds of the run (for runs "
             "made before CPU timing, wall seconds; a rerun of the same run keeps the least "
             "measured, since the machine is shared and a wall time includes its waits).", "",
             "Estimators (mean over seeds; error = sqrt(sd^2/k + mean(err_i^2)/k), one seed "
             "takes the seed spread of the other rates): phi_J unload / loading = p -> 0 fit "
             "(median over pressure windows, bootstrap + window spread); phi_J energy = first "
             "E_k/E_p < 1e-5 on loading (the chapter's criterion); C_J unload = z* on the "
             "unloading branch taken to p = 0 (z* = C_J + B p^beta, beta = 1/2 unless BIC "
             "prefers it free, median over the pressure windows 1e-4 or 3e-4 to "
             "2e-3, 5e-3 or 1e-2) under the scene's rattler rule "
             "(iterated removal of particles with fewer than 4 contacts if mu = 0, else 2), and "
             "under the other rule (2 if mu = 0, else 4); C_J quasi-static = the same fit on "
             "the windows next to p = 0 (1e-6 to 3e-5 ... 1e-5 to 3e-4), failed where the "
             "unloading is dynamic there (median E_k/E_p > 1e-2): Table 12.2's C_J, from the "
             f"slow unloadings (I_v <= {UNLOAD_SLOW_IMAX:g}, rate >= 1e-7) of the rungs below; "
             "C_J at φ_J = z* of the loading at "
             "the loading's own φ_J. '–': the estimator failed on every seed (its reason is in "
             "the CSV). C_J columns use only rows made by the current estimator code (column "
             "`estimators` of the CSV; see `convergence.CHANGED`). The ladder's unloading "
             f"(I_v <= {UNLOAD_MAX_INERTIAL:g}) is dynamic next to p = 0 (E_k/E_p ~ 0.1 for "
             "mu = 0): its C_J unload carries that, and its C_J quasi-static fails.", "",
             "| μ | rate | N | seeds | φ_J unload | φ_J loading (p→0) | φ_J energy | C_J unload "
             "| C_J unload, other rule | C_J at φ_J | φ_z | E_k/E_p at p_z | CPU s/run |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    ladder = means[means["setting"] == "ladder"]
    for _, r in ladder.sort_values(["mu", "n", "rate"], ascending=[True, True, False]).iterrows():
        ek = 10 ** r["log10_ek_ep_z"] if np.isfinite(r.get("log10_ek_ep_z", np.nan)) else None
        other = other_rule(r["mu"], "C_J_p0_unload")
        lines.append(
            f"| {r['mu']:g} | {r['rate']:g} | {int(r['n'])} | {int(r['seeds'])} | "
            f"{_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
            f"{_fmt(r['phi_J_p0'], r['phi_J_p0_err'], 4)} | "
            f"{_fmt(r['phi_J_energy'], r['phi_J_energy_err'], 4)} | "
            f"{_fmt(r['C_J_p0_unload'], r['C_J_p0_unload_err'], 2)} | "
            f"{_fmt(r[other], r[f'{other}_err'], 2)} | "
            f"{_fmt(r['C_J_at_phi'], r['C_J_at_phi_err'], 2)} | "
            f"{_fmt(r['phi_z'], r['phi_z_err'], 4)} | "
            f"{'–' if ek is None else f'{ek:.2g}'} | {r['cpu_seconds']:.0f} |")
    lines += slow_lines(means)
    lines += ["", f"![rate ladder]({figure_path})", "",
              "**Chapter-protocol estimates** (rate 1e-7, N = 1000): each quantity fitted as "
              "v = v_inf + c rate^kappa (kappa = 1/2 and 1, weighted by the errors, over the "
              f"rungs at or below {FIT_MAX_RATE:g}), evaluated at 1e-7; error = fit error "
              "(scaled by chi^2/dof when above 1) and half the spread between the two forms. "
              "E_k/E_p at p_z: log10 fitted linearly in log10(load rate), slope beta measured.",
              "C_J quasi-static from the slowly unloaded rungs' rates ('rates fitted'; with "
              "two the form is not checked). C_J loading: z* of the loading extrapolated to "
              "p = 0 (the only C_J at μ = 1, whose unloading collapses; not quasi-static, so "
              "not the table's C_J elsewhere).",
              "", "| μ | φ_J unload | φ_J loading | φ_J energy | C_J quasi-static | C_J "
              "quasi-static, other rule | C_J unload (ladder) | C_J loading | C_J at φ_J | φ_z "
              "| E_k/E_p at p_z | β | rates fitted (φ_J unload, C_J) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, e in est.iterrows():
        ek, dex = e["ek_ep_z"], e["ek_ep_z_err_log10"]
        eks = "–" if ek is None or not np.isfinite(ek) else f"{ek:.2g} (±{dex:.2f} dex)"
        other = other_rule(e["mu"])
        lines.append(
            f"| {e['mu']:g} | {_fmt(e['phi_J_unload'], e['phi_J_unload_err'], 4)} | "
            f"{_fmt(e['phi_J_p0'], e['phi_J_p0_err'], 4)} | "
            f"{_fmt(e['phi_J_energy'], e['phi_J_energy_err'], 4)} | "
            f"{_fmt(e[TABLE_C], e[f'{TABLE_C}_err'], 2)} | "
            f"{_fmt(e[other], e[f'{other}_err'], 2)} | "
            f"{_fmt(e['C_J_p0_unload'], e['C_J_p0_unload_err'], 2)} | "
            f"{_fmt(e['C_J_p0'], e['C_J_p0_err'], 2)} | "
            f"{_fmt(e['C_J_at_phi'], e['C_J_at_phi_err'], 2)} | "
            f"{_fmt(e['phi_z'], e['phi_z_err'], 4)} | "
            f"{eks} | "
            f"{_fmt(e['ek_ep_beta'], e['ek_ep_beta_err'], 2)} | {int(e['phi_J_unload_rates'])}, "
            f"{int(e[f'{TABLE_C}_rates'])} |")
    h = headline(rows, means, est)
    own = h["estimate_errors"]
    compared = ", ".join(f"{m:g}" for m in c_compared(est)) or "none"
    lines += ["", f"Tolerances {TOL_PHI:g} in φ and {TOL_C:g} in C against the estimates "
              f"above (φ_J = {h['phi_key']}, C_J = {TABLE_C}, compared at μ = {compared}: "
              "where the estimate has one); the estimates' own largest "
              f"errors are {own[h['phi_key']]:.3g} (φ_J), {own[TABLE_C]:.3g} (C_J) and "
              f"{own['phi_z']:.3g} (φ_z): a distance smaller than them is not resolved.", ""]
    lines += ["**Accuracy front** (N = 1000): every protocol measured, cheapest first; the "
              "worst distance over μ of its seed means from the chapter-protocol estimates, ± "
              "that distance's error (the seed mean's and the estimate's in quadrature); CPU "
              "time of its Table 12.2 (4 μ × 3 seeds, loading plus unloading; 'runs' says how "
              "many of the 12 it has).", ""]
    lines += _front_table(h)
    b = h["best"]
    lines += ["", "Headline: " + ("no complete protocol is within the tolerances of every "
                                  "estimate yet." if b is None else
                                  f"the cheapest protocol within the tolerances is "
                                  f"{b['setting']} at rate {b['rate']:g}: Table 12.2 at "
                                  f"N = 1000 in {b['cpu_hours']:.2f} CPU-h.")]
    lines += finite_size_lines(rows, means)
    if imax is not None and len(imax):
        imax = unload_rate_defaults(imax)
        imax = imax[imax["dt_factor"] == 1.0]
        lines += ["", "Unloading rate: the same p_z packings (N = 1000, the chapter's dt; "
                  "'rung': its run) decompressed with the inertial number bounded at "
                  "different I_max:", "",
                  "| μ | rung | loaded at | I_max | φ_J unload (p→0) | φ_J (p < 1e-6) | steps "
                  "| CPU s |", "|---|---|---|---|---|---|---|---|"]
        for _, r in imax.iterrows():
            lines.append(f"| {r['mu']:g} | {str(r['rung'])[:8]} | {r['rate']:g} | "
                         f"{r['max_inertial']:g} | "
                         f"{_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 5)} | "
                         f"{_fmt(r['phi_J_unload_cross'], None, 5)} | {int(r['steps'])} | "
                         f"{float(r['cpu_seconds']):.0f} |")
    missing = [f"{p}" for p in PHASES if p not in set(rows.get("phase", []))]
    if missing:
        lines += ["", f"Phases with no finished rung yet: {', '.join(missing)}."]
    return "\n".join(lines) + "\n"
