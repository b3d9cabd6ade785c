"""The plugin's ``compute lmpflow/network`` (a sample's contact statistics, read by the driver
at every sample) against :func:`lmpflow.contacts.stats.network_stats` on the rows of compute
pair/local (the reference, and the driver's path with pair granular), through the real LAMMPS:
jammed packings with sliding contacts and rattler cascades, spheres touching their own periodic
images, both plugin modes, two MPI ranks, and whole runs of the driver."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import packing_case as case
import pytest

from lmpflow.contacts.stats import NETWORK_STATS, Contacts, network_stats
from lmpflow.io import store
from lmpflow.model import config
from lmpflow.simulate import runner, session
from lmpflow.simulate.hooks import RunHooks
from lmpflow.simulate.observe import local_contacts, network_vector

HERE = Path(__file__).parent
MATERIAL = case.MATERIAL
EXACT = ("n_contacts", "z", "z_star", "n_rattlers", "z_star_2", "z_star_4", "z_star_4_once",
         "max_overlap")
"""Integer counts and their ratios, and one contact's overlap: the same floating-point numbers.
The energies are sums in another order (1e-12)."""


def assert_same_stats(native: dict, ref: dict, rtol: float = 1e-12) -> None:
    assert list(native) == list(NETWORK_STATS) == list(ref)[:len(NETWORK_STATS)]
    for k in EXACT:
        assert native[k] == ref[k], (k, native[k], ref[k])
    for k in ("ep_normal", "ep_tangential"):
        assert native[k] == pytest.approx(ref[k], rel=rtol), k


def both(lmp, min_contacts: int) -> tuple[dict, dict]:
    """The compute's statistics and network_stats on compute pair/local's rows, in the state
    the driver samples (the end of a run)."""
    native = network_vector(lmp, f"lf_net{min_contacts}")
    c = local_contacts(lmp, MATERIAL)
    ref = network_stats(c, case.KN, int(lmp.get_natoms()), min_contacts)
    return native, ref | {"self_contacts": int((c.id1 == c.id2).sum())}


def with_computes(lmp) -> None:
    for k in (2, 4):
        lmp.command(f"compute lf_net{k} all lmpflow/network {k}")


@pytest.fixture(scope="module")
def jammed(tmp_path_factory) -> Path:
    return case.jammed_data(tmp_path_factory.mktemp("network") / "jammed.data")


@pytest.mark.parametrize("engine, newton", [("lmpflow", "on"), ("lmpflow", "off"),
                                            ("images", "on"), ("positions", "on")])
def test_native_statistics_equal_the_reference_on_a_jammed_packing(jammed, engine, newton):
    """After 1500 steps of the slow compression (sliding contacts, springs, rebuilds), for
    MIN_CONTACTS 2 and 4: the same counts, z, z* (a rattler cascade: the 4-core differs from
    one removal pass) and energies; the plugin with LAMMPS's newton on and off (contacts across
    a periodic face listed twice), and its images mode with and without ghost velocities."""
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, engine, newton=newton))
    with_computes(lmp)
    lmp.command("run 1500")
    for k in (2, 4):
        native, ref = both(lmp, k)
        assert_same_stats(native, ref)
    lmp.close()
    assert ref["n_rattlers"] > 0 and ref["z_star_4"] != ref["z_star_4_once"]
    assert ref["ep_tangential"] > 0 and ref["n_contacts"] > 500


@pytest.mark.parametrize("engine", ["lmpflow", "positions"])
def test_native_statistics_with_spheres_touching_their_own_images(tmp_path, engine):
    """A box smaller than two cutoffs: a sphere's contacts with its own images, and pairs
    through two faces, counted as compute pair/local counts them. (After ``run 0``: at a run's
    end the ghosts still have the positions before fix deform's last remap of the owned atoms,
    and compute pair/local, which picks a self-image pair's copy by position, may then keep
    neither copy; the images mode picks it when the list is built.)"""
    data = case.small_box_data(tmp_path / "small.data")
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(data, engine, skin=0.2))
    with_computes(lmp)
    lmp.command("run 200")
    lmp.command("run 0 post no")
    native, ref = both(lmp, 2)
    lmp.close()
    assert_same_stats(native, ref)
    assert native["n_contacts"] > 7 and ref["self_contacts"] > 0


def test_native_statistics_agree_with_pair_granular(jammed):
    """The same state from pair granular's contacts (compute property/local and pair/local,
    reconstructed springs): the same network, overlaps to 1e-9, the tangential energy to the
    reconstruction's 1e-4 (see test_plugin.test_same_state_gives_the_same_contact_outputs)."""
    got = {}
    for engine in ("granular", "images"):
        lmp = case.after_run(jammed, engine)
        c = local_contacts(lmp, MATERIAL)
        got[engine] = (network_vector(lmp) if engine == "images" else
                       network_stats(c, case.KN, int(lmp.get_natoms()), 2))
        lmp.close()
    a, b = got["granular"], got["images"]
    for k in ("n_contacts", "n_rattlers", "z", "z_star", "z_star_4", "z_star_4_once"):
        assert b[k] == a[k], k
    assert b["ep_normal"] == pytest.approx(a["ep_normal"], rel=1e-9)
    assert b["max_overlap"] == pytest.approx(a["max_overlap"], rel=1e-9)
    assert b["ep_tangential"] == pytest.approx(a["ep_tangential"], rel=1e-4)


