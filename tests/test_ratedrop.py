"""lmpflow.post.ratedrop: E_k/E_p after a rate drop, on synthetic series with known answers
and on a real rate drop through LAMMPS."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest

from lmpflow.model import config
from lmpflow.post import ratedrop as rd
from lmpflow.simulate import runner

LEVEL = 3e-10
TAU = 30.0
AMP = 1e3
DT = 1.85          # 500 steps of dt = 0.0037
RATE = 1e-6


def synthetic(n: int = 2000, tau: float = TAU, noise: float = 0.1, seed: int = 1,
              level: float = LEVEL) -> dict[str, np.ndarray]:
    """E_k/E_p = level (1 + AMP exp(-t/tau)) x lognormal noise; E_p constant, E_k,rot = 0.3
    E_k; strain and p linear in time."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    r = level * (1 + AMP * np.exp(-t / tau)) * np.exp(rng.normal(0.0, noise, n))
    ep = np.full(n, 2e5)
    strain = RATE * t
    return {"time": t, "strain": strain, "ek": r * ep, "ek_rot": 0.3 * r * ep, "ep": ep,
            "p": 0.0215 + 0.33 * strain}


def run(s: dict[str, np.ndarray], **kw) -> rd.RateDropEstimate:
    return rd.estimate(s["time"], s["strain"], s["ek"], s["ek_rot"], s["ep"], s["p"], **kw)


def test_exponential_transient_onto_a_known_level() -> None:
    s = synthetic()
    est = run(s)
    assert est.flags == ()
    # the median of lognormal noise about LEVEL is LEVEL: within 3 standard errors of it
    se = 1.2533 * 0.1 / math.sqrt(est.n_settled)
    assert abs(math.log(est.ek_ep / LEVEL)) < 3 * se + 1e-3
    assert abs(math.log(est.ekrot_ep / (0.3 * LEVEL))) < 3 * se + 1e-3
    # 16-84 %: exp(-+0.1) about the level
    assert est.ek_ep_q16 / LEVEL == pytest.approx(math.exp(-0.1), rel=0.02)
    assert est.ek_ep_q84 / LEVEL == pytest.approx(math.exp(0.1), rel=0.02)
    assert est.tau == pytest.approx(TAU, rel=0.1)
    # forgotten where the excess AMP exp(-t/tau) reaches the tolerance 0.2 (within a few tau)
    t_forget = TAU * math.log(AMP / 0.2)
    assert abs(est.forget_time - t_forget) < 2 * TAU
    assert est.forget_strain == pytest.approx(RATE * est.forget_time)
    assert est.sigma == pytest.approx(0.1, rel=0.15)


def test_the_settled_part_starts_later_for_a_slower_transient() -> None:
    fast, slow = run(synthetic(tau=20.0)), run(synthetic(tau=60.0))
    assert slow.forget_time > 2.5 * fast.forget_time
    assert slow.tau == pytest.approx(60.0, rel=0.1)


def test_a_series_that_never_settles_is_flagged() -> None:
    s = synthetic(tau=5000.0)     # the transient outlasts the series (t_end = 3700)
    est = run(s)
    assert "never_settled" in est.flags
    assert not est.ok
    # its value is the late level: the median of the last third, a bound, not a settled value
    r = s["ek"] / s["ep"]
    assert est.ek_ep == pytest.approx(float(np.median(r[-round(len(r) / 3):])), rel=1e-12)


def test_a_slow_drift_through_the_tail_is_flagged() -> None:
    s = synthetic()
    s["ek"] = s["ek"] * np.exp(s["time"] / s["time"][-1] * 1.5)   # x 4.5 across the series
    assert "never_settled" in run(s).flags


def test_an_event_in_the_settled_part_is_flagged() -> None:
    s = synthetic(noise=0.05)
    k = 1500
    s["ek"][k:k + 40] *= 1 + 200 * np.exp(-np.arange(40) / 6.0)
    est = run(s)
    assert "event" in est.flags
    assert "event" not in run(synthetic(noise=0.05)).flags


def test_short_settled_part_and_the_pressure_window() -> None:
    s = synthetic()
    est = run(s, p_at=float(s["p"][-5]), half_width=float(3 * (s["p"][1] - s["p"][0])))
    assert "short" in est.flags and est.n_settled < 20
    hw = 0.0002
    est = run(s, p_at=0.0225, half_width=hw)
    keep = (np.arange(len(s["p"])) >= est.forget_index) & (np.abs(s["p"] - 0.0225) <= hw)
    assert est.n_settled == keep.sum()
    assert est.ek_ep == pytest.approx(float(np.median((s["ek"] / s["ep"])[keep])), rel=1e-12)
    assert "no_window" in run(s, p_at=0.1, half_width=hw).flags


