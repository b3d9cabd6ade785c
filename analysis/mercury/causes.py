"""Issue 29 item 2: candidate causes of the frictional rows' offset, each a change of ONE thing.

At mu = 1, N = 1000, five seeds, the shipped ``default`` scene (gas to phi = 0.5 at 1e-2, relax,
loading at 1e-4 to p_z = 0.022, checkpoint, on to phi = 0.70 at 1e-3; branch: window at 1e-5
to p = 0.026, adaptive unloading to p = 1e-7), every candidate against the baseline on the same
seeds. Each run is ``lmpflow run default --set particles.n=1000 --set material.mu=1 --set
particles.seed=S [--set CHANGE] --out RUNS/<candidate>_s<S>``, then ``lmpflow summary``.
The preparation candidates (PREP_CANDIDATES) change the gas stage's rate, or (PREPARED) run the
preparation at mu = 0 in a run of its own (``causes_prep.toml``) and load it with friction on
(``causes_from_prep.toml``, a restart from its phi = 0.5 checkpoint), on seeds SEEDS_OF.

Resumable: a run whose state.json says finished is skipped, a killed one resumed
(``lmpflow run --resume``); summaries are cached beside each run (causes_summary.json).

    .venv/bin/python analysis/mercury/causes.py [--runs runs/mercury_causes] [--jobs 2]

writes benchmarks/mercury/causes.csv (one row per run) and benchmarks/mercury/causes.md (the
paired differences against the baseline with their standard errors).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks" / "mercury"
SEEDS = (1, 2, 3, 4, 5)
COMMON = ("particles.n=1000", "material.mu=1")
CANDIDATES: dict[str, tuple[tuple[str, ...], str]] = {
    "baseline": ((), "lmpflow's defaults: spin lever = full radius (LAMMPS), background torque "
                     "-gamma_br r^2 w with gamma_br/gamma_n = 0.02"),
    "contact_point": (("material.contact_lever=contact_point",),
                      "spin lever r - delta/2 in the contact velocity (MercuryDPM's contact "
                      "point; torque arm unchanged, r - delta/2)"),
    "no_torque": (("material.gammabr_over_gamman=0",),
                  "no background torque (MercuryDPM's Kernel has none)"),
    "prep_frictionless": (("material.mu=0 in the preparation",),
                          "gas (1e-2) and relax at mu = 0, friction on from phi = 0.5 (the "
                          "chapter's 12.2.2: every mu starts from one packing at phi_0 that "
                          "originates from mu = 0; the ladder's preparation, with default's "
                          "relax): two runs, PREPARED below"),
    "gas_slow": (("stages.gas.strain_rate=1e-3",),
                 "friction on, gas compressed to phi = 0.5 at 1e-3 instead of 1e-2"),
    "gas_slower": (("stages.gas.strain_rate=1e-4",),
                   "friction on, gas compressed to phi = 0.5 at 1e-4 (seed 1 only)"),
    "relax_long": (("stages.relax.max_steps=1000000",),
                   "friction on, gas at 1e-2, the relax run until the mean translational KE "
                   "per sphere is below 1e-8 (its until_ke; at most 1e6 steps) instead of "
                   "ending at its 20000 steps: the chapter's 'relaxed at phi_1 ... dissipate "
                   "their kinetic energy and reach zero pressure' (seed 1 only)"),
    "dt_half": (("integration.dt=0.00185",),
                "the time step halved (0.00185 instead of the chapter's 0.0037): the "
                "integration error of every stage (seed 1 run, 6 CPU minutes; seeds 2-3: "
                "`causes.py --only dt_half --seeds 2 3`; dt x 2 against x 1 on "
                "the ladder's committed series is in rattler.md)"),
}
PREPARED: dict[str, tuple[str, tuple[str, ...]]] = {
    "prep_frictionless": ("prep_mu0", ("material.mu=0",))}
"""Candidates run in two steps: ``causes_prep.toml`` (the default scene's generate, gas and
relax, then a checkpoint ``phi0``) with COMMON, the seed and these overrides, into
``RUNS/<name>_s<S>``; then ``causes_from_prep.toml`` (the default scene from its
``load`` stage on, started from that checkpoint) with COMMON and the seed: only the friction
of the preparation differs from the baseline."""
SEEDS_OF: dict[str, tuple[int, ...]] = {"prep_frictionless": (1, 2, 3), "gas_slow": (1, 2, 3),
                                        "gas_slower": (1,), "relax_long": (1,),
                                        "dt_half": (1, 2, 3)}
"""Seeds a candidate is run on (default SEEDS): the preparation candidates had a budget of
~25 CPU minutes."""
PREP_CANDIDATES = ("prep_frictionless", "gas_slow", "gas_slower", "relax_long")
"""The candidates of the preparation (the second half of the verdict)."""
NOT_OFFERED = {
    "torque_omega2": "background torque -gamma_br r^2 |w| w (eq. 12.5's w^2): not a config "
                     "choice of lmpflow (the two-particle driver has it as torque=omega2, "
                     "benchmarks/mercury/two_particle.md); with |w| ~ 1e-3 in slow compression "
                     "it is next to no damping, so 'no_torque' bounds its effect",
}
LMPFLOW = [sys.executable, "-m", "lmpflow"]
BUSY = 3   # lmpflow run's exit code when another process writes the folder


def run_dir(runs: Path, cand: str, seed: int) -> Path:
    return runs / f"{cand}_s{seed}"


def status(out: Path) -> str | None:
    try:
        return json.loads((out / "state.json").read_text()).get("status")
    except (OSError, ValueError):
        return None


HERE = Path(__file__).resolve().parent


def prep_dir(runs: Path, cand: str, seed: int) -> Path:
    """The preparation run of a PREPARED candidate."""
    return runs / f"{PREPARED[cand][0]}_s{seed}"


def command(cand: str, seed: int, out: Path) -> list[str]:
    """The ``lmpflow run`` of one run (for a PREPARED candidate its second step, from the
    ``phi0`` checkpoint of ``prep_dir``)."""
    sets = [*COMMON, f"particles.seed={seed}"]
    if cand in PREPARED:
        restart = prep_dir(out.parent, cand, seed) / "checkpoints" / "phi0.restart"
        sets.append(f"stages.prepared.path={restart.resolve()}")
        config = str(HERE / "causes_from_prep.toml")
    else:
        sets += CANDIDATES[cand][0]
        config = "default"
    return _lmpflow_run(config, sets, out)


def prep_command(cand: str, seed: int, out: Path) -> list[str]:
    """The ``lmpflow run`` of a PREPARED candidate's preparation."""
    return _lmpflow_run(str(HERE / "causes_prep.toml"),
                        [*COMMON, f"particles.seed={seed}", *PREPARED[cand][1]], out)


