"""The claims table (lmpflow/post/claims.py): each verdict on synthetic studies with a known
answer, both ways, and "not resolved" on too few data; the CLI on a folder of real files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from scipy.stats import binomtest

from lmpflow.cli import main
from lmpflow.post import claims as cl

MUS4 = (0.0, 1e-4, 0.1, 1.0)


# ------------------------------------------------------------------ helpers


def estimates(phi_j=(0.662, 0.661, 0.631, 0.601), phi_z=(0.706, 0.706, 0.676, 0.657),
              c_j=(5.92, 5.93, 5.11, 4.05), err_phi=0.0015, err_c=0.06) -> pd.DataFrame:
    """A chapter_estimates table: one row per mu, values with errors (the table estimators
    phi_J_unload, phi_z and C_J_p0 only)."""
    return pd.DataFrame({"mu": MUS4, "phi_J_unload": phi_j, "phi_J_unload_err": err_phi,
                         "phi_z": phi_z, "phi_z_err": err_phi, "C_J_p0": c_j,
                         "C_J_p0_err": err_c})


def windows(spec: dict, method: str = "full", n: int = 1000, cpu: float = 10.0,
            fast_factor: float = float("nan"), check_ok: bool = True) -> pd.DataFrame:
    """front_windows rows: spec maps (mu, rate) -> list of (n_events, baseline) per seed."""
    rows = []
    for (mu, rate), seeds in spec.items():
        for seed, (ne, base) in enumerate(seeds, start=1):
            rows.append({"mu": mu, "seed": seed, "n": n, "rate": rate, "method": method,
                         "fast_factor": fast_factor, "n_events": ne,
                         "baseline_median": base, "baseline_q16": base / 2,
                         "baseline_q84": base * 2, "steps": 1000, "cpu_s": cpu,
                         "check_ok": check_ok, "flags": ""})
    return pd.DataFrame(rows)


def events(rows: list[dict], n: int = 1000, method: str = "full") -> pd.DataFrame:
    """front_events rows with defaults for the columns a test does not set."""
    base = {"n": n, "method": method, "fast_factor": float("nan"), "p_onset": 0.024,
            "peak_over_baseline": 100.0, "decay_rate": 0.02, "undershoot": False,
            "undershoot_depth": 0.0, "undershoot_duration": 0.0, "gained": 20, "lost": 100,
            "at_target": True}
    return pd.DataFrame([{**base, "event": i, **r} for i, r in enumerate(rows)])


def windows_of(ev: pd.DataFrame, cpu: float = 10.0) -> pd.DataFrame:
    """One usable full window per (mu, seed, n, rate) of ``ev``, its event count."""
    g = ev.groupby(["mu", "seed", "n", "rate"]).size().reset_index(name="n_events")
    return g.assign(method="full", fast_factor=float("nan"), baseline_median=1e-10,
                    cpu_s=cpu, check_ok=True)


# ------------------------------------------------------------------- tests


def test_sign_and_trend_rules():
    assert cl.sign_at(1.0, 0.4) == 1 and cl.sign_at(-1.0, 0.4) == -1
    assert cl.sign_at(0.7, 0.4) == 0 and cl.sign_at(math.nan, 0.1) == 0
    assert cl.ordered_trend([3, 2, 1], [0.1] * 3, -1)[0] == cl.HOLDS
    assert cl.ordered_trend([1, 2, 3], [0.1] * 3, -1)[0] == cl.CONTRADICTED
    # end to end falling, one step rising at 2 sigma: contradicted
    assert cl.ordered_trend([3, 3.5, 1], [0.1] * 3, -1)[0] == cl.CONTRADICTED
    assert cl.ordered_trend([3, 2.9, 2.85], [0.1] * 3, -1)[0] == cl.NOT_RESOLVED
    assert cl.ordered_trend([3], [0.1], -1)[0] == cl.NOT_RESOLVED


def test_count_ratio_interval_matches_the_binomial_interval():
    # independently: the exact binomial interval of t1 | T, mapped to the ratio of rates
    for t1, k1, t2, k2 in ((7, 3, 2, 3), (0, 2, 5, 4), (12, 5, 12, 5), (4, 1, 0, 2)):
        r, lo, hi = cl.count_ratio_ci(t1, k1, t2, k2)
        ci = binomtest(t1, t1 + t2).proportion_ci(confidence_level=0.95, method="exact")

        def rho(p, k1=k1, k2=k2):
            return math.inf if p >= 1 else p * k2 / ((1 - p) * k1)

        assert lo == pytest.approx(rho(ci.low), rel=1e-9, abs=1e-12)
        assert hi == pytest.approx(rho(ci.high), rel=1e-9) or hi == rho(ci.high) == math.inf
        assert lo <= r <= hi
    r, lo, hi = cl.count_ratio_ci(12, 5, 12, 5)
    assert r == 1 and lo * hi == pytest.approx(1.0)  # symmetric in log about 1
    assert cl.count_ratio_ci(0, 3, 0, 3) is None
    with pytest.raises(ValueError, match="windows k1 = 0"):
        cl.count_ratio_ci(1, 0, 1, 1)


def test_counts_decidable_knows_when_no_outcome_could_decide():
    assert not cl.counts_decidable(2, 1, 1)  # 2 events: even 2 to 0 leaves 1 inside
    assert cl.counts_decidable(10, 3, 3)  # 10 to 0 excludes a ratio of 1
    assert not cl.counts_decidable(0, 3, 3)
    # "the same within a factor 2" needs many events even when they split evenly
    assert cl.counts_decidable(100, 4, 4, equivalence=True)
    r, lo, hi = cl.count_ratio_ci(50, 4, 50, 4)
    assert 0.5 <= lo < 1 < hi <= 2
    r, lo, hi = cl.count_ratio_ci(10, 4, 10, 4)
    assert lo < 0.5  # 20 events split evenly: not yet "the same"


def test_share_se_is_the_laplace_binomial_error():
    assert cl.share_se(5, 10) == pytest.approx(math.sqrt(0.25 / 12))
    assert cl.share_se(0, 8) == pytest.approx(math.sqrt(0.1 * 0.9 / 10)) and \
        cl.share_se(8, 8) == pytest.approx(cl.share_se(0, 8))


def test_slope_recovers_a_known_slope_with_group_intercepts():
    rng = np.random.default_rng(3)
    x = np.tile(np.arange(5.0), 3)
    g = np.repeat([0, 1, 2], 5)
    y = 10.0 * g - 0.7 * x + rng.normal(0, 0.01, x.size)
    b, se, dof = cl.slope(x, y, g)
    assert b == pytest.approx(-0.7, abs=4 * se) and se < 0.01 and dof == 15 - 3 - 1
    assert cl.slope(np.ones(4), np.arange(4.0)) is None  # one distinct x: no fit
    assert cl.slope([0.0, 1.0], [0.0, 1.0]) is None  # no residual degree of freedom


def test_c1_overlap_both_ways_and_without_power():
    assert cl.c1_overlap(estimates()).verdict == cl.HOLDS
    far = estimates(phi_j=(0.672, 0.661, 0.631, 0.601))  # mu = 0 jams 0.011 denser
    c = cl.c1_overlap(far)
    assert c.verdict == cl.CONTRADICTED and "phi_J" in c.reason and c.value > 2
    wide = estimates(err_phi=0.02)  # 2 sigma_d = 0.057 > half the mu = 0.1 effect (0.015)
    c = cl.c1_overlap(wide)
    assert c.verdict == cl.NOT_RESOLVED and "half the mu = 0.1 effect" in c.reason


def test_c1_looser_and_coordination_both_ways():
    assert cl.c1_looser(estimates()).verdict == cl.HOLDS
    assert cl.c1_looser(estimates(phi_j=(0.60, 0.60, 0.63, 0.66))).verdict == cl.CONTRADICTED
    flat = estimates(phi_j=(0.66, 0.66, 0.6605, 0.6601))
    assert cl.c1_looser(flat).verdict == cl.NOT_RESOLVED
    c = cl.c1_coordination(estimates())
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(4.05)
    assert cl.c1_coordination(estimates(c_j=(5.9, 5.9, 5.1, 5.6))).verdict == cl.CONTRADICTED
    far = cl.c1_coordination(estimates(c_j=(5.9, 5.9, 5.1, 4.6)))  # falls, but not to 4
    assert far.verdict == cl.CONTRADICTED and "differs from 4" in far.reason
    vague = cl.c1_coordination(estimates(c_j=(5.9, 5.9, 5.1, 4.1), err_c=0.45))
    assert vague.verdict == cl.NOT_RESOLVED


def test_c1_prefers_the_table_estimator_where_every_mu_has_it():
    est = estimates().assign(C_J_p0_unload_low=[5.9, 5.9, 5.1, np.nan],
                             C_J_p0_unload_low_err=[0.05, 0.05, 0.05, np.nan])
    c = cl.c1_coordination(est)
    assert "0.0001 -> 0.1 (C_J_p0_unload_low)" in c.detail and "0.1 -> 1 (C_J_p0)" in c.detail


def test_c9_gap_both_ways_and_unresolved():
    est = estimates(phi_j=(0.650, 0.650, 0.620, 0.601), phi_z=(0.706, 0.706, 0.676, 0.657),
                    err_phi=0.0008)
    c = cl.c9_gap(est)
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(0.056, abs=1e-4)
    est = estimates(phi_j=(0.662, 0.661, 0.631, 0.601), err_phi=0.0008)  # gaps 0.044..0.056
    c = cl.c9_gap(est)
    assert c.verdict == cl.CONTRADICTED and "outside" in c.reason
    est = estimates(phi_j=(0.650, 0.650, 0.620, 0.601), err_phi=0.003)
    assert cl.c9_gap(est).verdict == cl.NOT_RESOLVED
    assert cl.c9_gap(est, phi_j="phi_J_energy").reason == "no phi_J_energy column"


def test_usable_windows_prefer_full_and_drop_failed_checks():
    full = windows({(0.1, 1e-7): [(1, 1e-12)]})
    mr = windows({(0.1, 1e-7): [(5, 1e-12)], (0.1, 1e-8): [(2, 1e-13)]}, method="multirate",
                 fast_factor=10.0)
    bad = windows({(1.0, 1e-8): [(3, 1e-13)]}, method="multirate", fast_factor=10.0,
                  check_ok=False)
    w = cl.usable_windows(pd.concat([mr, full, bad]))
    assert len(w) == 2
    assert w[w["rate"] == 1e-7]["method"].item() == "full"
    assert w[w["rate"] == 1e-8]["method"].item() == "multirate"
    ev = events([{"mu": 0.1, "seed": 1, "rate": 1e-7},
                 {"mu": 0.1, "seed": 1, "rate": 1e-7, "method": "multirate",
                  "fast_factor": 10.0}])
    assert len(cl.window_events(pd.concat([mr, full]), ev)) == 1  # not counted twice
    fast_part = events([{"mu": 0.1, "seed": 1, "rate": 1e-8, "method": "multirate",
                         "fast_factor": 10.0, "at_target": False}])
    assert cl.window_events(mr, fast_part).empty  # simulated at the fast rate: not used
    far = windows({(1e-4, 1e-8): [(0, 1e-13)]}, method="multirate", fast_factor=100.0)
    assert cl.usable_windows(far).empty  # past the validated factor, though its check passed


def test_a_full_window_in_two_fronts_counts_once():
    # the 1e-6 front's reference and the 1e-7 front's fast pass: both full windows at 1e-6
    # of the same packing; the reference is taken and its events alone are counted
    ref = windows({(0.1, 1e-6): [(2, 1e-11)]}).assign(target=1e-6)
    fast = windows({(0.1, 1e-6): [(3, 1e-11)]}).assign(target=1e-7)
    mr7 = windows({(0.1, 1e-7): [(2, 1e-13)]}, method="multirate",
                  fast_factor=10.0).assign(target=1e-7)
    ev = events([{"mu": 0.1, "seed": 1, "rate": 1e-6, "target": t}
                 for t in (1e-6, 1e-6, 1e-7, 1e-7, 1e-7)]
                + [{"mu": 0.1, "seed": 1, "rate": 1e-7, "target": 1e-7,
                    "method": "multirate", "fast_factor": 10.0}])
    for order in ([fast, ref, mr7], [ref, fast, mr7]):
        w = cl.usable_windows(pd.concat(order))
        assert len(w) == 2
        assert w[w["rate"] == 1e-6]["target"].item() == 1e-6
        got = cl.counted_windows(pd.concat(order), ev).set_index("rate")["n_events"]
        assert got.to_dict() == {1e-6: 2, 1e-7: 1}
    # only the 1e-7 front's fast pass: it is the 1e-6 window
    got = cl.counted_windows(pd.concat([fast, mr7]), ev).set_index("rate")["n_events"]
    assert got.to_dict() == {1e-6: 3, 1e-7: 1}
    # a partial full window at 1e-7 (a reference still running) is not used: the
    # multi-rate window is
    part = windows({(0.1, 1e-7): [(0, 1e-13)]}).assign(target=1e-7, partial=True)
    w = cl.usable_windows(pd.concat([ref.assign(partial=False), part, mr7]))
    assert w[w["rate"] == 1e-7]["method"].item() == "multirate"
    w = cl.usable_windows(pd.concat([part.assign(partial=False), mr7]))
    assert w[w["rate"] == 1e-7]["method"].item() == "full"


def test_counted_windows_count_only_events_at_the_window_rate():
    w = windows({(0.1, 1e-7): [(5, 1e-12), (4, 1e-12)]}, method="multirate",
                fast_factor=10.0)
    ev = events([{"mu": 0.1, "seed": 1, "rate": 1e-7, "at_target": t}
                 for t in (True, True, False, False, False)], method="multirate")
    ev["fast_factor"] = 10.0
    got = cl.counted_windows(w, ev).set_index("seed")["n_events"]
    assert got.to_dict() == {1: 2, 2: 0}
    assert cl.counted_windows(w, None)["n_events"].tolist() == [5, 4]


def test_c2_baseline_and_events_both_ways():
    spec = {(1e-4, 1e-7): [(8, 1e-10), (9, 1.2e-10), (7, 0.9e-10)],
            (0.1, 1e-7): [(3, 1e-12), (2, 1.1e-12), (4, 0.9e-12)],
            (1.0, 1e-7): [(0, 1e-14), (1, 1.1e-14), (0, 0.9e-14)]}
    w = windows(spec)
    a, b = cl.c2_baseline(w), cl.c2_events(w)
    assert a.verdict == cl.HOLDS and a.value == pytest.approx(-4, abs=0.05)
    assert b.verdict == cl.HOLDS and b.n == 34 and a.cpu_s == 90
    rev = windows({(m, r): [(10 - ne, 1 / base) for ne, base in s] for (m, r), s in
                   spec.items()})
    assert cl.c2_baseline(rev).verdict == cl.CONTRADICTED
    assert cl.c2_events(rev).verdict == cl.CONTRADICTED
    one = windows({(m, r): s[:1] for (m, r), s in spec.items()})  # one seed per mu
    assert cl.c2_baseline(one).verdict == cl.NOT_RESOLVED
    few = windows({(1e-4, 1e-7): [(1, 1e-10), (1, 1e-10)], (1.0, 1e-7): [(0, 1e-14)] * 2})
    c = cl.c2_events(few)
    assert c.verdict == cl.NOT_RESOLVED and "2 events: too few" in c.reason
    # the slowest rate with two mus of two windows is the one used
    slow = pd.concat([w, windows({(0.1, 1e-9): [(1, 1e-16)] * 2,
                                  (1.0, 1e-9): [(5, 1e-15)] * 2})])
    assert cl.c2_baseline(slow).rates == "1e-09"


def test_c3_contact_loss_both_ways_and_too_few():
    lose = [{"mu": 0.1, "seed": s, "rate": 1e-7, "lost": 150, "gained": 25,
             "peak_over_baseline": 10.0 * s} for s in range(1, 9)]
    ev = events(lose)
    c = cl.c3_contact_loss(windows_of(ev), ev)
    assert c.verdict == cl.HOLDS and c.value == 1.0 and "150 lost, 25 gained" in c.detail
    gain = events([{**r, "lost": 5, "gained": 30} for r in lose])
    assert cl.c3_contact_loss(windows_of(gain), gain).verdict == cl.CONTRADICTED
    few = events(lose[:3])
    c = cl.c3_contact_loss(windows_of(few), few)
    assert c.verdict == cl.NOT_RESOLVED and c.reason == "3 events: too few to decide"


def _under(mu, rate, k, n, seed0=1):
    return [{"mu": mu, "seed": seed0 + i, "rate": rate, "undershoot": i < k} for i in range(n)]


def test_c4_undershoots_by_rate_both_ways_and_no_slow_run():
    ev = events(_under(0.1, 1e-8, 7, 8) + _under(0.1, 1e-6, 0, 8))
    c = cl.c4_rate(windows_of(ev), ev)
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(7 / 8)
    ev = events(_under(0.1, 1e-8, 0, 8) + _under(0.1, 1e-6, 7, 8))
    assert cl.c4_rate(windows_of(ev), ev).verdict == cl.CONTRADICTED
    ev = events(_under(0.1, 1e-6, 3, 8))
    c = cl.c4_rate(windows_of(ev), ev)
    assert c.verdict == cl.NOT_RESOLVED and c.reason == "no run at 1e-08 or slower"
    ev = events(_under(0.1, 1e-8, 1, 1) + _under(0.1, 1e-6, 0, 2))
    assert "too few to decide" in cl.c4_rate(windows_of(ev), ev).reason


def test_c4_no_undershoots_at_mu_1_both_ways():
    ev = events(_under(1.0, 1e-8, 0, 8) + _under(0.1, 1e-8, 7, 8))
    assert cl.c4_mu1(windows_of(ev), ev).verdict == cl.HOLDS
    ev = events(_under(1.0, 1e-8, 8, 8) + _under(0.1, 1e-8, 1, 8))
    assert cl.c4_mu1(windows_of(ev), ev).verdict == cl.CONTRADICTED
    ev = events(_under(1.0, 1e-7, 0, 8) + _under(0.1, 1e-8, 7, 8))
    assert cl.c4_mu1(windows_of(ev), ev).verdict == cl.NOT_RESOLVED


def test_c5_count_against_rate_both_ways_per_mu():
    same = windows({(0.1, 1e-6): [(10, 1e-9)] * 4, (0.1, 1e-8): [(10, 1e-13)] * 4})
    differ = windows({(0.1, 1e-6): [(20, 1e-9)] * 4, (0.1, 1e-8): [(3, 1e-13)] * 4})
    assert cl.c5_count(same, 0.1).verdict == cl.HOLDS
    assert cl.c5_count(differ, 0.1).verdict == cl.CONTRADICTED
    lo = differ.assign(mu=1e-4)
    c = cl.c5_count(lo, 1e-4)
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(3 / 20)
    assert cl.c5_count(same.assign(mu=1e-4), 1e-4).verdict == cl.CONTRADICTED
    few = windows({(1.0, 1e-6): [(1, 1e-9)], (1.0, 1e-8): [(1, 1e-13)]})
    c = cl.c5_count(few, 1.0)
    assert c.verdict == cl.NOT_RESOLVED and "2 events: too few" in c.reason
    one_rate = windows({(1.0, 1e-6): [(1, 1e-9)] * 3})
    assert "one rate only" in cl.c5_count(one_rate, 1.0).reason
    # one window at a slower rate does not replace the two-window ends; it is named
    lo1 = pd.concat([lo, windows({(1e-4, 1e-9): [(0, 1e-15)]})])
    c = cl.c5_count(lo1, 1e-4)
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(3 / 20)
    assert "not compared (fewer than two windows): rate 1e-09: 0 in 1" in c.detail
    # with two windows there it is the slow end
    lo2 = pd.concat([lo, windows({(1e-4, 1e-9): [(20, 1e-15)] * 2})])
    assert cl.c5_count(lo2, 1e-4).value == pytest.approx((40 / 2) / (80 / 4))


def _sloped(column, b, rates=(1e-6, 1e-7, 1e-8), mus=(0.1, 1.0), per=4, noise=0.05,
            xcol="rate"):
    """Events with log10(column) = 2 + b log10(x) +- noise (alternating by seed: the
    least-squares slope is b exactly, its standard error set by noise)."""
    rows = []
    for m in mus:
        for r in rates:
            for s in range(per):
                x = r if xcol == "rate" else m
                rows.append({"mu": m, "rate": r, "seed": s + 1,
                             column: 10 ** (2 + b * math.log10(x) + noise * (-1) ** s)})
    return events(rows)


def test_c5_peak_slope_both_ways_and_too_few():
    ev = _sloped("peak_over_baseline", -0.5)
    c = cl.c5_peak(windows_of(ev), ev)
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(-0.5, abs=4 * c.uncertainty)
    ev = _sloped("peak_over_baseline", 0.5)
    assert cl.c5_peak(windows_of(ev), ev).verdict == cl.CONTRADICTED
    ev = _sloped("peak_over_baseline", -0.5, rates=(1e-6,), per=2)
    assert cl.c5_peak(windows_of(ev), ev).verdict == cl.NOT_RESOLVED


def test_c6_decay_same_in_time_or_in_pressure():
    ev = _sloped("decay_rate", 0.0)  # the same in time
    c = cl.c6_decay(windows_of(ev), ev)
    assert c.verdict == cl.HOLDS and abs(c.value) < 4 * c.uncertainty
    ev = _sloped("decay_rate", 1.0)  # the same against pressure: lambda_t ~ rate
    assert cl.c6_decay(windows_of(ev), ev).verdict == cl.CONTRADICTED
    ev = _sloped("decay_rate", 0.5, rates=(1e-6, 1e-7), per=2, noise=1.0)
    assert cl.c6_decay(windows_of(ev), ev).verdict == cl.NOT_RESOLVED


def test_c6_beta_both_ways_and_from_windows():
    ok = pd.DataFrame({"mu": [1e-4, 0.1, 1.0], "beta": [2.05, 1.97, 2.0],
                       "beta_err": [0.05, 0.06, 0.04]})
    c = cl.c6_beta(ok, "t")
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(2.0, abs=0.05)
    assert cl.c6_beta(ok.assign(beta=[1.0, 2.0, 2.0]), "t").verdict == cl.CONTRADICTED
    assert cl.c6_beta(ok.assign(beta=[2.6, 2.0, 2.0]), "t").verdict == cl.CONTRADICTED
    # 2.04 +- 0.014 differs from 2 at 3 sigma, but lies well within the tolerance
    assert cl.c6_beta(ok.assign(beta=2.04, beta_err=0.014), "t").verdict == cl.HOLDS
    assert cl.c6_beta(ok.assign(beta_err=0.6), "t").verdict == cl.NOT_RESOLVED
    assert cl.c6_beta(ok.assign(beta=[2.2, 2.0, 2.0]), "t").verdict == cl.NOT_RESOLVED
    spec = {(m, r): [(1, 1e-4 * m * r**2 * f) for f in (0.9, 1.0, 1.1)]
            for m in (0.1, 1.0) for r in (1e-6, 1e-7, 1e-8)}
    beta = cl.beta_from_windows(windows(spec))
    assert beta["beta"].to_numpy() == pytest.approx([2.0, 2.0], abs=0.05)


def test_c7_kt_both_ways_and_no_data():
    rows = [{"kt_over_kn": kt, "undershoot": u, "rate": 1e-7, "n": 1000}
            for kt, u in [(0.8, True)] * 6 + [(0.5, True)] * 2 + [(0.01, False)] * 8]
    assert cl.c7_kt(pd.DataFrame(rows)).verdict == cl.HOLDS
    flip = pd.DataFrame(rows).assign(undershoot=lambda d: ~d["undershoot"])
    assert cl.c7_kt(flip).verdict == cl.CONTRADICTED
    c = cl.c7_kt(None)
    assert c.verdict == cl.NOT_RESOLVED and c.reason.startswith("no data")


def test_c7_kt_of_one_mu_counts_only_its_events_and_names_its_runs():
    """mu = 0.1 holds while mu = 1 says the opposite: the pooled claim is not the panel's."""
    rows = ([{"mu": 0.1, "kt_over_kn": kt, "undershoot": u}
             for kt, u in [(0.8, True)] * 6 + [(0.01, False)] * 6]
            + [{"mu": 1.0, "kt_over_kn": kt, "undershoot": u}
               for kt, u in [(0.8, False)] * 6 + [(0.01, True)] * 6])
    runs = pd.DataFrame([{"mu": m, "kt_over_kn": kt, "events": 6, "cpu_s": 10.0,
                          "rate": 1e-5, "n": 500} for m in (0.1, 1.0) for kt in (0.01, 0.8)]
                        + [{"mu": 0.1, "kt_over_kn": 0.1, "events": 0, "cpu_s": 10.0,
                            "rate": 1e-5, "n": 500}])
    ev = pd.DataFrame(rows)
    c = cl.c7_kt(ev, mu=0.1, runs=runs)
    assert c.verdict == cl.HOLDS and c.id == "C7 [mu = 0.1]" and c.n == 12
    assert c.value == pytest.approx(1.0) and c.cpu_s == pytest.approx(30.0)
    assert "0.1: 0 in 1 run(s)" in c.detail  # a run without events is named
    assert cl.c7_kt(ev, mu=1.0, runs=runs).verdict == cl.CONTRADICTED
    assert cl.c7_kt(ev, runs=runs).verdict == cl.NOT_RESOLVED  # pooled: half and half
    none = cl.c7_kt(ev.iloc[:0], mu=0.1, runs=runs[runs["events"] == 0])
    assert none.verdict == cl.NOT_RESOLVED and "too few to decide" in none.reason


