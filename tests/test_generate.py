"""The initial gas: no overlaps, the same gas whether a KD-tree narrows the checks or not, the
sequential path unchanged to the last bit, the batched path (large N) exact and deterministic."""

import hashlib

import numpy as np
import pytest
from scipy.spatial import cKDTree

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


# sha256 of x, v, radius (bytes) and repr(box) of gas(), computed on the code before the
# batched path was added (commit ab8580b): the sequential path must keep them to the last bit
GOLDEN = {
    ("default", ()): "fa925a70a66808587325a9e264f5b4cfb55c7850906f0cc1e143075a982ea7ab",
    ("ladder", ()): "19cf9ecca108114cccf6d26e3c0ee280e982a4aac4c4874015c72948eb2d3e1b",
    ("chapter", ()): "8288540ac639a67be28e01f31dea29d8bda5ad69f9158827b67f2f609a1420a3",
    ("default", ("particles.n=1500", "stages.generate.phi=0.3")):
        "d7d78fa2d66a32e6dee0a8430f34d273e163952f3b2252e3d9a73238bf715d87",
}


def _digest(gas: generate.Gas) -> str:
    h = hashlib.sha256()
    for a in (gas.x, gas.v, gas.radius):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr(gas.box).encode())
    return h.hexdigest()


def _scene(n: int, phi: float, *extra: str) -> config.Scene:
    return config.load("default", [f"particles.n={n}", f"stages.generate.phi={phi}", *extra])


def _overlaps(gas: generate.Gas) -> int:
    """Pairs with |x_i - x_j| < r_i + r_j (minimum image), counted with scipy's periodic KD-tree
    over every pair closer than 2 r_max (independent of lmpflow's cell list)."""
    tree = cKDTree(np.mod(gas.x, gas.box), boxsize=gas.box)
    pairs = tree.query_pairs(2 * float(gas.radius.max()), output_type="ndarray")
    d = gas.x[pairs[:, 0]] - gas.x[pairs[:, 1]]
    d -= gas.box * np.round(d / gas.box)
    reach = gas.radius[pairs[:, 0]] + gas.radius[pairs[:, 1]]
    return int(np.sum(np.einsum("ij,ij->i", d, d) < reach**2))


@pytest.mark.parametrize("name, overrides", list(GOLDEN))
def test_sequential_gas_is_unchanged(name, overrides):
    """Every scene up to SEQUENTIAL_MAX spheres gets the gas lmpflow always made."""
    s = config.load(name, list(overrides))
    assert s.particles.n <= generate.SEQUENTIAL_MAX
    assert _digest(generate.gas(s.particles, s.stages[0])) == GOLDEN[(name, overrides)]


@pytest.mark.parametrize("phi", [0.1, 0.3])
def test_batched_gas_has_no_overlap(phi):
    """N = 2e4 above a lowered threshold: no pair overlaps (an independent KD-tree count),
    positions in [0, L), the radii and box of the sequential path."""
    s = _scene(20_000, phi)
    g = generate.gas(s.particles, s.stages[0], sequential_max=1000)
    assert _overlaps(g) == 0
    assert np.all((g.x >= 0) & (g.x < g.box)) and np.isfinite(g.x).all()
    np.testing.assert_array_equal(g.radius, generate.radii(s.particles))
    assert g.box == generate.box_length(s.particles, phi)
    assert abs(g.solid_volume / g.box**3 - phi) < 1e-12


@pytest.mark.parametrize("n, width", [(40, 3.0), (600, 10.0)])
def test_batched_gas_small_boxes_brute_force(n, width):
    """A box of a few cells (the 27 neighbours wrap onto each other) and a wide size ratio,
    checked over every pair."""
    s = _scene(n, 0.3, f"particles.width={width}")
    g = generate.gas(s.particles, s.stages[0], sequential_max=0)
    assert _min_gap(g) >= 0.0


def test_batched_gas_is_deterministic():
    """The same seed gives the same gas to the last bit; another seed another gas."""
    s = _scene(5000, 0.25)
    a, b = (generate.gas(s.particles, s.stages[0], sequential_max=0) for _ in range(2))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.v, b.v)
    c = generate.gas(_scene(5000, 0.25, "particles.seed=2").particles, s.stages[0],
                     sequential_max=0)
    assert not np.array_equal(a.x, c.x) and not np.array_equal(a.v, c.v)


@pytest.mark.parametrize("sequential_max", [10**9, 0])
def test_impossible_phi_names_the_key(sequential_max):
    """phi = 0.6 (above what random insertion reaches; the config caps phi at 0.3, the stage
    is copied past it): both paths give up after max_tries and name stages.generate.phi."""
    s = _scene(400, 0.3)
    stage = s.stages[0].model_copy(update={"phi": 0.6})
    with pytest.raises(RuntimeError, match=r"phi=0\.6: lower stages\.generate\.phi"):
        generate.gas(s.particles, stage, max_tries=50, sequential_max=sequential_max)


@pytest.mark.parametrize("sequential_max", [10**9, 0])
def test_velocity_contract(sequential_max):
    """Velocities from the gas's generator ([seed, 1], after the positions): zero total
    momentum, rms speed stage.velocity exactly; velocity = 0 gives zeros and the same x."""
    s = _scene(1000, 0.2, "stages.generate.velocity=0.5")
    g = generate.gas(s.particles, s.stages[0], sequential_max=sequential_max)
    assert np.abs(g.v.sum(axis=0)).max() < 1e-10
    assert np.sqrt((g.v**2).sum(axis=1).mean()) == pytest.approx(0.5, rel=1e-12)
    still = s.stages[0].model_copy(update={"velocity": 0.0})
    g0 = generate.gas(s.particles, still, sequential_max=sequential_max)
    assert not g0.v.any()
    np.testing.assert_array_equal(g0.x, g.x)


def test_progress_only_when_asked(capsys):
    """The batched path draws a tqdm bar on stderr with progress=True, nothing without; the
    sequential path never prints."""
    s = _scene(3000, 0.1)
    generate.gas(s.particles, s.stages[0], sequential_max=0, progress=True)
    out = capsys.readouterr()
    assert "gas" in out.err and "3000/3000" in out.err and out.out == ""
    generate.gas(s.particles, s.stages[0], sequential_max=0)
    generate.gas(s.particles, s.stages[0], progress=True)
    out = capsys.readouterr()
    assert out.err == "" and out.out == ""


def test_batched_gas_does_not_depend_on_chunks_or_threads(monkeypatch):
    """Conflict checks in chunks of 500 trials on 1 or 2 threads: the same gas to the last bit
    as in one chunk."""
    s = _scene(2000, 0.25)
    ref = generate.gas(s.particles, s.stages[0], sequential_max=0)
    monkeypatch.setattr(generate, "CHUNK", 500)
    for workers in (1, 2):
        monkeypatch.setattr(generate, "WORKERS", workers)
        g = generate.gas(s.particles, s.stages[0], sequential_max=0)
        np.testing.assert_array_equal(g.x, ref.x)
        np.testing.assert_array_equal(g.v, ref.v)
