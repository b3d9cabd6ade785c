"""The validation front of the multi-rate window (issue 28, item 2): full windows at the
target rate against multi-rate windows from a fast pass 10x and 100x faster.

For each mu and seed, the default scene's packing is prepared once to p_z = 0.022 (N
particles), and from that state
* the full window p 0.022 -> 0.026 at the target rate (``reference``) and at 10x and 100x
  the target rate: those two are the multi-rate studies' fast passes (``study_fF/fast``: the
  same window at that rate, cut into 41 compress stages with a checkpoint before each);
* the multi-rate window (``lmpflow multirate``, :mod:`lmpflow.studies.multirate`) for the
  target rate from the fast pass ``F`` x faster (``study_fF``).
Every run is a run folder under ``--work`` (default ``runs/multirate_validate``), run with
:func:`lmpflow.studies.multirate.ensure_run` or :func:`~lmpflow.studies.multirate.run_study`:
a rerun skips finished work and resumes killed work. The driver runs at most ``--jobs``
simulations at once (each a subprocess of this script, ``--job KEY``), in an order where
partial results are already useful (every mu of the first seed first).

The report (``--report``, also written after the runs) compares, for every event of the
full window at the target rate: found again or not, |dp_onset|, peak over the baseline
(each against its own window's target-rate baseline level: the full window's event-free
samples, the multi-rate window's baseline segments), decay rate in time, undershoot
presence, depth and duration, contacts gained and lost; the baseline E_k/E_p; and the cost
(steps, CPU s from each run's ``state.json``). It writes ``front.md``, ``front.png``,
``front_windows.csv`` and ``front_events.csv`` beside this file (and ``front_compare.csv``,
one row per event of each reference against each other window).

    .venv/bin/python benchmarks/multirate/validate.py              # run, then report
    .venv/bin/python benchmarks/multirate/validate.py --report     # report what finished
    .venv/bin/python benchmarks/multirate/validate.py --plan       # the jobs and their state
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import first_case as fc  # noqa: E402  (the preparation and window scenes)

from lmpflow.errors import ConfigError  # noqa: E402
from lmpflow.io import store  # noqa: E402
from lmpflow.io.folder import RunFolder  # noqa: E402
from lmpflow.model import config  # noqa: E402
from lmpflow.post import transitions as tr  # noqa: E402
from lmpflow.studies import multirate as mr  # noqa: E402

MUS = (1e-4, 0.1, 1.0)
SEEDS = (1, 2)
FACTORS = (10, 100)
MATCH_P = 5e-4
"""A window's event is the reference's when their onsets are within this in p (the studies'
``match_p``)."""

WINDOW_COLUMNS = ["target", "mu", "seed", "n", "rate", "method", "fast_factor", "n_events",
                  "baseline_median", "baseline_q16", "baseline_q84", "ekrot_baseline_median",
                  "steps", "cpu_s", "check_ok", "flags", "p_end", "partial"]
"""``target``: the front the window belongs to (a 1e-7 front's fast pass is a full window at
1e-6 too, and is not the 1e-6 front's reference); ``partial``: a staged reference not
finished, measured up to ``p_end``."""
EVENT_COLUMNS = ["target", "mu", "seed", "n", "rate", "method", "fast_factor", "event",
                 "p_onset",
                 "peak_over_baseline", "decay_rate", "undershoot", "undershoot_depth",
                 "undershoot_duration", "gained", "lost", "at_target"]
PARTIAL_MARGIN_P = 2e-4
"""Against a partial reference (run to p_end) only events with onset below p_end minus this
are compared (an event near the end may not have been detected yet)."""
MIN_PARTIAL_P = 0.023
"""A partial reference is compared only once its cut (p_end - PARTIAL_MARGIN_P) is past
this: a quarter of the window (before it no window of the front had an event)."""
TARGETS: dict[float, dict[str, Any]] = {
    1e-6: dict(lead_time=None, extra="", factors=FACTORS),
    1e-7: dict(lead_time=mr.LEAD_TIME_MEASURED,
               extra="[after_event]\ncover_fast = false\nmin_strain = 5e-5\n"
                     "[baseline]\ncount = 1\n", factors=(10,),
               checkpoints={(0.1, 10): 200}),
    1e-8: dict(lead_time=mr.LEAD_TIME_MEASURED,
               extra="[forget]\nmin_strain = 1e-6\n"
                     "[after_event]\ncover_fast = false\nmin_strain = 5e-6\n"
                     "[baseline]\ncount = 1\nstrain = 3e-5\n", factors=(10, 100),
               checkpoints={(0.1, 100): 200, (1.0, 100): 200})}
"""The fronts the report gathers, the lead of their multi-rate studies, what else their
files set, their fast factors and the checkpoint count of each (mu, fast factor)'s fast pass
where it is not the shipped 40.

At 1e-7 the shipped after_event and baseline keys would make the window longer than the
first 1e-7 session's budget (6.1e6 segment steps, 2.9x cheaper than the full window): the
segments there end at the fast event's duration in time x 2 at the target rate plus 5e-5 in
strain (500 time units at 1e-7; the 1e-6 front's longest event with its undershoot lasted
507), not at the fast event's end in strain (``cover_fast``: an event hidden in the fast
decay is missed), and the probe is the one baseline segment. mu = 1e-4 ran with the 40
checkpoints; mu = 0.1 and 1 with 200 (a segment restarts on average half a spacing before
its lead: 1.3e-4 in strain with 40, 13000 time units at 1e-8), so that their fast passes at
1e-6 serve the 1e-8 front's 100x studies too (:func:`share_fast`).

At 1e-8 the keys in strain are those of 1e-7 divided by ten, i.e. the same in time (a
segment costs its time, not its strain): forgetting span floor 1e-6 (100 time units), 5e-6
(500) after an event, a 3e-5 (3000) baseline probe; the lead is 30 time units at the fast
rate as at 1e-7 (``lead.md``: the fast pass's late shift is the same in time at 10x and
100x), which is 3000 time units at 1e-8."""


def target_options(target: float) -> dict[str, Any]:
    """:data:`TARGETS`' entry of ``target`` (none: the shipped defaults)."""
    for t, opts in TARGETS.items():
        if math.isclose(t, target):
            return {"factors": FACTORS, "checkpoints": {}, **opts}
    return dict(lead_time=None, extra="", factors=FACTORS, checkpoints={})


def case_extra(target: float) -> str:
    """The TOML lines every study of ``target`` appends (:data:`TARGETS`)."""
    return str(target_options(target)["extra"])


def checkpoint_lines(target: float, mu: float, f: int) -> str:
    """The ``[checkpoints]`` lines of the study of (``target``, ``mu``, ``f``) where its count
    is not the shipped one (:data:`TARGETS`)."""
    count = next((c for (m, ff), c in target_options(target)["checkpoints"].items()
                  if math.isclose(m, mu) and ff == f), None)
    return f"[checkpoints]\ncount = {count}\n" if count else ""


# --------------------------------------------------------------------------------------------
# Layout


DEFAULT_TARGET = 1e-6
"""The target rate of the first front: its folders and job keys carry no target suffix."""

