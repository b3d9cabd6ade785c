"""Estimators of phi_J and C_J on synthetic curves with a known answer (and failed fits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lmpflow.post import jamming


def _loading(phi_j=0.645, a=0.45, alpha=1.0, noise=0.02, n=3000, seed=1):
    """p = a (phi - phi_J)^alpha with correlated multiplicative noise, below-jamming p ~ 0."""
    rng = np.random.default_rng(seed)
    phi = np.linspace(phi_j - 0.02, phi_j + 0.04, n)
    clean = a * np.clip(phi - phi_j, 0, None) ** alpha
    red = np.convolve(rng.normal(0, noise, n + 20), np.ones(20) / np.sqrt(20), "valid")[:n]
    p = clean * (1 + red) + 1e-7 * rng.random(n)
    return phi, p


@pytest.mark.parametrize("alpha", [1.0, 1.5])
def test_pressure_extrapolation_recovers_phi_j(alpha):
    phi, p = _loading(alpha=alpha)
    est = jamming.phi_j_from_pressure(phi, p)
    assert est.ok, est.flag
    assert abs(est.value - 0.645) < max(3 * est.err, 2e-4)
    assert est.err < 0.003
    forms = {w["form"] for w in est.details["windows"] if "form" in w}
    assert ("power" in forms) == (alpha != 1.0)  # the form is chosen from the data


def test_pressure_extrapolation_reports_a_failed_fit():
    """A window of pure noise (no rise of p with phi) is a failed estimate, not a number."""
    rng = np.random.default_rng(3)
    phi = np.linspace(0.6, 0.7, 500)
    p = 10 ** rng.uniform(-4, -2, 500)
    est = jamming.phi_j_from_pressure(phi, p)
    assert est.value is None and est.err is None
    assert est.flag.startswith("failed")
    none = jamming.phi_j_from_pressure(phi[:3], p[:3])
    assert none.value is None and "fewer than" in none.flag


def test_uncertainty_too_large_is_a_failure():
    phi, p = _loading(noise=0.1, n=400)
    est = jamming.phi_j_from_pressure(phi, p, max_err=1e-5)
    assert est.value is None and "exceeds" in est.flag


def test_coordination_extrapolated_to_jamming():
    rng = np.random.default_rng(2)
    p = np.geomspace(1e-5, 2e-2, 2000)
    z = 4.3 + 9.0 * p**0.5 + rng.normal(0, 0.03, p.size)
    est = jamming.coordination_at_jamming(p, z)
    assert est.ok, est.flag
    assert abs(est.value - 4.3) < max(3 * est.err, 0.02)
    assert 0.0 < est.err < 0.1


def test_coordination_at_phi_carries_phi_j_error():
    phi = np.linspace(0.6, 0.7, 101)
    z = 10 * (phi - 0.6)  # slope 10
    phi_j = jamming.Estimate("phi_J_p0", 0.65, 0.002, "test")
    est = jamming.coordination_at_phi(phi, z, phi_j)
    assert est.value == pytest.approx(0.5)
    assert est.err == pytest.approx(0.02)
    failed = jamming.coordination_at_phi(phi, z, jamming.Estimate("x", None, None, "t", "failed"))
    assert failed.value is None


def test_energy_criterion_and_rate_contamination():
    phi = np.linspace(0.6, 0.7, 1001)
    p = np.clip(0.45 * (phi - 0.64), 0, None) + 1e-9
    r = 10 ** (-3 - 100 * (phi - 0.6))  # falls through 1e-5 at phi = 0.62
    clean = jamming.energy_criterion(phi, p, r + 1e-9)
    assert clean.value == pytest.approx(0.62, abs=1e-4)
    assert clean.details["baseline"] < 1e-6
    assert clean.flag == ""
    fast = jamming.energy_criterion(phi, p, r + 5e-6)  # baseline at half the threshold
    assert fast.value is not None and fast.flag.startswith("rate-contaminated")
    never = jamming.energy_criterion(phi, p, r + 1e-3)
    assert never.value is None and never.flag.startswith("failed")


def test_unloading_crossing():
    phi = np.linspace(0.70, 0.60, 1001)  # decreasing: unloading
    p = np.clip(0.45 * (phi - 0.65), 0, None)
    est = jamming.unloading_crossing(phi, p, p_floor=1e-6)
    assert est.value == pytest.approx(0.65 + 1e-6 / 0.45, abs=1e-4)
    fit = jamming.phi_j_from_pressure(phi, p + 1e-12)
    assert fit.ok and fit.value == pytest.approx(0.65, abs=1e-5)


def test_implausible_coordination_flags():
    ok = jamming.Estimate("C", 6.05, 0.05, "t")
    assert jamming.implausible_c(ok, 0.0) == ""
    assert "above" in jamming.implausible_c(jamming.Estimate("C", 7.4, 0.05, "t"), 0.0)
    assert "below the frictionless" in jamming.implausible_c(
        jamming.Estimate("C", 5.1, 0.05, "t"), 0.0)
    assert jamming.implausible_c(jamming.Estimate("C", 5.1, 0.05, "t"), 0.1) == ""


def _series(phi, p, stage, ek_ep=1e-7, z=5.0):
    import pandas as pd

    n = len(phi)
    return pd.DataFrame({"phi": phi, "p": p, "ek_ep": np.full(n, ek_ep), "z": np.full(n, z),
                         "z_star": np.where(p > 0, z + 10 * np.sqrt(np.clip(p, 0, None)), 0),
                         "z_star_2": np.nan, "z_star_4": np.nan, "z_star_4_once": np.nan,
                         "stage": stage, "branch": 0})


def test_summary_prefers_unloading_and_names_every_estimator():
    """With a decompress stage the table's phi_J is the unloading one (the chapter's
    definition), with its error and name; every other estimator is reported beside it."""
    import pandas as pd

    from lmpflow.post.summary import summarize

    phi, p = _loading(phi_j=0.640, noise=0.01)
    load = _series(phi, p, 1)
    uphi = phi[::-1]
    unload = _series(uphi, 0.45 * np.clip(uphi - 0.646, 0, None), 2)
    s = summarize(pd.concat([load, unload], ignore_index=True),
                  ["generate", "compress", "decompress"], p_z=0.01, mu=0.1)
    assert s["phi_J_estimator"] == "phi_J_unload"
    assert s["phi_J"] == pytest.approx(0.646, abs=1e-3) and s["phi_J_err"] < 2e-3
    assert s["estimators"]["phi_J_p0"]["value"] == pytest.approx(0.640, abs=2e-3)
    # a quasi-static unloading (E_k/E_p = 1e-7): C_J from the windows next to p = 0
    assert s["C_J_estimator"] == "C_J_p0_unload_low"
    assert abs(s["C_J"] - 5.0) < 0.05 and s["C_J_err"] is not None
    # dynamic next to p = 0 only (E_k/E_p = 0.1 up to p = 3e-4, 1e-7 above): the higher
    # windows' estimate, the low one failed and saying why, and a note on C_J and phi_J
    up = 0.45 * np.clip(uphi - 0.646, 0, None)
    shaken = _series(uphi, up, 2).assign(ek_ep=np.where(up <= 3e-4, 0.1, 1e-7))
    s = summarize(pd.concat([load, shaken], ignore_index=True),
                  ["generate", "compress", "decompress"], p_z=0.01, mu=0.1)
    # within the package's own C tolerance (the accurate preset's 0.1), not its 0.3 fit limit
    from lmpflow.bench.convergence import TOL_C

    assert s["C_J_estimator"] == "C_J_p0_unload" and s["C_J"] == pytest.approx(5.0, abs=TOL_C)
    assert s["C_J_err"] < TOL_C
    assert "dynamic unloading" in s["estimators"]["C_J_p0_unload_low"]["flag"]
    assert s["phi_J_flag"] == "" and s["C_J_flag"] == ""
    assert "dynamic next to p = 0" in s["C_J_note"] and "C_J_p0_unload_low" in s["C_J_note"]
    assert "dynamic next to p = 0" in s["phi_J_note"]
    # dynamic in C_J_p0_unload's own windows too: flagged, so C_J is the loading's, and
    # the note says why; phi_J_unload flagged likewise, so phi_J is the loading's
    flowing = _series(uphi, up, 2, ek_ep=0.1)
    s = summarize(pd.concat([load, flowing], ignore_index=True),
                  ["generate", "compress", "decompress"], p_z=0.01, mu=0.1)
    assert "dynamic unloading in its fit windows" in s["estimators"]["C_J_p0_unload"]["flag"]
    assert "dynamic unloading in its fit windows" in s["estimators"]["phi_J_unload"]["flag"]
    assert s["phi_J_estimator"] == "phi_J_p0" and s["C_J_estimator"] == "C_J_p0"
    assert s["C_J_note"].startswith("not from the unloading") and s["phi_J_note"] == ""
    # a quasi-static unloading has no note
    s = summarize(pd.concat([load, unload], ignore_index=True),
                  ["generate", "compress", "decompress"], p_z=0.01, mu=0.1)
    assert s["C_J_note"] == "" and s["phi_J_note"] == ""


def test_summary_flags_a_phi_j_past_phi_z():
    """The p -> 0 fit fails (p jumps past every fit window) and the energy criterion fires
    after p_z: the phi_J printed is flagged as impossible, never silently."""
    from lmpflow.post.summary import summarize

    phi = np.linspace(0.6, 0.7, 2000)
    p = np.where(phi < 0.64, 1e-8, 0.05)
    r = 10 ** (-3 - 40 * (phi - 0.6))  # crosses 1e-5 at phi = 0.65, after p_z
    df = _series(phi, p, 1).assign(ek_ep=r)
    s = summarize(df, ["generate", "compress"], p_z=0.02, mu=0.1)
    assert s["estimators"]["phi_J_p0"]["flag"].startswith("failed")
    assert s["phi_J_estimator"] == "phi_J_energy"
    assert s["phi_J"] == pytest.approx(0.65, abs=1e-3) and s["phi_z"] < 0.641
    assert "impossible" in s["phi_J_flag"]


def test_stray_pre_jamming_samples_do_not_pin_the_root():
    """A few pressure bursts before jamming that enter a window (fast rates) must not set
    the root: the fit uses only the samples past the last one below the window."""
    phi, p = _loading(phi_j=0.640, a=0.5, noise=0.02)
    stray = (phi > 0.630) & (phi < 0.6365)
    p = p.copy()
    p[np.flatnonzero(stray)[::40][:4]] = 5e-4
    est = jamming.phi_j_from_pressure(phi, p)
    assert est.ok, est.flag
    assert abs(est.value - 0.640) < max(3 * est.err, 5e-4)


def test_energy_criterion_below_from_the_start_is_a_failure():
    phi = np.linspace(0.6, 0.7, 100)
    est = jamming.energy_criterion(phi, np.full(100, 1e-3), np.full(100, 1e-7))
    assert est.value is None and "from the first" in est.flag


def test_summary_of_an_unloading_only_run():
    """A restart -> decompress run has no loading branch: no crash, the unloading phi_J."""
    import pandas as pd

    from lmpflow.post.summary import summarize

    uphi = np.linspace(0.70, 0.62, 2000)
    df = _series(uphi, 0.45 * np.clip(uphi - 0.646, 0, None), 1)
    s = summarize(pd.concat([df]), ["restart", "decompress"], mu=0.1)
    assert s["phi_J_estimator"] == "phi_J_unload" and s["z_J"] is None


def test_coordination_on_a_real_frictionless_unloading():
    """A recorded unloading (mu = 0, N = 1000, ladder seed 1 at 1e-4, decompressed at
    I_v <= 3e-4; tests/data/unload_mu0.npz). Its free-beta fits end on beta's bounds in
    three windows: those are no evidence against beta = 1/2, and with them rejected C_J is
    near the isostatic 6 with an error below 0.3 (it failed with 0.85 when they counted)."""
    d = np.load(Path(__file__).parent / "data" / "unload_mu0.npz")
    est = jamming.coordination_at_jamming(d["p"], d["z_star"], name="C_J_p0_unload")
    assert est.ok and est.err < 0.3
    assert 5.5 < est.value < 6.1
    used = [w for w in est.details["windows"] if "value" in w]
    assert all(w["form"] == "sqrt" or 0.2 + 1e-3 < w["beta"] < 1 - 1e-3 for w in used)


def test_quasistatic_coordination_reads_the_windows_next_to_jamming():
    """z* = 5.9 + 9 sqrt(p) near p = 0, with the memory of a faster unloading above 3e-4
    (z* 0.15 low there): the quasi-static estimator, which fits p <= 3e-4 only, finds 5.9;
    the higher windows' estimator is pulled off by the memory. A dynamic unloading (E_k/E_p
    = 0.05 near p = 0) fails, saying so; one at 5e-3 does not."""
    rng = np.random.default_rng(4)
    p = np.geomspace(1e-7, 2e-2, 4000)
    z = 5.9 + 9.0 * p**0.5 - 0.15 * (p > 3e-4) + rng.normal(0, 0.01, p.size)
    quiet, shaken = np.full_like(p, 5e-3), np.where(p < 1e-3, 0.05, 1e-4)
    low = jamming.coordination_quasistatic(p, z, quiet)
    assert low.ok, low.flag
    assert abs(low.value - 5.9) < max(3 * low.err, 0.01) and low.err < 0.03
    high = jamming.coordination_at_jamming(p, z)
    assert abs(high.value - 5.9) > 0.05  # what the low windows avoid
    dyn = jamming.coordination_quasistatic(p, z, shaken)
    assert dyn.value is None and "dynamic unloading: median E_k/E_p = 0.05" in dyn.flag
    few = jamming.coordination_quasistatic(p[p > 3e-4], z[p > 3e-4], quiet[p > 3e-4])
    assert few.value is None and "no E_k/E_p sample" in few.flag
    thin = jamming.coordination_quasistatic(p[::600], z[::600], quiet[::600])
    assert thin.value is None and "fewer than" in thin.flag
    unknown = jamming.coordination_quasistatic(p, z, np.full_like(p, np.nan))  # older files
    assert unknown.value is None and "quasi-static unloading not shown" in unknown.flag
    odd = jamming.coordination_quasistatic(p, z, quiet[:-1])
    assert odd.value is None and "differ in length" in odd.flag


def test_quasistatic_coordination_on_real_unloadings():
    """The same p_z packings' unloadings (mu = 0, N = 1000, loaded at 1e-4): at I_v <= 3e-5
    (seed 2; every 4th sample, tests/data/unload_mu0_slow.npz) the quasi-static C_J is near
    the isostatic 6 with an error below 0.1; the ladder's unloading at I_v <= 3e-4 (seed 1,
    tests/data/unload_mu0.npz) is dynamic next to p = 0 and fails."""
    here = Path(__file__).parent / "data"
    slow = np.load(here / "unload_mu0_slow.npz")
    est = jamming.coordination_quasistatic(slow["p"], slow["z_star"], slow["ek_ep"])
    assert est.ok, est.flag
    assert 5.8 < est.value < 6.05 and est.err < 0.1
    fast = np.load(here / "unload_mu0.npz")
    failed = jamming.coordination_quasistatic(fast["p"], fast["z_star"], fast["ek_ep"])
    assert failed.value is None and "dynamic" in failed.flag


def test_summary_reads_z_star_at_the_energy_phi_j():
    """C_J_at_phi_energy is z* at the energy criterion's phi_J (the chapter's phi_J), never the
    reported C_J: on a loading whose E_k/E_p drops below 1e-5 at phi = 0.650, past the
    pressure's phi_J = 0.640, z* = 5 + 10 sqrt(p) there is 5 + 10 sqrt(0.45 * 0.010)."""
    from lmpflow.post.summary import summarize

    phi = np.linspace(0.62, 0.68, 3001)
    p = 0.45 * np.clip(phi - 0.640, 0, None)
    load = _series(phi, p, 1)
    load["ek_ep"] = np.where(phi < 0.650, 1e-3, 1e-7)
    s = summarize(load, ["generate", "compress"], p_z=0.01, mu=0.1)
    e = s["estimators"]["C_J_at_phi_energy"]
    want = 5.0 + 10 * np.sqrt(0.45 * 0.010)
    assert s["estimators"]["phi_J_energy"]["value"] == pytest.approx(0.650, abs=2e-5)
    assert e["value"] == pytest.approx(want, abs=0.01) and e["err"] < 0.02
    assert s["C_J_estimator"] != "C_J_at_phi_energy"
    assert s["C_J"] == pytest.approx(5.0, abs=0.1)  # z* -> p = 0, the jamming point's own


def test_a_failed_uncertainty_is_shown_with_digits_enough_to_exceed_its_limit():
    assert jamming.exceeds(0.3004, 0.3) == "uncertainty 0.3004 exceeds 0.3"
    assert jamming.exceeds(0.59, 0.3) == "uncertainty 0.59 exceeds 0.3"
