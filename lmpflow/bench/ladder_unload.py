"""The unloadings of the ladder's p_z packings: running them, and the unloading-rate check.

Each finished rung's p_z packing is decompressed at the inertial-number bounds of
:func:`lmpflow.bench.ladder_protocol.unloads_of` (:func:`unload_scene`, run by
:func:`run_unloads` in :func:`lmpflow.bench.ladder_plan.unload_folder`): the chapter's phi_J
and C_J are read where the packing unjams, p -> 0. :func:`unload_rate_check` tabulates phi_J
and C_J of the packings unloaded at more than one bound (``unload_rate.csv``: the
unloading's own rate convergence).
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.bench.ladder_plan import leaf_folder, plans, rungs_of, unload_folder
from lmpflow.bench.ladder_protocol import UNLOAD_MAX_INERTIAL, unload_stage, unloads_of
from lmpflow.bench.ladder_rows import TABLE_C
from lmpflow.io.folder import RunFolder
from lmpflow.io.store import read_series
from lmpflow.model.physics import CHAPTER_DT as DT
from lmpflow.post import jamming
from lmpflow.studies import sweep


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


def unloadable(out: Path, store: Path | None = None, known: "Any" = None,
               phases: tuple[str, ...] | None = None, mus: tuple[float, ...] | None = None,
               seeds: tuple[int, ...] | None = None) -> list[tuple[Path, float]]:
    """(branch folder, I_max) of every unloading the planned rungs get (:func:`unloads_of`),
    of ``phases``, ``mus`` and ``seeds`` only if given."""
    return [(f, imax) for ph, sw in plans(out, store, known) if phases is None or ph in phases
            for r in rungs_of(sw)
            if (mus is None or r.mu in mus) and (seeds is None or r.seed in seeds)
            for f in [leaf_folder(sw, r)] for imax in unloads_of(r)]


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