def test_c7_kt_from_windows_beyond_the_validated_fast_factor_is_measured_not_decided():
    """The same events that hold from 10x multi-rate windows are 'not resolved' from 100x
    ones (the factor the fronts did not validate), with the value and Fisher p kept; the
    tag names the source in the id."""
    rows = [{"mu": 0.1, "kt_over_kn": kt, "undershoot": u, "rate": 1e-8, "n": 1000}
            for kt, u in [(0.8, True)] * 6 + [(0.01, False)] * 6]
    ten = pd.DataFrame(rows).assign(fast_factor=10.0)
    c = cl.c7_kt(ten, mu=0.1, tag="1e-08 multi-rate")
    assert c.verdict == cl.HOLDS and c.id == "C7 [mu = 0.1, 1e-08 multi-rate]"
    hundred = cl.c7_kt(ten.assign(fast_factor=100.0), mu=0.1, tag="1e-08 multi-rate")
    assert hundred.verdict == cl.NOT_RESOLVED and hundred.value == pytest.approx(1.0)
    assert "100x faster, beyond the validated 10x" in hundred.reason
    assert "Fisher p = " in hundred.reason


def test_c8_gamma_t_compares_the_trend_of_its_mu():
    tn = pd.DataFrame({"reading": ["fixed"], "b": [-0.3], "b_err": [0.04], "n_events": [7]})
    tt = pd.DataFrame({"reading": ["fixed"] * 2, "mu": [0.1, 1.0], "b": [-0.05, 0.5],
                       "b_err": [0.01, 0.05], "n_events": [12, 12], "rate": [1e-5] * 2,
                       "n": [500] * 2, "cpu_s": [100.0] * 2})
    c = cl.c8_gamma_t(tt, tn)
    assert c.verdict == cl.HOLDS and c.id == "C8b [mu = 0.1]" and "mu 1: b_t" in c.detail
    assert cl.c8_gamma_t(tt, tn, mu=1.0).verdict == cl.CONTRADICTED