@dataclass(frozen=True)
class Case:
    """One packing: N, mu, seed, the target rate of its windows, and the ``lead_time`` of
    its multi-rate studies (None: the shipped default, ``lead_p`` = ``match_p``)."""

    work: Path
    n: int
    mu: float
    seed: int
    target: float
    lead_time: float | None = None
    extra: str = ""
    """TOML lines appended to the multi-rate studies' files (:data:`TARGETS`)."""

    @property
    def base(self) -> Path:
        """The packing's folder: its preparation is the same for every target rate."""
        return self.work / f"n{self.n}_mu{self.mu:g}_s{self.seed}"

    @property
    def dir(self) -> Path:
        """The windows at this target rate (the first front's at 1e-6: ``base`` itself)."""
        if math.isclose(self.target, DEFAULT_TARGET):
            return self.base
        return self.work / f"n{self.n}_mu{self.mu:g}_s{self.seed}_t{self.target:g}"

    @property
    def prep(self) -> Path:
        return self.base / "prep"

    @property
    def reference(self) -> Path:
        return self.dir / "reference"

    @property
    def staged_reference(self) -> bool:
        """Whether the reference is the window cut into checkpointed stages (every target but
        the first front's: a 1e-7 window is an hour, and a killed one resumes from its last
        checkpoint; its stages are those of a fast pass at the target rate)."""
        return not math.isclose(self.target, DEFAULT_TARGET)

    @property
    def scene_file(self) -> Path:
        return self.dir / "window_scene.toml"

    @property
    def reference_spec_file(self) -> Path:
        return self.dir / "reference.toml"

    def study_dir(self, f: int) -> Path:
        lead = "" if self.lead_time is None else f"_lt{self.lead_time:g}"
        return self.dir / f"study_f{f}{lead}"

    def spec_file(self, f: int) -> Path:
        lead = "" if self.lead_time is None else f"_lt{self.lead_time:g}"
        return self.dir / f"study_f{f}{lead}.toml"

    def write_files(self) -> None:
        """The window scene (restart from the prepared p_z checkpoint, the window at the
        target rate) and the studies' files; needs the preparation finished."""
        self.dir.mkdir(parents=True, exist_ok=True)
        text = fc.window_toml(self.prep.resolve(), self.n, self.mu, self.seed, self.target)
        _write_if_changed(self.scene_file, text)
        lead = "" if self.lead_time is None else f"lead_time = {self.lead_time!r}\n"
        for f in FACTORS:
            spec = (f'name = "validate_f{f}"\nbase = "window_scene.toml"\nwindow = "window"\n'
                    f"target_rate = {self.target!r}\nfast_factor = {float(f)!r}\n{lead}"
                    f"{self.extra}{checkpoint_lines(self.target, self.mu, f)}")
            _write_if_changed(self.spec_file(f), spec)
        if self.staged_reference:  # a study at target/10 whose fast pass is the reference
            _write_if_changed(self.reference_spec_file, (
                'name = "validate_reference"\nbase = "window_scene.toml"\nwindow = "window"\n'
                f"target_rate = {float(f'{self.target / 10:.12g}')!r}\nfast_factor = 10.0\n"))

    def spec(self, f: int) -> mr.MultirateSpec:
        self.write_files()
        return mr.load_spec(self.spec_file(f))

    def reference_study(self) -> mr.Study:
        """The staged reference's layout (:attr:`staged_reference`)."""
        self.write_files()
        return mr.resolve(mr.load_spec(self.reference_spec_file))

    def reference_window(self) -> pd.DataFrame:
        """The reference's window rows (the staged one's so far, when it is not finished)."""
        if self.staged_reference:
            return mr.fast_window(self.reference_study(), self.reference)
        s = store.read_series(self.reference)
        return s[s["stage"] == 1].reset_index(drop=True)

    def label(self) -> str:
        return f"mu={self.mu:g} seed={self.seed}"


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def finished(folder: Path) -> bool:
    rf = RunFolder(folder)
    return rf.state.exists() and (rf.read_state() or {}).get("status") == "finished"


# --------------------------------------------------------------------------------------------
# Jobs


@dataclass(frozen=True)
class Job:
    """One unit of work: ``prep``, ``full`` (the reference), ``fast`` (a full window at F x
    the target rate: the study's fast pass) or ``study``; ``f`` the fast factor."""

    kind: str
    case: Case
    f: int = 1

    @property
    def key(self) -> str:
        """KIND:MU:SEED:F, then :tTARGET where the target is not the first front's and
        :ltLEAD for a study with its own lead (a 1e-7 job is not the 1e-6 one)."""
        c = self.case
        key = f"{self.kind}:{c.mu:g}:{c.seed}:{self.f}"
        if not math.isclose(c.target, DEFAULT_TARGET) and self.kind != "prep":
            key += f":t{c.target:g}"
        if c.lead_time is not None and self.kind in ("study", "fast"):
            key += f":lt{c.lead_time:g}"
        return key

    def deps(self) -> list[Job]:
        if self.kind == "prep":
            return []
        if self.kind == "study":
            return [Job("fast", self.case, self.f)]
        return [Job("prep", self.case)]

    def done(self) -> bool:
        c = self.case
        if self.kind == "prep":
            return finished(c.prep)
        if self.kind == "full":
            return finished(c.reference)
        if self.kind == "fast":
            return finished(c.study_dir(self.f) / mr.FAST)
        rec = c.study_dir(self.f) / mr.RECORD
        return rec.exists() and json.loads(rec.read_text()).get("validate") == 1

    def run(self) -> None:
        c = self.case
        if self.kind == "prep":
            mr.ensure_run(fc.prep_scene(c.n, c.mu, c.seed), c.prep)
        elif self.kind == "full" and c.staged_reference:
            mr.ensure_run(c.reference_study().fast_scene(), c.reference)
        elif self.kind == "full":
            c.write_files()
            mr.ensure_run(config.load(c.scene_file), c.reference)
        elif self.kind == "fast":
            study = mr.resolve(c.spec(self.f))
            fast = c.study_dir(self.f) / mr.FAST
            src = share_fast(c, study.fast_scene().to_dict(), fast)
            if src is not None:
                print(f"fast pass shared: {fast} -> {src}", flush=True)
            mr.ensure_run(study.fast_scene(), fast)
        else:
            out = mr.run_study(c.spec(self.f), c.study_dir(self.f),
                               say=lambda m: print(m, flush=True))
            rec = c.study_dir(self.f) / mr.RECORD  # marks the study as run by this script
            data = json.loads(rec.read_text())
            data["validate"] = 1
            rec.write_text(json.dumps(data, indent=1))
            print(f"study flagged: {out.record['flagged']}", flush=True)


def share_fast(case: Case, scene: dict[str, Any], fast: Path) -> Path | None:
    """Make ``fast`` (not there yet) a relative symlink to a finished fast pass of the same
    packing holding the same scene (the 1e-7 front's 10x pass is the 1e-8 front's 100x one:
    the same window at 1e-6 with the same checkpoints; the 1e-7 front's staged reference is
    the 1e-8 front's 10x pass); returns it, or None where there is none (``fast`` is then
    run). The study's cost counts the shared pass in full."""
    if fast.exists() or fast.is_symlink():
        return None
    cands = [*case.work.glob(f"{case.base.name}*/study_f*/{mr.FAST}"),
             *case.work.glob(f"{case.base.name}_t*/reference")]
    for cand in sorted(cands):
        if cand.is_symlink() or not finished(cand):
            continue
        rf = RunFolder(cand)
        if rf.scene.exists() and json.loads(rf.scene.read_text()) == scene:
            fast.parent.mkdir(parents=True, exist_ok=True)
            fast.symlink_to(os.path.relpath(cand, fast.parent), target_is_directory=True)
            return cand
    return None


def fast_event_count(case: Case, f: int) -> float:
    """Counted events of a finished fast pass (inf where not run): a study's cost grows with
    them (an event segment each), and is a probe and baseline segments without any."""
    fast = case.study_dir(f) / mr.FAST
    if not case.scene_file.exists() or not finished(fast):
        return math.inf
    study = mr.resolve(case.spec(f))
    return float(len(mr.fast_events(study, mr.fast_window(study, fast))[0]))


