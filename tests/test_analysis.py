"""Analysis algorithms against known answers: contact changes, events, pressure law, dumps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lmpflow.bench.detection import recall_precision, synthetic
from lmpflow.contacts import network
from lmpflow.io.dumps import find_contacts
from lmpflow.post import jamming
from lmpflow.post.transitions import Detector, counted, counts_per_window, detect


# -- contact networks ------------------------------------------------------------------------
def test_gained_and_lost_by_id_pair_whatever_the_listing():
    """(j, i) listings, duplicates from two periodic images or two ranks: one contact."""
    a1, a2 = np.array([1, 2, 3, 7, 5]), np.array([2, 3, 4, 9, 6])
    # B: 1-2 listed as (2, 1) and twice; 3-4 lost; 7-9 lost; 5-6 kept as (6, 5); new 1-8, 4-6
    b1, b2 = np.array([2, 2, 2, 6, 1, 6]), np.array([1, 1, 3, 5, 8, 4])
    ka, kb = network.pair_keys(a1, a2), network.pair_keys(b1, b2)
    gained, lost = network.changes(ka, kb)
    assert sorted(zip(*network.unpack(gained))) == [(1, 8), (4, 6)]
    assert sorted(zip(*network.unpack(lost))) == [(3, 4), (7, 9)]
    gc, lc = network.changed_particles(gained, lost, 9)
    assert gc.tolist() == [1, 0, 0, 1, 0, 1, 0, 1, 0]
    assert lc.tolist() == [0, 0, 1, 1, 0, 0, 1, 0, 1]


def test_random_networks_gain_and_loss_counts():
    rng = np.random.default_rng(4)
    n = 5000
    universe = np.unique(rng.integers(1, n + 1, size=(40000, 2)), axis=0)
    universe = universe[universe[:, 0] != universe[:, 1]]
    universe = np.unique(np.sort(universe, axis=1), axis=0)
    pick_a = rng.random(len(universe)) < 0.5
    pick_b = pick_a.copy()
    flip = rng.random(len(universe)) < 0.05
    pick_b[flip] = ~pick_b[flip]
    a, b = universe[pick_a], universe[pick_b]
    b = b[:, ::-1]  # reversed listing must not matter
    g, lo = network.changes(network.pair_keys(*a.T), network.pair_keys(*b.T))
    assert len(g) == int((flip & ~pick_a).sum())
    assert len(lo) == int((flip & pick_a).sum())


def test_network_series_resets_at_a_new_branch():
    snaps = [{"step": 0, "branch": 0, "id1": np.array([1, 2]), "id2": np.array([2, 3])},
             {"step": 10, "branch": 0, "id1": np.array([1, 3]), "id2": np.array([2, 4])},
             {"step": 5, "branch": 1, "id1": np.array([1]), "id2": np.array([2])}]
    df = network.network_series(snaps, 4, 1)
    assert np.isnan(df["gained"][0]) and np.isnan(df["gained"][2])
    assert (df["gained"][1], df["lost"][1]) == (1, 1)
    assert df["z"].tolist() == [1.0, 1.0, 0.5]


def test_periodic_contacts_across_every_face_and_corner():
    box = np.array([10.0, 12.0, 14.0])
    r = np.array([1.0, 1.0, 0.5, 0.5, 1.5, 0.8])
    x = np.array([[0.2, 6, 7], [9.5, 6, 7],            # across x: distance 0.7, touching
                  [5, 0.1, 0.2], [5, 11.5, 13.6],       # across y and z: touching
                  [0.3, 0.3, 0.3], [9.6, 11.7, 13.5]])  # across the corner: touching
    i, j, delta, dist = find_contacts(x, r, box)
    got = {(int(a), int(b)): d for a, b, d in zip(i, j, delta)}
    assert set(got) == {(0, 1), (2, 3), (4, 5)}
    assert got[(0, 1)] == pytest.approx(2.0 - 0.7)
    assert got[(4, 5)] == pytest.approx(2.3 - math.sqrt(0.7**2 + 0.6**2 + 0.8**2))
    x2 = x + box * 3.0  # positions outside the box (not yet wrapped) give the same contacts
    assert set(zip(*find_contacts(x2, r, box)[:2])) == set(got)


# -- transitions -------------------------------------------------------------------------------
@pytest.mark.parametrize("sigma", [0.02, 0.08, 0.15])
def test_event_recall_and_precision_on_synthetic_signals(sigma):
    """12 synthetic signals of 8 known events each (lmpflow.bench.detection): the default
    detector finds at least 95% of the onsets, and 95% of what it finds are onsets."""
    [(_, recall, precision)] = recall_precision([sigma], seeds=12)
    assert recall >= 0.95 and precision >= 0.95


def test_pure_noise_has_no_events_and_a_flat_baseline():
    rng = np.random.default_rng(1)
    n = 3000
    base = 1e-8 * np.linspace(1, 2, n)
    r = base * 10 ** (0.1 * rng.standard_normal(n))
    tr = detect(r, np.arange(n), np.linspace(0, 1, n))
    assert tr.n_events == 0
    assert tr.sigma == pytest.approx(0.1, rel=0.15)
    np.testing.assert_allclose(np.log10(tr.baseline[100:-100] / base[100:-100]), 0, atol=0.05)


def test_event_peak_decay_and_undershoot_are_measured():
    t, p, r, base, truth = synthetic(7, sigma=0.02, undershoot=True)
    tr = detect(r, t, p)
    ev = tr.events[~tr.events["initial"].astype(bool)].reset_index(drop=True)
    assert len(ev) == len(truth)
    for (_, e), (_, true) in zip(ev.iterrows(), truth.iterrows()):
        assert e["peak_ratio"] == pytest.approx(1 + true["amp"], rel=0.25)
        assert e["decay_rate_t"] == pytest.approx(true["lam"], rel=0.15)
        assert e["decay_rate_p"] == pytest.approx(true["lam"] * (t[1] / (p[1] - p[0])),
                                                  rel=0.15)
        assert bool(e["undershoot"]) == (true["depth"] > 0)
        if true["depth"]:
            assert e["undershoot_depth"] == pytest.approx(true["depth"], abs=0.1)
            assert e["undershoot_duration"] > 40
    np.testing.assert_allclose(np.log10(tr.baseline / base)[50:-50], 0, atol=0.05)
    counts = counts_per_window(tr.events, np.linspace(0.022, 0.026, 5))
    assert counts.sum() == len(truth)


def test_a_noise_crossing_at_the_start_of_an_undershoot_cuts_it_unless_the_return_holds():
    """Recorded at N = 1000, mu = 1e-4, 1e-7 (``tests/data/undershoot_split.npz``: time, p,
    E_k/E_p of one event's multi-rate segment and of the full window over the same strain;
    ``benchmarks/multirate/undershoot_miss.md``). The segment's smoothed residual touches 0
    for one sample as the decay ends, so with ``return_hold = 1`` its 0.54-deep undershoot
    is cut before its deep part and not counted; with the return held for 5 samples it is,
    at the full window's depth (0.535) within 0.02. The full window has it either way."""
    data = np.load(Path(__file__).parent / "data" / "undershoot_split.npz")

    def event(series: str, hold: int):
        t, p, r = data[series].T
        ev = counted(detect(r, t, p, Detector(return_hold=hold)).events)
        assert len(ev) == 1 and ev["p_onset"].iloc[0] == pytest.approx(0.024636, abs=2e-6)
        return ev.iloc[0]

    assert not bool(event("seg", 1)["undershoot"])
    held = event("seg", 5)
    assert bool(held["undershoot"])
    for hold in (1, 5):
        full = event("full", hold)
        assert bool(full["undershoot"])
        assert held["undershoot_depth"] == pytest.approx(full["undershoot_depth"], abs=0.02)