def test_c8_gamma_trends_both_ways_and_too_few():
    t = pd.DataFrame({"reading": ["fixed", "scaled", "few"], "b": [-0.12, 0.3, -1.0],
                      "b_err": [0.04, 0.1, 0.1], "n_events": [7, 7, 3]})
    assert cl.c8_gamma(t, "fixed").verdict == cl.HOLDS
    assert cl.c8_gamma(t, "scaled").verdict == cl.CONTRADICTED
    c = cl.c8_gamma(t, "few")
    assert c.verdict == cl.NOT_RESOLVED and c.reason == "3 events: too few to decide"
    weak = t.assign(b=[-0.05, 0.3, -1.0])
    assert cl.c8_gamma(weak, "fixed").verdict == cl.NOT_RESOLVED
    tn = t.assign(b=-0.3, b_err=0.04)
    tt = t.assign(b=-0.05, b_err=0.01)
    assert cl.c8_gamma_t(tt, tn).verdict == cl.HOLDS  # slows, less than gamma_n
    assert cl.c8_gamma_t(t.assign(b=-0.6, b_err=0.04), tn).verdict == cl.CONTRADICTED
    assert cl.c8_gamma_t(t.assign(b=0.2, b_err=0.04), tn).verdict == cl.CONTRADICTED
    assert cl.c8_gamma_t(t.assign(b=-0.05, b_err=0.1), tn).verdict == cl.NOT_RESOLVED
    assert cl.c8_gamma_t(None, tn).verdict == cl.NOT_RESOLVED