def plan_jobs(work: Path, n: int, mus: tuple[float, ...], seeds: tuple[int, ...],
              target: float, f100_seeds: tuple[int, ...], factors: tuple[int, ...] = FACTORS,
              lead_time: float | None = None, reference: bool = True) -> list[Job]:
    """The jobs in the order they are started: per seed, the preparations, the cheap full
    windows at 100x and 10x, the references (the longest runs, started first; none without
    ``reference``), then the studies (the 100x ones of ``f100_seeds`` only), those with
    fewer fast events (cheaper) first."""
    jobs: list[Job] = []
    for seed in seeds:
        cases = [Case(work, n, mu, seed, target, lead_time, case_extra(target))
                 for mu in mus]
        jobs += [Job("prep", c) for c in cases]
        jobs += [Job("fast", c, f) for f in sorted(factors, reverse=True) for c in cases]
        jobs += [Job("full", c) for c in cases] if reference else []
        studies = [Job("study", c, f) for f in factors for c in cases
                   if f != 100 or seed in f100_seeds]
        jobs += sorted(studies, key=lambda j: fast_event_count(j.case, j.f))  # stable
    return jobs


def lock_path(work: Path, key: str) -> Path:
    return work / "logs" / f"{key.replace(':', '_')}.lock"


def busy(work: Path, key: str) -> bool:
    """Whether a process (of this driver or another) holds the job's lock."""
    path = lock_path(work, key)
    if not path.exists():
        return False
    with path.open("a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
    return False


def cpu_used(work: Path) -> float:
    """CPU seconds of every run folder under ``work`` (their state.json)."""
    total = 0.0
    for st in work.rglob("state.json"):
        try:
            total += float(json.loads(st.read_text()).get("cpu_seconds") or 0.0)
        except (OSError, ValueError):
            pass
    return total


def drive(jobs: list[Job], args: argparse.Namespace) -> None:
    """Run the jobs not done, at most ``args.jobs`` at once, each as ``--job KEY``; stop
    starting new ones once ``args.max_cpu_min`` CPU minutes are used under the work folder."""
    logs = args.work / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    todo = [j for j in jobs if not j.done()]
    failed: set[str] = set()
    running: dict[str, tuple[subprocess.Popen, Job]] = {}
    base = [sys.executable, str(Path(__file__).resolve()), "--work", str(args.work), "--n",
            str(args.n), "--target", repr(args.target)]
    while todo or running:
        for key, (proc, job) in list(running.items()):
            if proc.poll() is not None:
                del running[key]
                ok = proc.returncode == 0 and job.done()
                print(f"{time.strftime('%H:%M:%S')} {key} {'done' if ok else 'FAILED'} "
                      f"(rc {proc.returncode}); CPU used {cpu_used(args.work) / 60:.1f} min",
                      flush=True)
                if not ok:
                    failed.add(key)
        blocked = [j for j in todo if any(d.key in failed for d in j.deps())]
        for j in blocked:
            print(f"{j.key}: not started (a job it needs failed)", flush=True)
            failed.add(j.key)
            todo.remove(j)
        over = args.max_cpu_min is not None and cpu_used(args.work) / 60 > args.max_cpu_min
        elsewhere = [j for j in todo if busy(args.work, j.key)]  # another driver's child
        todo = [j for j in todo if j in elsewhere or not j.done()]
        while len(running) + len(elsewhere) < args.jobs and not over:
            ready = [j for j in todo if all(d.done() for d in j.deps())
                     and j not in elsewhere]
            if not ready:
                break
            j = ready[0]
            todo.remove(j)
            log = (logs / f"{j.key.replace(':', '_')}.log").open("a")
            print(f"{time.strftime('%H:%M:%S')} start {j.key}", flush=True)
            running[j.key] = (subprocess.Popen(
                ["nice", "-n", "5", *base, "--job", j.key], stdout=log, stderr=subprocess.STDOUT,
                cwd=ROOT), j)
        if over and not running:
            print(f"CPU budget {args.max_cpu_min} min used: {len(todo)} job(s) not started: "
                  f"{[j.key for j in todo]}", flush=True)
            break
        if not running and todo and not elsewhere:
            print(f"nothing ready: {[j.key for j in todo]}", flush=True)
            break
        time.sleep(5)


# --------------------------------------------------------------------------------------------
# Measuring one window


def baseline_mask(n: int, events: pd.DataFrame) -> np.ndarray:
    """Samples outside every event (the start transient included), from its onset to its
    end or its return from an undershoot, whichever is later."""
    m = np.ones(n, dtype=bool)
    for _, e in events.iterrows():
        m[int(e["onset"]):max(int(e["end"]), int(e["return_index"])) + 1] = False
    return m


def ekrot_ep(s: pd.DataFrame) -> np.ndarray:
    """Rotational E_k over E_p: ek_rot * (ek_ep / ek_trans)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return (s["ek_rot"] * s["ek_ep"] / s["ek_trans"]).to_numpy(dtype=float)


def level_stats(ek: np.ndarray, rot: np.ndarray) -> dict[str, float]:
    ek, rot = ek[np.isfinite(ek)], rot[np.isfinite(rot)]
    if not len(ek):
        return dict(baseline_median=math.nan, baseline_q16=math.nan, baseline_q84=math.nan,
                    ekrot_baseline_median=math.nan)
    return dict(baseline_median=float(np.median(ek)), baseline_q16=float(np.quantile(ek, .16)),
                baseline_q84=float(np.quantile(ek, .84)),
                ekrot_baseline_median=float(np.median(rot)) if len(rot) else math.nan)


_NET: dict[str, tuple[list[dict[str, Any]], pd.DataFrame]] = {}


def pair_keys(snap: dict[str, Any]) -> np.ndarray:
    """The contacts of a snapshot as sorted unique keys of the unordered id pairs."""
    a = np.asarray(snap["id1"], dtype=np.int64)
    b = np.asarray(snap["id2"], dtype=np.int64)
    return np.unique(np.minimum(a, b) * (1 << 32) + np.maximum(a, b))


def bracket(steps: np.ndarray, step_a: int, step_b: int) -> tuple[int, int] | None:
    """Indices of the last snapshot at or before ``step_a`` and the first at or after
    ``step_b`` (``steps`` ascending); None when either is missing."""
    i = int(np.searchsorted(steps, step_a, side="right")) - 1
    j = int(np.searchsorted(steps, step_b, side="left"))
    return None if i < 0 or j >= len(steps) else (i, j)


def contacts(folder: Path, events: pd.DataFrame, branch: int) -> pd.DataFrame:
    """``events`` with ``gained``/``lost``: contacts present in the snapshot after the event
    settles (the first at or after ``step_settled``) and not in the one before its onset (the
    last at or before ``step_onset``), and the other way round; NaN without both."""
    key = str(folder)
    if key not in _NET:
        snaps = [x for x in store.read_run(folder).snapshots if int(x["branch"]) == branch]
        steps = pd.DataFrame({"step": [int(x["step"]) for x in snaps]})
        _NET[key] = (snaps, steps)
    snaps, steps = _NET[key]
    ev = events.copy()
    ev["gained"], ev["lost"] = math.nan, math.nan
    st = steps["step"].to_numpy()
    for k, row in ev.iterrows():
        br = bracket(st, int(row["step_onset"]), int(row["step_settled"]))
        if br is None:
            continue
        a, b = pair_keys(snaps[br[0]]), pair_keys(snaps[br[1]])
        ev.loc[k, "gained"] = float(len(np.setdiff1d(b, a)))
        ev.loc[k, "lost"] = float(len(np.setdiff1d(a, b)))
    return ev


def event_rows(ev: pd.DataFrame, ek: np.ndarray, level: float, at_target: bool,
               ) -> list[dict[str, Any]]:
    rows = []
    for _, e in ev.iterrows():
        rows.append({"p_onset": float(e["p_onset"]),
                     "peak_over_baseline": float(ek[int(e["peak"])] / level),
                     "decay_rate": float(e["decay_rate_t"]), "undershoot": bool(e["undershoot"]),
                     "undershoot_depth": float(e["undershoot_depth"]),
                     "undershoot_duration": float(e["undershoot_duration"]),
                     "gained": float(e.get("gained", math.nan)),
                     "lost": float(e.get("lost", math.nan)), "at_target": at_target})
    return rows


def full_window(folder: Path | None, series: pd.DataFrame, det: tr.Detector
                ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A full window's baseline statistics and events (peaks over its baseline median;
    contacts gained and lost from the snapshots of ``folder``, NaN where None)."""
    s = series.reset_index(drop=True)
    ek = s["ek_ep"].to_numpy(dtype=float)
    res = tr.detect(ek, s["time"].to_numpy(), s["p"].to_numpy(), det, s["step"].to_numpy())
    m = baseline_mask(len(s), res.events)
    stats = level_stats(ek[m], ekrot_ep(s)[m])
    ev = tr.counted(res.events)
    ev = contacts(folder, ev, int(s["branch"].iloc[0])) if folder is not None else ev
    return stats, event_rows(ev, ek, stats["baseline_median"], True)


def study_window(case: Case, f: int, det: tr.Detector
                 ) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any]]:
    """A multi-rate window: the baseline segments' statistics (their target parts' samples
    outside every event the detector finds there, as for a full window), its events (those
    of each segment's target part that the splice takes from it; the fast pass's events found
    again nowhere, ``at_target`` false), peaks over the median of those samples, and its
    record."""
    out = case.study_dir(f)
    rec = json.loads((out / mr.RECORD).read_text())
    spliced = pd.read_csv(out / "spliced.csv")
    level = 1.0  # the peaks' E_k/E_p, over the baseline below once it is known
    ek_b, rot_b, rows, p_b = [], [], [], []
    sv_spl = spliced["strain_v"].to_numpy()
    for seg in rec["segments"]:
        folder = out / mr.SEGMENTS / seg["name"]
        s = store.read_series(folder)
        s = s[s["stage"] == 1].reset_index(drop=True)
        part = s if seg["fresh"] else s[s["strain_v"] >= seg["target_from"]]
        part = part.reset_index(drop=True)
        if len(part) < 3:
            continue
        ek = part["ek_ep"].to_numpy(dtype=float)
        res = tr.detect(ek, part["time"].to_numpy(), part["p"].to_numpy(), det,
                        part["step"].to_numpy())
        if seg["kind"] == "baseline":  # its samples outside any event (a fresh segment's
            m = baseline_mask(len(part), res.events)  # start transient included)
            ek_b.append(ek[m])
            rot_b.append(ekrot_ep(part)[m])
            p_b.append((float(part["p"].min()), float(part["p"].max())))
        ev = tr.counted(res.events)
        if not len(ev):
            continue
        # keep an event only where the splice takes its onset from this segment, at the target
        # rate (overlapping segments would count it twice)
        on = part["strain_v"].to_numpy()[ev["onset"].astype(int).to_numpy()]
        j = np.clip(np.searchsorted(sv_spl, on), 0, len(spliced) - 1)
        own = ((spliced["segment"].to_numpy()[j] == seg["name"])
               & (spliced["provenance"].to_numpy()[j] == "target"))
        ev = ev[own]
        if not len(ev):
            continue
        ev = contacts(folder, ev, int(part["branch"].iloc[0]))
        rows += event_rows(ev, ek, level, True)
    stats = level_stats(np.concatenate(ek_b) if ek_b else np.array([]),
                        np.concatenate(rot_b) if rot_b else np.array([]))
    stats["p_ranges"] = p_b  # where the baseline was measured (not a CSV column)
    # fast events that no target event matches: what the spliced window shows there is fast
    w = mr.fast_window(mr.resolve(case.spec(f)), out / mr.FAST)
    wek = w["ek_ep"].to_numpy(dtype=float)
    fres = tr.detect(wek, w["time"].to_numpy(), w["p"].to_numpy(), det, w["step"].to_numpy())
    got = np.array([r["p_onset"] for r in rows])
    fast_ev = tr.counted(fres.events)
    lone = [k for k, (_, e) in enumerate(fast_ev.iterrows())
            if not len(got) or np.min(np.abs(got - e["p_onset"])) > MATCH_P]
    if lone:
        ev = contacts(out / mr.FAST, fast_ev.iloc[lone], int(w["branch"].iloc[0]))
        rows += event_rows(ev, wek, level, False)
    for r in rows:
        r["peak_over_baseline"] /= stats["baseline_median"]
    rows.sort(key=lambda r: r["p_onset"])
    return stats, rows, rec


