"""The rows of ``ladder.csv``: every estimator of one (rung, unloading), cached, merged into
the recorded rows.

:func:`row_of` computes a row from a rung's series (pure); :func:`rung_row` caches it in the
rung's folder (``ladder_row*.json``), keyed by :data:`lmpflow.version.ESTIMATOR_VERSION` and
the series files' modification times; :func:`ladder_table` gathers the rows of every finished
rung and merges them into the recorded ones (:func:`merge_rows`, :func:`least_cost`), and
:func:`refresh` recomputes the rows made by other estimator code from their archives.
:func:`usable` hides the values an older estimator made.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.bench.ladder_plan import leaf_folder, plans, rungs_of, unload_folder
from lmpflow.bench.ladder_protocol import (
    FIT_MAX_RATE,
    KEY,
    Rung,
    setting,
    unloads_of,
    with_defaults,
)
from lmpflow.bench.ladder_series import (
    RungSeries,
    archive_path,
    read_archive,
    read_rung,
    verify_archives,
    write_archive,
)
from lmpflow.io.folder import RunFolder
from lmpflow.post.summary import summarize
from lmpflow.studies import sweep
from lmpflow.version import ESTIMATOR_VERSION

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


TABLE_C = "C_J_p0_unload_low"
"""Table 12.2's C_J: z* of a quasi-static unloading taken to p = 0 from the windows next to
it (:func:`lmpflow.post.jamming.coordination_quasistatic`; C at the chapter's phi_J)."""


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


def made_now(version: Any) -> bool:
    """Whether a row's ``estimators`` entry is :func:`estimator_version`, as written or as
    pandas reads it back from ``ladder.csv`` (the version "2" comes back as the float 2.0; a
    row with none predates the column)."""
    now = estimator_version()
    if isinstance(version, str):
        return version == now
    try:
        return float(version) == float(now)
    except (TypeError, ValueError):  # no version, or a version that is not a number
        return False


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
    out = []
    for r in with_defaults(rows).to_dict("records"):
        rung = Rung(float(r["mu"]), float(r["rate"]), int(r["seed"]), int(r["n"]),
                    float(r["phi_a"]), float(r["dt_factor"]))
        imax = None if not np.isfinite(r["unload_imax"]) else float(r["unload_imax"])
        path = archive_path(archive, rung, imax)
        if not made_now(r.get("estimators")) and path.exists():
            r = {"phase": r.get("phase"),
                 **row_of(rung, read_archive(path), r.get("run", ""), imax)}
        out.append(r)
    return pd.DataFrame(out)


def ladder_table(out: Path, store: Path | None = None, known: "Any" = None,
                 archive: Path | None = None) -> "Any":
    """One row per finished rung of every phase (pandas DataFrame), merged into the rows
    recorded in ``known`` (``ladder.csv``): a rung's new row replaces its recorded one, and a
    recorded rung whose run folder is gone (another machine, a cleaned store) keeps its row.
    The archives present in ``archive`` are verified against its manifest first
    (:func:`lmpflow.bench.ladder_series.verify_archives`)."""
    if archive is not None and archive.is_dir():
        verify_archives(archive)
    rows = []
    for phase, sw in plans(out, store, known):
        for r in rungs_of(sw):
            f = leaf_folder(sw, r)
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