def test_c8_mu_no_effect_both_ways():
    ev = _sloped("decay_rate", 0.0, mus=(1e-4, 0.1, 1.0), xcol="mu", noise=0.02)
    c = cl.c8_mu(windows_of(ev), ev)
    assert c.verdict == cl.HOLDS
    ev = _sloped("decay_rate", 0.2, mus=(1e-4, 0.1, 1.0), xcol="mu", noise=0.02)
    c = cl.c8_mu(windows_of(ev), ev)
    assert c.verdict == cl.CONTRADICTED and c.value == pytest.approx(0.8, abs=0.1)
    ev = _sloped("decay_rate", 0.0, mus=(1e-4, 1.0), xcol="mu", noise=0.5, per=2,
                 rates=(1e-7,))
    assert cl.c8_mu(windows_of(ev), ev).verdict == cl.NOT_RESOLVED


def test_ladder_cost_sums_the_rows_behind_the_estimate():
    means = pd.DataFrame({"n": 1000, "rate": [1e-5, 1e-5, 1e-3, 1e-5],
                          "setting": ["ladder", "slow", "ladder", "other"],
                          "seeds": [3, 2, 3, 3], "cpu_seconds": [100.0, 100.0, 7.0, 9.0],
                          "unload_cpu_seconds": [10.0, 50.0, 1.0, 1.0]})
    proto = cl.LadderProtocol(max_rate=1e-4, slow_setting="slow")
    # ladder at 1e-5: 3 x (100 + 10); slow unloading: 2 x 50; the 1e-3 rung is not fitted
    assert cl.ladder_cost(means, 1000, proto) == (430.0, "1e-05")
    assert cl.ladder_cost(means, 1000, None) == (None, "")
    assert cl.ladder_cost(means, 4096, proto)[0] == 0.0