def study_cost(case: Case, f: int, rec: dict[str, Any]) -> tuple[float, float]:
    """Steps and CPU s of a multi-rate window: the fast pass's window (its share of the fast
    pass's CPU, by steps) and every segment run (probes included)."""
    out = case.study_dir(f)
    st = RunFolder(out / mr.FAST).read_state() or {}
    c = rec["cost"]
    frac = c["fast_window_steps"] / max(float(st.get("steps_run") or 1), 1.0)
    cpu = float(st.get("cpu_seconds") or 0.0) * frac + sum(float(s["cpu_seconds"])
                                                           for s in rec["segments"])
    return float(c["multirate_steps"]), cpu


def started_reference(c: Case) -> pd.DataFrame | None:
    """The reference's window rows: a finished one's, or a staged one's so far (None when
    there are none yet)."""
    if finished(c.reference):
        return c.reference_window()
    if not c.staged_reference or not (c.reference / "observables.h5").exists():
        return None
    try:
        w = c.reference_window()
    except Exception:  # noqa: BLE001  (an unfinished file mid-write: not yet)
        return None
    return w if len(w) > 10 else None


# --------------------------------------------------------------------------------------------
# The report


def measure(cases: list[Case], det: tr.Detector, say: Any = print
            ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """front_windows and front_events rows of every finished window of ``cases``."""
    wins, evs = [], []

    def add(c: Case, rate: float, method: str, f: int, stats: dict[str, Any],
            rows: list[dict[str, Any]], steps: float, cpu: float, ok: bool, flags: str) -> None:
        head = {"target": c.target, "mu": c.mu, "seed": c.seed, "n": c.n, "rate": rate,
                "method": method, "fast_factor": f}
        stats = {"p_end": math.nan, "partial": False, **stats}
        wins.append({**head, "n_events": len(rows), **stats, "steps": steps, "cpu_s": cpu,
                     "check_ok": ok, "flags": flags})
        evs.extend({**head, "event": k, **r} for k, r in enumerate(rows))

    for c in cases:
        ref_s = started_reference(c)
        if ref_s is not None:
            st = RunFolder(c.reference).read_state() or {}
            done = finished(c.reference)
            stats, rows = full_window(c.reference, ref_s, det)
            res = tr.detect(ref_s["ek_ep"].to_numpy(), ref_s["time"].to_numpy(),
                            ref_s["p"].to_numpy(), det, ref_s["step"].to_numpy())
            ref_base = ref_s[baseline_mask(len(ref_s), res.events)]
            steps = float(st["steps_run"]) if done else float(
                ref_s["step"].iloc[-1] - ref_s["step"].iloc[0])
            cpu = float(st.get("cpu_seconds") or math.nan) if done else math.nan
            add(c, c.target, "full", 1, {**stats, "p_end": float(ref_s["p"].max()),
                                         "partial": not done}, rows, steps, cpu, True,
                "" if done else "partial: not finished (resumable)")
            say(f"{c.label()}: full at {c.target:g}: {len(rows)} events"
                + ("" if done else f" (partial, to p {ref_s['p'].max():.5f})"))
        for f in FACTORS:
            fast = c.study_dir(f) / mr.FAST
            if finished(fast):
                study = mr.resolve(c.spec(f))
                w = mr.fast_window(study, fast)
                st = RunFolder(fast).read_state() or {}
                steps = float(w["step"].iloc[-1] - w["step"].iloc[0])
                cpu = float(st["cpu_seconds"]) * steps / max(float(st["steps_run"]), 1.0)
                stats, rows = full_window(fast, w, det)
                stats["p_end"] = float(w["p"].max())
                add(c, study.spec.fast_rate, "full", 1, stats, rows, steps, cpu, True, "")
                say(f"{c.label()}: full at {study.spec.fast_rate:g}: {len(rows)} events")
            if Job("study", c, f).done():
                stats, rows, rec = study_window(c, f, det)
                if ref_s is not None:
                    pr = ref_base["p"].to_numpy()
                    inside = np.zeros(len(pr), dtype=bool)
                    for lo, hi in stats["p_ranges"]:
                        inside |= (pr >= lo) & (pr <= hi)
                    stats["baseline_ref_same_p"] = (float(np.median(ref_base["ek_ep"][inside]))
                                                    if inside.any() else math.nan)
                steps, cpu = study_cost(c, f, rec)
                flags = "; ".join(f"{x['kind']}: {x['message']}" for x in rec["flags"])
                add(c, c.target, "multirate", f, {**stats, "p_end": float(rec["p_window"][1])},
                    rows, steps, cpu, not rec["flagged"], flags)
                say(f"{c.label()}: multirate {f}x: {len(rows)} events, flags {len(rec['flags'])}")
    return (pd.DataFrame(wins, columns=[*WINDOW_COLUMNS, "baseline_ref_same_p"]),
            pd.DataFrame(evs, columns=EVENT_COLUMNS))


CMP_COLUMNS = ["mu", "seed", "n", "method", "factor", "rate", "ref_event", "ref_p_onset",
               "ref_peak", "ref_decay", "ref_undershoot", "ref_us_depth", "ref_us_duration",
               "ref_gained", "ref_lost", "found",
               "at_target", "dp_onset", "dp_signed", "peak", "decay", "undershoot",
               "undershoot_depth", "undershoot_duration", "gained", "lost", "extra"]
"""front_compare.csv: ``ref_event`` -1 is the row that counts the window's extra events."""


def match_onsets(ref: pd.DataFrame, other: pd.DataFrame) -> dict[int, int]:
    """Each event of ``ref`` (index) matched to one of ``other`` (index) whose onset is within
    :data:`MATCH_P` in p, nearest pairs first, one to one; unmatched ones are absent."""
    pairs = sorted((abs(a["p_onset"] - b["p_onset"]), i, j)
                   for i, a in ref.iterrows() for j, b in other.iterrows()
                   if abs(a["p_onset"] - b["p_onset"]) <= MATCH_P)
    got: dict[int, int] = {}
    used: set[int] = set()
    for _, i, j in pairs:
        if i not in got and j not in used:
            got[i] = j
            used.add(j)
    return got


def compare(wins: pd.DataFrame, evs: pd.DataFrame, target: float) -> pd.DataFrame:
    """One row per event of each full window at the target rate (the reference) against each
    other window of the same mu and seed: the nearest of its events with onset within
    MATCH_P in p, matched one to one (nearest pairs first)."""
    rows = []
    key = ["mu", "seed", "n"]
    wins = wins[np.isclose(wins["target"].astype(float), target)]
    evs = evs[np.isclose(evs["target"].astype(float), target)]
    for (mu, seed, n), grp in wins.groupby(key):
        ref = grp[(grp["method"] == "full") & np.isclose(grp["rate"], target)]
        if not len(ref):
            continue
        e_of = evs[(evs["mu"] == mu) & (evs["seed"] == seed) & (evs["n"] == n)]
        if _truthy(ref["partial"].iloc[0]):  # only where the reference has got to
            cut = float(ref["p_end"].iloc[0]) - PARTIAL_MARGIN_P
            if cut < MIN_PARTIAL_P:
                continue
            e_of = e_of[e_of["p_onset"] <= cut]
        re = e_of[(e_of["method"] == "full") & np.isclose(e_of["rate"], target)]
        for _, w in grp.iterrows():
            if w["method"] == "full" and math.isclose(w["rate"], target):
                continue
            f = int(w["fast_factor"]) if w["method"] == "multirate" else int(
                round(w["rate"] / target))
            oe = e_of[(e_of["method"] == w["method"]) & np.isclose(e_of["rate"], w["rate"])
                      & (e_of["fast_factor"] == w["fast_factor"])]
            used_r = match_onsets(re, oe)
            used_o = set(used_r.values())
            for i, a in re.iterrows():
                b = oe.loc[used_r[i]] if i in used_r else None
                row = {"mu": mu, "seed": seed, "n": n, "method": w["method"], "factor": f,
                       "rate": w["rate"], "ref_event": int(a["event"]),
                       "ref_p_onset": a["p_onset"], "ref_peak": a["peak_over_baseline"],
                       "ref_decay": a["decay_rate"], "ref_undershoot": bool(a["undershoot"]),
                       "ref_us_depth": a["undershoot_depth"],
                       "ref_us_duration": a["undershoot_duration"],
                       "ref_gained": a["gained"], "ref_lost": a["lost"],
                       "found": b is not None}
                if b is not None:
                    row.update(at_target=bool(b["at_target"]),
                               dp_onset=abs(b["p_onset"] - a["p_onset"]),
                               dp_signed=b["p_onset"] - a["p_onset"],
                               peak=b["peak_over_baseline"], decay=b["decay_rate"],
                               undershoot=bool(b["undershoot"]),
                               undershoot_depth=b["undershoot_depth"],
                               undershoot_duration=b["undershoot_duration"],
                               gained=b["gained"], lost=b["lost"])
                rows.append(row)
            rows.append({"mu": mu, "seed": seed, "n": n, "method": w["method"], "factor": f,
                         "rate": w["rate"], "ref_event": -1, "extra": len(oe) - len(used_o),
                         "found": False})
    return pd.DataFrame(rows, columns=CMP_COLUMNS)


def summary(wins: pd.DataFrame, cmp: pd.DataFrame, target: float) -> pd.DataFrame:
    """One row per window against its reference: events found, missed, extra; median errors;
    baseline ratio; cost."""
    out = []
    if not len(cmp):
        return pd.DataFrame()
    for (mu, seed, n, method, f), g in cmp.groupby(["mu", "seed", "n", "method", "factor"]):
        ev = g[g["ref_event"] >= 0]
        ex = int(g.loc[g["ref_event"] < 0, "extra"].sum())
        fo = ev[ev["found"].astype(bool)]
        wt = wins[np.isclose(wins["target"].astype(float), target)]
        ref = wt[(wt["mu"] == mu) & (wt["seed"] == seed) & (wt["method"] == "full")
                 & np.isclose(wt["rate"], target)].iloc[0]
        rate = target if method == "multirate" else target * f
        me = wt[(wt["mu"] == mu) & (wt["seed"] == seed) & (wt["method"] == method)
                & np.isclose(wt["rate"], rate)
                & (wt["fast_factor"] == (f if method == "multirate" else 1))].iloc[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            lpk = np.abs(np.log10(fo["peak"].astype(float) / fo["ref_peak"].astype(float)))
            dec = np.abs(fo["decay"].astype(float) / fo["ref_decay"].astype(float) - 1)
        n_ref = len(ev)
        out.append({
            "mu": mu, "seed": seed, "n": n, "method": method, "factor": f,
            "n_ref": n_ref, "found": len(fo), "found_at_target": int(
                fo["at_target"].astype(bool).sum()) if len(fo) else 0,
            "extra": ex, "miss_frac": ((n_ref - len(fo)) + ex) / max(n_ref, 1),
            "dp_median": float(fo["dp_onset"].median()) if len(fo) else math.nan,
            "dp_max": float(fo["dp_onset"].max()) if len(fo) else math.nan,
            "dp_signed_median": float(fo["dp_signed"].median()) if len(fo) else math.nan,
            "log_peak_err": float(np.nanmedian(lpk)) if len(fo) else math.nan,
            "decay_err": float(np.nanmedian(dec)) if len(fo) and np.isfinite(dec).any()
            else math.nan,
            "undershoot_agree": int((fo["undershoot"].astype(bool)
                                     == fo["ref_undershoot"].astype(bool)).sum()),
            "gained_err": float(np.nanmedian(np.abs(fo["gained"].astype(float)
                                                    - fo["ref_gained"].astype(float))))
            if len(fo) and fo["gained"].notna().any() and fo["ref_gained"].notna().any()
            else math.nan,
            "lost_err": float(np.nanmedian(np.abs(fo["lost"].astype(float)
                                                  - fo["ref_lost"].astype(float))))
            if len(fo) and fo["lost"].notna().any() and fo["ref_lost"].notna().any()
            else math.nan,
            "baseline_ratio": me["baseline_median"] / ref["baseline_median"],
            "baseline_ratio_same_p": me["baseline_median"] / me.get("baseline_ref_same_p",
                                                                    math.nan)
            if method == "multirate" else math.nan,
            "cpu_s": me["cpu_s"], "ref_cpu_s": ref["cpu_s"],
            "speedup_cpu": ref["cpu_s"] / me["cpu_s"], "speedup_steps":
            ref["steps"] / me["steps"], "check_ok": bool(me["check_ok"])})
    return pd.DataFrame(out)


def figure(summ: pd.DataFrame, wins: pd.DataFrame, target: float, path: Path) -> None:
    """Run time (CPU s) against three errors, per method and fast factor, medians large."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    styles = {("multirate", 10): ("tab:blue", "multi-rate, fast 10x"),
              ("multirate", 100): ("tab:purple", "multi-rate, fast 100x"),
              ("full", 10): ("tab:orange", "full window at 10x"),
              ("full", 100): ("tab:red", "full window at 100x")}
    markers = {1e-4: "o", 0.1: "s", 1.0: "^"}
    errs = [("miss_frac", "(missed + extra events) / max(1, reference events)", False),
            ("log_peak_err", "median |log10(peak / peak_ref)| (found events)", True),
            ("baseline_ratio", "|log10(baseline / baseline_ref)|", True)]
    ref = wins[(wins["method"] == "full") & np.isclose(wins["rate"], target)]
    for ax, (col, lab, log) in zip(axes, errs):
        plotted = False
        for (method, f), (color, name) in styles.items():
            g = summ[(summ["method"] == method) & (summ["factor"] == f)]
            if not len(g):
                continue
            x = g[col].astype(float).to_numpy()
            if col == "baseline_ratio":
                x = np.abs(np.log10(x))
            if log:
                x = np.maximum(x, 1e-3)
            for (_, r), xi in zip(g.iterrows(), x):
                ax.scatter(xi, r["cpu_s"], color=color, marker=markers.get(r["mu"], "o"),
                           s=22, alpha=0.6)
            ok = np.isfinite(x)
            plotted |= bool(ok.any())
            if ok.any():
                ax.scatter(np.median(x[ok]), np.median(g["cpu_s"]), color=color, marker="*",
                           s=220, edgecolor="k", label=name, zorder=5)
        if len(ref):
            ax.axhline(float(np.median(ref["cpu_s"])), color="k", ls="--", lw=0.8,
                       label=f"full window at {target:g} (median)")
        if log and plotted:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(lab + (" (floor 1e-3)" if log else ""), fontsize=8)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("CPU s of the window")
    for mu, m in markers.items():
        axes[2].scatter([], [], color="0.4", marker=m, label=f"mu = {mu:g}")
    axes[2].legend(fontsize=7, loc="best", markerscale=0.6)
    fig.suptitle(f"Multi-rate window against the full window at {target:g} (stars: medians)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _truthy(x: Any) -> bool:
    if isinstance(x, str):
        return x.strip().lower() in ("true", "1", "yes")
    return bool(x) and not (isinstance(x, float) and math.isnan(x))


def _fmt(x: Any, spec: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, spec)


def markdown(summ: pd.DataFrame, cmp: pd.DataFrame, wins: pd.DataFrame, target: float,
             command: str, missing: list[str], notes: str,
             figure_name: str | None = "front.png", intro: str | None = None) -> str:
    wins = wins[np.isclose(wins["target"].astype(float), target)]
    n_txt = ", ".join(sorted({str(int(x)) for x in wins["n"]})) or "-"
    head = (f"## Multi-rate window: the validation front (N = {n_txt}, target {target:g})"
            if intro is None else f"### Target {target:g} (N = {n_txt})")
    out = [head, "", f"Regenerate: `{command}`", ""]
    out += [intro, ""] if intro else [
           "For mu = 1e-4, 0.1, 1 and seeds 1, 2 the default scene's packing is prepared once to "
           "p_z = 0.022, then the window p 0.022 -> 0.026 is run in full at the target rate "
           f"{target:g} (the reference), in full at 10x and 100x that rate (these are the "
           "multi-rate studies' fast passes), and as a multi-rate window (`lmpflow multirate`, "
           "the shipped defaults) from the fast pass 10x and 100x faster. Every event of the "
           "reference (the detector's counted events) is looked for in each other window "
           f"(onset within {MATCH_P:g} in p, one to one). Peaks over the baseline: the peak's "
           "E_k/E_p over the window's own baseline level at its target rate (the full "
           "window's samples outside every event; the multi-rate window's baseline "
           "segments). CPU s from each run's state.json on 2 cores shared with other work; "
           "steps are exact. Per window: `front_windows.csv`; per event: `front_events.csv`; "
           "per reference event against each window: `front_compare.csv`.", ""]
    h3 = "###" if intro is None else "####"
    if len(summ) or intro is None:
        out += [f"{h3} The front", "",
                *([f"![front]({figure_name})", ""] if figure_name else []),
                "| mu | seed | window | ref. events | found (at target) | extra | "
                "median dp, max \\|dp\\| | median \\|log10 peak ratio\\| | median \\|decay "
                "err\\| | undershoot agrees | median \\|dgained\\|, \\|dlost\\| | baseline / ref "
                "(at the same p) | CPU s | speed-up (CPU, steps) | check |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    order = (summ.sort_values(["method", "factor", "mu", "seed"],
                              ascending=[False, True, True, True]) if len(summ) else summ)
    for _, r in order.iterrows():
        name = (f"multi-rate {r['factor']}x" if r["method"] == "multirate"
                else f"full at {target * r['factor']:g}")
        out.append(f"| {r['mu']:g} | {r['seed']} | {name} | {r['n_ref']} | {r['found']} "
                   f"({r['found_at_target']}) | {r['extra']} | "
                   f"{_fmt(r['dp_signed_median'], '+.2g')}, "
                   f"{_fmt(r['dp_max'], '.2g')} | {_fmt(r['log_peak_err'], '.2f')} | "
                   f"{_fmt(r['decay_err'], '.2f')} | {r['undershoot_agree']}/{r['found']} | "
                   f"{_fmt(r['gained_err'], '.3g')}, {_fmt(r['lost_err'], '.3g')} | "
                   f"{_fmt(r['baseline_ratio'], '.3g')} "
                   f"({_fmt(r['baseline_ratio_same_p'], '.3g')}) | "
                   f"{r['cpu_s']:.0f} | "
                   f"{r['speedup_cpu']:.2f}, {r['speedup_steps']:.2f} | "
                   f"{'ok' if r['check_ok'] else 'flagged'} |")
    if len(summ):
        out += ["", "Medians over the (mu, seed) cases (16th-84th percentile):", "",
                "| window | cases | events found / reference | median \\|log10 peak ratio\\| | "
                "baseline / ref | speed-up (CPU) |", "|---|---|---|---|---|---|"]
        for (method, f), g in summ.groupby(["method", "factor"], sort=False):
            name = (f"multi-rate {f}x" if method == "multirate" else f"full at {target * f:g}")

            def q(x: pd.Series, spec: str = ".3g") -> str:
                x = x.astype(float).dropna()
                if not len(x):
                    return "-"
                return (f"{np.median(x):{spec}} ({np.quantile(x, .16):{spec}}-"
                        f"{np.quantile(x, .84):{spec}})")
            out.append(f"| {name} | {len(g)} | {int(g['found'].sum())}/{int(g['n_ref'].sum())} "
                       f"| {q(g['log_peak_err'], '.2f')} | {q(g['baseline_ratio'])} | "
                       f"{q(g['speedup_cpu'], '.2f')} |")
    out += ["", f"{h3} The windows", "",
            "| mu | seed | rate | window | events | baseline E_k/E_p median (q16-q84) | "
            "E_rot/E_p median | steps | CPU s | check |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for _, w in wins.sort_values(["mu", "seed", "method", "rate", "fast_factor"]).iterrows():
        name = "full" if w["method"] == "full" else f"multi-rate {w['fast_factor']}x"
        out.append(f"| {w['mu']:g} | {w['seed']} | {w['rate']:g} | {name} | {w['n_events']} | "
                   f"{_fmt(w['baseline_median'])} ({_fmt(w['baseline_q16'])}-"
                   f"{_fmt(w['baseline_q84'])}) | {_fmt(w['ekrot_baseline_median'])} | "
                   f"{w['steps']:.3g} | {w['cpu_s']:.0f} | "
                   + (f"partial: to p {w['p_end']:.5f} (resumable) |" if _truthy(w["partial"])
                      else f"{'ok' if w['check_ok'] else 'flagged: ' + str(w['flags'])[:300]} |"))
    if len(cmp):
        out += ["", f"{h3} Each event of the reference", "",
                "p_onset, peak over baseline, decay rate (per time unit), undershoot (depth, "
                "duration in time units), contacts gained/lost of the reference event, then "
                "what each window finds there.", ""]
        ev = cmp[cmp["ref_event"] >= 0]
        for (mu, seed), g in ev.groupby(["mu", "seed"]):
            out.append(f"- mu = {mu:g}, seed {seed}:")
            for k, e in g.groupby("ref_event"):
                a = e.iloc[0]
                parts = []
                for _, b in e.iterrows():
                    name = (f"mr {b['factor']}x" if b["method"] == "multirate"
                            else f"full {target * b['factor']:g}")
                    if not b["found"]:
                        parts.append(f"{name}: not found")
                    else:
                        parts.append(
                            f"{name}: dp {b['dp_onset']:.1e}, peak {b['peak']:.3g}, decay "
                            f"{_fmt(b['decay'])}, us "
                            + (f"y ({b['undershoot_depth']:.2f}, {b['undershoot_duration']:.0f})"
                               if b["undershoot"] else "n") + ", "
                            f"+{_fmt(b['gained'], '.0f')}/-{_fmt(b['lost'], '.0f')}"
                            + ("" if b["at_target"] else " (fast part)"))
                out.append(f"  - {k}: p {a['ref_p_onset']:.5f}, peak {a['ref_peak']:.3g}, "
                           f"decay {_fmt(a['ref_decay'])}, undershoot "
                           + (f"yes (depth {a['ref_us_depth']:.2f}, duration "
                              f"{a['ref_us_duration']:.0f})" if a["ref_undershoot"] else "no")
                           + ", +"
                           f"{_fmt(a['ref_gained'], '.0f')}/-{_fmt(a['ref_lost'], '.0f')}; "
                           + "; ".join(parts))
    if missing:
        out += ["", f"{h3} Not run yet", "", "Resume with the command above (finished runs are "
                "skipped, killed ones resumed): " + ", ".join(missing) + "."]
    return "\n".join(out) + "\n" + (("\n" + notes) if notes else "")


def events_list(evs: pd.DataFrame) -> list[str]:
    """Markdown table of every window's events (for a front without a finished reference)."""
    out = ["| mu | seed | window | p onset | peak / baseline | decay rate | undershoot (depth, "
           "duration) | +gained/-lost | at target |", "|---|---|---|---|---|---|---|---|---|"]
    for _, e in evs.sort_values(["mu", "seed", "method", "rate", "p_onset"]).iterrows():
        name = (f"multi-rate {e['fast_factor']}x at {e['rate']:g}" if e["method"] == "multirate"
                else f"full at {e['rate']:g}")
        us = (f"yes ({e['undershoot_depth']:.2f}, {_fmt(e['undershoot_duration'], '.0f')})"
              if _truthy(e["undershoot"]) else "no")
        out.append(f"| {e['mu']:g} | {e['seed']} | {name} | {e['p_onset']:.5f} | "
                   f"{_fmt(e['peak_over_baseline'])} | {_fmt(e['decay_rate'])} | {us} | "
                   f"+{_fmt(e['gained'], '.0f')}/-{_fmt(e['lost'], '.0f')} | "
                   f"{'yes' if _truthy(e['at_target']) else 'no'} |")
    return out


def keep_committed(wins: pd.DataFrame, evs: pd.DataFrame, out: Path, target: float
                   ) -> tuple[pd.DataFrame, pd.DataFrame, set[tuple[float, int]]]:
    """``wins`` and ``evs`` (measured from the runs on this machine) with the committed rows
    of ``out``'s front_windows.csv and front_events.csv for this ``target`` whose packing
    (mu, seed) has no window measured here: the runs live in a work folder that a new
    machine does not have, and their report stays until they are run again. Returns the
    merged frames and the (mu, seed) kept from the files."""
    paths = out / "front_windows.csv", out / "front_events.csv"
    if not all(p.exists() for p in paths):
        return wins, evs, set()
    old_w, old_e = (pd.read_csv(p) for p in paths)
    old_w = old_w[np.isclose(old_w["target"], target)]
    old_e = old_e[np.isclose(old_e["target"], target)]
    here = {(round(float(m), 12), int(sd)) for m, sd in zip(wins.get("mu", []),
                                                           wins.get("seed", []))}

    def kept(df: pd.DataFrame) -> pd.Series:
        return pd.Series([(round(float(m), 12), int(sd)) not in here
                          for m, sd in zip(df["mu"], df["seed"])], index=df.index, dtype=bool)

    old_w, old_e = old_w[kept(old_w)], old_e[kept(old_e)]
    got = {(float(m), int(sd)) for m, sd in zip(old_w["mu"], old_w["seed"])}
    return (pd.concat([wins, old_w], ignore_index=True) if len(old_w) else wins,
            pd.concat([evs, old_e], ignore_index=True) if len(old_e) else evs, got)


def committed_section(text: str, target: float) -> str | None:
    """The part of a written front.md that is target ``target``'s: from its start (the
    1e-6 front) or its "### Target ..." heading to the next target's heading; None if none."""
    heads = [m.start() for m in re.finditer(r"^### Target ", text, re.M)]
    if math.isclose(target, DEFAULT_TARGET):
        return text[:heads[0]] if heads else text
    for k, h in enumerate(heads):
        m = re.match(r"### Target ([0-9.e+-]+)", text[h:])
        if m and math.isclose(float(m.group(1)), target):
            return text[h:heads[k + 1] if k + 1 < len(heads) else len(text)]
    return None


def report(args: argparse.Namespace, mus: tuple[float, ...], seeds: tuple[int, ...],
           f100: tuple[int, ...]) -> None:
    """Measure every finished window of every front in :data:`TARGETS` (the 1e-6 one with
    both fast factors, the others at 10x), write the CSVs (a ``target`` column) and front.md
    (the 1e-6 front, then a section per other target)."""
    det = tr.Detector()
    parts, wins_all, evs_all, cmp_all = [], [], [], []
    for target, opts in TARGETS.items():
        first = math.isclose(target, DEFAULT_TARGET)
        jobs = plan_jobs(args.work, args.n, mus, seeds if first else (1,), target, f100,
                         FACTORS if first else opts["factors"], opts["lead_time"])
        cases = list({j.case: None for j in jobs})
        wins, evs = measure(cases, det)
        ran_here = len(wins) > 0
        wins, evs, kept = keep_committed(wins, evs, args.out, target)
        if not len(wins):
            continue
        old_md = args.out / "front.md"
        same = (None if ran_here or not old_md.exists()
                else committed_section(old_md.read_text(), target))
        cmp = compare(wins, evs, target)
        summ = summary(wins, cmp, target)
        tag = "" if first else f"_{target:g}"
        if len(summ) and same is None:  # else the committed figure stays
            figure(summ, wins, target, args.out / f"front{tag}.png")
        missing = [j.key for j in jobs if not j.done()
                   and (round(j.case.mu, 12), j.case.seed) not in
                   {(round(m, 12), sd) for m, sd in kept}]
        notes_file = args.out / f"front_notes{tag}.md"
        notes = notes_file.read_text() if notes_file.exists() else ""
        facs = [int(f) for f in opts["factors"]]
        passes = " and ".join(f"at {f * target:g} ({f}x)" for f in facs)
        intro = None if first else (
            f"Run: `{COMMAND} --target {target:g} --factors "
            f"{','.join(str(f) for f in facs)} --lead-time "
            f"{opts['lead_time']:g} --seeds 1 --jobs 1` (one simulation at a time; "
            "`--no-reference` plans no full window at the target rate; the "
            f"report: `{COMMAND} --report`). The same windows as below for seed 1 at target "
            f"{target:g}: the reference is the window at {target:g} cut into the 41 "
            "checkpointed stages of a fast pass (a killed one resumes; a partial one is "
            f"compared where it got to, events below its last p minus {PARTIAL_MARGIN_P:g}), "
            f"the fast passes are the full windows {passes}, and the multi-rate window "
            "uses the shipped defaults but for these keys of its file: `lead_time = "
            f"{opts['lead_time']:g}` and " + ", ".join(
                f"`{x}`" for x in opts["extra"].strip().splitlines())
            + "".join(f", `[checkpoints] count = {c}` for mu = {m:g} at {ff}x"
                      for (m, ff), c in opts["checkpoints"].items()) + " (see TARGETS in "
            "validate.py: the session's budget; an event hidden in the fast decay is missed "
            "without cover_fast).")
        md = markdown(summ, cmp, wins, target, COMMAND + ("" if first else " --report"),
                      missing, notes, figure_name=f"front{tag}.png" if len(summ) else None,
                      intro=intro)
        if kept:
            md += ("\nThe windows of " + ", ".join(f"mu = {m:g} seed {sd}" for m, sd in
                                                 sorted(kept))
                   + " are the committed rows of `front_windows.csv` and `front_events.csv`"
                   " (their runs were not in the work folder of the machine that wrote this "
                   "report).\n")
        if not first:  # a section of the 1e-6 front's file
            lead = opts["lead_time"]
            md += ("\n#### Events of each window\n\n" + "\n".join(events_list(evs)) + "\n"
                   + (f"\nThe multi-rate windows of this target run with `lead_time = "
                      f"{lead:g}` (`lead.md`); their fast passes are the full windows "
                      f"{passes} in this section's tables.\n" if lead else ""))
        parts.append(md if same is None else same.rstrip("\n") + "\n")  # nothing new here
        wins_all.append(wins)
        evs_all.append(evs)
        cmp_all.append(cmp.assign(target=target))
    if not parts:
        print("no finished window yet", flush=True)
        return
    wins, evs = pd.concat(wins_all), pd.concat(evs_all)
    wins.to_csv(args.out / "front_windows.csv", index=False, columns=WINDOW_COLUMNS)
    evs.to_csv(args.out / "front_events.csv", index=False, columns=EVENT_COLUMNS)
    cmp = pd.concat(cmp_all)
    cmp.to_csv(args.out / "front_compare.csv", index=False, columns=["target", *CMP_COLUMNS])
    (args.out / "front.md").write_text("\n".join(parts))
    print(f"wrote {args.out / 'front.md'}: {len(wins)} windows, {len(evs)} events", flush=True)


COMMAND = ".venv/bin/python benchmarks/multirate/validate.py"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=ROOT / "runs" / "multirate_validate")
    ap.add_argument("--out", type=Path, default=HERE, help="where the report goes")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--target", type=float, default=1e-6)
    ap.add_argument("--mus", default=",".join(f"{m:g}" for m in MUS))
    ap.add_argument("--seeds", default=",".join(str(s) for s in SEEDS))
    ap.add_argument("--f100-seeds", default="1,2", help="seeds whose 100x study is run (after "
                    "every other job of their seed)")
    ap.add_argument("--factors", default=",".join(str(f) for f in FACTORS),
                    help="fast factors of the multi-rate windows")
    ap.add_argument("--lead-time", type=float, default=None, help="lead_time of the "
                    "multi-rate studies (default: none, their lead_p = match_p; "
                    f"{mr.LEAD_TIME_MEASURED:g} is the one the 1e-6 front supports)")
    ap.add_argument("--jobs", type=int, default=2, help="simulations at once")
    ap.add_argument("--max-cpu-min", type=float, default=None, help="start no job once this "
                    "many CPU minutes are used by the run folders under --work")
    ap.add_argument("--no-reference", action="store_true", help="plan no full window at "
                    "the target rate (the multi-rate windows unvalidated there; a reference "
                    "already run is still reported)")
    ap.add_argument("--job", help="run this one job (KIND:MU:SEED:F) and exit")
    ap.add_argument("--plan", action="store_true", help="list the jobs and whether done")
    ap.add_argument("--report", action="store_true", help="only write the report")
    a = ap.parse_args()
    a.work = a.work.resolve()
    mus = tuple(float(x) for x in a.mus.split(",") if x)
    seeds = tuple(int(x) for x in a.seeds.split(",") if x)
    f100 = tuple(int(x) for x in a.f100_seeds.split(",") if x)
    factors = tuple(int(x) for x in a.factors.split(",") if x)
    jobs = plan_jobs(a.work, a.n, mus, seeds, a.target, f100, factors, a.lead_time,
                     reference=not a.no_reference)
    if a.job:
        kind, mu, seed, f = a.job.split(":")[:4]  # the key's :t / :lt parts: the options'
        job = Job(kind, Case(a.work, a.n, float(mu), int(seed), a.target, a.lead_time,
                             case_extra(a.target)), int(f))
        lock_path(a.work, job.key).parent.mkdir(parents=True, exist_ok=True)
        with lock_path(a.work, job.key).open("a") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                sys.exit(f"validate: job {job.key} is running in another process")
            job.run()
        return
    if a.plan:
        for j in jobs:
            print(f"{j.key:24s} {'done' if j.done() else 'to run'}")
        print(f"CPU used under {a.work}: {cpu_used(a.work) / 60:.1f} min")
        return
    if not a.report:
        try:
            drive(jobs, a)
        except ConfigError as err:
            sys.exit(f"validate: {err}")
    report(a, mus, seeds, f100)


if __name__ == "__main__":
    main()