def _lmpflow_run(config: str, sets: list[str], out: Path) -> list[str]:
    return [*LMPFLOW, "run", config, *(a for s in sets for a in ("--set", s)), "--out",
            str(out), "--no-progress"]


def ensure(cand: str, seed: int, runs: Path) -> Path:
    """Run (or resume) one run until its state says finished (a PREPARED candidate's
    preparation first)."""
    if cand in PREPARED:
        out = prep_dir(runs, cand, seed)
        _finish(out, prep_command(cand, seed, out), f"{cand} seed {seed} (preparation)")
    out = run_dir(runs, cand, seed)
    _finish(out, command(cand, seed, out), f"{cand} seed {seed}")
    return out


def _finish(out: Path, fresh: list[str], what: str) -> None:
    while status(out) != "finished":
        if (out / "state.json").exists():
            cmd = [*LMPFLOW, "run", "--resume", "--out", str(out), "--no-progress"]
        else:
            cmd = fresh + (["--redo-uncommitted"] if out.exists() else [])
        print(f"[causes] {what}: {' '.join(cmd[2:])}", flush=True)
        with open(out.parent / f"{out.name}.log", "a") as log:
            rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode
        if rc == BUSY:
            time.sleep(30)    # another process (an earlier invocation) is on it
        elif rc != 0 and status(out) != "finished":
            raise RuntimeError(f"{out}: lmpflow run exited {rc} (see {out}.log)")


def summary(out: Path, from_restart: bool = False) -> dict:
    """``lmpflow summary`` of a run, cached beside it. ``from_restart``: a scene whose first
    stage is a restart (``causes_from_prep.toml``), whose loading is branch 1, not the branch
    0 that ``lmpflow summary`` reads as the loading: the same summary with the branches
    numbered from its first stage."""
    cache = out / "causes_summary.json"
    if cache.exists() and cache.stat().st_mtime >= (out / "state.json").stat().st_mtime:
        return json.loads(cache.read_text())
    if from_restart:
        res = json.dumps(_summary_from_restart(out), indent=1)
    else:
        res = subprocess.run([*LMPFLOW, "summary", str(out)], capture_output=True, text=True,
                             check=True).stdout
    cache.write_text(res)
    return json.loads(res)


def _summary_from_restart(out: Path) -> dict:
    """:func:`lmpflow.post.summary.summarize_run` (its arguments, not writing summary.json)
    with the series' branch shifted down by one, so the run's first branch (its loading, after
    the starting restart) is branch 0."""
    from lmpflow.io.store import read_run
    from lmpflow.post import summary as summ

    data = read_run(out, snapshots=False)
    scene = data.scene
    if scene.stages[0].type != "restart":
        raise ValueError(f"{out}: its first stage is {scene.stages[0].type!r}, not a restart")
    series = data.series.copy()
    series["branch"] = series["branch"] - 1
    res = summ.summarize(series, summ.stage_types(scene), p_z=summ.default_p_z(scene),
                         mu=scene.material.mu, rule=scene.output.rattler_min_contacts)
    why = summ.unfinished(out)
    if why is not None:
        summ.withhold(res, why)
    return res


