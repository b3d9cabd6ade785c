"""Realisation noise (issue 31 item 4): the seed-to-seed spread table, its lookup per N and the
cells that carry it, on known answers."""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpflow.io.tables import plus_minus_noise
from lmpflow.post import summary as summ

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("seed_spread",
                                                  ROOT / "benchmarks/noise/seed_spread.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _ladder(groups):
    """A ladder.csv-like frame: one protocol group per entry, its seeds' phi_z values."""
    rows = []
    for g, values in enumerate(groups):
        for s, v in enumerate(values, 1):
            row = {"phase": "x", "setting": "s", "rate": 10.0 ** -(g + 3), "dt_factor": 1.0,
                   "unload_imax": np.nan, "mu": 0.1, "n": 1000, "seed": s, "ek_ep_z": 1e-7}
            for q in _script().QUANTITIES:
                row[q], row[f"{q}_err"] = np.nan, np.nan
            row["phi_z"], row["phi_z_err"] = v, 1e-5
            rows.append(row)
    return pd.DataFrame(rows)


def test_pooled_spread_of_known_groups():
    # group sds 1 (dof 2) and sqrt(8) (dof 1): pooled sqrt((2*1 + 1*8)/3); a single-seed
    # group adds nothing
    t = _script().spread(_ladder([[1.0, 2.0, 3.0], [10.0, 14.0], [7.0]]))
    r = t[t["quantity"] == "phi_z"].iloc[0]
    assert r["sd"] == pytest.approx(math.sqrt(10 / 3)) and r["dof"] == 3 and r["groups"] == 2
    assert r["runs"] == 5 and r["median_fit_err"] == pytest.approx(1e-5)


def test_shipped_table_is_the_one_the_ladder_gives():
    """inputs/presets/seed_spread.csv is what benchmarks/noise/seed_spread.py computes from the
    committed benchmarks/convergence/ladder.csv (rerun it when the ladder changes)."""
    mod = _script()
    want = mod.spread(pd.read_csv(mod.LADDER))
    have = summ.noise_table()
    assert len(have) == len(want)
    np.testing.assert_allclose(have["sd"], want["sd"], rtol=1e-5)
    assert (have["quantity"] == want["quantity"]).all() and (have["n"] == want["n"]).all()


TABLE = pd.DataFrame({"quantity": ["phi_J_unload"] * 2, "mu": [1.0, 1.0], "n": [1000, 4096],
                      "sd": [0.004, 0.001], "dof": [10, 4]})


def test_noise_at_between_and_outside_the_measured_sizes():
    sd, note = summ.realisation_noise("phi_J_unload", 1.0, 1000, TABLE)
    assert sd == 0.004 and "measured at N = 1000" in note and "dof 10" in note
    # log-log between 1000 and 4096: sd = 0.004 (N/1000)^(ln(1/4)/ln 4.096), so at N = 2048
    # there 0.004 * 4^(-ln 2.048 / ln 4.096)
    sd, note = summ.realisation_noise("phi_J_unload", 1.0, 2048, TABLE)
    want = 0.004 * 4.0 ** (-math.log(2.048) / math.log(4.096))
    assert sd == pytest.approx(want, rel=1e-12) and "interpolated" in note
    assert 0.001 < sd < 0.004
    sd, note = summ.realisation_noise("phi_J_unload", 1.0, 250, TABLE)
    assert sd is None and "not measured at N = 250" in note
    assert f"would give {0.004 * 2:.2g}" in note  # N^-1/2 from 1000: twice, not applied
    sd, note = summ.realisation_noise("phi_J_unload", 0.1, 1000, TABLE)
    assert sd is None and "not measured at mu = 0.1" in note
    sd, _ = summ.realisation_noise("C_J_p0", 1.0, 1000, TABLE)
    assert sd is None


def test_a_summary_carries_its_noise_in_quadrature():
    s = {"phi_J": 0.59, "phi_J_err": 0.003, "phi_J_estimator": "phi_J_unload",
         "C_J": None, "C_J_err": None, "C_J_estimator": None, "phi_z": 0.65, "phi_z_err": 1e-5}
    summ.add_noise(s, 1.0, 1000, TABLE)
    assert s["phi_J_noise"] == 0.004 and s["phi_J_err_total"] == pytest.approx(0.005)
    assert "C_J_noise" not in s  # a failed value gets no noise
    assert s["phi_z_noise"] is None and s["phi_z_err_total"] is None
    assert "not measured" in s["phi_z_noise_note"]


def test_shipped_noise_at_n1000_exceeds_the_fit_error_of_phi_z():
    """What issue 31 saw: a run's printed error is far below the spread between packings."""
    sd, note = summ.realisation_noise("phi_z", 0.0, 1000)
    assert sd is not None and 5e-4 < sd < 1e-2 and "measured at N = 1000" in note


def test_cells_with_noise():
    assert plus_minus_noise(0.6602, 0.0004, 0.0019, 4, n=1000) == \
        "0.6602 ± 0.0019 (fit 0.0004, seeds 0.0019 at N = 1000)"
    assert plus_minus_noise(0.6602, 0.0004, None, 4, n=500) == \
        "0.6602 ± 0.0004 (fit only; seed noise not measured at N = 500)"
    assert plus_minus_noise(None, None, 0.1, 2, "failed: fit") == "– (failed: fit)"
    assert plus_minus_noise(0.0, 0.0, 0.1, 2, "failed: zeros") == "– (failed: zeros)"


def test_a_real_run_summary_carries_its_noise_or_says_why_not(tmp_path):
    """Through LAMMPS: 50 spheres loaded to p_z = 2e-3 (~2 s). N = 50 is off the measured
    sizes, so the summary says so, with the N^-1/2 guess from N = 1000's spread; given a table
    measured at N = 50 its phi_z carries that sd in quadrature with its own error."""
    from lmpflow.model import config
    from lmpflow.simulate import runner

    scene = {"name": "pack", "particles": {"n": 50, "seed": 1},
             "integration": {"dt": 0.0037}, "material": {"mu": 0.1},
             "output": {"sample_every": 200, "contacts_every": 0},
             "stages": [{"type": "generate", "phi": 0.1},
                        {"type": "compress", "name": "gas", "strain_rate": 3e-2,
                         "until_phi": 0.5},
                        {"type": "relax", "name": "relax", "max_steps": 2000},
                        {"type": "compress", "name": "load", "strain_rate": 3e-3,
                         "until_p": 2e-3},
                        {"type": "checkpoint", "name": "pz"}]}
    out = tmp_path / "run"
    runner.run(config.from_dict(scene), out, progress=False)
    s = summ.summarize_run(out, p_z=2e-3, write=False)
    assert s["phi_z"] is not None and s["phi_z_noise"] is None
    # its loading at 3e-3 ends at I_v = 3e-3 * 2 sqrt(2000 * 2 / (2e-3 * 1e5)) = 0.027 > 1e-3
    assert s["loading_warnings"] == [
        "stages.load.strain_rate = 0.003: inertial number 0.027 at p = 0.002, above the "
        "quasi-static 0.001 (stages[3])"], s["loading_warnings"]
    from lmpflow.cli.common import summary_text
    assert "loading not quasi-static: stages.load.strain_rate = 0.003" in summary_text(s, out)
    slow = config.from_dict({**scene, "stages": [*scene["stages"][:3], {
        **scene["stages"][3], "strain_rate": 1e-4}, scene["stages"][4]]})
    assert summ.loading_warnings(slow) == []   # I_v = 9e-4
    # a fast window after the restart is not the loading: not listed
    window = config.from_dict({**scene, "stages": [
        *slow.to_dict()["stages"], {"type": "restart", "name": "from", "checkpoint": "pz"},
        {"type": "compress", "name": "window", "strain_rate": 1e-2, "until_p": 3e-3}]})
    assert any("stages.window" in w for w in window.warnings())
    assert summ.loading_warnings(window) == []
    sd1000 = summ.realisation_noise("phi_z", 0.1, 1000)[0]
    note = s["phi_z_noise_note"]
    assert "not measured at N = 50" in note
    assert f"would give {sd1000 * math.sqrt(1000 / 50):.2g}" in note
    table = pd.DataFrame({"quantity": ["phi_z"], "mu": [0.1], "n": [50], "sd": [0.01],
                          "dof": [4]})
    summ.add_noise(s, 0.1, 50, table)
    assert s["phi_z_noise"] == 0.01
    assert s["phi_z_err_total"] == pytest.approx(math.hypot(s["phi_z_err"], 0.01))


def _variants(values, unload=(None, 3e-5), seeds=None, q="phi_z", err=1e-5):
    """One loading protocol, its seeds' loading values repeated over the unloading variants
    (as ladder.csv repeats a loading run per unloading bound); ``seeds[i]``: variant i's seeds
    (default all)."""
    rows = []
    for i, imax in enumerate(unload):
        for s, v in enumerate(values, 1):
            if seeds is not None and s not in seeds[i]:
                continue
            row = {"phase": "x", "setting": f"unload {imax}", "rate": 1e-4, "dt_factor": 1.0,
                   "unload_imax": np.nan if imax is None else imax, "mu": 0.1, "n": 1000,
                   "seed": s, "ek_ep_z": 1e-7}
            for k in _script().QUANTITIES:
                row[k], row[f"{k}_err"] = np.nan, np.nan
            row[q], row[f"{q}_err"] = v, err
            rows.append(row)
    return pd.DataFrame(rows)


def test_loading_values_count_once_per_packing():
    # seeds 1-3 give phi_z 0, 1, 3; the variant with unload bound 3e-5 repeats seeds 2, 3.
    # One protocol, three packings: sd of (0, 1, 3) = sqrt(7/3), dof 2 (counted per
    # unloading group it was sqrt((2 * 7/3 + 1 * 2) / 3) = sqrt(20/9), dof 3)
    t = _script().spread(_variants([0.0, 1.0, 3.0], seeds=[(1, 2, 3), (2, 3)], err=0.0))
    r = t[t["quantity"] == "phi_z"].iloc[0]
    assert r["sd_seeds"] == pytest.approx(math.sqrt(7 / 3), rel=1e-12)
    assert r["dof"] == 2 and r["packings"] == 3 and r["runs"] == 3


def test_unloading_values_have_the_packings_dof():
    # phi_J_unload differs between the two unloading bounds, so both groups are pooled
    # (dof_pooled 2 + 2), but they are 3 packings of one loading protocol: dof 2
    d = _variants([0.0, 1.0, 3.0], q="phi_J_unload", err=0.0)
    d.loc[d["unload_imax"] == 3e-5, "phi_J_unload"] += 0.5
    r = _script().spread(d).set_index("quantity").loc["phi_J_unload"]
    assert r["dof_pooled"] == 4 and r["dof"] == 2
    assert r["sd_seeds"] == pytest.approx(math.sqrt(7 / 3), rel=1e-12)


def test_loading_values_that_differ_between_variants_are_an_error():
    d = _variants([0.0, 1.0, 3.0])
    d.loc[d.index[-1], "phi_z"] = 9.0
    with pytest.raises(ValueError, match="phi_z differs between the unloading variants"):
        _script().spread(d)


def test_too_few_packings_give_no_number_and_say_why():
    mod = _script()
    t = mod.spread(_variants([0.0, 1.0]))  # 2 packings: dof 1
    r = t[t["quantity"] == "phi_z"].iloc[0]
    assert r["dof"] == 1 and math.isnan(r["sd"]) and "dof 1 < 2" in r["note"]
    assert r["sd_seeds"] == pytest.approx(math.sqrt(0.5))  # the raw spread is kept
    assert "no sd: dof 1 < 2 (2 packings)" in mod.markdown(t)
    sd, note = summ.realisation_noise("phi_z", 0.1, 1000, t)
    assert sd is None and "too few packings" in note and "dof 1 < 2" in note


def test_fit_scatter_is_taken_out_of_the_seed_spread_once():
    # values 1, 2, 3 (s_seeds = 1) each with fit error 0.5: sigma_real = sqrt(1 - 0.25)
    mod = _script()
    r = mod.spread(_variants([1.0, 2.0, 3.0], err=0.5)).set_index("quantity").loc["phi_z"]
    assert r["sd_seeds"] == pytest.approx(1.0) and r["mean_fit_var"] == pytest.approx(0.25)
    assert r["sd"] == pytest.approx(math.sqrt(0.75), rel=1e-12)
    # fit errors larger than the spread: sigma_real clipped to 0, not imaginary
    r = mod.spread(_variants([1.0, 2.0, 3.0], err=2.0)).set_index("quantity").loc["phi_z"]
    assert r["sd"] == 0.0 and r["sd_seeds"] == pytest.approx(1.0)
    # a run's total then counts its own fit error once: hypot(0.5, sqrt(0.75)) = 1 = s_seeds
    t = mod.spread(_variants([1.0, 2.0, 3.0], err=0.5))
    s = {"phi_z": 2.0, "phi_z_err": 0.5}
    summ.add_noise(s, 0.1, 1000, t)
    assert s["phi_z_err_total"] == pytest.approx(1.0, rel=1e-12)


def test_shipped_table_stores_raw_spread_and_fit_variance():
    t = summ.noise_table()
    ok = np.isfinite(t["sd"])
    want = np.sqrt(np.maximum(t["sd_seeds"] ** 2 - t["mean_fit_var"].fillna(0.0), 0.0))
    np.testing.assert_allclose(t.loc[ok, "sd"], want[ok], rtol=1e-5, atol=1e-12)
    assert (t.loc[~ok, "dof"] < 2).all() and (t.loc[ok, "dof"] >= 2).all()
    # the front4096 duplicates no longer count: mu = 1, N = 4096 phi_J_energy has dof 2
    r = t[(t["quantity"] == "phi_J_energy") & (t["mu"] == 1.0) & (t["n"] == 4096)].iloc[0]
    assert r["dof"] == 2 and r["packings"] == 3


def test_shipped_markdown_is_the_one_the_ladder_gives():
    mod = _script()
    assert mod.OUT_MD.read_text() == mod.markdown(mod.spread(pd.read_csv(mod.LADDER)))


def test_a_missing_fit_error_gives_no_total_and_says_why():
    for err in (None, math.nan):
        s = {"phi_J": 0.59, "phi_J_err": err, "phi_J_estimator": "phi_J_unload",
             "phi_J_flag": "flagged: few points"}
        summ.add_noise(s, 1.0, 1000, TABLE)
        assert s["phi_J_noise"] == 0.004  # the noise is still known
        assert s["phi_J_err_total"] is None
        assert "phi_J_err is missing" in s["phi_J_noise_note"]
        assert "flagged: few points" in s["phi_J_noise_note"]
    assert plus_minus_noise(0.6602, None, 0.0019, 4, n=1000) == \
        "0.6602 (no total: fit error missing)"


def _fields(text: str) -> set[str]:
    return set(re.findall(r"<key>_(\w+)", text))


def test_documented_noise_fields_are_the_ones_written():
    s = {"phi_J": 0.59, "phi_J_err": 0.003, "phi_J_estimator": "phi_J_unload"}
    summ.add_noise(s, 1.0, 1000, TABLE)
    written = {k[len("phi_J_"):] for k in s if k.startswith("phi_J_")} - {"err", "estimator"}
    mod = _script()
    md = mod.markdown(mod.spread(pd.read_csv(mod.LADDER)))
    assert _fields(md) == written, (_fields(md), written)
    assert _fields(summ.add_noise.__doc__ or "") >= written
    assert _fields(summ.__doc__ or "") >= written
