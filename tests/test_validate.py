"""Longer physics checks against the chapter's findings (``make validate``, marker validate)."""

from __future__ import annotations

import numpy as np
import pytest

from lmpflow.post.analysis import analyse_run
from lmpflow.studies import sweep

pytestmark = pytest.mark.validate


def test_ek_ep_baseline_scales_as_the_strain_rate_squared(tmp_path):
    """Chapter 12.3.2: in elastic phases the non-affine velocities scale with the rate, so the
    E_k/E_p baseline scales as rate^2. Two quasi-static windows (1e-5 and 1e-4, I_v < 1e-3)
    from one p_z packing:
    late-window baselines differ by 100x within a factor 3."""
    spec = {"name": "scaling", "base": "default", "mode": "product",
            "set": ["particles.n=300", "stages.relax.max_steps=5000",
                    "stages.load.strain_rate=1e-4", "stages.load.until_p=0.01",
                    "stages.load_max.until_phi=0.66", "stages.window.until_p=0.016",
                    "output.sample_every=200", "output.contacts_every=0"],
            "axes": {"stages.window.strain_rate": [1e-5, 1e-4]}}
    plan = sweep.run_sweep(sweep.expand(spec, tmp_path / "s"), progress=False)
    assert {j.status for j in plan.jobs.values()} == {"done"}
    base = {}
    for folder in sweep.leaf_folders(tmp_path / "s"):
        a = analyse_run(folder)
        late = a.transitions.baseline[int(0.6 * len(a.window)):]  # after the load transient
        base[a.params["strain_rate"]] = float(np.median(late))
    ratio = base[1e-4] / base[1e-5]
    assert 100 / 3 < ratio < 100 * 3, base