# the quantities compared, from lmpflow summary's JSON: (column, label)
QUANTITIES: list[tuple[str, str]] = [
    ("phi_z", "phi_z (p = 0.022 on loading)"),
    ("z_z", "z at p_z"),
    ("phi_J_energy", "phi_J, energy criterion (loading, E_k/E_p < 1e-5)"),
    ("phi_J_p0", "phi_J, loading p -> 0"),
    ("phi_J_unload", "phi_J, unloading p -> 0"),
    ("phi_J_unload_cross", "phi_J, unloading p < 1e-6"),
    ("C_J_p0", "C_J, loading side (C_J_p0, scene's rule)"),
    ("C_J_at_phi", "C_J_at_phi (loading z* at phi_J_p0)"),
    ("C_J_p0_unload", "C_J, unloading p -> 0 (C_J_p0_unload)"),
    ("C_J", "C_J as lmpflow summary reports it (its estimator per run below)"),
    ("ek_ep_z", "E_k/E_p at p_z"),
]
WOULD_BE = re.compile(r"value would be ([-+0-9.eE]+)")


def _value(est: dict | None) -> tuple[float, str]:
    """An estimator's value, or the value its flag says it would have had (a failed fit:
    uncertainty over the limit), with the flag."""
    if not est:
        return math.nan, "missing"
    flag = est.get("flag") or ""
    if est.get("value") is not None:
        return float(est["value"]), flag
    m = WOULD_BE.search(flag)
    return (float(m.group(1)) if m else math.nan), flag


def extract(s: dict) -> dict:
    ests = s.get("estimators", {})
    row: dict = {}
    for key in ("phi_z", "z_z", "ek_ep_z", "C_J"):
        row[key] = math.nan if s.get(key) is None else float(s[key])
    row["C_J_estimator"] = s.get("C_J_estimator", "")
    row["C_J_flag"] = s.get("C_J_flag", "")
    for key in ("phi_J_energy", "phi_J_p0", "phi_J_unload", "phi_J_unload_cross", "C_J_p0",
                "C_J_at_phi", "C_J_p0_unload"):
        row[key], flag = _value(ests.get(key))
        row[key + "_flag"] = flag
    return row


def paired(rows: list[dict], cand: str, key: str, ref: str = "baseline"
           ) -> tuple[float, float, int]:
    """Mean and standard error of (candidate - ref) over the seeds both have."""
    by = {(r["candidate"], r["seed"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows})
    d = [by[(cand, s)][key] - by[(ref, s)][key] for s in seeds
         if (cand, s) in by and (ref, s) in by
         and _finite(by[(cand, s)][key]) and _finite(by[(ref, s)][key])]
    if not d:
        return math.nan, math.nan, 0
    mean = sum(d) / len(d)
    se = (math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d))
          if len(d) > 1 else math.nan)
    return mean, se, len(d)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "mercury_causes")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None, help="candidates to run (default all)")
    ap.add_argument("--seeds", nargs="*", type=int, default=list(SEEDS),
                    help=f"seeds to run (default {' '.join(map(str, SEEDS))}); the tables take "
                         "every seed with finished runs")
    ap.add_argument("--report-only", action="store_true", help="no runs: tables of what is done")
    args = ap.parse_args(argv)
    args.runs.mkdir(parents=True, exist_ok=True)
    cands = args.only or list(CANDIDATES)
    jobs = [(c, s) for s in args.seeds for c in cands if s in SEEDS_OF.get(c, SEEDS)]
    jobs.sort(key=lambda j: run_dir(args.runs, *j).exists())  # another invocation's last
    if not args.report_only:
        with ThreadPoolExecutor(args.jobs) as pool:
            for f in [pool.submit(ensure, c, s, args.runs) for c, s in jobs]:
                f.result()
    rows = []
    done = sorted(int(p.name.rsplit("_s", 1)[1]) for p in args.runs.glob("baseline_s*")
                  if p.is_dir() and p.name.rsplit("_s", 1)[1].isdigit())
    for c, s in [(c, s) for c in CANDIDATES for s in done]:
        out = run_dir(args.runs, c, s)
        if status(out) == "finished":
            rows.append({"candidate": c, "seed": s,
                         **extract(summary(out, from_restart=c in PREPARED))})
    write(rows, args.runs)


def cost(out: Path) -> tuple[float, float]:
    """(CPU seconds, wall seconds) the run spent, from its state.json."""
    try:
        spent = json.loads((out / "state.json").read_text())["checkpoint"]["spent"]
        return float(spent["cpu_seconds"]), float(spent["wall_seconds"])
    except (OSError, ValueError, KeyError):
        return math.nan, math.nan


def _f(x: float, digits: int = 4) -> str:
    return "—" if not _finite(x) else f"{x:.{digits}f}"


def _g(x: float) -> str:
    return "—" if not _finite(x) else f"{x:.3g}"


COMMAND = ".venv/bin/python analysis/mercury/causes.py --jobs 2"
"""Seeds 1-5 for the lever and the torque (three were asked for; with three every effect was
within its noise, and the budget allowed two more); the preparation candidates on SEEDS_OF."""

GAP = {"phi_z": -0.02, "phi_J_energy": -0.02, "phi_J_p0": -0.02, "C_J_p0": +0.5, "C_J": +0.5}
"""Issue 29: at mu = 1 lmpflow's phi_z and energy phi_J are about 0.02 above the chapter's
Table 12.2 and the loading-side C_J about 0.5 below it: the sign and size of the move that
would close the gap. phi_J_p0 (p -> 0 on loading) is given the energy phi_J's gap: the table
has one phi_J, and a cause in the packing's density moves both alike."""


