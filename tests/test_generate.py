"""The initial gas: no overlaps, and the same gas whether a KD-tree narrows the checks or not."""

import numpy as np

from lmpflow.model import config, generate


def _min_gap(gas: generate.Gas) -> float:
    """min over pairs of |x_i - x_j| - (r_i + r_j), minimum image, every pair (O(N^2))."""
    d = gas.x[:, None, :] - gas.x[None, :, :]
    d -= gas.box * np.round(d / gas.box)
    dist = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    gap = dist - (gas.radius[:, None] + gas.radius[None, :])
    np.fill_diagonal(gap, np.inf)
    return float(gap.min())


def test_gas_has_no_overlap_and_does_not_depend_on_the_tree():
    """phi = 0.3 (crowded: many rejected trials), N = 1500: brute force throughout, the tree
    from 64 spheres on (lmpflow's earlier rule) and from 1024 (the default) give the same gas
    to the last bit, and no pair overlaps."""
    s = config.load("default", ["particles.n=1500", "stages.generate.phi=0.3"])
    stage = s.stages[0]
    gases = [generate.gas(s.particles, stage, tree_from=k) for k in (10**9, 64, 1024)]
    for g in gases[1:]:
        np.testing.assert_array_equal(g.x, gases[0].x)
        np.testing.assert_array_equal(g.v, gases[0].v)
    assert _min_gap(gases[0]) >= 0.0
    assert np.all((gases[0].x >= 0) & (gases[0].x < gases[0].box))
