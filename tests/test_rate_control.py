"""The adaptive rate and the decompress stage, through the real LAMMPS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmpflow.deck import render as deck
from lmpflow.io import store
from lmpflow.model import config, physics
from lmpflow.post import jamming
from lmpflow.simulate import runner
from lmpflow.simulate.inputs import resolve

ADAPT = {"max_inertial": 1e-3, "max_rate": 1e-2}


def _scene(stages, n=100, **sections):
    raw = {"name": "t", "particles": {"n": n, "seed": 3}, "stages": stages}
    raw.update(sections)
    return config.from_dict(raw)


def _jammed_then(stages, **output):
    return _scene([{"type": "generate", "phi": 0.1, "velocity": 0.01},
                   {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.55},
                   {"type": "compress", "name": "load", "strain_rate": 1e-4, "until_p": 5e-3,
                    **ADAPT}, *stages],
                  output={"sample_every": 200, "checkpoint_every": 0, **output})


def test_adaptive_rate_bounds():
    """I_v of the chosen rate is at most I_max, within one grid step (2^(1/4)) of it."""
    d, rho, kn = 2.0, 2000.0, 1e5
    for p in (1e-5, 1e-4, 1e-3, 1e-2):
        r = physics.adaptive_rate(1e-3, d, rho, p, kn, 1e-6, 1.0)
        i_v = physics.inertial_number(r, d, rho, p, kn)
        assert 1e-3 / 2 ** 0.25 < i_v <= 1e-3 * (1 + 1e-9)
        assert math.log2(r / 1e-6) * 4 == pytest.approx(round(math.log2(r / 1e-6) * 4))
    assert physics.adaptive_rate(1e-3, d, rho, 0.0, kn, 1e-6, 1.0) == 1e-6
    assert physics.adaptive_rate(1e-3, d, rho, 1e-12, kn, 1e-6, 1.0) == 1e-6
    assert physics.adaptive_rate(1e-3, d, rho, 1.0, kn, 1e-6, 1e-4) == 1e-4


def test_adaptive_needs_both_keys_and_a_faster_max():
    base = [{"type": "generate", "phi": 0.1}]
    with pytest.raises(config.ConfigError, match="max_inertial and max_rate"):
        _scene(base + [{"type": "compress", "name": "c", "strain_rate": 1e-4,
                        "until_phi": 0.2, "max_inertial": 1e-3}])
    with pytest.raises(config.ConfigError, match="max_rate = 1e-05: allowed range is above"):
        _scene(base + [{"type": "compress", "name": "c", "strain_rate": 1e-4,
                        "until_phi": 0.2, "max_inertial": 1e-3, "max_rate": 1e-5}])


def test_adaptive_rate_changes_between_chunks_and_phi_is_its_integral(tmp_path):
    """Through jamming the rate follows the pressure (one rate per chunk, chosen from the
    previous sample); phi is the exact integral of the piecewise rate, across a cadence
    checkpoint too; and a target phi is met exactly."""
    s = _jammed_then([{"type": "compress", "name": "more", "strain_rate": 1e-4,
                       "until_phi": 0.68, **ADAPT}], checkpoint_every=3000)
    runner.run(s, tmp_path / "r", progress=False)
    df = store.read_series(tmp_path / "r")
    for name in ("load", "more"):
        g = df[df["stage"] == [st.name for st in s.stages].index(name)]
        rate, phi, t = (g[k].to_numpy() for k in ("strain_rate", "phi", "time"))
        assert len(set(rate)) >= 3  # the rate did change
        assert rate.min() >= 1e-4 and rate.max() <= 1e-2
        # each chunk's rate is the one the previous sample's pressure asks for
        expect = [physics.adaptive_rate(1e-3, 2.0, 2000.0, p, 1e5, 1e-4, 1e-2)
                  for p in g["p"].to_numpy()[:-1]]
        np.testing.assert_array_equal(rate[1:], expect)
        # phi_k = phi_(k-1) exp(rate_k (t_k - t_(k-1))): the integral of the rate
        np.testing.assert_allclose(np.log(phi[1:] / phi[:-1]), rate[1:] * np.diff(t),
                                   rtol=1e-9, atol=1e-15)
    assert df["phi"].iloc[-1] == pytest.approx(0.68, abs=0.68 * 1e-2 * 0.0037)


def test_decompress_unjams_and_gives_phi_j(tmp_path):
    """Decompressing a jammed packing lowers phi at the (negative) rate until p falls to the
    target; the p -> 0 extrapolation on unloading and the p = 0 crossing agree."""
    s = _jammed_then([{"type": "decompress", "name": "unload", "strain_rate": 1e-5,
                       "until_p": 1e-7, **ADAPT}])
    text = deck.render_deck(s, resolve(s)).text
    # expansion (plugin: the in-LAMMPS fix; pair granular: fix deform with a positive trate)
    assert ("lmpflow/adapt 200 expand rate 1e-05 0.01" in text
            if "plugin load" in text else "x trate 3.3333333333333337e-06" in text)
    runner.run(s, tmp_path / "r", progress=False)
    df = store.read_series(tmp_path / "r")
    un = df[df["stage"] == 3]
    assert (np.diff(un["phi"]) < 0).all() and (un["strain_rate"] < 0).all()
    assert un["p"].iloc[0] > 1e-3 and un["p"].iloc[-1] <= 1e-7
    np.testing.assert_allclose(np.log(un["phi"].to_numpy()[1:] / un["phi"].to_numpy()[:-1]),
                               un["strain_rate"].to_numpy()[1:] * np.diff(un["time"]),
                               rtol=1e-9)
    cross = jamming.unloading_crossing(un["phi"], un["p"], p_floor=1e-6)
    fit = jamming.phi_j_from_pressure(un["phi"], un["p"], min_points=5)
    assert cross.value is not None and fit.value is not None, (cross.flag, fit.flag)
    assert un["phi"].iloc[-1] < cross.value < un["phi"].iloc[0]
    assert abs(fit.value - cross.value) < 3e-3


def test_adaptive_stage_stops_at_its_phi_cap(tmp_path):
    """An until_p that is never reached: the adaptive compression still stops at max_phi
    (its step budget is counted at the minimum rate and would overshoot the cap)."""
    s = _jammed_then([{"type": "compress", "name": "more", "strain_rate": 1e-4,
                       "until_p": 0.9, "max_phi": 0.67, **ADAPT}])
    runner.run(s, tmp_path / "r", progress=False)
    df = store.read_series(tmp_path / "r")
    more = df[df["stage"] == 3]
    assert more["phi"].iloc[-1] == pytest.approx(0.67, abs=0.67 * 1e-2 * 0.0037)
    assert more["phi"].max() <= 0.67 * (1 + 1e-2 * 0.0037)


def test_a_tighter_bound_near_jamming(tmp_path):
    """With slow_below_p the unloading's rate keeps I_v <= max_inertial above that pressure
    and I_v <= slow_max_inertial below it (each chunk's rate from the previous sample's p),
    and phi is still the exact integral of the rate."""
    slow = {"slow_below_p": 1e-3, "slow_max_inertial": 1e-4}
    s = _jammed_then([{"type": "decompress", "name": "unload", "strain_rate": 1e-6,
                       "until_p": 1e-6, **ADAPT, **slow}])
    runner.run(s, tmp_path / "r", progress=False)
    un = store.read_series(tmp_path / "r")
    un = un[un["stage"] == 3]
    p, rate = un["p"].to_numpy(), -un["strain_rate"].to_numpy()
    bound = np.where(p[:-1] < 1e-3, 1e-4, 1e-3)
    expect = [physics.adaptive_rate(b, 2.0, 2000.0, q, 1e5, 1e-6, 1e-2)
              for b, q in zip(bound, p[:-1])]
    np.testing.assert_array_equal(rate[1:], expect)
    assert (p[:-1] >= 1e-3).sum() >= 3 and (p[:-1] < 1e-3).sum() >= 3  # both bounds ran
    i_v = [physics.inertial_number(r, 2.0, 2000.0, q, 1e5) for r, q in zip(rate[1:], p[:-1])]
    above_floor = [i for i, q, r in zip(i_v, p[:-1], rate[1:]) if q < 1e-3 and r > 1e-6]
    assert len(above_floor) >= 3 and max(above_floor) <= 1e-4 * (1 + 1e-9)
    np.testing.assert_allclose(np.log(un["phi"].to_numpy()[1:] / un["phi"].to_numpy()[:-1]),
                               -rate[1:] * np.diff(un["time"]), rtol=1e-9, atol=1e-14)


def test_the_tighter_bound_needs_its_pair_and_an_adaptive_rate():
    base = [{"type": "generate", "phi": 0.1}]
    stage = {"type": "decompress", "name": "u", "strain_rate": 1e-6, "until_p": 1e-6}
    with pytest.raises(config.ConfigError, match="slow_below_p and slow_max_inertial"):
        _scene(base + [{**stage, **ADAPT, "slow_below_p": 1e-3}])
    with pytest.raises(config.ConfigError, match="needs an adaptive rate"):
        _scene(base + [{**stage, "slow_below_p": 1e-3, "slow_max_inertial": 1e-4}])
    with pytest.raises(config.ConfigError, match="slow_max_inertial = 0.01: allowed range is "
                       "at most max_inertial = 0.001"):
        _scene(base + [{**stage, **ADAPT, "slow_below_p": 1e-3, "slow_max_inertial": 1e-2}])
    with pytest.raises(config.ConfigError, match="slow_below_p = 1e-07: allowed range is "
                       "above until_p = 1e-06"):
        _scene(base + [{**stage, **ADAPT, "slow_below_p": 1e-7, "slow_max_inertial": 1e-4}])
    same = _scene(base + [{**stage, **ADAPT, "slow_below_p": 1e-3, "slow_max_inertial": 1e-3}])
    assert same.stage("u").slow_max_inertial == same.stage("u").max_inertial  # no slower part