def verdicts(rows: list[dict], ref: str = "baseline", cands: tuple[str, ...] | None = None
             ) -> list[str]:
    """For each candidate (of ``cands``, default all) and gap quantity: the paired effect
    against the gap (toward or away from the chapter, the fraction of the gap, and whether it
    exceeds 2 s.e.)."""
    out = []
    have = {r["candidate"] for r in rows}
    for c in cands or tuple(CANDIDATES):
        if c in ("baseline", ref) or c not in have:
            continue
        parts = []
        for key, gap in GAP.items():
            d, se, n = paired(rows, c, key, ref)
            if not _finite(d):
                continue
            toward = "toward" if d * gap > 0 else "away from"
            sig = ("" if not _finite(se) else
                   f", {abs(d) / se:.1f} s.e." if se > 0 else ", s.e. 0")
            most = max(0.0, d * math.copysign(1.0, gap) + 2 * se)   # toward the chapter
            bound = (f"; a move toward the chapter of at most {most:.4f} (2 s.e.) = "
                     f"{100 * most / abs(gap):.0f} % of the gap" if _finite(se) else "")
            parts.append(f"Δ{key} = {d:+.4f} ± {_f(se)} ({toward} the chapter, "
                         f"{100 * abs(d / gap):.0f} % of the gap{sig}{bound})")
        out.append(f"- **{c}** (n = {paired(rows, c, 'phi_z', ref)[2]} seeds):\n  - "
                   + "\n  - ".join(parts))
    return out


PREP_NOTES = """
### Verdict on the preparation (measured 2026-12-22; three seeds, one for gas_slower and relax_long)

**The preparation is a real cause, and it explains the phi offsets, not C_J's.** At mu = 1
the gas compression decides the jammed density; the relax after it does not:

{prep_table}

- **The frictionless preparation (the ladder's, and the chapter-protocol estimates of issue
  29) makes the mu = 1 packings denser, away from the chapter**: +0.0104 ± 0.0014 in phi_z,
  +0.0103 ± 0.0003 in phi_J (p -> 0 on loading), +0.0105 ± 0.0005 on unloading, +0.0077 ±
  0.0032 in the energy phi_J; no C_J estimator moves beyond 1.2 s.e. Its phi_z, 0.6579 ±
  0.0004, is the ladder's (0.6570 / 0.6593 / 0.6584 in issue 29, approached more slowly):
  the difference between the `default` scene and the ladder at mu = 1 is this preparation.
- **A slower friction-on gas makes them looser, toward the chapter.** `gas_slow` against the
  default: phi_z -0.0111 ± 0.0004 (56 % of the 0.02 gap), phi_J energy -0.0161 ± 0.0015
  (81 %), phi_J p -> 0 -0.0161 ± 0.0051 (80 %), unloading -0.0116 ± 0.0008. Against the
  frictionless preparation (the ladder's, where the gap was measured): phi_z -0.0215 ±
  0.0011, phi_J energy -0.0238 ± 0.0020, phi_J p -> 0 -0.0264 ± 0.0051: **107 %, 119 % and
  132 % of the gap, each more than 5 s.e.** Subtracting them from the ladder's chapter-protocol
  estimates (phi_z 0.657, energy phi_J 0.600) gives 0.636 and 0.576, where the chapter's
  table is (about 0.637 and 0.580 by issue 29's "about 0.02 above"). The effect does not
  saturate by 1e-3: on seed 1, phi_z is 0.6493, 0.6380, 0.6292 for gas rates 1e-2, 1e-3,
  1e-4 (-0.011 and -0.009 a decade), so a gas at 1e-4 overshoots the chapter by about 0.008.
- **C_J is not explained.** No preparation moves a C_J estimator by more than 2 s.e.:
  C_J_p0 (loading, mostly failed fits at N = 1000) +0.15 ± 0.09 for gas_slow, +0.27 for
  gas_slower (one seed), +0.04 ± 0.26 for prep_frictionless; the unloading C_J_p0_unload
  -0.04 ± 0.06 and -0.16 ± 0.13. The +0.5 gap in C_J at mu = 1 has another cause: not
  the rattler rule (every other rule lowers C_J), but the estimator, z* read at the energy
  phi_J (+0.55 ± 0.06 on the ladder at 1e-5): "The rattler rule and the C_J estimator" below.
- **It is the gas, not the relax.** The relax after the 1e-2 gas ends at its 20000 steps
  with KE/sphere 0.34 (translational) and 0.42 (rotational), p = 4e-6; relaxed to 1e-8
  (`relax_long`) phi_z moves by -0.0004 on seed 1, within the baseline's seed scatter
  (sd 0.0028), and phi_J p -> 0 by +0.002. What differs at phi = 0.5 is how hot the gas was
  when friction acted: at the end of the gas (seed 1) KE/sphere is 7.5 at 1e-2, 0.078 at
  1e-3 and 0.0009 at 1e-4 (frictionless 1e-2: 8.7), with 1.5, 0.64 and 0.70 contacts per
  sphere (frictionless: 0.45). A reading, not measured here: a colder frictional gas meets
  in contacts that stick, building a looser structure (as in random loose packing) that the
  loading at 1e-4 does not undo.
- **E_k/E_p at p_z** is unchanged by the frictionless preparation (-2.2e-8 ± 1.0e-8, on
  1.2e-7) and scattered by the slow gas (1.0e-7, 6.6e-7, 1.5e-6 for seeds 1-3: looser
  packings rearrange more near p_z); the chapter's 400x larger value at mu = 1 is not this.
- **Which reading lmpflow takes.** The chapter's 12.2.2 describes one preparation for every
  sample (random generation, isotropic compression to phi_1 = 0.5, relax to zero pressure, all
  compression "during the sample preparation" at 1e-7) with no friction switched on part-way;
  12.3.1's "all starting from the same initial configuration at phi_0, which originates from
  mu = 0" does not define phi_0 (it appears nowhere else). Read as a shared phi = 0.5 packing
  prepared at mu = 0 (the ladder's reading), it puts the mu = 1 rows 0.02 above the chapter's
  table; read as the shared random configuration that each mu then compresses with its own
  friction (the `default` and `chapter` scenes' reading), it is consistent with the table,
  to issue 29's "about" (the table itself is withheld here), at a gas rate of 1e-3, a rate
  chosen after the fact on 3 seeds (the `default` scene's 1e-2 gets half-way; a 1e-4 gas,
  one seed, overshoots by ~0.008). lmpflow's shipped scenes take the second reading (friction
  on from the gas) because the text describes no switch of friction part-way. The ladder
  (`lmpflow bench convergence`, `inputs/configs/ladder.toml`, reuse_prepared = material.mu)
  takes the first: its frictionless preparation alone makes mu = 1 packings 0.010 denser
  than the `default` scene's, and 0.02 denser than a friction-on gas at 1e-3 gives.
- **Cost.** A gas at 1e-3 adds 3.9e5 steps at low density: +30 s CPU on a 3-minute run at
  N = 1000 (`gas_slow` 205-213 s against the baseline's 170-193 s); at 1e-4 +4e6 steps,
  +250 s. The chapter's literal 1e-7 gas (the `chapter` scene) is 4e9 steps, and since the
  trend does not saturate by 1e-4, what it gives at mu = 1 is not known here.
"""

