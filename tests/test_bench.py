"""Benchmark machinery: stability verdicts at the bounds, accuracy bookkeeping, presets, speed."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lmpflow import accuracy, config, presets, speed, stability


@pytest.fixture(scope="module")
def packed(tmp_path_factory):
    return stability.packing(tmp_path_factory.mktemp("stab"), n=120)


def test_energy_is_conserved_below_the_refused_time_step_and_diverges_above(packed):
    """The map behind physics.DT_OVER_TC_UNSTABLE = 0.5, through the real LAMMPS."""
    scene, restart = packed
    t_c = stability.undamped_tc(scene)
    fine = stability.energy_trial(scene, restart, dt=0.05 * t_c)
    assert fine["verdict"] == "stable" and fine["energy_drift"] < 1e-3
    at_bound = stability.energy_trial(scene, restart, dt=0.45 * t_c)
    assert at_bound["verdict"] == "stable"
    # drift of velocity-Verlet grows as (omega dt)^2 below the limit
    assert at_bound["energy_drift"] > 10 * fine["energy_drift"]
    beyond = stability.energy_trial(scene, restart, dt=0.9 * t_c)
    assert beyond["verdict"] == "unstable"
    # with k_t/k_n = 0.8 the tangential mode is 1.67x faster: 0.45 in the normal dt/t_c is
    # 0.75 in the effective one, beyond the limit
    stiff = stability.energy_trial(scene, restart, dt=0.45 * t_c, kt_over_kn=0.8)
    assert stiff["dt_over_tc_eff"] == pytest.approx(0.45 * math.sqrt(3.5 * 0.8))
    assert stiff["verdict"] == "unstable"


def test_damping_is_monotonic_below_the_explicit_limit_and_not_above(packed):
    scene, restart = packed
    assert stability.damping_trial(scene, restart, which="gamma_b", x=1.0)["verdict"] == "stable"
    assert stability.damping_trial(scene, restart, which="gamma_b", x=2.5)["verdict"] != "stable"


def _frame(rows):
    return pd.DataFrame(rows, columns=["setting", "atom_steps", "err_phi_J", "err_C_J",
                                       "err_phi_z", "spread_phi_J", "spread_C_J"])


def test_presets_are_the_cheapest_settings_inside_their_tolerances():
    """fast: phi_z within 1e-3 (and a phi_J); balanced: also phi_J within 0.015; accurate:
    phi_J within 0.01 and C_J within 0.1 (else the reference)."""
    df = _frame([["reference", 100.0, 0.0, 0.0, 0.0, 0.002, 0.03],
                 ["a", 10.0, 0.006, 0.05, 0.0005, 0, 0],
                 ["b", 3.0, 0.02, 0.3, 0.0008, 0, 0],
                 ["c", 1.0, math.inf, math.inf, 0.0003, 0, 0],
                 ["d", 30.0, 0.001, 0.02, 0.0001, 0, 0],
                 ["e", 5.0, 0.012, 0.2, 0.0009, 0, 0]])
    assert accuracy.pick_presets(df) == {"fast": "b", "balanced": "e", "accurate": "a"}
    assert accuracy.pick_presets(df[df["setting"] != "a"].iloc[:-1])["accurate"] == "d"
    assert accuracy.pick_presets(df[~df["setting"].isin(["a", "d"])])["accurate"] == "reference"
    front = accuracy.pareto(df[np.isfinite(df["err_phi_J"])])
    assert list(front.sort_values("atom_steps")["setting"]) == ["b", "e", "a", "d", "reference"]


def test_accuracy_spec_pairs_every_setting_with_every_seed():
    spec = accuracy.spec(accuracy.SETTINGS[:2], (1, 2))
    lengths = {len(v) for v in spec["axes"].values()}
    assert lengths == {6} and spec["mode"] == "zip"
    params = {k: v[0] for k, v in spec["axes"].items()}
    assert accuracy._label(params, accuracy.SETTINGS[:2]) == "reference"


def test_presets_set_the_time_step_and_the_rates_of_the_stages_a_config_has():
    for name in ("fast", "balanced", "accurate"):
        assert name in presets.names()
        s = config.load("default", preset=name)
        p = presets.read(name)
        assert s.integration.dt == pytest.approx(0.0037 * p["dt_factor"])
        for stage, rate in p["rates"].items():
            if stage in [st.name for st in s.stages]:
                assert s.stage(stage).strain_rate == rate
    # user overrides come after the preset
    s = config.load("default", ["integration.dt=0.002"], preset="fast")
    assert s.integration.dt == 0.002
    with pytest.raises(config.ConfigError, match="preset 'quick': unknown; allowed"):
        config.load("default", preset="quick")


def test_speed_timers_run_the_real_executables(tmp_path):
    pack = speed.make_packing(tmp_path, 150, phi=0.62)
    assert (pack / "packing.data").exists()
    assert speed.time_lmp(pack, speed.peer_deck(), 50, 200) > 0
    assert speed.time_lmpflow(pack, 100, 3000) > 0
    with pytest.raises(RuntimeError, match="Loop time"):
        speed._loop_rate("no timing here")
