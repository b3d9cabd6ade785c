"""The rate ladder's planning and statistics (no LAMMPS: the runs are the bench's)."""

from __future__ import annotations

import hashlib
import json
import re

import numpy as np
import pandas as pd
import pytest

from lmpflow.bench.ladder_plan import (
    approach_end,
    phase_rungs,
    plan,
    plans,
    recorded,
    recorded_phi_a,
    spec,
)
from lmpflow.bench.ladder_protocol import (
    CHAPTER_RATE,
    FRONT_SETTING,
    FRONT_UNLOAD_IMAX,
    HYBRID_SETTING,
    MUS,
    PHASES,
    SEEDS,
    SLOW_SETTING,
    UNLOAD_MAX_INERTIAL,
    UNLOAD_SLOW_IMAX,
    Rung,
    rung_key,
    setting,
    unload_stage,
    unloads_of,
    with_defaults,
)
from lmpflow.bench.ladder_report import finite_size_lines
from lmpflow.bench.ladder_rows import (
    ESTIMATORS,
    TABLE_C,
    estimator_version,
    ladder_table,
    made_now,
    merge_rows,
    refresh,
    row_of,
)
from lmpflow.bench.ladder_series import (
    MANIFEST,
    RungSeries,
    archive_path,
    read_archive,
    read_manifest,
    verify_archive,
    verify_archives,
    write_archive,
)
from lmpflow.bench.ladder_stats import (
    TABLE_QUANTITIES,
    c_compared,
    chapter_estimates,
    chapter_estimates_at,
    extrapolate,
    extrapolate_ek_ep,
    finite_size_shift,
    headline,
    seed_means,
)
from lmpflow.bench.ladder_unload import merge_unload_rates, unload_rate_row, unload_scene
from lmpflow.errors import DamagedFileError
from lmpflow.model.physics import CHAPTER_DT as DT
from lmpflow.studies import sweep


def test_extrapolation_recovers_the_slow_limit():
    """v = v_inf + c sqrt(rate): the estimate at 1e-7 is within its error of the truth, and
    the error covers the choice between the two forms."""
    rate = np.array([1e-4, 1e-5, 1e-6])
    v = 0.66 - 2.0 * np.sqrt(rate)
    x = extrapolate(rate, v, np.full(3, 1e-4))
    truth = 0.66 - 2.0 * np.sqrt(1e-7)
    assert abs(x["value"] - truth) <= x["err"]
    assert x["err"] < 0.01
    assert extrapolate([1e-4], [0.6], [1e-3])["value"] is None


def test_ek_ep_scaling_is_measured():
    rate = np.array([1e-3, 1e-4, 1e-5])
    logv = np.log10(3.0 * rate**2)
    x = extrapolate_ek_ep(rate, logv, np.full(3, 0.05))
    assert x["beta"] == pytest.approx(2.0, abs=1e-9)
    assert x["value"] == pytest.approx(3e-14, rel=1e-6)


def test_seed_means_combine_spread_and_run_errors():
    rows = pd.DataFrame({"mu": 0.1, "rate": 1e-5, "n": 1000, "seed": [1, 2, 3],
                         "phi_J_p0": [0.62, 0.63, 0.64], "phi_J_p0_err": [0.003] * 3,
                         "cpu_seconds": 10.0})
    for c in ESTIMATORS + ("phi_z",):
        if c != "phi_J_p0":
            rows[c], rows[f"{c}_err"] = np.nan, np.nan
    m = seed_means(rows).iloc[0]
    assert m["phi_J_p0"] == pytest.approx(0.63)
    assert m["phi_J_p0_err"] == pytest.approx(np.sqrt(0.01**2 / 3 + 0.003**2 / 3))


def test_approach_end_and_sampling():
    assert approach_end(0.6312) == pytest.approx(0.615)
    assert approach_end(0.52) == 0.51
    assert Rung(0.1, 1e-6, 1).sample_every == 1000
    assert Rung(0.1, 1e-3, 1).sample_every == 10