def test_claim_rejects_an_unknown_verdict():
    with pytest.raises(ValueError, match="verdict = 'maybe'"):
        cl.Claim("C3", cl.STATEMENTS["C3"], "q", 1.0, 0.1, "", 1, "runs", "1e-6", "1000",
                 1.0, "maybe", "r")
    assert cl.Claim("C3", "s", "q", 1.0, 0.1, "", 1, "runs", "", "", 1.0, cl.HOLDS,
                    "r").verdict == cl.HOLDS


# ------------------------------------------------------------------- CLI


def _data_folder(root: Path) -> Path:
    d = root / "bench data"
    (d / "convergence").mkdir(parents=True)
    (d / "multirate").mkdir()
    estimates().to_csv(d / "convergence" / "chapter_estimates.csv", index=False)
    ev = events([{"mu": 0.1, "seed": s, "rate": 1e-7, "lost": 150, "gained": 25}
                 for s in range(1, 9)])
    ev.to_csv(d / "multirate" / "front_events.csv", index=False)
    windows_of(ev).to_csv(d / "multirate" / "front_windows.csv", index=False)
    return d


def test_cli_claims_writes_the_table(tmp_path):
    d = _data_folder(tmp_path)
    md, csv = tmp_path / "out" / "claims.md", tmp_path / "out" / "claims.csv"
    res = CliRunner().invoke(main, ["claims", "--data", str(d), "--out", str(md),
                                    "--csv", str(csv)])
    assert res.exit_code == 0, res.output
    assert "| C1b |" in res.output and "CPU time of this report" in res.output
    assert md.read_text().startswith("## The chapter's claims")
    assert f"--out {md}" in md.read_text()
    table = pd.read_csv(csv).set_index("id")
    assert table.loc["C1b", "verdict"] == cl.HOLDS
    assert table.loc["C3", "verdict"] == cl.HOLDS and table.loc["C3", "n"] == 8
    assert table.loc["C3", "cpu_s"] == 80
    assert table.loc["C8a [fixed]", "reason"].startswith("no data")
    assert table.loc["C1a (N = 4096)", "reason"].startswith("no data")
    assert set(table["verdict"]) <= set(cl.VERDICTS)


