"""Issue 29 item 1, the packing-level cross-engine check: lmpflow against MercuryDPM on the same
packings.

Per seed, lmpflow prepares the ladder's frictionless phi = 0.5 packing (``packing_prep.toml``:
gas at 1e-2 to phi = 0.5, relax). ``export`` writes its positions, radii and box twice: as a
text file for MercuryDPM's ``packing_driver`` (built by ``build_and_run.sh``) and as a LAMMPS
restart file with velocities, spins and contact history zero (and a sidecar) for lmpflow's
``packing_load.toml``. Both engines then load the same packing with friction mu switched on, at
a constant true volumetric rate (V = V0 exp(-rate t); per axis rate/3): an approach at
``APPROACH_RATE`` to ``APPROACH_PHI[mu]`` (below jamming in both engines), then at ``RATE``
until p = 0.03 (past p_z = 0.022), sampled every 1000 steps with the same observables (phi, p
from the contact virial, z, z* with lmpflow's iterated rattler rule, E_k translational and
rotational, E_p normal and tangential). ``compare`` applies lmpflow's own estimators
(:mod:`lmpflow.post.jamming`) to both engines' series.

    .venv/bin/python analysis/mercury/packing.py run [--jobs 2] [--mu 1 0.1 0] [--seeds 1 2]
    .venv/bin/python analysis/mercury/packing.py compare

``run`` is resumable (finished series are skipped). Runs in ``runs/mercury_packing``; writes
benchmarks/mercury/packing.{csv,md,png}.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1].parent
HERE = ROOT / "analysis" / "mercury"
BENCH = ROOT / "benchmarks" / "mercury"
RUNS = ROOT / "runs" / "mercury_packing"
DRIVER = Path("/work/scratch/mercury/bin/packing_driver")
LMPFLOW = [sys.executable, "-m", "lmpflow"]
RATE = 1e-4
APPROACH_RATE = 1e-3
APPROACH = {1e-4: 1e-3, 1e-3: 1e-2}
"""The approach's rate for each loading rate (the loading's x 10; 1e-2 is the gas's rate)."""
APPROACH_PHI = {0.0: 0.625, 0.1: 0.59, 1.0: 0.57}
"""Where the approach at APPROACH_RATE ends: below lmpflow's loading phi_J (p -> 0) at each mu
(about 0.64, 0.61, 0.588 at N = 1000, 1e-4) by at least 0.015, and below its energy-criterion
phi_J by more (the chapter's preparation approaches at one rate; this one saves MercuryDPM's
CPU: it runs ~25x slower than lmpflow here)."""
UNTIL_P = 0.03
EVERY = 1000


def tag(mu: float, seed: int) -> str:
    return f"mu{mu:g}_s{seed}"


# --------------------------------------------------------------------------------------------
# preparation and export

def prepare(seed: int) -> Path:
    """lmpflow's phi = 0.5 packing of ``seed`` (packing_prep.toml), run once."""
    out = RUNS / f"prep_s{seed}"
    if not (out / "checkpoints" / "phi0.restart").exists():
        if out.exists():
            shutil.rmtree(out)
        subprocess.run([*LMPFLOW, "run", str(HERE / "packing_prep.toml"), "--set",
                        f"particles.seed={seed}", "--out", str(out), "--no-progress"],
                       check=True, stdout=subprocess.DEVNULL)
    return out / "checkpoints" / "phi0.restart"


def export(seed: int) -> tuple[Path, Path]:
    """The packing of ``seed`` as MercuryDPM's text file and as a restart file for lmpflow (both
    with zero velocities, spins and no contact history)."""
    text, restart = RUNS / f"packing_s{seed}.txt", RUNS / f"packing_s{seed}.restart"
    if text.exists() and restart.exists() and restart.with_suffix(".json").exists():
        return text, restart
    src = prepare(seed)
    from lmpflow.io.runstate import sha256
    from lmpflow.simulate import session
    from lmpflow.simulate.inputs import plugin_path
    from lmpflow.simulate.observe import gather_positions

    lmp = session.open_lammps()
    lmp.commands_string(
        f"atom_modify map array\nplugin load {plugin_path('lmpflow')}\nread_restart {src}\n"
        "velocity all set 0 0 0\nset group all omega 0 0 0\n"
        # the restart's pair style is re-issued (frictionless: no history to carry)
        "comm_modify vel yes\npair_style lmpflow/hooke\n"
        "pair_coeff * * 100000.0 1000.0 0.0 0.0 0.0\n")
    x, r = gather_positions(lmp)
    lo, hi = lmp.extract_box()[:2]
    tmp = restart.with_suffix(".tmp")
    lmp.command(f"write_restart {tmp}")
    lmp.close()
    lines = [str(len(x)), " ".join(f"{a:.17g} {b:.17g}" for a, b in zip(lo, hi))]
    lines += [f"{p[0]:.17g} {p[1]:.17g} {p[2]:.17g} {rr:.17g}" for p, rr in zip(x, r)]
    text.write_text("\n".join(lines) + "\n")
    meta = json.loads(src.with_suffix(".json").read_text())
    meta.update(sha256=sha256(tmp), note="phi0 of prep_s%d with v = omega = 0" % seed)
    restart.with_suffix(".json").write_text(json.dumps(meta, indent=1, sort_keys=True))
    tmp.rename(restart)
    return text, restart


# --------------------------------------------------------------------------------------------
# the two engines' loadings

def _rate_tag(rate: float) -> str:
    return "" if rate == RATE else f"_r{rate:g}"


def mercury_csv(mu: float, seed: int, rate: float = RATE) -> Path:
    return RUNS / f"mercury_{tag(mu, seed)}{_rate_tag(rate)}.csv"


def lmpflow_dir(mu: float, seed: int, rate: float = RATE) -> Path:
    return RUNS / f"lmpflow_{tag(mu, seed)}{_rate_tag(rate)}"


def run_mercury(mu: float, seed: int, rate: float = RATE) -> Path:
    out = mercury_csv(mu, seed, rate)
    if out.exists():
        return out
    text, _ = export(seed)
    part = out.with_suffix(".part")
    cmd = [str(DRIVER), str(text), f"mu={mu!r}", f"rate={rate!r}", f"until_p={UNTIL_P!r}",
           f"every={EVERY}", f"approach_rate={APPROACH[rate]!r}",
           f"approach_phi={APPROACH_PHI[mu]!r}"]
    print(f"[packing] mercury {tag(mu, seed)}: {' '.join(cmd)}", flush=True)
    t0 = time.process_time()
    with open(part, "w") as f, open(out.with_suffix(".log"), "w") as log:
        subprocess.run(cmd, stdout=f, stderr=log, check=True)
    part.rename(out)
    print(f"[packing] mercury {tag(mu, seed)} done ({time.process_time() - t0:.0f} s)", flush=True)
    return out