def test_transient_at_the_start_is_not_an_event():
    n = 500
    t = np.arange(n, dtype=float)
    r = 1e-9 * (1 + 1e4 * np.exp(-0.05 * t))
    tr = detect(r, t, np.linspace(0, 1, n))
    assert tr.n_events == 0 and bool(tr.events["initial"].iloc[0])


@pytest.mark.parametrize("kw", [{"factor": 1.0}, {"end_factor": 20.0}, {"window": 0},
                                {"return_hold": 0}])
def test_detector_refuses_bad_parameters(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        Detector(**kw)


# -- jamming and the pressure law --------------------------------------------------------------
def _pressure_curve(phi_j=0.64, lam=0.12, gamma_p=0.8, c_j=4.6, noise=0.0, seed=0):
    phi = np.linspace(phi_j - 0.02, 0.82, 3000)
    x = np.log(phi / phi_j)
    c = np.where(x > 0, c_j + 8.0 * np.sqrt(np.clip(phi - phi_j, 0, None)), 1.0)
    p = np.where(x > 0, lam * phi * c / phi_j * x * (1 - gamma_p * x), 0.0)
    p = p * (1 + noise * np.random.default_rng(seed).standard_normal(len(p)))
    return phi, c, p


def test_pressure_law_fit_recovers_lambda_and_gamma_p():
    phi, c, p = _pressure_curve(noise=0.01)
    law = jamming.fit_pressure_law(phi, c, p, 0.64)
    assert law.lam == pytest.approx(0.12, rel=0.01)
    assert law.gamma_p == pytest.approx(0.8, rel=0.03)
    assert abs(law.lam - 0.12) < 4 * law.lam_err and abs(law.gamma_p - 0.8) < 4 * law.gamma_p_err
    assert law.r2 > 0.99
    np.testing.assert_allclose(law.predict(phi[phi > 0.64], c[phi > 0.64], 0.64),
                               p[phi > 0.64] / (1 + 0), rtol=0.05)


def test_extrapolated_jamming_fraction_and_c_j():
    phi, c, p = _pressure_curve()
    phi0 = jamming.phi_j_from_pressure(phi, p).value
    assert phi0 == pytest.approx(0.64, abs=1e-3)
    assert jamming.coordination_at(phi, c, 0.65) == pytest.approx(4.6 + 8 * 0.1, abs=0.01)


def test_decay_trend_recovers_a_power_law():
    """ln lambda = a + b ln x with scatter: b within its bootstrap error, sign certain."""
    from lmpflow.post.transitions import decay_trend

    rng = np.random.default_rng(3)
    x = np.repeat([100.0, 300.0, 1000.0, 3000.0, 10000.0], 6)
    lam = 0.02 * (x / 1000) ** 0.7 * np.exp(rng.normal(0, 0.2, x.size))
    t = decay_trend(x, lam)
    assert abs(t["b"] - 0.7) < 3 * t["b_err"] and t["b_err"] < 0.1
    assert t["p_other_sign"] == 0.0 and t["n_events"] == 30
    flat = decay_trend(x, 0.02 * np.exp(rng.normal(0, 0.2, x.size)))
    assert abs(flat["b"]) < 3 * flat["b_err"]
    assert np.isnan(decay_trend([1.0, 1.0], [0.1, 0.2])["b"])