NOTES = """
### The new choice against MercuryDPM's two-particle answers

`material.contact_lever = "contact_point"` (the lmpflow/hooke plugin only; refused with
`integration.pair = "granular"`), on the quarter-turn cases of `two_particle.md` (the same
kinematics, `tests/test_contact_lever.py` checks them against the analytic answers):

| case | lmpflow, radius (default) | lmpflow, contact_point | MercuryDPM | analytic (no slip) |
|---|---|---|---|---|
| rolling on a sphere, \\|F_t\\| after a quarter turn | 242.565 | 1.2e-12 | 5.6e-12 | 0 |
| rigid quarter turn of a loaded contact, \\|F_t\\|/k_t xi_0 | 7.49455 | 0.9999998 | 0.999709 | 1 |

(MercuryDPM turns the spring to first order, lmpflow projects and rescales it: the 3e-4 of the
last row.)

### Verdict on the contact lever and the background torque (measured 2026-12-22, five seeds)

Neither candidate is the cause of the frictional rows' offset. At mu = 1, against a gap of
-0.02 in phi_z and phi_J and +0.5 in C_J, every paired effect is within 2.1 s.e. of zero and
the largest move toward the chapter they allow (effect + 2 s.e.) is a fifth of the phi_z gap
(contact_point, 0.004) and at most about half of the phi_J and summary-C_J gaps (whose
s.e. are large). `contact_point` moves the loading-side C_J up by 0.07 ± 0.03 (2.1 s.e., 14 %
of the gap) and phi_J_energy down by 0.003 ± 0.003: in the chapter's direction, but small;
phi_z does not move (-0.0004 ± 0.0018). `no_torque` moves nothing beyond 1 s.e. (phi_z
+0.0008 ± 0.0016, the unloading phi_J +0.0019 ± 0.0022: denser if anything, away from the
chapter). With seeds 1-4 alone contact_point's E_k/E_p at p_z looked 26 % lower (4 s.e.);
seed 5 removed it (-4 % ± 25 %): read nothing from four seeds. The default stays 'radius'
(today's decks, identities and results unchanged); 'contact_point' is the MercuryDPM-faithful
choice for the cross-engine runs of item 1.

Pairing buys nothing here: a one-key change decorrelates the packing from the gas stage on,
so the paired s.e. in phi_z (0.0018) equals the unpaired sqrt(2/5) x 0.0028 (the baseline's sd
over five seeds). Halving the s.e. takes four times the seeds (or N = 4000).

### Reading the table

- **Protocol and cost.** The shipped `default` scene, unchanged but for N, mu and the seed:
  ~1.45e6 steps, ~3 CPU minutes a run here (2 cores shared with other work: ~11 minutes of
  wall time each, two at a time). Its absolute values are not the chapter-protocol estimates
  of issue 29 (that baseline, phi_z = 0.657 and energy phi_J = 0.600, came from the ladder's
  frictionless preparation and its approach, 1e-4 then slower through jamming; `default`
  compresses the gas at 1e-2 with friction on, so its mu = 1 packings are looser: by 0.0104
  ± 0.0014 in phi_z, `prep_frictionless` above): only the paired differences are read, on
  the assumption that a cause shifts both protocols alike. The preparation candidates'
  lines against `prep_frictionless` are not one change from it (friction in the preparation
  as well as the candidate's key): they say where each lands against the ladder's start.
- **How prep_frictionless is run.** No config key switches friction per stage; the restart
  does (as the ladder's sweep does with reuse_prepared): `causes_prep.toml` runs default's
  generate, gas and relax at mu = 0 (its deck's `pair_coeff * * 100000.0 1000.0 0.0 0.0
  0.0`: k_t, gamma_t and mu all 0), `causes_from_prep.toml` restarts from its phi0
  checkpoint with mu = 1 (`pair_coeff ... 20000.0 0.2 1.0`). Such a run's loading is on
  branch 1 (the starting restart opens a branch), which `lmpflow summary` does not read as
  loading (it takes branch 0): causes.py summarises it with lmpflow's own
  `summarize` on the series with the branches renumbered from 0.
- **Which estimator.** phi_J_energy is flagged *rate-contaminated* in every run (the elastic
  baseline of E_k/E_p at 1e-4 loading is ~1e-3, within 10x of the 1e-5 threshold): its paired
  difference still compares like with like. The loading-side C_J (C_J_p0) fails the summary's
  0.3 uncertainty limit at N = 1000 in most runs; the table takes the value the fit would have
  given (`value would be` in its flag; `(failed fit)` per run). The rule-4 rattler variants
  are left out: at N = 1000 their fits scatter by more than 1 between seeds (2.49 unflagged
  and -0.05 failed for contact_point seeds 1 and 2). `lmpflow summary`'s own C_J takes the first
  usable of its estimators, so it can change estimator between a baseline and a candidate run
  (see the per-run table): its Δ mixes estimators where they differ; C_J_p0_unload is the
  like-for-like unloading one.
- **contact_point** changes the spin's lever in the contact velocity only (the torque arm is
  r - delta/2 for both levers, in LAMMPS and in MercuryDPM alike). With the full radius a
  rolling contact slips by (delta/2)(w_i + w_j) x n: a spurious slip of relative size
  delta/(2r) ~ delta/d ~ pi p/(phi z) ~ 0.019 of the rolling speed at p_z (baseline seed 1:
  p = 0.022, phi = 0.649, z = 5.69), less below it.
- **no_torque** removes lmpflow's background torque -gamma_br r^2 w (MercuryDPM's Kernel has
  none, DPMBase.cc:3166-3179; the chapter's driver must have added one, form unknown). Less
  spin damping lets spheres roll more freely, so the packings get denser, away from the
  chapter.
- **torque on w^2** (eq. 12.5 as printed) is not a config choice (not implemented here, as
  asked): it is the linear torque times |w|, and near p_z the spins are tiny (rms |w| =
  1.1e-4 from E_k,rot = 2.0e-5 per sphere, baseline seed 1, loading at 1e-4), so it is
  effectively no spin damping there and its effect is that of `no_torque` (the gas and the
  approach, at larger |w|, would be damped a little).
"""