VARIANTS: dict[str, tuple[str, ...]] = {
    "lever": ("material.contact_lever=contact_point",),
}
"""lmpflow variants, each a change of one key, run on the same packings: ``lever`` takes the
spin's lever in the contact velocity at MercuryDPM's contact point (r - delta/2) instead of the
full radius (benchmarks/mercury/two_particle.md, table c)."""


def lmpflow_run(out: Path, toml: str, seed: int, sets: list[str], label: str) -> Path:
    """lmpflow's run of ``toml`` (in this folder) on the exported packing of ``seed`` with
    ``sets``, into ``out`` (skipped when finished there; an unfinished one starts over)."""
    state = out / "state.json"
    if state.exists() and json.loads(state.read_text()).get("status") == "finished":
        return out
    _, restart = export(seed)
    if out.exists():
        shutil.rmtree(out)
    sets = [f"particles.seed={seed}", f"stages.load_from.path={restart}", *sets]
    cmd = [*LMPFLOW, "run", str(HERE / toml), *(a for x in sets for a in ("--set", x)),
           "--out", str(out), "--no-progress"]
    print(f"[packing] {label}", flush=True)
    with open(str(out) + ".log", "w") as log:
        subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, check=True)
    return out


def run_lmpflow(mu: float, seed: int, rate: float = RATE, variant: str = "") -> Path:
    out = lmpflow_dir(mu, seed, rate)
    if variant:
        out = out.with_name(out.name.replace("lmpflow_", f"lmpflow-{variant}_"))
    sets = [f"material.mu={mu!r}", f"stages.approach.strain_rate={APPROACH[rate]!r}",
            f"stages.approach.until_phi={APPROACH_PHI[mu]!r}", f"stages.load.strain_rate={rate!r}",
            f"stages.load.until_p={UNTIL_P!r}", f"output.sample_every={EVERY}",
            *(VARIANTS[variant] if variant else ())]
    return lmpflow_run(out, "packing_load.toml", seed, sets,
                       f"lmpflow{'-' + variant if variant else ''} {tag(mu, seed)}")


