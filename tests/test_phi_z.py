"""phi_z, the volume fraction where the loading reaches p_z (the chapter's window start),
against series with a known answer: a dynamic pressure that passes p_z during a fast gas
compression and relaxes to ~0 is not the crossing (the new-user trial's `tiny` case, where
it gave phi_z = 0.48 below phi_J); an event's small pressure drop does not undo it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from lmpflow.post.summary import pz_crossing, summarize

P_Z = 0.022


def _series(gas_spike: bool, event_drop: float = 0.0) -> pd.DataFrame:
    """Gas to phi = 0.5 (optionally a transient p = 3 p_z at phi = 0.48), relaxed to p ~ 0,
    then a loading p = 0.5 (phi - 0.64) from phi = 0.60 to 0.70, whose crossing of p_z is
    at phi_z = 0.64 + p_z / 0.5 = 0.684 exactly (linear between samples)."""
    gas_phi = np.linspace(0.30, 0.50, 41)
    gas_p = np.where(np.isclose(gas_phi, 0.48), 3 * P_Z, 1e-5) if gas_spike else \
        np.full_like(gas_phi, 1e-5)
    load_phi = np.linspace(0.60, 0.70, 101)
    load_p = 0.5 * np.clip(load_phi - 0.64, 0, None)
    if event_drop:
        k = np.flatnonzero(load_p >= P_Z)[3]  # an event just above p_z
        load_p[k:k + 2] *= 1 - event_drop
    phi = np.concatenate([gas_phi, np.full(10, 0.5), load_phi])
    p = np.concatenate([gas_p, np.full(10, 1e-9), load_p])
    n = len(phi)
    return pd.DataFrame({"step": np.arange(n) * 100, "stage": [0] * 41 + [1] * 10 + [2] * 101,
                         "branch": 0, "phi": phi, "p": p, "ek_ep": np.full(n, 1e-6),
                         "z": np.where(p > 1e-4, 5.0, 0.0),
                         "z_star": np.where(p > 1e-4, 5.0, 0.0)})


@pytest.mark.parametrize("spike", [False, True])
@pytest.mark.parametrize("drop", [0.0, 0.05])
def test_phi_z_is_where_the_loading_reaches_p_z_to_stay(spike, drop):
    df = _series(spike, drop)
    s = summarize(df, ["compress", "relax", "compress"], p_z=P_Z, mu=1.0)
    assert s["phi_z"] == pytest.approx(0.64 + P_Z / 0.5, abs=1e-12)
    assert s["phi_z_err"] == pytest.approx(0.0005, abs=1e-12)  # half a sample spacing


def test_the_first_sample_past_p_z_would_have_been_the_gas_spike():
    """The rule the crossing replaced (the first p >= p_z) picks the gas's transient: the
    test above fails on it."""
    p = _series(True)["p"].to_numpy()
    first = int(np.flatnonzero(p >= P_Z)[0])
    assert first < 41 and pz_crossing(p, P_Z) > 51


def test_no_crossing_when_the_loading_never_stays_above_p_z():
    p = np.array([0.0, 0.03, 0.0, 0.01, 0.02])
    assert pz_crossing(p, P_Z) is None