def test_cli_claims_on_an_empty_folder_and_a_missing_one(tmp_path):
    res = CliRunner().invoke(main, ["claims", "--data", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "Verdicts: holds 0, contradicted 0, not resolved" in res.output
    assert res.output.count("no data:") == len(cl.evaluate(cl.Data()))
    res = CliRunner().invoke(main, ["claims", "--data", str(tmp_path / "nope")])
    assert res.exit_code == 2 and "does not exist" in res.output


def test_equivalence_is_decided_against_its_margin_not_against_zero():
    """"The same" within a factor 2 (0.301 decades): a small, tightly measured change is
    still the same; a band straddling the margin is not resolved; a band beyond it
    contradicts; no error decides nothing."""
    m = math.log10(2.0)
    assert cl.equivalence(0.1, 0.01, m)[0] == cl.HOLDS  # differs from 0 at 10 se
    assert cl.equivalence(0.3, 0.1, m)[0] == cl.NOT_RESOLVED
    assert cl.equivalence(-0.8, 0.1, m)[0] == cl.CONTRADICTED
    assert cl.equivalence(0.1, 0.0, m)[0] == cl.NOT_RESOLVED
    assert cl.equivalence(math.nan, 0.1, m)[0] == cl.NOT_RESOLVED


def test_c6_and_c8_a_small_but_resolved_effect_is_still_the_same():
    """A decay rate changing by 0.05 decades per decade (0.1 over the two decades of rate,
    a factor 1.26) at tiny noise: it differs from 0 at many se, yet it is the same within
    the factor 2 the claim allows. The old rule (differs from 0: contradicted) fails this."""
    ev = _sloped("decay_rate", 0.05, noise=0.001)
    c = cl.c6_decay(windows_of(ev), ev)
    assert c.verdict == cl.HOLDS and c.value == pytest.approx(0.05, abs=0.01)
    ev = _sloped("decay_rate", 0.02, mus=(1e-4, 0.1, 1.0), xcol="mu", noise=0.001)
    assert cl.c8_mu(windows_of(ev), ev).verdict == cl.HOLDS


def test_c5_a_count_that_differs_but_within_the_factor_is_not_a_contradiction():
    """mu = 0.1: 400 against 300 events in 4 windows each (ratio 0.75, its 95 % interval
    0.64-0.87 excludes 1 but lies inside [1/2, 2]): "independent of the rate" holds within
    the factor, where the old rule said contradicted; 400 against 200 (interval around 1/2)
    is not resolved; at mu = 1e-4 ("depends") both hold."""
    w = windows({(0.1, 1e-6): [(100, 1e-9)] * 4, (0.1, 1e-8): [(75, 1e-13)] * 4})
    assert cl.c5_count(w, 0.1).verdict == cl.HOLDS
    assert cl.c5_count(w.assign(mu=1e-4), 1e-4).verdict == cl.HOLDS
    w = windows({(0.1, 1e-6): [(100, 1e-9)] * 4, (0.1, 1e-8): [(50, 1e-13)] * 4})
    c = cl.c5_count(w, 0.1)
    assert c.verdict == cl.NOT_RESOLVED and "not beyond a factor" in c.reason


def test_no_error_decides_nothing():
    """Zero or missing errors (a failed fit's) never give a verdict: a trend with zero
    errors, an overlap with zero errors, a gamma_n trend with b_err = 0 or NaN."""
    assert cl.sign_at(1.0, 0.0) == 0 and cl.sign_at(1.0, math.nan) == 0
    assert cl.ordered_trend([1, 0.9], [0, 0], -1)[0] == cl.NOT_RESOLVED
    for b, e in ((-0.2, 0.0), (math.nan, math.nan)):
        trend = pd.DataFrame([{"reading": "fixed", "b": b, "b_err": e, "n_events": 9}])
        c = cl.c8_gamma(trend, "fixed")
        assert c.verdict == cl.NOT_RESOLVED and "nothing decided" in c.reason


def test_c4_names_the_slow_windows_it_does_not_use():
    """A 1e-8 window from a 100x fast pass is not used (MAX_FAST_FACTOR), and the reason says
    what it shows instead of "no run at 1e-8"."""
    head = {"seed": 1, "n": 1000, "check_ok": True, "partial": False, "target": 1e-6}
    wins = pd.DataFrame([{**head, "mu": 0.1, "rate": 1e-6, "method": "full",
                          "fast_factor": 1, "n_events": 2},
                         {**head, "target": 1e-8, "mu": 0.1, "rate": 1e-8,
                          "method": "multirate", "fast_factor": 100, "n_events": 2}])
    ev = pd.DataFrame([{**head, "mu": 0.1, "rate": 1e-6, "method": "full", "fast_factor": 1,
                        "event": k, "undershoot": False, "at_target": True} for k in (0, 1)]
                      + [{**head, "target": 1e-8, "mu": 0.1, "rate": 1e-8,
                          "method": "multirate", "fast_factor": 100, "event": k,
                          "undershoot": k == 0, "at_target": True} for k in (0, 1)])
    c = cl.c4_rate(wins, ev)
    assert c.verdict == cl.NOT_RESOLVED
    assert "only multi-rate windows from a pass 100x faster" in c.reason
    assert "1 of 2 of their events with an undershoot" in c.reason


def test_the_committed_claims_table_is_the_one_the_committed_results_give(tmp_path):
    """docs/claims.csv is what `lmpflow claims` makes of the committed CSVs under
    benchmarks/ (`make claims` after every change of them): a stale table fails here."""
    root = Path(__file__).resolve().parents[1]
    csv = tmp_path / "claims.csv"
    res = CliRunner().invoke(main, ["claims", "--data", str(root / "benchmarks"), "--out",
                                    str(tmp_path / "claims.md"), "--csv", str(csv)])
    assert res.exit_code == 0, res.output
    fresh = pd.read_csv(csv)
    committed = pd.read_csv(root / "docs" / "claims.csv")
    pd.testing.assert_frame_equal(fresh, committed, check_exact=False, rtol=1e-9)