def run(mus: list[float], seeds: list[int], jobs: int, rate: float = RATE,
        engines: tuple[str, ...] = ("lmpflow", "mercury")) -> None:
    RUNS.mkdir(parents=True, exist_ok=True)
    for s in seeds:
        export(s)
    # mu by mu (the first mu first), the seeds of a mu on different workers; lmpflow's run of
    # a packing (~25x faster) right before MercuryDPM's on the same worker
    kinds = tuple(e[0] for e in ("lmpflow", "mercury") if e in engines)
    work = [(kind, mu, s) for mu in mus for s in seeds for kind in kinds]
    queues: list[list[tuple[str, float, int]]] = [[] for _ in range(jobs)]
    for k, item in enumerate(work):
        queues[(k // 2) % jobs].append(item)

    def worker(q: list[tuple[str, float, int]]) -> None:
        for kind, mu, s in q:
            (run_mercury if kind == "m" else run_lmpflow)(mu, s, rate)

    with ThreadPoolExecutor(jobs) as pool:
        for f in [pool.submit(worker, q) for q in queues]:
            f.result()


# --------------------------------------------------------------------------------------------
# the rate drop in both engines (issue 29 item 3)

DROP_FROM, DROP_P, DROP_UNTIL, DROP_EVERY = 1e-4, 0.019, 0.0225, 500
"""The drop's protocol, analysis/ratedrop.py's 1e-5 drop: loading at DROP_FROM (after the
approach) to p = DROP_P, then the dropped rate to p = DROP_UNTIL = p_z + 0.0005, sampled every
DROP_EVERY steps; E_k/E_p read where it has forgotten the faster rate, within 0.0005 of p_z
(:func:`lmpflow.post.ratedrop.estimate`)."""
DROP_HALF_WIDTH = 5e-4


def drop_tag(mu: float, seed: int, rate: float) -> str:
    return f"{tag(mu, seed)}_drop{rate:g}"


def run_mercury_drop(mu: float, seed: int, rate: float) -> Path:
    out = RUNS / f"mercury_{drop_tag(mu, seed, rate)}.csv"
    if out.exists():
        return out
    text, _ = export(seed)
    part = out.with_suffix(".part")
    cmd = [str(DRIVER), str(text), f"mu={mu!r}", f"rate={DROP_FROM!r}",
           f"until_p={DROP_UNTIL!r}", f"every={DROP_EVERY}",
           f"approach_rate={APPROACH[DROP_FROM]!r}",
           f"approach_phi={APPROACH_PHI[mu]!r}", f"drop_p={DROP_P!r}", f"drop_rate={rate!r}"]
    print(f"[packing] mercury drop {drop_tag(mu, seed, rate)}: {' '.join(cmd)}", flush=True)
    with open(part, "w") as f, open(out.with_suffix(".log"), "w") as log:
        subprocess.run(cmd, stdout=f, stderr=log, check=True)
    part.rename(out)
    return out


def run_lmpflow_drop(mu: float, seed: int, rate: float) -> Path:
    sets = [f"material.mu={mu!r}", f"stages.approach.strain_rate={APPROACH[DROP_FROM]!r}",
            f"stages.approach.until_phi={APPROACH_PHI[mu]!r}",
            f"stages.load.strain_rate={DROP_FROM!r}", f"stages.load.until_p={DROP_P!r}",
            f"stages.drop.strain_rate={rate!r}", f"stages.drop.until_p={DROP_UNTIL!r}"]
    return lmpflow_run(RUNS / f"lmpflow_{drop_tag(mu, seed, rate)}", "packing_drop.toml", seed,
                       sets, f"lmpflow drop {drop_tag(mu, seed, rate)}")


def drop_series(engine: str, mu: float, seed: int, rate: float) -> tuple[pd.DataFrame, float]:
    """The series from the rate drop on (time, strain_v, energies, p) and the run's CPU
    seconds: MercuryDPM from the first sample after the one that reached DROP_P (its log
    names the step), lmpflow its ``drop`` stage."""
    if engine == "mercury":
        f = RUNS / f"mercury_{drop_tag(mu, seed, rate)}.csv"
        df = read_mercury(f if f.exists() else f.with_suffix(".part"))
        m = re.search(r"rate dropped to \S+ at step (\d+)", f.with_suffix(".log").read_text())
        if m is None:
            raise SystemExit(f"{f}: the rate was not dropped yet")
        df = df[df.step >= int(m[1])].reset_index(drop=True)
        df["strain_v"] = np.log(df.phi / df.phi.iloc[0])
        return df, float(df.cpu_s.iloc[-1])
    from lmpflow.io.store import read_scene, read_series
    out = RUNS / f"lmpflow_{drop_tag(mu, seed, rate)}"
    df = read_series(out)
    k = [st.name for st in read_scene(out).stages].index("drop")
    state = json.loads((out / "state.json").read_text())
    return (df[df.stage == k].reset_index(drop=True),
            float(state.get("cpu_seconds") or math.nan))


def measure_drop(engine: str, mu: float, seed: int, rate: float) -> dict:
    from lmpflow.post import ratedrop as rd
    df, cpu = drop_series(engine, mu, seed, rate)
    est = rd.estimate(df["time"].to_numpy(), df["strain_v"].to_numpy(),
                      df["ek_trans"].to_numpy(), df["ek_rot"].to_numpy(),
                      (df["ep_normal"] + df["ep_tangential"]).to_numpy(), df["p"].to_numpy(),
                      p_at=P_Z, half_width=DROP_HALF_WIDTH)
    return {"engine": engine, "mu": mu, "seed": seed, "rate": rate, "ek_ep": est.ek_ep,
            "ek_ep_q16": est.ek_ep_q16, "ek_ep_q84": est.ek_ep_q84, "ekrot_ep": est.ekrot_ep,
            "tau": est.tau, "forget_strain": est.forget_strain,
            "forget_time": est.forget_time, "n_settled": est.n_settled,
            "flags": ";".join(est.flags) or "–", "samples": len(df), "cpu_s": cpu}


def drop_report(mu: float, seeds: list[int], rate: float) -> None:
    rows = pd.DataFrame([measure_drop(e, mu, s, rate) for s in seeds for e in ENGINES])
    BENCH.mkdir(parents=True, exist_ok=True)
    rows.to_csv(BENCH / "ratedrop.csv", index=False, float_format="%.6g")
    L = ["## Cross-engine check, step 3: a rate drop in both engines (E_k/E_p at p_z)", "",
         f"The packing of each seed (step 2's frictionless phi = 0.5 packing, friction mu = "
         f"{mu:g} switched on) approached at {APPROACH[DROP_FROM]:g} to phi = "
         f"{APPROACH_PHI[mu]}, loaded at {DROP_FROM:g} to p = {DROP_P}, then compressed at the "
         f"dropped rate {rate:g} to p = {DROP_UNTIL} (analysis/ratedrop.py's drop), in "
         f"MercuryDPM (`packing_driver ... drop_p={DROP_P} drop_rate={rate:g}`, the rate "
         f"switched at the first {DROP_EVERY}-step sample past p = {DROP_P}) and in lmpflow "
         "(`analysis/mercury/packing_drop.toml`), sampled every "
         f"{DROP_EVERY} steps. Both series from the drop on go through lmpflow's rate-drop "
         "estimator (`lmpflow.post.ratedrop.estimate`: E_k/E_p over the samples that have "
         f"forgotten the faster rate, within {DROP_HALF_WIDTH} of p_z; median and 16-84 % of "
         "those samples; E_k translational, non-affine, E_k,rot beside it).", "",
         "Regenerate (resumable; runs in `runs/mercury_packing`): "
         f"`.venv/bin/python analysis/mercury/packing.py drop --mu {mu:g} --seeds "
         f"{' '.join(map(str, seeds))} --rate {rate:g}`.", "",
         "| engine | seed | E_k/E_p at p_z (median) | 16-84 % | E_k,rot/E_p | tau | "
         "forgetting strain | settled samples | flags | CPU s |", "|---" * 10 + "|"]
    for _, r in rows.iterrows():
        L.append(f"| {'MercuryDPM' if r.engine == 'mercury' else 'lmpflow'} | {r.seed} | "
                 f"{r.ek_ep:.3g} | {r.ek_ep_q16:.3g} – {r.ek_ep_q84:.3g} | {r.ekrot_ep:.3g} | "
                 f"{r.tau:.3g} | {r.forget_strain:.2g} | {r.n_settled} | {r['flags']} | "
                 f"{r.cpu_s:.0f} |")
    ratio = []
    for sd in seeds:
        a = rows[(rows.engine == "mercury") & (rows.seed == sd)].ek_ep
        b = rows[(rows.engine == "lmpflow") & (rows.seed == sd)].ek_ep
        if len(a) and len(b):
            ratio.append(f"seed {sd}: {float(a.iloc[0]) / float(b.iloc[0]):.3g}")
    L += ["", "MercuryDPM / lmpflow, E_k/E_p at p_z: " + (", ".join(ratio) or "—") + ".", ""]
    pk = pd.read_csv(BENCH / "packing.csv") if (BENCH / "packing.csv").exists() else None
    betas = []
    for _, r in rows.iterrows():   # against the same packing's loading at DROP_FROM (step 2)
        if pk is None:
            break
        m = pk[(pk.engine == r.engine) & (pk.rate == DROP_FROM) & (pk.mu == mu)
               & (pk.seed == r.seed)]
        if len(m) and np.isfinite(r.ek_ep) and r.ek_ep > 0:
            load = float(m.ek_ep_trans_z_median.iloc[0])
            betas.append(f"{'MercuryDPM' if r.engine == 'mercury' else 'lmpflow'} seed "
                         f"{r.seed}: {load:.3g} at {DROP_FROM:g} -> {r.ek_ep:.3g} at {rate:g}, "
                         f"beta = {math.log10(load / r.ek_ep) / math.log10(DROP_FROM / rate):.2f}")
    if betas:
        L += ["E_k/E_p ∝ rate^beta between the loading at " + f"{DROP_FROM:g} (step 2's "
              "median over 0.9 p_z..p_z, a rate-set value) and the drop: " + "; ".join(betas)
              + ".", ""]
    (BENCH / "ratedrop.md").write_text("\n".join(L) + "\n")
    print(BENCH / "ratedrop.md")


# --------------------------------------------------------------------------------------------
# comparison: lmpflow's own estimators on both engines' series

P_Z = 0.022
Z_AT = (1e-3, 3e-3, 1e-2, 0.022)
"""Pressures at which z* is compared (median over the loading samples within a factor 1.2,
past the last sample below p/3: pre-jamming pressure bursts do not count)."""
ENGINES = ("mercury", "lmpflow")


def read_mercury(path: Path) -> pd.DataFrame:
    """packing_driver's CSV; MercuryDPM's own log lines on the same stdout are dropped."""
    import io
    lines = path.read_text().splitlines()
    keep = [ln for ln in lines if ln.startswith("step,") or ln[:1].isdigit()]
    df = pd.read_csv(io.StringIO("\n".join(keep)))
    return df.drop_duplicates("step", keep="last").reset_index(drop=True)


def mercury_file(mu: float, seed: int, rate: float = RATE) -> Path:
    """The finished series, else the one still being written (``.part``)."""
    f = mercury_csv(mu, seed, rate)
    return f if f.exists() else f.with_suffix(".part")


def mercury_series(mu: float, seed: int, rate: float = RATE) -> tuple[pd.DataFrame, list[str]]:
    """MercuryDPM's series in lmpflow's columns, as one compress stage after a restart."""
    df = read_mercury(mercury_file(mu, seed, rate))
    df["stage"], df["branch"] = 1, 0
    return df, ["restart", "compress"]


def lmpflow_series(mu: float, seed: int, rate: float = RATE, variant: str = ""
                   ) -> tuple[pd.DataFrame, list[str]]:
    from lmpflow.io.store import read_scene, read_series
    out = lmpflow_dir(mu, seed, rate)
    if variant:
        out = out.with_name(out.name.replace("lmpflow_", f"lmpflow-{variant}_"))
    df = read_series(out)
    df["branch"] = 0   # one branch: the restart from the exported packing (lmpflow counts it 1)
    return df, [st.type for st in read_scene(out).stages]


def z_star_at(load: pd.DataFrame, p_at: float) -> float:
    p, z = load["p"].to_numpy(), load["z_star"].to_numpy()
    below = np.flatnonzero(p < p_at / 3)
    start = int(below[-1]) + 1 if len(below) else 0
    sel = (np.arange(len(p)) >= start) & (p >= p_at / 1.2) & (p <= p_at * 1.2)
    return float(np.median(z[sel])) if sel.any() else math.nan


def cpu_seconds(engine: str, mu: float, seed: int, rate: float = RATE) -> float:
    """MercuryDPM: the driver's CPU time; lmpflow: the wall time its log reports."""
    if engine == "mercury":
        return float(read_mercury(mercury_file(mu, seed, rate))["cpu_s"].iloc[-1])
    text = Path(str(lmpflow_dir(mu, seed, rate)) + ".log").read_text()
    m = re.findall(r"steps in ([0-9.]+) s", text)
    return float(m[-1]) if m else math.nan


def measure(engine: str, mu: float, seed: int, rate: float = RATE) -> dict:
    """One run's row: lmpflow.post.summary.summarize on its series, plus z*(p) and the
    translational and rotational E_k/E_p at p_z."""
    from lmpflow.post.summary import loading_branch, summarize
    if engine.startswith("lmpflow-"):
        df, types = lmpflow_series(mu, seed, rate, engine.removeprefix("lmpflow-"))
    else:
        df, types = (mercury_series if engine == "mercury" else lmpflow_series)(mu, seed, rate)
    s = summarize(df, types, p_z=P_Z, mu=mu, unload=df.iloc[0:0])
    load = loading_branch(df, types)
    est = s["estimators"]
    row: dict = {"engine": engine, "rate": rate, "mu": mu, "seed": seed,
                 "n_samples": len(load),
                 "phi_end": float(load["phi"].iloc[-1]), "p_end": float(load["p"].iloc[-1]),
                 "partial": engine == "mercury" and not mercury_csv(mu, seed, rate).exists(),
                 "phi_z": s["phi_z"], "phi_z_err": s["phi_z_err"], "z_z": s["z_z"]}
    for key in ("phi_J_energy", "phi_J_p0", "C_J_p0", "C_J_at_phi"):
        e = est.get(key, {})
        row[key], row[key + "_err"] = e.get("value"), e.get("err")
        row[key + "_flag"] = e.get("flag", "")
        if row[key] is None and "value would be" in (e.get("flag") or ""):
            row[key] = float(e["flag"].split("value would be ")[1].rstrip(")"))
    p = load["p"].to_numpy()
    ep = (load["ep_normal"] + load["ep_tangential"]).to_numpy()
    kz = int(np.flatnonzero(p >= P_Z)[0]) if (p >= P_Z).any() else None
    near = (p >= 0.9 * P_Z) & (p <= P_Z * 1.0001)
    for col, name in (("ek_trans", "ek_ep_trans_z"), ("ek_rot", "ek_ep_rot_z")):
        r = load[col].to_numpy() / ep
        row[name] = float(r[kz]) if kz is not None else math.nan
        row[name + "_median"] = float(np.median(r[near])) if near.any() else math.nan
    row["ep_tangential_frac_z"] = (float(load["ep_tangential"].to_numpy()[kz] / ep[kz])
                                   if kz is not None else math.nan)
    for pa in Z_AT:
        row[f"z_star_at_{pa:g}"] = z_star_at(load, pa)
    row["cpu_s"] = cpu_seconds(engine, mu, seed, rate) if "-" not in engine else math.nan
    if row["partial"]:   # a series still being written: only what its inputs fully cover
        pe = row["p_end"]
        need = {"phi_J_energy": 2e-3, "phi_J_p0": 1e-2, "C_J_p0": 1e-2, "C_J_at_phi": 1e-2,
                **{f"z_star_at_{pa:g}": 1.2 * pa for pa in Z_AT}}
        for key, p_needed in need.items():
            if not pe >= p_needed:
                row[key] = math.nan
                if key + "_err" in row:
                    row[key + "_err"] = None
    return row


QUANTITIES: list[tuple[str, str, str]] = [
    ("phi_end", "last sample: phi", ".4f"),
    ("p_end", "last sample: p", ".3g"),
    ("phi_z", "phi_z (p = 0.022 on loading)", ".4f"),
    ("phi_J_energy", "phi_J, energy criterion (E_k/E_p < 1e-5 on loading)", ".4f"),
    ("phi_J_p0", "phi_J, p -> 0 on loading", ".4f"),
    ("C_J_p0", "C_J, loading (z* -> p = 0)", ".3f"),
    ("C_J_at_phi", "C_J_at_phi (z* at phi_J p -> 0)", ".3f"),
    ("z_z", "z at p_z", ".3f"),
    *[(f"z_star_at_{pa:g}", f"z* at p = {pa:g}", ".3f") for pa in Z_AT],
    ("ek_ep_trans_z", "E_k,trans/E_p at p_z", ".3g"),
    ("ek_ep_rot_z", "E_k,rot/E_p at p_z", ".3g"),
    ("ek_ep_trans_z_median", "E_k,trans/E_p, median 0.9 p_z..p_z", ".3g"),
    ("ek_ep_rot_z_median", "E_k,rot/E_p, median 0.9 p_z..p_z", ".3g"),
    ("ep_tangential_frac_z", "E_t/E_p at p_z", ".3g"),
]


def _fmt(v: float, f: str) -> str:
    return "—" if v is None or not np.isfinite(v) else format(v, f)


UNTALLIED = ("C_J_p0", "phi_J_energy")
"""Quantities left out of the agreement tally: at 1e-3 the loading C_J fit fails in both
engines and the energy-criterion phi_J lies past phi_z (set by the rate)."""


def paired(rows: pd.DataFrame, rate: float, mu: float, key: str) -> tuple[float, float, int]:
    """Mean and standard error (sd/sqrt(n)) of mercury - lmpflow over the seeds both have."""
    case = rows[(rows.rate == rate) & (rows.mu == mu)]
    a = case[(case.engine == "mercury") & ~case.partial.astype(bool)].set_index("seed")[key]
    b = case[case.engine == "lmpflow"].set_index("seed")[key]
    d = (a - b).dropna()
    d = d[np.isfinite(d.astype(float))].astype(float)
    if not len(d):
        return math.nan, math.nan, 0
    se = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan
    return float(d.mean()), se, len(d)


def with_committed(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` measured here, and the rows ``packing.csv`` holds (as last written) for every
    run (engine, rate, mu, seed) not measured here, marked ``source = kept``: a machine
    without some run folders regenerates the report without losing them. Delete a row from
    the CSV to drop a run."""
    path = BENCH / "packing.csv"
    if not path.exists():
        return rows
    old = pd.read_csv(path)
    key = ["engine", "rate", "mu", "seed"]
    have = set(map(tuple, rows[key].itertuples(index=False))) if len(rows) else set()
    keep = old[[tuple(k) not in have for k in old[key].itertuples(index=False)]]
    keep = keep.assign(partial=keep["partial"].fillna(False).astype(bool) if "partial" in keep
                       else False, source="kept")
    return pd.concat([rows, keep], ignore_index=True) if len(rows) else keep.reset_index(drop=True)


def figure(cases: list[tuple[float, float]], seeds: dict[tuple[float, float], list[int]],
           path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lmpflow.post.summary import loading_branch
    fig, ax = plt.subplots(2, len(cases), figsize=(4.2 * len(cases), 7), squeeze=False)
    colors = {"mercury": "C3", "lmpflow": "C0"}
    for j, (rate, mu) in enumerate(cases):
        for eng in ENGINES:
            for k, seed in enumerate(seeds[(rate, mu)]):
                df, types = (mercury_series if eng == "mercury" else lmpflow_series)(mu, seed,
                                                                                     rate)
                load = loading_branch(df, types)
                load = load[load.p > 0]
                ls = ("-", "--", ":")[k % 3]
                lab = f"{'MercuryDPM' if eng == 'mercury' else 'lmpflow'} seed {seed}"
                ax[0, j].semilogy(load.phi, load.p, ls, color=colors[eng], lw=1, label=lab)
                low = np.flatnonzero(load.p.to_numpy() < 1e-4)   # jammed for good after it
                past = load.iloc[int(low[-1]) + 1 if len(low) else 0:]
                ax[1, j].semilogx(past.p, past.z_star, ls, color=colors[eng], lw=1, label=lab)
        ax[0, j].axhline(P_Z, color="k", lw=0.5)
        ax[0, j].set(title=f"mu = {mu:g}, loading at {rate:g}", xlabel="phi",
                     ylabel="p = P d / k_n", ylim=(1e-6, 0.05))
        ax[1, j].set(xlabel="p (past the last sample below 1e-4)", ylabel="z* (non-rattlers)",
                     xlim=(1e-4, 0.05))
        ax[0, j].legend(fontsize=7)
    fig.suptitle("Same packings, same protocol (N = 1000):\nMercuryDPM (red), lmpflow (blue)",
                 fontsize=10 if len(cases) > 1 else 9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare() -> None:
    done = []
    pat = re.compile(r"mercury_mu([0-9.]+)_s([0-9]+)(?:_r([0-9.e-]+))?$")
    for f in sorted(set(RUNS.glob("mercury_mu*.csv")) | set(RUNS.glob("mercury_mu*.part"))):
        m = pat.match(f.stem)
        if m is None or (f.suffix == ".part" and f.with_suffix(".csv").exists()):
            continue
        mu, seed, rate = float(m[1]), int(m[2]), float(m[3]) if m[3] else RATE
        state = lmpflow_dir(mu, seed, rate) / "state.json"
        if state.exists() and json.loads(state.read_text()).get("status") == "finished":
            done.append((rate, mu, seed))
    rows = pd.DataFrame([measure(e, mu, s, rate) for rate, mu, s in done for e in ENGINES])
    # lmpflow runs without a MercuryDPM counterpart (the rate's effect on lmpflow alone)
    alone = []
    for d in sorted(RUNS.glob("lmpflow_mu*_s*")):
        m = re.match(r"lmpflow_mu([0-9.]+)_s([0-9]+)(?:_r([0-9.e-]+))?$", d.name)
        if m is None or not d.is_dir():
            continue
        mu, seed, rate = float(m[1]), int(m[2]), float(m[3]) if m[3] else RATE
        state = d / "state.json"
        if (rate, mu, seed) not in done and state.exists() and json.loads(
                state.read_text()).get("status") == "finished":
            alone.append(measure("lmpflow", mu, seed, rate))
    if alone:
        rows = pd.concat([rows, pd.DataFrame(alone).assign(partial=False)], ignore_index=True)
    var = []
    for name in VARIANTS:
        for rate, mu, seed in done:
            d = lmpflow_dir(mu, seed, rate)
            d = d.with_name(d.name.replace("lmpflow_", f"lmpflow-{name}_"))
            state = d / "state.json"
            if state.exists() and json.loads(state.read_text()).get("status") == "finished":
                var.append(measure(f"lmpflow-{name}", mu, seed, rate))
    if var:
        rows = pd.concat([rows, pd.DataFrame(var).assign(partial=False)], ignore_index=True)
    here = set(done)   # (rate, mu, seed) whose series are on this machine
    rows = with_committed(rows.assign(source="measured") if len(rows) else rows)
    if not len(rows):
        raise SystemExit(f"no finished pair of runs in {RUNS} and none committed")
    both = rows[rows.engine.isin(ENGINES)].groupby(["rate", "mu", "seed"]).engine.nunique()
    done = sorted(tuple(k) for k in both[both == len(ENGINES)].index)
    BENCH.mkdir(parents=True, exist_ok=True)
    rows.to_csv(BENCH / "packing.csv", index=False, float_format="%.8g")
    cases = sorted({(rate, mu) for rate, mu, _ in done}, key=lambda c: (-c[0], -c[1]))
    seeds = {c: sorted(s for r, m, s in done if (r, m) == c) for c in cases}
    for rate in sorted({r for r, _ in cases}):   # a rate's figure where all its series are here
        mine = [c for c in cases if c[0] == rate]
        if all((r, m, sd) in here for r, m in mine for sd in seeds[(r, m)]):
            figure(mine, seeds, BENCH / f"packing_r{rate:g}.png")
    figures = [f"packing_r{r:g}.png" for r in sorted({r for r, _ in cases}, reverse=True)
               if (BENCH / f"packing_r{r:g}.png").exists()]
    (BENCH / "packing.md").write_text(report(rows, cases, seeds, figures))
    print(BENCH / "packing.md")


def verdict(rows: pd.DataFrame, cases: list[tuple[float, float]]) -> list[str]:
    """The verdict, with the paired numbers it rests on."""
    def d(rate: float, mu: float, key: str, f: str) -> str:
        m, se, n = paired(rows, rate, mu, key)
        if not np.isfinite(m):
            return "—"
        return f"{m:+{f}} ± {se:{f}} (n = {n})" if n > 1 else f"{m:+{f}} (n = 1)"

    def sd(rate: float, mu: float, key: str, f: str) -> str:
        v = rows[(rows.engine == "lmpflow") & (rows.rate == rate) & (rows.mu == mu)][key]
        v = v.astype(float).dropna()
        return format(float(v.std(ddof=1)), f) if len(v) > 1 else "—"

    L = ["### Verdict", ""]
    for rate, mu in cases:
        L.append(
            f"- mu = {mu:g}, {rate:g}: Δphi_z = {d(rate, mu, 'phi_z', '.4f')}, "
            f"Δphi_J (p -> 0) = {d(rate, mu, 'phi_J_p0', '.4f')}, Δphi_J (energy) = "
            f"{d(rate, mu, 'phi_J_energy', '.4f')}, Δz* at p_z = "
            f"{d(rate, mu, 'z_star_at_0.022', '.3f')}, ΔE_k,trans/E_p at p_z (median) = "
            f"{d(rate, mu, 'ek_ep_trans_z_median', '.2g')}, ΔE_k,rot/E_p = "
            f"{d(rate, mu, 'ek_ep_rot_z_median', '.2g')}; lmpflow's seed sd: phi_z "
            f"{sd(rate, mu, 'phi_z', '.4f')}, phi_J (p -> 0) {sd(rate, mu, 'phi_J_p0', '.4f')}.")
    L += ["", VERDICT, ""]
    return L


VERDICT = (
    "**No packing-level difference between lmpflow and MercuryDPM is resolved.** At 1e-3 ("
    "2 seeds at mu = 1, one seed each at mu = 0.1 and 0, where nothing is tested against a "
    "seed spread). On the same packings and protocol, phi_z differs by -0.0001 ± 0.0004 (mu = 1, 2 "
    "seeds), -0.0004 (mu = 0.1) and +0.0014 (mu = 0), and both phi_J estimates by at most "
    "0.002: MercuryDPM's loading phi_J (p -> 0) is lower in all three frictional packings "
    "(by 0.0018, 0.0007, 0.0020; -0.0012 ± 0.0005 at mu = 1), less than one estimate's own "
    "error (0.002) and lmpflow's seed sd (0.002), so not resolved. z* at p_z is lower in "
    "MercuryDPM in 3 of 4 packings (-0.10, -0.05, -0.14) and higher in one (+0.04): "
    "-0.03 ± 0.07 at mu = 1, not resolved; E_k/E_p at p_z (translational and rotational "
    "medians) agrees within the seeds' spread at mu = 1 (the single mu = 0.1 and mu = 0 "
    "pairs differ by 20-30 %, inside the spread of these rate-set values). None of this "
    "approaches the 0.02 by which lmpflow's mu = 1 phi_J and phi_z lie above the chapter's "
    "table (issue 29): the chapter's engine, given lmpflow's protocol, reproduces lmpflow's "
    "numbers at 1e-3, so that offset is not in the contact law, the integrator or the "
    "bookkeeping at that rate; what appears only at slower rates is not tested here. The "
    "preparation explains about half of it (causes.md). Not tested by this "
    "comparison, because both drivers share them: the background torque (added to "
    "MercuryDPM as -gamma_br r^2 w, as lmpflow has it), the rattler rule and the estimators. "
    "The cheap test of the one model difference the two-particle laws found, the spin's "
    "lever (lmpflow with MercuryDPM's contact point, `lever`), changes nothing resolvable "
    "on these packings (|Δ| <= 0.0014 in phi, <= 0.04 in z*), as causes.md found at 1e-4. "
    "**At 1e-4** (mu = 1, seed 1; measured 2026-12-22) the engines agree as closely: phi_z "
    "0.6596 against 0.6587 (+0.0009: 3x the sd of lmpflow's two 1e-4 seeds, 0.0003, but "
    "below the realisation sd of phi_z at N = 1000, 0.0013-0.0023, seed_spread.md, which "
    "bounds a paired difference once the two trajectories have diverged), the energy-criterion "
    "phi_J 0.6168 in both (here it falls before p_z: not rate-set), phi_J (p -> 0) +0.0009, "
    "the loading C_J fit 3.804 against 3.818 (both fail the 0.3 limit at N = 1000), z* within "
    "0.05 from p = 1e-3 to p_z, and E_k/E_p at p_z 8.47e-8 against 8.84e-8 (translational; "
    "rotational 2.93e-8 against 3.22e-8): the same within the 16-84 % spread of a rate-set "
    "value. So the chapter's engine, given this protocol at 1e-4, gives lmpflow's E_k/E_p, "
    "not the chapter's 400x larger one (issue 29), and lmpflow's phi_z and phi_J, not the "
    "chapter's 0.02 looser ones: neither gap is in the engine at 1e-4 either.")
"""Written from the tables above (regenerating with other runs needs a look at it)."""


def report(rows: pd.DataFrame, cases: list[tuple[float, float]],
           seeds: dict[tuple[float, float], list[int]], figures: list[str]) -> str:
    L: list[str] = [
        "## Cross-engine check, step 2: packings (lmpflow against MercuryDPM)", "",
        "The same N = 1000 packings in both engines: lmpflow's frictionless phi = 0.5 packing "
        "of each seed (the ladder's preparation, `analysis/mercury/packing_prep.toml`), "
        "exported with velocities, spins and contact history zero; friction mu switched on; "
        "compressed at a constant true volumetric rate (per axis rate/3; MercuryDPM: "
        "StressStrainControlBoundary, lmpflow: fix deform ... remap x), "
        "first at 10x the loading rate up to phi_a (mu = 1: "
        f"{APPROACH_PHI[1.0]}, 0.1: {APPROACH_PHI[0.1]}, 0: {APPROACH_PHI[0.0]}), then at the "
        f"loading rate (the table headings) to p = {UNTIL_P} (the 'last sample' rows: "
        "MercuryDPM's driver stops at the first 1000-step sample past it, lmpflow checks every "
        "10 steps); Table 12.1 contact model "
        "(MercuryDPM's LinearViscoelasticSlidingFrictionSpecies; the background torque "
        "-gamma_br r^2 w added in `analysis/mercury/packing_driver.cpp`), dt = 0.0037, sampled "
        f"every {EVERY} steps with the same observables. Both engines' series go through "
        "lmpflow's own estimators (`lmpflow.post.summary.summarize`, `lmpflow.post.jamming`), "
        "rattler rule: iterated removal of spheres with < 4 contacts (mu = 0) or < 2 (mu > 0). "
        "MercuryDPM: github:kuwt/MercuryDPM_fork at "
        "fb0ebf1d47d46acc10f2e21c29018d43ef585932, Kernel only, built in a scratch folder.", "",
        "Regenerate (resumable: finished runs are skipped; runs in `runs/mercury_packing`):", "",
        "```",
        "analysis/mercury/build_and_run.sh /work/scratch/mercury",
        "PK=analysis/mercury/packing.py",
        ".venv/bin/python $PK run --jobs 1 --rate 1e-3 --mu 1 --seeds 1 2",
        ".venv/bin/python $PK run --jobs 1 --rate 1e-3 --mu 0.1 0 --seeds 1",
        ".venv/bin/python $PK variant lever --rate 1e-3 --mu 1 --seeds 1 2",
        ".venv/bin/python $PK run --jobs 1 --rate 1e-4 --mu 1 --seeds 1 2",
        ".venv/bin/python $PK compare",
        "```", "",
        "**What was run, and what was not.** The brief asked for loading at 1e-4 and 1e-5, "
        "three seeds, mu = 0, 0.1 and 1. MercuryDPM's Kernel finds contacts every step (no "
        "neighbour list: 46 % of its time in Mercury3D::hGridFindContactsWithTargetCell, "
        "`perf`; one hgrid level is fastest, 2 and 3 levels 5 % and 29 % slower): 1.3-2 ms of "
        "CPU per step below jamming, 6-8 ms at z ~ 5-6, 20-80x lmpflow. A 1e-4 loading from "
        "phi = 0.5 to p = 0.03 (~480 000 steps) costs ~30-50 CPU minutes per packing, a 1e-5 "
        "one ~10x that. Run: at **1e-3** (approach at 1e-2), mu = 1 seeds 1 and 2, mu = 0.1 "
        "and mu = 0 seed 1; at **1e-4** (approach at 1e-3), mu = 1 seed 1 (seed 2 was "
        "stopped at phi = 0.57 for the CPU the rate drop needed; lmpflow's seed 2 is listed "
        "alone), on 2 cores shared with other simulations. Not run: 1e-5 loadings, mu = 0 "
        "and 0.1 at 1e-4, more seeds (about 8 CPU hours in all); the "
        "1e-5 rate is reached by a rate drop instead (`ratedrop.md`, step 3). At 1e-3 E_k/E_p "
        "stays above 1e-5 up to p_z, so the energy-criterion phi_J is rate-set (it lies past "
        "phi_z) and the loading C_J fits fail (flagged): the engine comparison holds for "
        "them, the chapter comparison does not; at 1e-4 the energy criterion falls before "
        "p_z.", "",
        "Per-run values: `packing.csv` (`source`: measured in the last `compare`, or kept "
        "from the CSV for runs not on that machine); figures, one per loading rate: "
        + ", ".join(f"`{f}`" for f in figures) + " (p against phi, z* against p). "
        "Paired difference: MercuryDPM - lmpflow on the same packing, mean ± standard error "
        "(sd/sqrt(n) over the n seeds; with n = 2 the s.e. is itself uncertain by ~70 %).", ""]
    for rate, mu in cases:
        ss = seeds[(rate, mu)]
        part = rows[(rows.rate == rate) & (rows.mu == mu) & rows.partial.astype(bool)]
        note = (" — MercuryDPM still running (last sample in the table)" if len(part) else "")
        L += [f"### mu = {mu:g}, loading at {rate:g} (seeds {', '.join(map(str, ss))}){note}",
              ""]
        head = "| quantity | " + " | ".join(f"MercuryDPM s{s} | lmpflow s{s}" for s in ss) + \
            " | Δ (Mercury - lmpflow) | Δ / s.e. |"
        L += [head, "|" + "---|" * (3 + 2 * len(ss))]
        for key, label, f in QUANTITIES:
            cells = []
            for s in ss:
                for e in ENGINES:
                    r = rows[(rows.engine == e) & (rows.mu == mu) & (rows.seed == s)
                             & (rows.rate == rate)]
                    v = float(r[key].iloc[0]) if len(r) and r[key].iloc[0] is not None else math.nan
                    err = (r[key + "_err"].iloc[0] if key + "_err" in r and len(r) else None)
                    flag = (r[key + "_flag"].iloc[0] if key + "_flag" in r and len(r) else "")
                    c = _fmt(v, f)
                    if err is not None and np.isfinite(float(err)) and c != "—":
                        c += f" ± {float(err):{f}}"
                    if isinstance(flag, str) and flag.startswith("failed"):
                        c += " (failed fit)"
                    cells.append(c)
            m, se, n = paired(rows, rate, mu, key)
            t = abs(m) / se if np.isfinite(se) and se > 0 else math.nan
            d = "—" if not np.isfinite(m) else (f"{m:+{f}} ± {se:{f}}" if np.isfinite(se)
                                                else f"{m:+{f}}")
            L.append(f"| {label} | " + " | ".join(cells) + f" | {d} | {_fmt(t, '.1f')} |")
        L.append("")
    paired_keys = {(r, m, s) for r, m, s in zip(rows.rate, rows.mu, rows.seed)
                   if ((rows.engine == "mercury") & (rows.rate == r) & (rows.mu == m)
                       & (rows.seed == s)).any()}
    alone = rows[[(r, m, s) not in paired_keys and e == "lmpflow"
                  for r, m, s, e in zip(rows.rate, rows.mu, rows.seed, rows.engine)]]
    variants = rows[rows.engine.str.startswith("lmpflow-")]
    for (eng, rate, mu), grp in variants.groupby(["engine", "rate", "mu"]):
        name = eng.removeprefix("lmpflow-")
        ss = sorted(grp.seed)
        L += [f"### Cheap test of a cause: lmpflow with `{' '.join(VARIANTS[name])}` "
              f"(mu = {mu:g}, {rate:g})", "",
              "| quantity | " + " | ".join(f"MercuryDPM s{s} | lmpflow s{s} | {name} s{s}"
                                          for s in ss) +
              f" | Δ ({name} - lmpflow) | Δ (MercuryDPM - {name}) |",
              "|" + "---|" * (3 + 3 * len(ss))]
        case = rows[(rows.rate == rate) & (rows.mu == mu)]
        for key, label, f in QUANTITIES[2:]:
            cells = []
            for sd in ss:
                for e in ("mercury", "lmpflow", eng):
                    r = case[(case.engine == e) & (case.seed == sd)]
                    cells.append(_fmt(float(r[key].iloc[0]) if len(r) and r[key].iloc[0]
                                      is not None else math.nan, f))
            diffs = []
            for a_eng, b_eng in ((eng, "lmpflow"), ("mercury", eng)):
                a = case[case.engine == a_eng].set_index("seed")[key].astype(float)
                b = case[case.engine == b_eng].set_index("seed")[key].astype(float)
                dd = (a - b).dropna()
                dd = dd[np.isfinite(dd)]
                diffs.append("—" if not len(dd) else (
                    f"{dd.mean():+{f}} ± {dd.std(ddof=1) / math.sqrt(len(dd)):{f}}"
                    if len(dd) > 1 else f"{dd.mean():+{f}}"))
            L.append(f"| {label} | " + " | ".join(cells) + f" | {diffs[0]} | {diffs[1]} |")
        L.append("")
    if len(alone):
        L += ["### lmpflow alone on the same packings (no MercuryDPM run: see the cost below)",
              "", "| mu | rate | seed | phi_z | phi_J energy | phi_J p -> 0 | C_J (loading) | "
              "z* at p_z | E_k,trans/E_p at p_z | E_k,rot/E_p at p_z |", "|---" * 10 + "|"]
        for _, r in alone.sort_values(["mu", "rate", "seed"], ascending=[False, False, True]
                                      ).iterrows():
            L.append(f"| {r.mu:g} | {r.rate:g} | {r.seed} | {_fmt(r.phi_z, '.4f')} | "
                     f"{_fmt(r.phi_J_energy, '.4f')} | {_fmt(r.phi_J_p0, '.4f')} | "
                     f"{_fmt(r.C_J_p0, '.3f')} | {_fmt(r['z_star_at_0.022'], '.3f')} | "
                     f"{_fmt(r.ek_ep_trans_z, '.3g')} | {_fmt(r.ek_ep_rot_z, '.3g')} |")
        L.append("")
    L += ["### Agreement, quantity by quantity", "",
          "A paired difference counts as a disagreement when |Δ| exceeds 2 s.e. and also the "
          "seeds' own spread (the larger sd of the two engines over seeds): with 2 seeds the "
          "s.e. of a difference can come out small by chance. Not tallied: "
          + ", ".join(UNTALLIED) + " (a failed fit, or rate-set past phi_z, in every run at "
          "1e-3; their values are in the table).", ""]
    for rate, mu in cases:
        case = rows[(rows.rate == rate) & (rows.mu == mu)]
        full = case[~case.partial.astype(bool)]
        agree, differ = [], []
        for key, label, f in QUANTITIES[2:]:
            if key in UNTALLIED:
                continue
            m, se, n = paired(rows, rate, mu, key)
            if n < 2 or not np.isfinite(m):
                continue
            sd = max(float(full[full.engine == e][key].astype(float).std(ddof=1))
                     for e in ENGINES)
            bound = max(2 * se, sd) if np.isfinite(sd) else 2 * se
            (differ if abs(m) > bound else agree).append(
                f"{label} {m:+{f}} (s.e. {se:{f}}, seed sd {sd:{f}})")
        if not agree and not differ:
            L.append(f"- mu = {mu:g}, {rate:g}: not tested (fewer than 2 full seeds)")
            continue
        L.append(f"- mu = {mu:g}, {rate:g}: " + (
            "no quantity differs beyond its uncertainty" if not differ else
            "**differs**: " + "; ".join(differ)) + f" (agree: {len(agree)} quantities)")
    L.append("")
    L += verdict(rows, cases)
    cpu = rows[rows.engine.isin(ENGINES)].groupby("engine")["cpu_s"].sum()
    L += [f"Cost: MercuryDPM {cpu.get('mercury', math.nan):.0f} CPU s (the driver's clock), "
          f"lmpflow {cpu.get('lmpflow', math.nan):.0f} wall s (its log) for these runs, on 2 "
          "cores shared with other work (load 8-14).", ""]
    return "\n".join(L) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--jobs", type=int, default=2, choices=(1, 2))
    r.add_argument("--mu", type=float, nargs="+", default=[1.0, 0.1, 0.0])
    r.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    r.add_argument("--rate", type=float, default=RATE, choices=sorted(APPROACH),
                   help="loading rate (the approach runs 10x faster)")
    r.add_argument("--engines", nargs="+", default=["lmpflow", "mercury"],
                   choices=["lmpflow", "mercury"])
    v = sub.add_parser("variant", help="lmpflow only, one key changed (VARIANTS)")
    v.add_argument("name", choices=sorted(VARIANTS))
    v.add_argument("--mu", type=float, nargs="+", default=[1.0])
    v.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    v.add_argument("--rate", type=float, default=RATE, choices=sorted(APPROACH))
    sub.add_parser("compare")
    dp = sub.add_parser("drop", help="a rate drop in both engines (DROP_*), then its report")
    dp.add_argument("--mu", type=float, nargs="+", default=[1.0])
    dp.add_argument("--seeds", type=int, nargs="+", default=[1])
    dp.add_argument("--rate", type=float, default=1e-5, choices=(1e-5, 1e-6))
    dp.add_argument("--report-only", action="store_true")
    a = ap.parse_args()
    for mu in getattr(a, "mu", []):
        if mu not in APPROACH_PHI:
            ap.error(f"--mu {mu}: allowed values {sorted(APPROACH_PHI)}")
    if a.cmd == "run":
        run(a.mu, a.seeds, a.jobs, a.rate, tuple(a.engines))
    elif a.cmd == "variant":
        for mu in a.mu:
            for seed in a.seeds:
                run_lmpflow(mu, seed, a.rate, a.name)
    elif a.cmd == "drop":
        if len(a.mu) != 1:
            ap.error("drop: one --mu at a time (its report is one table)")
        if not a.report_only:
            RUNS.mkdir(parents=True, exist_ok=True)
            for seed in a.seeds:
                run_lmpflow_drop(a.mu[0], seed, a.rate)
                run_mercury_drop(a.mu[0], seed, a.rate)
        drop_report(a.mu[0], a.seeds, a.rate)
    else:
        compare()


if __name__ == "__main__":
    main()