@pytest.mark.mpi
def test_native_statistics_on_two_ranks_equal_the_reference(jammed, tmp_path):
    """Under mpiexec -n 2 in the images mode (contacts across the ranks listed by both): the
    compute's statistics over both ranks equal network_stats of the contacts compute pair/local
    lists on the ranks, gathered (2000 steps of the compression, atoms migrating)."""
    out = tmp_path / "mpi.npz"
    subprocess.run(session.mpiexec(2) + [sys.executable, str(HERE / "packing_case.py"),
                                         "images", str(jammed), str(out)],
                   check=True, capture_output=True, timeout=600)
    got = np.load(out)
    native, ref = (dict(zip(NETWORK_STATS, got[k].tolist()))
                   for k in ("network", "network_reference"))
    assert_same_stats(native, ref)
    serial = dict(zip(NETWORK_STATS, case.jammed_compression("images", jammed)["network"]))
    assert native["n_contacts"] == serial["n_contacts"] > 500  # the same state (to 2e-8)


@pytest.mark.parametrize("setup, message", [
    ("pair_style granular\npair_coeff * * hooke 1 0 tangential linear_history 1 0 0.1 "
     "damping velocity\ncompute n all lmpflow/network 2\nrun 0",
     "compute lmpflow/network needs pair_style lmpflow/hooke"),
    ("compute n all lmpflow/network 0", "MIN_CONTACTS = 0 must be >= 1"),
    ("compute n all lmpflow/network", "takes MIN_CONTACTS: got 0 values"),
])
def test_network_compute_misuse_is_refused(setup, message):
    case.refused(setup, message)


@pytest.mark.parametrize("setup, message", [
    ("fix s all lmpflow/sample 100 p k e", "takes N PRESSURE KE EROT PHI NETWORK: got 4 values"),
    ("fix s all lmpflow/sample 0 p k e phi n", "N = 0 must be >= 1"),
    ("fix s all lmpflow/sample 10 p k e phi n\nrun 0", "fix lmpflow/sample: no compute p"),
    ("compute p all pressure NULL virial\ncompute k all ke\nvariable phi equal 1\n"
     "fix s all lmpflow/sample 10 p k k phi p\nrun 0", "compute p is not lmpflow/network"),
    ("pair_style lmpflow/hooke\npair_coeff * * 1000 0 0 0 0\ncompute p all pressure NULL "
     "virial\ncompute k all ke\ncompute n all lmpflow/network 2\n"
     "fix s all lmpflow/sample 10 p k k nophi n\nrun 0", "no equal-style variable nophi"),
])
def test_sampling_fix_misuse_is_refused(setup, message):
    case.refused(setup, message)


def test_native_statistics_before_the_pair_has_run_are_refused(jammed):
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, "positions"))
    lmp.command("compute n all lmpflow/network 2")
    with pytest.raises(Exception, match="has not evaluated the current neighbour list"):
        lmp.numpy.extract_compute("n", 0, 1)
    lmp.close()


SCENE = """
name = "net"
[particles]
n = 200
seed = 3
[output]
sample_every = 200
contacts_every = {contacts}
checkpoint_every = 0
[[stages]]
type = "generate"
phi = 0.1
[[stages]]
type = "compress"
name = "c"
strain_rate = 1e-2
until_phi = 0.66
[[stages]]
type = "relax"
name = "r"
max_steps = 4000
"""


def test_a_run_gives_its_snapshots_statistics_and_does_not_depend_on_them(tmp_path,
                                                                          monkeypatch):
    """Through the driver: a frictional compression past jamming sampled every 200 steps.
    Every row's statistics are read from the plugin's compute, and at each snapshot they
    equal network_stats of the contacts stored with it (the tangential energy is not stored);
    the same run without snapshots gives the same series, bit for bit. (A row's statistics
    are read from the compute by the driver, or inside the run by fix lmpflow/sample: no row
    has them from the contacts in Python.)"""
    calls, python = [], []
    hooks = RunHooks(after_record=lambda row: calls.append(1))
    monkeypatch.setattr(runner, "network_stats", lambda *a, **k: python.append(1))
    series, n = {}, {}
    for contacts in (200, 0):
        cfg = tmp_path / f"s{contacts}.toml"
        cfg.write_text(SCENE.format(contacts=contacts))
        scene = config.load(cfg, ["integration.pair=lmpflow"])
        runner.run(scene, tmp_path / f"r{contacts}", progress=False, hooks=hooks)
        series[contacts] = store.read_series(tmp_path / f"r{contacts}")
        n[contacts], calls[:] = len(calls), []
    a, b = series[200], series[0]
    assert n[200] == n[0] == len(a) == len(b) and not python
    assert (a["z_star_4"] != a["z_star_4_once"]).any() and a["n_rattlers"].max() > 0
    for k in a.columns:
        np.testing.assert_array_equal(b[k], a[k], err_msg=k)
    snaps = store.read_snapshots(tmp_path / "r200")
    with h5py.File(tmp_path / "r200" / "observables.h5", "r") as f:
        radius = f["particles/radius"][:]
    assert not store.read_snapshots(tmp_path / "r0") and len(snaps) >= len(a) - 3
    checked = 0
    for snap in snaps:
        i, j = np.asarray(snap["id1"]), np.asarray(snap["id2"])
        c = Contacts(i, j, np.asarray(snap["delta_n"]), np.asarray(snap["fn"]),
                     np.asarray(snap["ft"]), np.zeros(len(i)), np.asarray(snap["sliding"]),
                     2 * np.minimum(radius[i - 1], radius[j - 1]))
        ref = network_stats(c, scene.material.kn, len(radius), scene.rattler_min_contacts)
        row = a[a["step"] == snap["step"]].iloc[-1]
        for k in EXACT:
            assert row[k] == ref[k], (k, snap["step"])
        assert row["ep_normal"] == pytest.approx(ref["ep_normal"], rel=1e-12, abs=1e-300)
        checked += ref["n_contacts"] > 0
    assert checked > len(snaps) // 2