def test_the_ladder_shares_one_frictionless_preparation_per_seed(tmp_path):
    """Every mu of a seed branches from one prepare job (mu = 0: the chapter's preparation)."""
    rungs = phase_rungs("fast", {})
    sw = sweep.expand(spec(rungs), tmp_path / "c", tmp_path / "store")
    assert len(sw.prepares) == len(SEEDS)
    assert all(p.scene["material"]["mu"] == 0.0 for p in sw.prepares)
    assert len(sw.leaves) == len(rungs)
    mus = {sw.jobs[j].scene["material"]["mu"] for j in sw.leaves}
    assert mus == set(MUS)
    with pytest.raises(Exception, match="scout"):
        plan("mid", tmp_path / "c" / "mid", tmp_path / "store")


def _recorded(rungs):
    """ladder.csv rows of these rungs (the columns planning reads)."""
    return pd.DataFrame([{"phase": "x", "mu": r.mu, "rate": r.rate, "seed": r.seed, "n": r.n,
                          "phi_a": r.phi_a, "phi_J_p0": 0.6} for r in rungs])


def test_a_recorded_ladder_plans_only_its_missing_rungs(tmp_path):
    """On a machine without the run folders, ladder.csv gives phi_a (as its slow rungs used
    it) and the rungs it holds are not rerun."""
    known = _recorded([Rung(0.0, 1e-5, 1, phi_a=0.615), Rung(1.0, 1e-6, 1, phi_a=0.575)])
    assert recorded_phi_a(known) == {(0.0, 1, 1000): 0.615, (1.0, 1, 1000): 0.575}
    with pytest.raises(Exception, match="scout"):  # mu = 1e-4 and 0.1 have no phi_a
        plan("slow", tmp_path / "slow", tmp_path / "store", known=known)
    known = _recorded([Rung(mu, 1e-5, 1, phi_a=0.6) for mu in MUS] +
                      [Rung(1.0, 1e-6, 1, phi_a=0.6)])
    sw = plan("slow", tmp_path / "slow", tmp_path / "store", known=known, skip_known=True)
    left = sorted(sw.jobs[j].params["material.mu"] for j in sw.leaves)
    assert left == [0.0, 1e-4, 0.1]
    assert {sw.jobs[j].params["stages.approach.until_phi"] for j in sw.leaves} == {0.6}
    every = _recorded(phase_rungs("fast", {}))
    assert plan("fast", tmp_path / "fast", tmp_path / "store", known=every,
                   skip_known=True) is None


def test_new_rows_replace_their_recorded_rung_and_keep_the_others():
    known = _recorded([Rung(0.0, 1e-4, 1), Rung(0.1, 1e-4, 1)])
    new = _recorded([Rung(0.1, 1e-4, 1), Rung(1.0, 1e-6, 1)]).assign(phi_J_p0=0.7)
    out = merge_rows(known, new)
    got = {(r.mu, r.rate): r.phi_J_p0 for r in out.itertuples()}
    assert got == {(0.0, 1e-4): 0.6, (0.1, 1e-4): 0.7, (1.0, 1e-6): 0.7}
    assert merge_rows(None, new).equals(new.reset_index(drop=True))
    assert len(merge_rows(known, pd.DataFrame())) == 2


def _series() -> RungSeries:
    """A synthetic rung's series: jamming at phi = 0.64, p = 0.5 (phi - 0.64) above it."""
    phi = np.linspace(0.60, 0.70, 400)
    p = np.clip(0.5 * (phi - 0.64), 1e-9, None) + 1e-7
    load = pd.DataFrame({"phi": phi, "p": p, "ek_ep": 1e-3 * np.exp(-200 * (phi - 0.6)),
                         "z": 4 + 30 * (phi - 0.6), "strain_rate": 1e-4,
                         "stage": np.where(phi < 0.62, 0, np.where(p < 2e-3, 1, 2)),
                         "branch": 0})
    for c in ("z_star", "z_star_2", "z_star_4", "z_star_4_once"):
        load[c] = np.where(phi > 0.64, 6 + 10 * np.sqrt(np.clip(p, 0, None)), 0.0)
    unload = load[phi > 0.64].iloc[::-1].assign(strain_rate=-1e-5)
    return RungSeries(load, unload, ["compress"] * 3 + ["checkpoint", "decompress"],
                      ["approach", "jam", "load", "pz", "unload"], 12.5, 1000, 3.0, 200)