def _mean_sd(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return math.nan, math.nan
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else math.nan
    return m, sd


def effect_table(rows: list[dict], ref: str, cands: list[str]) -> list[str]:
    """Markdown: the reference's mean ± sd over its seeds, and each candidate's paired effect
    (candidate - ref, mean ± s.e. over the seeds both have)."""
    lines = [f"| quantity | {ref} | " + " | ".join(f"Δ {c}" for c in cands) + " |",
             "|---" * (2 + len(cands)) + "|"]
    for key, label in QUANTITIES:
        m, sd = _mean_sd([r[key] for r in rows if r["candidate"] == ref and _finite(r[key])])
        n_ref = sum(1 for r in rows if r["candidate"] == ref and _finite(r[key]))
        fmt = _g if key == "ek_ep_z" else _f
        cells = [f"{fmt(m)} ± {fmt(sd)} (n={n_ref})"]
        for c in cands:
            d, se, n = paired(rows, c, key, ref)
            cells.append(f"{fmt(d)} ± {fmt(se)} (n={n})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


PREP_ORDER = ("prep_frictionless", "baseline", "relax_long", "gas_slow", "gas_slower")
"""The preparations, densest first (as measured)."""


def prep_table(rows: list[dict]) -> list[str]:
    """Markdown: phi_z of each preparation, seed 1, mean ± sd over its seeds, and the paired
    effect against the baseline."""
    lines = ["| preparation (Candidates above) | phi_z, seed 1 | phi_z, mean ± sd (seeds) | "
             "Δphi_z, paired against baseline |", "|---|---|---|---|"]
    for c in PREP_ORDER:
        mine = {r["seed"]: r["phi_z"] for r in rows if r["candidate"] == c}
        if not mine:
            continue
        m, sd = _mean_sd([v for v in mine.values() if _finite(v)])
        d, se, n = paired(rows, c, "phi_z")
        eff = "—" if c == "baseline" else f"{d:+.4f} ± {_f(se)} (n = {n})"
        lines.append(f"| {c} | {_f(mine.get(1, math.nan))} | {_f(m)} ± {_f(sd)} "
                     f"(n = {len(mine)}) | {eff} |")
    return lines


RATTLER_COMMAND = ".venv/bin/python analysis/mercury/rattler.py"


def rattler_rows() -> list[str]:
    """The rattler-rule and C_J-estimator candidates (``rattler.py``, re-applied to the saved
    series of these runs and of the ladder: no run of their own), from ``rattler.csv``:
    the paired Delta C_J of each against rule2 / C_J_p0 (Delta phi_z = 0: post-processing)."""
    path = BENCH / "rattler.csv"
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        rr = list(csv.DictReader(fh))
    val = {(r["source"], int(r["seed"]), r["rule"], r["estimator"]): float(r["value"] or "nan")
           for r in rr}
    cases = [("rule -> none (every sphere)", ("none", "C_J_p0")),
             ("rule -> rule4_once (< 4, one pass)", ("rule4_once", "C_J_p0")),
             ("rule -> rule4 (< 4, iterated)", ("rule4", "C_J_p0")),
             ("estimator -> z* at the energy phi_J", ("rule2", "C_J_at_phi_energy"))]
    out = ["", "### The rattler rule and the C_J estimator (re-applied to saved series)", "",
           f"Regenerate: `{RATTLER_COMMAND}` (no runs, ~1 CPU minute; full tables in "
           "`rattler.md`). Each is one change of how C_J is read from the same packings, so "
           "Delta phi_z = 0 exactly; Delta C_J = candidate - C_J_p0 under rule2 (the "
           "scene's), paired per seed, mean ± s.e. (n seeds).", "",
           "| candidate | " + " | ".join(sorted({r["source"] for r in rr},
                                                key=[r["source"] for r in rr].index)) + " |",
           "|---|" + "---|" * len({r["source"] for r in rr})]
    sources = sorted({r["source"] for r in rr}, key=[r["source"] for r in rr].index)
    for label, (rule, est) in cases:
        cells = []
        for src in sources:
            seeds = sorted({int(r["seed"]) for r in rr if r["source"] == src})
            d = [val[(src, s, rule, est)] - val[(src, s, "rule2", "C_J_p0")] for s in seeds
                 if _finite(val.get((src, s, rule, est), math.nan))
                 and _finite(val.get((src, s, "rule2", "C_J_p0"), math.nan))]
            if not d:
                cells.append("– (no valid value)")
                continue
            m = sum(d) / len(d)
            se = (math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1) / len(d))
                  if len(d) > 1 else math.nan)
            cells.append(f"{m:+.2f} ± {_f(se, 2)} (n={len(d)})")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    a, b = "ladder N=1000, 1e-4, dt x1", "ladder N=1000, 1e-4, dt x2"
    parts = []
    for key, est in (("phi_z", "C_J_p0"), ("C_J_p0", "C_J_p0")):
        col = "phi_z" if key == "phi_z" else "value"
        d = []
        for sd in (1, 2, 3):
            x = [float(r[col] or "nan") for r in rr if r["source"] == a and int(r["seed"]) == sd
                 and r["rule"] == "rule2" and r["estimator"] == est]
            y = [float(r[col] or "nan") for r in rr if r["source"] == b and int(r["seed"]) == sd
                 and r["rule"] == "rule2" and r["estimator"] == est]
            if x and y and _finite(x[0]) and _finite(y[0]):
                d.append(y[0] - x[0])
        if len(d) > 1:
            m = sum(d) / len(d)
            se = math.sqrt(sum((v - m) ** 2 for v in d) / (len(d) - 1) / len(d))
            parts.append(f"Δ{key} = {m:+.4f} ± {se:.4f}" if key == "phi_z" else
                         f"Δ{key} = {m:+.2f} ± {se:.2f}")
    if parts:
        out += ["", "The time step (same script, the ladder's committed mu = 1 series at 1e-4, "
                "dt x 2 against the chapter's dt, seeds 1-3 paired, loading side): "
                + ", ".join(parts) + f" (n = {len(d)}): not the cause."]
    return out