@pytest.mark.parametrize("kw, key", [({"tail": 0.0}, "ratedrop.tail"),
                                     ({"tol": -1.0}, "ratedrop.tol"),
                                     ({"window": 0}, "ratedrop.window"),
                                     ({"min_settled": 2}, "ratedrop.min_settled"),
                                     ({"p_at": 0.02}, "ratedrop.p_at")])
def test_bad_parameters_name_the_key(kw: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key):
        run(synthetic(n=100), **kw)


def test_bad_series_are_refused() -> None:
    s = synthetic(n=100)
    with pytest.raises(ValueError, match="one length"):
        rd.estimate(s["time"], s["strain"], s["ek"][:-1], s["ek_rot"], s["ep"], s["p"])
    with pytest.raises(ValueError, match="at least 6"):
        rd.estimate(s["time"][:5], s["strain"][:5], s["ek"][:5], s["ek_rot"][:5],
                    s["ep"][:5], s["p"][:5])
    with pytest.raises(ValueError, match="increase"):
        rd.estimate(s["time"][::-1], s["strain"], s["ek"], s["ek_rot"], s["ep"], s["p"])


def test_a_real_rate_drop_through_lammps(tmp_path) -> None:
    """N = 200, mu = 1: the default scene's preparation loaded at 1e-4 to p_z, then on at
    1e-6 (a rate drop at the p_z point) for ~1100 time units; the estimate is the median of
    the settled part read independently from the HDF5 file."""
    raw = config.load("default", {"particles.n": 200, "material.mu": 1.0,
                                  "output.contacts_every": 0}).to_dict()
    stages = [s for s in raw["stages"] if s["name"] in ("generate", "gas", "relax", "load")]
    load = stages[-1]
    stages.append({**load, "name": "drop", "strain_rate": RATE, "until_p": 0.0224})
    raw["stages"] = stages
    out = tmp_path / "run"
    runner.run(config.from_dict(raw), out, progress=False)
    with h5py.File(out / "observables.h5", "r") as f:
        g = f["series"]
        names = json.loads(f.attrs["stage_names"])
        sel = np.asarray(g["stage"][:]) == names.index("drop")
        col = {k: np.asarray(g[k][:], dtype=float)[sel] for k in
               ("time", "strain_v", "ek_trans", "ek_rot", "ep_normal", "ep_tangential", "p")}
    ep = col["ep_normal"] + col["ep_tangential"]
    est = rd.estimate(col["time"], col["strain_v"], col["ek_trans"], col["ek_rot"], ep,
                      col["p"])
    assert math.isfinite(est.tau) and est.tau > 0
    assert est.flags == ()
    # the drop is 100x in rate: E_k/E_p falls by orders of magnitude before it settles
    r = col["ek_trans"] / ep
    assert r[0] > 30 * est.ek_ep
    late = slice(est.forget_index, None)
    assert est.ek_ep == pytest.approx(float(np.median(r[late])), rel=1e-12)
    assert est.ekrot_ep == pytest.approx(float(np.median((col["ek_rot"] / ep)[late])),
                                         rel=1e-12)
    # and the last half (surely settled) has the same level within the samples' spread
    half = r[len(r) // 2:]
    assert est.ek_ep_q16 <= float(np.median(half)) <= est.ek_ep_q84
    assert 0 < est.forget_time < col["time"][-1] - col["time"][0]


def test_forgetting_counts_from_the_first_sample_and_missing_rotation_is_flagged() -> None:
    """The same series with its first 50 samples of E_k missing: the forgetting time is
    measured from the series' first sample (t[forget_index] - t[0]), as for the whole
    series; E_k,rot missing in the settled part is flagged, not reported as a value."""
    s = synthetic()
    whole = run(s)
    s["ek"][:50] = np.nan
    cut = run(s)
    assert cut.forget_index == whole.forget_index
    assert cut.forget_time == pytest.approx(s["time"][cut.forget_index] - s["time"][0])
    assert cut.forget_time == pytest.approx(whole.forget_time)
    s = synthetic()
    s["ek_rot"][-10:] = np.nan
    est = run(s)
    assert "no_rot" in est.flags and math.isnan(est.ekrot_ep)
    assert "no_rot" not in run(synthetic()).flags