def _same(a, b) -> bool:
    """Equal, NaN equal to NaN (bit for bit otherwise: no tolerance)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and np.isnan(a)
                      and np.isnan(b))


def test_archived_series_give_the_same_row(tmp_path):
    """write_archive/read_archive keep what the estimators read at full precision (float64 in,
    float64 out), so a row recomputed from the archive equals the run's own, bit for bit, and
    refresh recomputes a row made by other estimator code to those numbers."""
    rs = _series()
    rung = Rung(0.0, 1e-4, 1)
    row = row_of(rung, rs, "r1")
    path = write_archive(archive_path(tmp_path, rung), rs)
    again = row_of(rung, read_archive(path), "r1")
    assert again.keys() == row.keys()
    for k, v in row.items():
        assert _same(again[k], v), (k, again[k], v)
    assert row["phi_J_unload"] == pytest.approx(0.64, abs=2e-3)
    stale = pd.DataFrame([{**row, "phase": "fast", "estimators": "old", "C_J": -1.0}])
    fresh = refresh(stale, tmp_path).iloc[0]
    assert fresh["estimators"] == estimator_version()
    assert _same(fresh["C_J"], row["C_J"]) and fresh["phase"] == "fast"
    other = stale.assign(seed=2)  # no archive: kept as recorded
    assert refresh(other, tmp_path).iloc[0]["C_J"] == -1.0


def test_a_current_row_read_back_from_the_csv_is_not_recomputed(tmp_path):
    """ladder.csv's ``estimators`` column comes back from pandas as a float (2.0 for the
    version "2"): such a row is current and stays as recorded, while a row of another
    version, or of none, is recomputed from its archive (before, every row was recomputed on
    every run, as 2.0 != "2")."""
    rs, rung = _series(), Rung(0.0, 1e-4, 1)
    write_archive(archive_path(tmp_path, rung), rs)
    row = row_of(rung, rs, "r1")
    pd.DataFrame([{**row, "phase": "fast", "C_J": -1.0}]).to_csv(tmp_path / "l.csv", index=False)
    back = pd.read_csv(tmp_path / "l.csv")
    assert made_now(back["estimators"].iloc[0]) and made_now(estimator_version())
    assert refresh(back, tmp_path).iloc[0]["C_J"] == -1.0  # current: kept as recorded
    for old in ("1", float("nan"), None):
        again = refresh(back.assign(estimators=old), tmp_path).iloc[0]
        assert _same(again["C_J"], row["C_J"]) and again["estimators"] == estimator_version()
    assert not made_now("2.0x") and not made_now(float("nan"))


def test_rungs_can_be_selected_and_partly_planned(tmp_path):
    known = _recorded([Rung(mu, 1e-5, 1, phi_a=0.6) for mu in MUS])
    sw = plan("mid", tmp_path / "mid", tmp_path / "store", known=known, mus=(0.1, 1.0),
                 seeds=(1,))
    assert sorted(sw.jobs[j].params["material.mu"] for j in sw.leaves) == [0.1, 1.0]
    with pytest.raises(Exception, match="scout"):  # seeds 2, 3 have no phi_a
        plan("mid", tmp_path / "mid", tmp_path / "store", known=known)
    part = plan("mid", tmp_path / "mid", tmp_path / "store", known=known, partial=True)
    assert len(part.leaves) == len(MUS)
    phases = dict(plans(tmp_path, tmp_path / "store", known))
    assert set(phases) == set(PHASES)
    assert len(phases["mid"].leaves) == len(phases["slow"].leaves) == len(MUS)


def test_front_settings_and_their_unloadings():
    """The ladder unloads its rungs at or below 1e-4 (chapter's dt) at UNLOAD_MAX_INERTIAL;
    the accuracy front unloads the 1e-3 rungs at N = 1000 and the dt x 2 rungs at
    FRONT_UNLOAD_IMAX; each (rung, unloading) is its own row, keyed by its setting."""
    ladder, fast, big = Rung(0.1, 1e-4, 1), Rung(0.1, 1e-3, 1), Rung(0.1, 1e-3, 1, 4096)
    dt2 = Rung(0.1, 1e-4, 1, dt_factor=2.0)
    slow = UNLOAD_SLOW_IMAX  # C_J's reference on the ladder's rungs, the hybrid on dt x 2
    assert unloads_of(ladder) == (UNLOAD_MAX_INERTIAL, slow)
    assert unloads_of(fast) == (FRONT_UNLOAD_IMAX,) and unloads_of(big) == ()
    assert unloads_of(dt2) == (FRONT_UNLOAD_IMAX, slow)
    assert unloads_of(Rung(1.0, 1e-4, 1)) == (UNLOAD_MAX_INERTIAL,)  # collapses
    assert unloads_of(Rung(0.0, 1e-5, 2)) == (UNLOAD_MAX_INERTIAL, slow)
    assert unloads_of(Rung(0.0, 1e-6, 1)) == (UNLOAD_MAX_INERTIAL, slow)
    assert unloads_of(Rung(0.0, 1e-6, 2)) == (UNLOAD_MAX_INERTIAL,)  # one seed there
    big2 = Rung(0.0, 1e-4, 1, n=4096, dt_factor=2.0)
    assert unloads_of(big2) == (FRONT_UNLOAD_IMAX, slow)
    assert setting(ladder, UNLOAD_MAX_INERTIAL) == setting(fast, None) == "ladder"
    assert setting(dt2, 1e-3) == "rate 0.0001, dt x2, unload I_v <= 0.001"
    assert setting(ladder, slow) == SLOW_SETTING == "ladder, unload I_v <= 3e-05"
    assert setting(dt2, slow) == "rate 0.0001, dt x2, unload I_v <= 0.001, 3e-05 below p = 0.002"
    # the slow unloading's stage: fully slow at the chapter's dt, the hybrid at dt x 2
    assert unload_stage(slow) == {"type": "decompress", "name": "unload",
                                     "strain_rate": 1e-7, "max_inertial": slow,
                                     "max_rate": 1e-4, "until_p": 1e-7, "min_phi": 0.5}
    assert unload_stage(slow, 2.0) == {**unload_stage(slow), "max_inertial": 1e-3,
                                          "slow_below_p": 2e-3, "slow_max_inertial": slow}
    assert unload_stage(1e-3, 2.0)["max_inertial"] == 1e-3
    assert "slow_below_p" not in unload_stage(1e-3, 2.0)
    assert dt2.overrides()["integration.dt"] == pytest.approx(2 * DT)
    assert "integration.dt" not in ladder.overrides()  # recorded rungs keep their hashes
    assert (ladder.sample_every, dt2.sample_every) == (50, 30)  # the same strain per sample
    old = _recorded([fast, ladder]).assign(unload_cpu_seconds=[np.nan, 100.0])
    d = with_defaults(old)
    assert list(d["setting"]) == ["ladder", "ladder"] and list(d["dt_factor"]) == [1.0, 1.0]
    assert np.isnan(d["unload_imax"].iloc[0]) and d["unload_imax"].iloc[1] == 3e-4
    front = _recorded([fast]).assign(setting=setting(fast, 1e-3))
    assert len(merge_rows(old, front)) == 3  # same rung, another protocol: a new row
    assert recorded(old) == {rung_key(fast), rung_key(ladder)}
    assert rung_key(dt2) not in recorded(old)


def test_a_rerun_keeps_the_least_cost_measured_for_the_same_run(tmp_path):
    """The same run (same folder id) measured twice on a shared machine: the smaller cost."""
    known = _recorded([Rung(0.1, 1e-4, 1)]).assign(run="abc", cpu_seconds=70.0,
                                                        unload_cpu_seconds=90.0)
    new = known.assign(cpu_seconds=200.0, unload_cpu_seconds=80.0, phi_J_p0=0.61)
    out = merge_rows(known, new).iloc[0]
    assert (out["cpu_seconds"], out["unload_cpu_seconds"], out["phi_J_p0"]) == (70.0, 80.0, 0.61)
    other = new.assign(run="xyz")  # another computation: its own cost
    assert merge_rows(known, other).iloc[0]["cpu_seconds"] == 200.0
    assert archive_path(tmp_path, Rung(0.1, 1e-3, 2), 1e-3
                           ).name == "mu0.1_rate0.001_seed2_n1000_I0.001.npz"
    assert archive_path(tmp_path, Rung(0.1, 1e-4, 2, dt_factor=2.0), 1e-3
                           ).name == "mu0.1_rate0.0001_seed2_n1000_dt2_I0.001.npz"
    assert archive_path(tmp_path, Rung(0.1, 1e-4, 2), 3e-4
                           ).name == "mu0.1_rate0.0001_seed2_n1000.npz"


def test_an_archive_reproduces_its_recorded_row():
    """benchmarks/convergence: the mu = 0, 1e-3, seed 1 rung's loading p -> 0 fit sits on
    its acceptance threshold (error 0.0089 against 0.01); from a float32 archive it failed
    (0.012). Recomputed from its archive (not tracked by git: skipped where the ladder has
    not written it), every estimator equals ladder.csv to 1e-9:
    the fit's least squares and numpy's sums take the kernels of the processor they run on
    (OpenBLAS's and numpy's dispatch), whose roundoff differs: 2.6e-10 in phi_J_p0 between
    the machine that wrote the row and an AMD EPYC; from a float32 archive the fit fails."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "benchmarks" / "convergence"
    rows = with_defaults(pd.read_csv(root / "ladder.csv"))
    r = rows[(rows["mu"] == 0) & (rows["rate"] == 1e-3) & (rows["seed"] == 1) &
             (rows["n"] == 1000) & (rows["setting"] == "ladder")].iloc[0]
    rung = Rung(0.0, 1e-3, 1, 1000, float(r["phi_a"]))
    path = archive_path(root / "series", rung)
    if not path.exists():
        pytest.skip(f"{path}: absent (`make convergence` writes it from the run folders)")
    row = row_of(rung, read_archive(path))
    for k in ESTIMATORS:
        if pd.isna(r[k]):
            assert row[k] is None, k
        else:
            assert row[k] == pytest.approx(r[k], rel=1e-9), k
    assert row["phi_J_p0"] == pytest.approx(0.61154, abs=1e-5)


def test_the_slow_unloading_and_its_row(tmp_path):
    """unload_scene floors the slow unloading's rate at the chapter's 1e-7 (the ladder's at
    1e-6); unload_rate_row recovers phi_J, C_J and z* near p -> 0 of a synthetic branch with
    p = 0.5 (phi - 0.64) and z* = 6 + 20 sqrt(p)."""
    from lmpflow.model import config

    rung = tmp_path / "rung"
    rung.mkdir()
    (rung / "scene.json").write_text(json.dumps(config.load("ladder").to_dict()))
    fast, slow = (unload_scene(rung, i)["stages"][1] for i in (UNLOAD_MAX_INERTIAL,
                                                                  UNLOAD_SLOW_IMAX))
    assert fast["strain_rate"] == 1e-6 and slow["strain_rate"] == CHAPTER_RATE == 1e-7
    assert slow["max_inertial"] == 3e-5 and fast["max_inertial"] == 3e-4
    rng = np.random.default_rng(4)
    p = np.append(np.geomspace(0.022, 2e-7, 3000), 0.0)  # the unloading's order
    phi = 0.64 + p / 0.5
    z = np.where(p > 0, 6 + 20 * np.sqrt(p) + rng.normal(0, 0.01, len(p)), 0.0)
    row = unload_rate_row(pd.DataFrame({"phi": phi, "p": p, "z_star": z,
                                           "ek_ep": np.full(len(p), 1e-6)}))
    assert row["phi_J_unload"] == pytest.approx(0.64, abs=2e-4)
    assert row["C_J_p0_unload"] == pytest.approx(6.0, abs=0.05) and row["C_J_p0_unload_err"] < 0.1
    assert row["z_star_low_p"] == pytest.approx(6 + 20 * np.sqrt(2e-5), abs=0.03)


def test_remeasured_unload_rates_replace_only_their_own_rows():
    old = pd.DataFrame({"rung": ["a", "a", "b"], "mu": [0.1, 0.1, 1.0],
                        "max_inertial": [1e-4, 3e-4, 1e-4], "phi_J_unload": [1.0, 2.0, 3.0]})
    new = pd.DataFrame({"rung": ["a", "c"], "mu": [0.1, 0.0], "max_inertial": [3e-4, 3e-5],
                        "phi_J_unload": [20.0, 4.0]})
    got = merge_unload_rates(old, new)
    assert sorted(zip(got["rung"], got["max_inertial"], got["phi_J_unload"])) == [
        ("a", 1e-4, 1.0), ("a", 3e-4, 20.0), ("b", 1e-4, 3.0), ("c", 3e-5, 4.0)]
    assert merge_unload_rates(old, new.iloc[:0]).equals(old)


def _means(records: list[dict]) -> pd.DataFrame:
    """Seed means as seed_means writes them: every Table 12.2 quantity with its error."""
    out = []
    for r in records:
        rec = {"mu": r["mu"], "rate": r["rate"], "n": r["n"], "setting": r.get("setting",
               "ladder"), "seeds": r.get("seeds", 3), "load_rate": max(r["rate"], 1e-5),
               "log10_ek_ep_z": np.nan, "log10_ek_ep_z_err": np.nan}
        for c in TABLE_QUANTITIES:
            rec[c] = r.get(c, np.nan)
            rec[f"{c}_err"] = r.get(f"{c}_err", 1e-4 if np.isfinite(rec[c]) else np.nan)
        out.append(rec)
    return pd.DataFrame(out)


def test_the_estimate_at_n_4096_is_the_n_1000_limit_plus_the_finite_size_shift():
    """phi(rate, N) = 0.66 - 2 sqrt(rate) + 0.002 [N = 4096]: the N = 4096 estimate is the
    N = 1000 limit plus 0.002, within its error; C_J, which the N = 4096 ladder lacks, takes
    the fast protocol's shift (marked 'front'); a mu without N = 4096 has none."""
    recs = []
    for rate in (1e-4, 1e-5, 1e-6):
        v = 0.66 - 2.0 * np.sqrt(rate)
        recs.append({"mu": 0.1, "rate": rate, "n": 1000, "phi_J_unload": v,
                     "phi_z": v + 0.05, "C_J_p0_unload": 9.0})
    for rate in (1e-4, 1e-5):  # C_J from the slow unloadings' rates only
        recs.append({"mu": 0.1, "rate": rate, "n": 1000, "setting": SLOW_SETTING,
                     TABLE_C: 5.2 - 10 * np.sqrt(rate)})
    v4 = 0.66 - 2.0 * np.sqrt(1e-4) + 0.002
    recs.append({"mu": 0.1, "rate": 1e-4, "n": 4096, "seeds": 1, "phi_J_unload": v4,
                 "phi_z": v4 + 0.05})
    recs += [{"mu": 0.1, "rate": 1e-4, "n": n, "setting": HYBRID_SETTING, TABLE_C: c}
             for n, c in ((1000, 5.0), (4096, 5.07))]
    recs += [{"mu": 0.1, "rate": 1e-4, "n": n, "setting": FRONT_SETTING, TABLE_C: c}
             for n, c in ((1000, 5.0), (4096, 5.5))]  # the hybrid's shift comes first
    est = chapter_estimates_at(_means(recs), 4096).set_index("mu")
    truth = 0.66 - 2.0 * np.sqrt(1e-7) + 0.002
    e = est.loc[0.1]
    assert abs(e["phi_J_unload"] - truth) <= e["phi_J_unload_err"] < 0.003
    assert abs(e["phi_z"] - truth - 0.05) <= e["phi_z_err"]
    assert e["phi_J_unload_shift"] == "ladder" and e[f"{TABLE_C}_shift"] == "hybrid"
    base = chapter_estimates(_means(recs), 1000).set_index("mu").loc[0.1]
    # two rates: the mean of the kappa = 1/2 (exact here) and 1 forms, half their spread
    assert abs(base[TABLE_C] - (5.2 - 10 * np.sqrt(1e-7))) <= base[f"{TABLE_C}_err"] < 0.02
    assert base[f"{TABLE_C}_rates"] == 2 and base["C_J_p0_unload"] == pytest.approx(9.0)
    assert e[TABLE_C] == pytest.approx(base[TABLE_C] + 0.07)
    shift = finite_size_shift(_means(recs), 4096).iloc[0]
    assert shift["phi_J_unload"] == pytest.approx(0.002) and shift["seeds"] == 1
    assert finite_size_shift(_means(recs), 2048).empty


def test_the_n_4096_section_is_left_out_without_its_runs():
    """A ladder without N = 4096 rows (a fresh CSV folder, a --mu subset, the fast phase
    only) gives no N = 4096 estimate and no section, rather than an error; an N = 1000
    estimate that failed (one rate only) gives NaN, not a TypeError."""
    one = _means([{"mu": 0.1, "rate": 1e-4, "n": 1000, "phi_J_unload": 0.63, "phi_z": 0.68}])
    assert chapter_estimates_at(one, 4096).empty
    assert finite_size_shift(one, 4096).empty
    both = _means([{"mu": 0.1, "rate": 1e-4, "n": n, "phi_J_unload": 0.63, "phi_z": 0.68}
                   for n in (1000, 4096)])
    est = chapter_estimates_at(both, 4096)
    assert len(est) == 1 and np.isnan(est["phi_J_unload"].iloc[0])
    rows = pd.DataFrame({"rate": [1e-4], "n": [1000], "setting": ["ladder"]})
    assert finite_size_lines(rows, one) == []


def test_the_cli_offers_every_phase():
    """`lmpflow bench convergence --phase` lists its choices literally (the CLI starts without
    pandas): they are the ladder's phases and 'unload'."""
    from lmpflow import cli

    opt = next(p for p in cli.bench_convergence.params if p.name == "phases")
    assert tuple(opt.type.choices) == PHASES + ("unload",)


def test_the_front_compares_c_j_where_the_estimate_has_one():
    """A protocol within 0.005 in phi and 0.1 in C at every mu whose estimate has a C_J is
    within, whatever it has at mu = 1 (no quasi-static C_J there); one 0.2 off in C at
    mu = 0 is not; with no C_J estimate at all, nothing is certified in C. The cost is its
    12 runs' loading plus unloading."""
    est = pd.DataFrame({"mu": list(MUS), "phi_J_unload": [0.66, 0.66, 0.63, 0.60],
                        "phi_z": [0.70, 0.70, 0.68, 0.66],
                        TABLE_C: [5.9, 5.9, 5.1, np.nan]})
    for c in ("phi_J_unload", "phi_z", TABLE_C):
        est[f"{c}_err"] = 0.01
    recs = []
    for label, dc in (("good", 0.05), ("off", 0.2)):
        for mu, e in est.set_index("mu").iterrows():
            c = e[TABLE_C] + (dc if mu == 0 or label == "good" else 0.0)
            recs.append({"mu": mu, "rate": 1e-4, "n": 1000, "setting": label,
                         "phi_J_unload": e["phi_J_unload"] + 0.002, "phi_z": e["phi_z"],
                         TABLE_C: c if np.isfinite(c) else np.nan})
    means = _means(recs)
    rows = pd.DataFrame([{"mu": mu, "rate": 1e-4, "seed": s, "n": 1000, "setting": label,
                          "cpu_seconds": 100.0, "unload_cpu_seconds": 50.0, "dt_factor": 1.0,
                          "unload_imax": 3e-5}
                         for label in ("good", "off") for mu in MUS for s in SEEDS])
    h = {v["setting"]: v for v in headline(rows, means, est)["rates"]}
    assert h["good"]["within"] and not h["off"]["within"]
    assert h["good"][f"max_err_{TABLE_C}"] == pytest.approx(0.05)
    assert h["off"][f"max_err_{TABLE_C}"] == pytest.approx(0.2)
    assert h["good"]["cpu_hours"] == pytest.approx(12 * 150 / 3600) and h["good"]["complete"]
    assert c_compared(est) == [0.0, 1e-4, 0.1]
    none = headline(rows, means, est.assign(**{TABLE_C: np.nan}))["rates"]
    assert not any(v["within"] for v in none)


def test_a_single_seed_borrows_the_spread_of_one_protocol_not_of_two_pooled():
    """The statistical floor of a one-seed rung is the largest seed spread of another rate,
    within one protocol: two protocols at the same rate (0.1 apart) are not one population."""
    vals = {"ladder": [0.60, 0.61, 0.62], "front": [0.70, 0.71, 0.72]}
    recs = [{"mu": 0.1, "rate": 1e-4, "n": 1000, "seed": s + 1, "setting": label,
             "phi_J_p0": v, "phi_J_p0_err": 0.0, "cpu_seconds": 1.0}
            for label, vs in vals.items() for s, v in enumerate(vs)]
    recs.append({"mu": 0.1, "rate": 1e-6, "n": 1000, "seed": 1, "setting": "ladder",
                 "phi_J_p0": 0.65, "phi_J_p0_err": 0.0, "cpu_seconds": 1.0})
    rows = pd.DataFrame(recs)
    for c in ESTIMATORS + ("phi_z",):
        if c != "phi_J_p0":
            rows[c], rows[f"{c}_err"] = np.nan, np.nan
    m = seed_means(rows).set_index(["rate", "setting"])
    assert m.loc[(1e-6, "ladder"), "phi_J_p0_err"] == pytest.approx(0.01)  # not 0.055


def test_an_archive_is_verified_against_its_manifest(tmp_path):
    """write_archive enters the archive's SHA-256 in SHA256SUMS (sha256sum's format, sorted);
    the same series written again gives the same bytes, so the recorded checksum holds; an
    archive damaged by one byte, one the manifest does not list, or a malformed manifest line
    is a DamagedFileError naming the file, from read_archive and from ladder_table."""
    rs = _series()
    a = write_archive(archive_path(tmp_path, Rung(0.0, 1e-4, 2)), rs)
    b = write_archive(archive_path(tmp_path, Rung(0.0, 1e-4, 1)), rs)
    sums = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (a, b)}
    assert (tmp_path / MANIFEST).read_text() == "".join(
        f"{sums[n]}  {n}\n" for n in sorted(sums))
    assert read_manifest(tmp_path) == sums and verify_archives(tmp_path) == sorted([a, b])
    write_archive(a, rs)  # regenerated from the same series
    assert read_manifest(tmp_path) == sums
    data = bytearray(a.read_bytes())
    data[len(data) // 2] ^= 0xFF
    a.write_bytes(bytes(data))
    with pytest.raises(DamagedFileError, match=f"{re.escape(str(a))}: SHA-256 .* differs"):
        read_archive(a)
    with pytest.raises(DamagedFileError, match=re.escape(str(a))):
        ladder_table(tmp_path / "runs", tmp_path / "store", archive=tmp_path)
    foreign = tmp_path / "mu1_rate0.001_seed1_n1000.npz"
    foreign.write_bytes(b.read_bytes())
    with pytest.raises(DamagedFileError, match=f"{re.escape(str(foreign))}: archive not listed"):
        verify_archive(foreign)
    (tmp_path / MANIFEST).write_text(f"{sums[b.name]} {b.name}\n")  # one space: not the format
    with pytest.raises(DamagedFileError, match=f"{MANIFEST}:1: "):
        read_archive(b)


def test_the_manifest_lists_the_archive_of_every_archived_row():
    """SHA256SUMS (committed) names exactly the archives of ladder.csv's rows made since rows
    were archived (those with an ``estimators`` version), and every archive present on disk
    has its recorded checksum."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "benchmarks" / "convergence"
    rows = with_defaults(pd.read_csv(root / "ladder.csv"))
    want = set()
    for r in rows[rows["estimators"].notna()].itertuples():
        rung = Rung(float(r.mu), float(r.rate), int(r.seed), int(r.n), float(r.phi_a),
                    float(r.dt_factor))
        imax = None if not np.isfinite(r.unload_imax) else float(r.unload_imax)
        want.add(archive_path(root / "series", rung, imax).name)
    assert set(read_manifest(root / "series")) == want
    for path in verify_archives(root / "series"):
        assert path.name in want