def write(rows: list[dict], runs: Path) -> None:
    BENCH.mkdir(parents=True, exist_ok=True)
    cols = ["candidate", "seed", *(k for k, _ in QUANTITIES), "C_J_estimator", "C_J_flag",
            *(k + "_flag" for k in ("phi_J_energy", "phi_J_p0", "phi_J_unload", "C_J_p0",
                                    "C_J_at_phi", "C_J_p0_unload")),
            "cpu_seconds", "wall_seconds"]
    for r in rows:
        c, seed = r["candidate"], r["seed"]
        r["cpu_seconds"], r["wall_seconds"] = cost(run_dir(runs, c, seed))
        if c in PREPARED:   # the preparation's cost too
            cpu, wall = cost(prep_dir(runs, c, seed))
            r["cpu_seconds"] += cpu
            r["wall_seconds"] += wall
    with open(BENCH / "causes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.8g}" if isinstance(v, float) else v) for k, v in r.items()})
    cpu = sum(r["cpu_seconds"] for r in rows if _finite(r["cpu_seconds"]))
    have = [c for c in CANDIDATES if c != "baseline" and any(r["candidate"] == c for r in rows)]
    seeds_of = {c: sorted(r["seed"] for r in rows if r["candidate"] == c) for c in CANDIDATES}
    lines = [
        "## Causes tried at mu = 1 (issue 29 item 2): each a change of one thing",
        "",
        "Protocol: the shipped `default` scene at N = 1000, mu = 1 (gas to phi = 0.5 at 1e-2 "
        "with friction on, relax, loading at 1e-4 to p_z = 0.022, on to phi = 0.70 at 1e-3; "
        "branch at p_z: window at 1e-5 to p = 0.026, adaptive unloading, inertial number "
        "<= 1e-3, 1e-6..1e-4, to p = 1e-7). Each run: `lmpflow run default --set "
        "particles.n=1000 --set material.mu=1 --set particles.seed=S [--set CHANGE]`, "
        "then `lmpflow summary RUN`; `prep_frictionless` is two runs, `lmpflow run "
        "analysis/mercury/causes_prep.toml --set particles.n=1000 --set material.mu=0 --set "
        "particles.seed=S` (default's generate, gas and relax, checkpoint `phi0`), then `lmpflow "
        "run analysis/mercury/causes_from_prep.toml --set particles.n=1000 --set material.mu=1 "
        "--set particles.seed=S --set stages.prepared.path=PREP/checkpoints/phi0.restart` "
        "(default from its `load` stage on: friction switched on at the restart, as the "
        "ladder's sweep does with reuse_prepared). Seeds: "
        + "; ".join(f"{c} {', '.join(map(str, seeds_of[c]))}" for c in CANDIDATES
                    if seeds_of[c])
        + ". Every candidate is run on seeds the baseline has, so its "
        "effect is the paired difference candidate - baseline per seed: mean ± standard error "
        "(sd/sqrt(n) over the n seeds; n in the table; n = 1: one difference, no s.e.).",
        "",
        f"Regenerate (resumable: finished runs are skipped, killed ones resumed): `{COMMAND}` "
        f"(runs in `{runs.relative_to(ROOT) if runs.is_relative_to(ROOT) else runs}`; "
        f"{len(rows)} runs, {cpu / 60:.0f} CPU minutes in all). Per-run values: `causes.csv`.",
        "",
        "### Candidates",
        "",
        "| candidate | change (one key) | what it is |",
        "|---|---|---|",
    ]
    for c, (sets, what) in CANDIDATES.items():
        if c == "baseline" or c in have:
            lines.append(f"| {c} | {', '.join(f'`{x}`' for x in sets) or '—'} | {what} |")
    for c, why in NOT_OFFERED.items():
        lines.append(f"| {c} | not run | {why} |")
    lines += ["", "### Baseline (mean ± sd over seeds) and paired effects (candidate - baseline,"
              " mean ± s.e.)", "", *effect_table(rows, "baseline", have)]
    ref = "prep_frictionless"
    others = [c for c in have if c in PREP_CANDIDATES and c != ref]  # one change from ref
    if ref in have and others:
        lines += ["", f"### Against the ladder-style frictionless preparation ({ref}: mean ± sd;"
                  f" paired effects candidate - {ref}, mean ± s.e.)", "",
                  *effect_table(rows, ref, others + ["baseline"])]
    lines += ["", "### Per run", "",
              "| candidate | seed | phi_z | z_z | phi_J energy | phi_J load p0 | phi_J unload | "
              "C_J_p0 (load) | C_J (summary, estimator) | CPU s |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cj_load = _f(r["C_J_p0"], 3) + (" (failed fit)" if "failed" in r["C_J_p0_flag"] else "")
        lines.append(f"| {r['candidate']} | {r['seed']} | {_f(r['phi_z'])} | {_f(r['z_z'], 3)} | "
                     f"{_f(r['phi_J_energy'])} | {_f(r['phi_J_p0'])} | {_f(r['phi_J_unload'])} | "
                     f"{cj_load} | {_f(r['C_J'], 3)} ({r['C_J_estimator']}) | "
                     f"{_f(r['cpu_seconds'], 0)} |")
    lines += ["", "### Against the chapter's gap", "", *verdicts(rows)]
    if ref in have and others:
        lines += ["", f"Against {ref} (the same lines, the reference being the frictionless "
                  "preparation):", "", *verdicts(rows, ref, PREP_CANDIDATES)]
    notes = PREP_NOTES.replace("{prep_table}", "\n".join(prep_table(rows)))
    lines += ["", notes.rstrip(), "", NOTES.lstrip("\n").rstrip(), *rattler_rows()]
    (BENCH / "causes.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {BENCH / 'causes.csv'} and {BENCH / 'causes.md'}")


if __name__ == "__main__":
    main()
