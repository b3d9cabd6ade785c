"""Whole protocols through the real LAMMPS: compression law, affine kinetic energy, jamming."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmpflow.io import store
from lmpflow.model import config, generate
from lmpflow.simulate import runner


def _scene(stages, n=100, **sections):
    raw = {"name": "t", "particles": {"n": n, "seed": 3}, "stages": stages}
    raw.update(sections)
    return config.from_dict(raw)


def test_compression_is_exponential_across_chunks_and_checkpoints(tmp_path):
    """phi(t) = phi0 exp(rate t) exactly, though the run is chunked and checkpointed mid-stage
    (write_restart re-inits fix deform; the driver must start a new segment after it)."""
    rate = 1e-2
    s = _scene([{"type": "generate", "phi": 0.02, "velocity": 0.0},
                {"type": "compress", "name": "c", "strain_rate": rate, "until_phi": 0.03}],
               output={"sample_every": 100, "checkpoint_every": 300})
    runner.run(s, tmp_path / "r", progress=False)
    df = store.read_series(tmp_path / "r")
    expected = 0.02 * np.exp(rate * df["time"].to_numpy())
    np.testing.assert_allclose(df["phi"], expected, rtol=1e-9)
    np.testing.assert_allclose(df["strain_v"], rate * df["time"], rtol=1e-9)
    assert df["phi"].iloc[-1] == pytest.approx(0.03, rel=rate * 0.0037)
    # a gas at rest compressed affinely has no non-affine kinetic energy at all (until
    # the affine motion itself brings a first pair into contact)
    free = np.cumsum(df["n_contacts"].to_numpy()) == 0
    assert free.sum() >= 5
    assert (df["ek_trans"][free] == 0).all()
    assert (df["ek_trans"][~free].iloc[1:] > 0).all()  # contacts do show up as non-affine KE


def test_known_peculiar_velocity_reports_half_m_v2(tmp_path):
    """With no damping and no contacts, ek_trans stays sum 1/2 m v^2 of the initial gas."""
    s = _scene([{"type": "generate", "phi": 0.005, "velocity": 0.01},
                {"type": "compress", "name": "c", "strain_rate": 1e-3, "until_phi": 0.00502}],
               material={"gammab_over_gamman": 0.0, "gammabr_over_gamman": 0.0},
               output={"sample_every": 200})
    runner.run(s, tmp_path / "r", progress=False)
    gas = generate.gas(s.particles, s.stages[0])
    m = 4 / 3 * np.pi * gas.radius**3 * s.material.density
    expected = 0.5 * np.sum(m[:, None] * gas.v**2)
    df = store.read_series(tmp_path / "r")
    assert df["n_contacts"].max() == 0
    np.testing.assert_allclose(df["ek_trans"], expected, rtol=1e-10)


def _jam(tmp_path, mu):
    s = _scene([{"type": "generate", "phi": 0.1, "velocity": 0.01},
                {"type": "compress", "name": "gas", "strain_rate": 1e-2, "until_phi": 0.45},
                {"type": "compress", "name": "mid", "strain_rate": 1e-3, "until_phi": 0.52},
                {"type": "relax", "name": "rest", "max_steps": 30000, "until_p": 1e-7},
                {"type": "compress", "name": "load", "strain_rate": 5e-5, "until_p": 2e-3}],
               n=300, material={"mu": mu}, output={"sample_every": 500, "checkpoint_every": 0})
    runner.run(s, tmp_path / f"mu{mu}", progress=False)
    return store.read_series(tmp_path / f"mu{mu}")


def test_jamming_coordination_frictionless_vs_frictional(tmp_path):
    """Slow loading (I_v < 1e-3 at p = 1e-3): p ~ 0 below jamming; z* ~ 6 at jamming for mu = 0
    (isostatic, band 5.5-6.8 for N = 300) and clearly lower for mu = 1 (band 3.5-5.2).
    Rattler rule: iterated removal below 4 contacts (mu = 0) or 2 (mu = 1)."""
    z_star = {}
    for mu in (0.0, 1.0):
        df = _jam(tmp_path, mu)
        load = df[df["stage"] == 4]
        k = int(np.flatnonzero(load["p"].to_numpy() >= 1e-3)[0])
        z_star[mu] = float(load["z_star"].iloc[k])
        phi_j = float(load["phi"].iloc[k])
        # p > 0 only above jamming: below phi_J - 0.02 the slow loading has p < 5% of p_J
        below = load[load["phi"] < phi_j - 0.02]
        assert len(below) > 10 and below["p"].max() < 5e-5, below["p"].max()
        assert float(load["inertial_number"].iloc[k]) < 1e-3
    assert 5.5 <= z_star[0.0] <= 6.8, z_star
    assert 3.5 <= z_star[1.0] <= 5.2, z_star
    assert z_star[1.0] < z_star[0.0] - 0.6


def test_restart_branch_matches_uninterrupted_run(tmp_path):
    """A branch from a checkpoint (contact history, contacts across periodic boundaries)
    continues as the uninterrupted run does."""
    stages = [{"type": "generate", "phi": 0.1, "velocity": 0.01},
              {"type": "compress", "name": "gas", "strain_rate": 1e-2, "until_phi": 0.6},
              {"type": "compress", "name": "load", "strain_rate": 1e-3, "until_p": 5e-3},
              {"type": "checkpoint", "name": "pz"},
              {"type": "relax", "name": "go", "max_steps": 3000},
              {"type": "restart", "name": "again", "checkpoint": "pz"},
              {"type": "relax", "name": "go2", "max_steps": 3000}]
    s = _scene(stages, n=200, output={"sample_every": 500, "checkpoint_every": 0})
    runner.run(s, tmp_path / "r", progress=False)
    df = store.read_series(tmp_path / "r")
    a, b = df[df["stage"] == 4].reset_index(), df[df["stage"] == 6].reset_index()
    assert len(a) == len(b) == 7  # multiples of 500 in 3000 steps, and the stage end
    assert (b["branch"] == 1).all() and (a["branch"] == 0).all()
    np.testing.assert_array_equal(a["step"], b["step"])
    # first sample after the restart: same contacts, same pressure (no zero-cutoff trap)
    assert a["n_contacts"][0] == b["n_contacts"][0]
    for col in ("p", "ep_normal", "ep_tangential", "z_star"):
        np.testing.assert_allclose(b[col], a[col], rtol=1e-6, atol=1e-12, err_msg=col)
    assert math.isfinite(a["ek_ep"][0])
