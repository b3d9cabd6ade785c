"""The lmpflow/hooke plugin against LAMMPS pair granular, force for force, through the real LAMMPS.

The two-particle laws are checked for both engines in ``test_contact.py``. Here dense packings
(collisions, sliding contacts, contacts made and broken, frequent re-neighbouring, springs carried
across rebuilds, MPI ranks and restart files) must give the same trajectory with both engines.
Trajectories of many spheres are chaotic: a difference in the last bit grows about tenfold every
300 steps in the gas and every 1000 steps in the jammed packing, so agreement is asserted at a
level that roundoff reaches in that many steps and a real difference of the model would not.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import packing_case as case
import pytest

from lmpflow.model.config import Material
from lmpflow.simulate import plugin, session
from lmpflow.simulate.observe import local_contacts

HERE = Path(__file__).parent
MATERIAL = Material(kn=case.KN, gamma_n=case.ETA_N, kt_over_kn=case.KT / case.KN,
                    gammat_over_gamman=case.XT, mu=case.MU)


def relative_difference(a: dict, b: dict) -> dict[str, float]:
    """Per field: max |a - b| over the largest |a|."""
    return {k: float(np.abs(a[k] - b[k]).max() / np.abs(a[k]).max()) for k in case.FIELDS}


def assert_same_state(a: dict, b: dict, rtol: float) -> None:
    for k, err in relative_difference(a, b).items():
        assert err < rtol, f"{k}: max relative difference {err:.2e} >= {rtol:.0e}"
    assert float(b["pressure"]) == pytest.approx(float(a["pressure"]), rel=rtol)


def pairs(c) -> set[tuple[int, int]]:
    return set(zip(np.minimum(c.id1, c.id2).tolist(), np.maximum(c.id1, c.id2).tolist()))


@pytest.fixture(scope="module")
def jammed(tmp_path_factory) -> Path:
    return case.jammed_data(tmp_path_factory.mktemp("plugin") / "jammed.data")


@pytest.fixture(scope="module")
def reference(jammed, tmp_path_factory) -> dict:
    """The jammed compression with pair granular."""
    return case.jammed_compression("granular", jammed)


@pytest.fixture(scope="module")
def with_plugin(jammed, tmp_path_factory) -> tuple[dict, str]:
    """The same with the plugin, and its LAMMPS log."""
    log = tmp_path_factory.mktemp("plugin-log") / "log.lammps"
    return case.jammed_compression("lmpflow", jammed, log=log), log.read_text()


def test_gas_compression_agrees_to_roundoff():
    """300 steps of collisions from the gas: the engines agree to 1e-12 (roundoff reaches
    ~1e-14 here; at the first step they agree to the last bit)."""
    for steps, rtol in ((1, 0.0), (300, 1e-12)):
        a, b = case.gas_compression("granular", steps), case.gas_compression("lmpflow", steps)
        errs = relative_difference(a, b)
        assert all(e <= rtol for e in errs.values()), (steps, errs)


def test_jammed_compression_exercises_sliding_and_rebuilds(jammed, with_plugin):
    """The jammed case is not a trivial check: sliding contacts, contacts made and broken,
    neighbour lists rebuilt often."""
    builds = int(re.search(r"Neighbor list builds = (\d+)", with_plugin[1]).group(1))
    assert builds > 50, builds
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, "lmpflow"))
    lmp.command("run 300")
    early = local_contacts(lmp, MATERIAL)
    lmp.command(f"run {case.STEPS - 300}")
    late = local_contacts(lmp, MATERIAL)
    lmp.close()
    assert early.n > 800 and early.sliding.sum() >= 10, (early.n, early.sliding.sum())
    assert len(pairs(early) - pairs(late)) > 10 and len(pairs(late) - pairs(early)) > 50


def test_jammed_compression_equals_pair_granular(reference, with_plugin):
    """2000 steps: positions, velocities, forces, spins, torques and pressure to 2e-8
    (roundoff grows to ~1e-9 in these steps)."""
    assert_same_state(reference, with_plugin[0], rtol=2e-8)


def test_same_state_gives_the_same_contact_outputs(jammed):
    """After the same 500 steps, every contact's overlap, forces and sliding flag agree between
    the engines (compute pair/local, i.e. the pair's single()), and the plugin's stored-spring
    energy agrees with the one reconstructed from pair granular's forces. That reconstruction
    takes the velocities of a pair across a periodic face from the owned copy (full step) where
    single() used the ghost's (half step), an error of order gamma_t dt |a| / |F_t| (~1e-4 here),
    so the energies agree to 2e-3 and the rest to 1e-9."""
    got = {}
    for engine in ("granular", "lmpflow"):
        lmp = case.after_run(jammed, engine, refresh=False)
        c = local_contacts(lmp, MATERIAL)
        got[engine] = c, np.lexsort((np.maximum(c.id1, c.id2), np.minimum(c.id1, c.id2)))
        lmp.close()
    (a, ka), (b, kb) = got["granular"], got["lmpflow"]
    assert pairs(a) == pairs(b)
    for field, rtol in (("delta", 1e-9), ("fn", 1e-9), ("ft", 1e-9), ("dmin", 1e-12),
                        ("et", 2e-3)):
        x, y = getattr(a, field)[ka], getattr(b, field)[kb]
        np.testing.assert_allclose(y, x, rtol=rtol, atol=rtol * 1e-2 * np.abs(x).max())
    assert (a.sliding[ka] == b.sliding[kb]).all() and a.sliding.sum() > 0
    assert b.et.sum() == pytest.approx(a.et.sum(), rel=1e-4)


@pytest.fixture(scope="module")
def restarted(jammed, tmp_path_factory) -> dict[str, dict]:
    """Both engines interrupted after 700 steps by write_restart, clear, read_restart and the
    model re-issued. (Any LAMMPS restart perturbs a damped run slightly: the first forces after
    it use full-step velocities where the uninterrupted run used half-step ones.)"""
    return {e: case.jammed_compression(e, jammed, restart_at=700,
                                       folder=tmp_path_factory.mktemp(e))
            for e in ("granular", "lmpflow")}


def test_restart_keeps_the_springs(restarted):
    """Restarted, the plugin run equals pair granular's restarted run: the springs travel in
    the restart file and come back on the right contacts with the right sign."""
    assert_same_state(restarted["granular"], restarted["lmpflow"], rtol=2e-8)


def test_restart_test_can_fail(jammed, tmp_path, restarted):
    """Losing the springs at the interruption (write_data keeps none) is caught."""
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, "lmpflow"))
    lmp.command("run 700")
    lmp.command(f"write_data {tmp_path / 'x.data'}")
    lmp.command("clear")
    lmp.commands_string(case.from_data(tmp_path / "x.data", "lmpflow"))
    lmp.command(f"run {case.STEPS - 700}")
    lost = case.state(lmp)
    lmp.close()
    assert relative_difference(restarted["lmpflow"], lost)["torque"] > 1e-2


def on_ranks(engine: str, data: Path, out: Path, newton: str = "on", processors: str = "",
             ranks: int = 2) -> dict[str, np.ndarray]:
    """packing_case's jammed compression of ``data`` under mpiexec -n ranks (its state)."""
    grid = ["--processors", processors] if processors else []
    subprocess.run(session.mpiexec(ranks) + [sys.executable, str(HERE / "packing_case.py"),
                                         engine, str(data), str(out), "--newton", newton, *grid],
                   check=True, capture_output=True, timeout=600)
    return dict(np.load(out))


@pytest.mark.mpi
@pytest.mark.parametrize("engine, newton", [("lmpflow", "on"), ("lmpflow", "off"),
                                            ("images", "on"), ("positions", "on")])
def test_two_mpi_ranks_equal_serial_pair_granular(jammed, tmp_path, reference, engine, newton):
    """Under mpiexec -n 2 (springs handed between ranks as atoms migrate), newton on and off,
    and the images mode (contacts with images of a rank's own spheres once, contacts across the
    ranks from both sides; the rank's newton setting is overridden by the mode's newton off),
    with ghost velocities sent by LAMMPS and by the plugin (lmpflow's setting)."""
    got = on_ranks(engine, jammed, tmp_path / "mpi.npz", newton)
    assert_same_state(reference, got, rtol=2e-8)
    # compute lmpflow/network over both ranks: the statistics of the contacts compute
    # pair/local lists on them (counts equal, energies summed in another order)
    np.testing.assert_allclose(got["network"], got["network_reference"], rtol=1e-12, atol=0)


@pytest.mark.mpi
@pytest.mark.parametrize("data, grid", [("jammed", "2 1 1"), ("jammed", "1 1 2"),
                                        ("small_box", "1 1 2"), ("jammed", "2 2 1"),
                                        ("jammed", "2 2 2")])
def test_plugin_sends_ghost_velocities_as_lammps_does(request, tmp_path, data, grid):
    """The images mode with comm_modify vel no (the plugin sends the velocities and spins of
    the ghosts that its entries read, of spheres owned by other ranks, in the exchanges
    between ranks only) gives the state of LAMMPS sending every ghost its velocity (vel yes),
    to the last bit. On 2 ranks: split first (the messages carry owned spheres only), split
    last (they carry the images made before them, read from their first copies), and a box
    smaller than two cutoffs (several swaps per dimension, spheres touching their own
    images); on 4 and 8 ranks (oversubscribed), where a swap forwards the spheres of a third
    rank that a later one reads."""
    path = request.getfixturevalue(data)
    ranks = math.prod(int(k) for k in grid.split())
    a = on_ranks("images", path, tmp_path / "a.npz", processors=grid, ranks=ranks)
    b = on_ranks("positions", path, tmp_path / "b.npz", processors=grid, ranks=ranks)
    assert np.abs(a["v"]).max() > 0 and np.abs(a["torque"]).max() > 0
    for k in (*case.FIELDS, "pressure", "network"):
        np.testing.assert_array_equal(b[k], a[k], err_msg=k)


def resorted(jammed: Path, engine: str) -> dict:
    """Two runs of the slow compression with a wide skin, so that the first rebuilds its list
    only at set-up; between them the sort bins change, so that the second run's set-up
    re-orders the atoms (the same list of pairs, under other indices)."""
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, engine, skin=0.6))
    lmp.command("run 100")
    lmp.command("atom_modify sort 1000 0.77")
    lmp.command("run 100")
    out = case.state(lmp)
    lmp.close()
    return out


def test_a_list_rebuilt_by_a_runs_setup_is_read_again(jammed):
    """A run whose set-up re-sorts the atoms, after a run that never rebuilt its list: the
    plugin must read the new list (LAMMPS's setup resets its count of builds, so only 'built
    this step' tells), and agree with pair granular to roundoff."""
    a, b = resorted(jammed, "granular"), resorted(jammed, "lmpflow")
    assert_same_state(a, b, rtol=1e-10)


def test_frictionless_keeps_no_history():
    """mu = 0: no tangential force and no history fix (nothing friction-only is computed)."""
    lmp = session.open_lammps()
    case.setup_gas(lmp, "lmpflow", mu=0.0)
    lmp.command(case.SQUEEZE)
    lmp.command("run 1000 post no")
    assert not lmp.has_id("fix", "LMPFLOW_CONTACT_HISTORY")
    assert np.abs(np.array(lmp.gather_atoms("f", 1, 3))).max() > 0
    assert np.abs(np.array(lmp.gather_atoms("torque", 1, 3))).max() == 0.0
    lmp.close()


@pytest.mark.parametrize("coeffs, message", [
    ("1000 5 800 0.5", "got 4 values, need 5"),
    ("-1 5 800 0.5 0.5", "KN = -1"),
    ("1000 5 0 0.5 0.5", "KT = 0 must be > 0 when MU = 0.5 > 0"),
    ("1000 5 800 -0.5 0.5", "X_GAMMA_T = -0.5"),
])
def test_bad_coefficients_are_refused_with_the_value(coeffs, message):
    refused(f"pair_style lmpflow/hooke\npair_coeff * * {coeffs}", message)


refused = case.refused


def test_periodic_restart_output_is_refused(jammed):
    """A ``restart N`` file written inside a run would miss the springs: refused, with why."""
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, "lmpflow", skin=0.2, compress=False)
                        + "restart 100 /dev/null\n")
    with pytest.raises(Exception, match="periodic restart output during a run"):
        lmp.command("run 10")
    lmp.close()


def test_more_contacts_than_the_partner_lists_hold_is_an_error_naming_the_atom():
    """A sphere of radius 4 touched by 80 spheres of radius 0.5 (more than the 64 springs a
    sphere keeps): a clear error at the end of the run, not silent loss of springs."""
    n = 80
    k = np.arange(n) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / n), np.pi * (1 + 5**0.5) * k
    pos = 4.45 * np.c_[np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                       np.cos(polar)]
    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\natom_modify map array\n"
                        "region b block -10 10 -10 10 -10 10\ncreate_box 1 b\n"
                        "create_atoms 1 single 0 0 0\nset atom 1 diameter 8.0\n")
    for x in pos:
        lmp.command("create_atoms 1 single {:.17g} {:.17g} {:.17g}".format(*x))
    lmp.commands_string("set atom 2*81 diameter 1.0\nset atom * density 1.0\n"
                        "velocity all create 0.1 5 loop geom\n" + case.dynamics("lmpflow"))
    with pytest.raises(Exception, match="atom 1 has more than 64 contacts with history"):
        lmp.command("run 2")
    lmp.close()


# ---- images mode on one process (lmpflow's serial deck): ghosts read from their owned copies,
# no ghost velocities sent, no forces summed back ----

def test_serial_mode_gas_agrees_with_pair_granular_to_roundoff():
    """One process, ``pair_style lmpflow/hooke images`` (newton off for pairs, comm_modify vel
    no): the forces are pair granular's with the reactions summed in another order, so they
    agree to a few ulps at the first step (not bitwise) and to 1e-12 after 300 steps."""
    for steps, rtol in ((1, 4e-15), (300, 1e-12)):
        a, b = case.gas_compression("granular", steps), case.gas_compression("positions", steps)
        errs = relative_difference(a, b)
        assert all(e <= rtol for e in errs.values()), (steps, errs)
        assert float(b["pressure"]) == pytest.approx(float(a["pressure"]), rel=rtol)


def test_serial_mode_jammed_compression_and_restart_equal_pair_granular(jammed, reference,
                                                                        restarted):
    """The jammed compression (springs carried across rebuilds, sliding), uninterrupted and
    through write_restart / read_restart: the same state as pair granular's to 2e-8."""
    assert_same_state(reference, case.jammed_compression("positions", jammed), rtol=2e-8)
    got = case.jammed_compression("positions", jammed, restart_at=700, folder=jammed.parent)
    assert_same_state(restarted["granular"], got, rtol=2e-8)


def test_serial_mode_evaluates_each_contact_once_and_reports_it_once(jammed):
    """compute pair/local (the pair's single(), with the owned copy's velocities) lists every
    contact once, with pair granular's overlap, forces and springs. (A ``run 0`` first sends
    pair granular's ghosts the velocities of the step's end, which images mode reads from the
    owned copies: after a run, the ghosts hold the half-step ones.)"""
    got = {}
    for engine in ("granular", "positions"):
        lmp = case.after_run(jammed, engine)
        c = local_contacts(lmp, MATERIAL)
        got[engine] = c, np.lexsort((np.maximum(c.id1, c.id2), np.minimum(c.id1, c.id2)))
        lmp.close()
    (a, ka), (b, kb) = got["granular"], got["positions"]
    assert len(pairs(b)) == b.n and pairs(a) == pairs(b)
    for field, rtol in (("delta", 1e-9), ("fn", 1e-9), ("ft", 1e-9), ("et", 2e-3)):
        x, y = getattr(a, field)[ka], getattr(b, field)[kb]
        np.testing.assert_allclose(y, x, rtol=rtol, atol=rtol * 1e-2 * np.abs(x).max())


@pytest.fixture(scope="module")
def small_box(tmp_path_factory) -> Path:
    """:func:`packing_case.small_box_data`: a sphere touching its own periodic images."""
    return case.small_box_data(tmp_path_factory.mktemp("small") / "small.data")


def test_serial_mode_handles_spheres_touching_their_own_images(small_box):
    """A sphere touching its own periodic images (ghosts of itself: kept once, by position)
    and pairs through two faces: 500 steps of the slow compression give pair granular's state
    (newton on) to 1e-12, with the big sphere's force and torque nonzero."""
    got = {}
    for engine in ("granular", "positions"):
        lmp = session.open_lammps()
        lmp.commands_string(case.from_data(small_box, engine, skin=0.2))
        lmp.command("run 500")
        got[engine] = case.state(lmp)
        lmp.close()
    a, b = got["granular"], got["positions"]
    assert float(a["pressure"]) > 0 and np.abs(a["torque"][0]).max() > 0
    assert_same_state(a, b, rtol=1e-12)


@pytest.mark.parametrize("setup, message", [
    ("newton on\ncomm_modify vel no\npair_style lmpflow/hooke images\npair_coeff * * 1 0 1 0 1",
     "images needs newton off for pairs"),
    ("newton off on\ncomm_modify vel yes\npair_style lmpflow/hooke fast\n",
     r"takes \[images\] \[lever radius\|contact_point\]: got 'fast'"),
    ("newton off on\ncomm_modify vel no\npair_style lmpflow/hooke\npair_coeff * * 1 0 1 0 1",
     "needs comm_modify vel yes"),
    ("newton off on\ncomm_modify vel no\npair_style lmpflow/hooke images\n"
     "pair_coeff * * 1 0 1 0 1\nfix d all deform 1 x erate 0.01 remap v",
     "images needs fix deform remap x"),
])
def test_serial_mode_misuse_is_refused(setup, message):
    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\natom_modify map array\n"
                        "region b block 0 5 0 5 0 5\ncreate_box 1 b\ncreate_atoms 1 single 1 1 1\n"
                        f"plugin load {plugin.path()}")
    with pytest.raises(Exception, match=message):
        lmp.commands_string(setup + "\nrun 0")
    lmp.close()


def test_positions_only_on_two_ranks_with_comm_style_tiled_is_refused(jammed, tmp_path):
    """The images mode without ghost velocities from LAMMPS on 2 ranks sends them itself in
    the brick's exchanges: under comm_style tiled it stops with an error that says why."""
    deck = tmp_path / "tiled.in"
    deck.write_text("comm_style tiled\n" + case.from_data(jammed, "positions", compress=False)
                    + "run 10\n")
    lmp = Path(sys.executable).parent / "lmp"
    res = subprocess.run(session.mpiexec(2) + [str(lmp), "-in", str(deck), "-log", "none"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode != 0
    assert "vel no on 2 processes needs comm_style brick" in res.stdout + res.stderr


@pytest.fixture
def fresh_plugin_cache(tmp_path, monkeypatch):
    """An empty plugin cache; the cached lookups are reset before and after."""
    monkeypatch.setenv("LMPFLOW_CACHE", str(tmp_path / "cache"))
    plugin.path.cache_clear()
    plugin.resolve.cache_clear()
    yield tmp_path / "cache"
    plugin.path.cache_clear()
    plugin.resolve.cache_clear()


def test_plugin_builds_from_source_into_an_empty_cache(fresh_plugin_cache):
    built = plugin.path()
    assert built.is_file() and fresh_plugin_cache in built.parents
    lmp = session.open_lammps()
    lmp.command(f"plugin load {built}")
    assert lmp.has_style("pair", "lmpflow/hooke") and lmp.has_style("fix", "lmpflow/history")
    assert lmp.has_style("fix", "lmpflow/nve/sphere")
    lmp.close()


def test_a_failed_build_is_reported_and_auto_falls_back(fresh_plugin_cache, monkeypatch):
    monkeypatch.setenv("CXX", "false")
    with pytest.raises(plugin.PluginError, match="building the lmpflow/hooke plugin failed"):
        plugin.resolve("lmpflow")
    with pytest.warns(UserWarning, match="falling back to pair granular"):
        assert plugin.resolve("auto") is None
    assert plugin.resolve("granular") is None


def test_minimize_is_refused(jammed):
    lmp = session.open_lammps()
    lmp.commands_string(case.from_data(jammed, "lmpflow", skin=0.2, compress=False))
    with pytest.raises(Exception, match="minimize is not supported"):
        lmp.command("minimize 0 1e-8 10 100")
    lmp.close()


# ---- fix lmpflow/nve/sphere: nve/sphere + viscous + viscous/sphere (scale r^2) in one fix ----

THREE_FIXES = ("fix nve {group} nve/sphere\nfix visc {group} viscous {gb}\n"
               "variable r2 atom radius*radius\n"
               "fix viscr {group} viscous/sphere {gbr} scale v_r2\n")
ONE_FIX = "fix nve {group} lmpflow/nve/sphere {gb} {gbr}\n"


def integrated(jammed: Path, fixes: str, group: str, steps: int = 500) -> dict:
    """``steps`` of the slow compression from the jammed packing with pair granular (so that
    only the integration differs) and the given fixes; ``group`` 'all' or the spheres of
    radius < 1 (the masked path)."""
    deck = case.from_data(jammed, "granular", skin=0.05).replace(
        "fix nve all nve/sphere\nfix visc all viscous 0.1\n", "")
    lmp = session.open_lammps()
    lmp.commands_string(f"plugin load {plugin.path()}\n{deck}\n"
                        "variable small atom radius<1.0\ngroup small variable small\n"
                        + fixes.format(group=group, gb=0.3, gbr=0.07))
    lmp.command(f"run {steps}")
    out = case.state(lmp)
    lmp.close()
    return out


@pytest.mark.parametrize("group", ["all", "small"])
def test_fused_integration_fix_equals_the_three_fixes_bitwise(jammed, group):
    """500 steps of a compression with contacts, sliding and re-neighbouring: every position,
    velocity, force, spin and torque is the same to the last bit as with fix nve/sphere, fix
    viscous and fix viscous/sphere scale r^2 (the same floating-point operations); with a
    group that is not all, the velocities outside it do not change (fix deform moves all)."""
    a = integrated(jammed, THREE_FIXES, group)
    b = integrated(jammed, ONE_FIX, group)
    for k in case.FIELDS:
        np.testing.assert_array_equal(b[k], a[k], err_msg=k)
    start = integrated(jammed, ONE_FIX, group, steps=0)
    changed = np.abs(b["v"] - start["v"]).max(axis=1) > 0
    assert changed.mean() > 0.3 and (group == "all") == changed.all()


def test_fused_integration_fix_damps_as_the_law_says(jammed):
    """A free sphere with no contact: v(t) = v0 exp(-gamma_b t / m) and
    omega(t) = omega0 exp(-gamma_br r^2 t / I), I = 0.4 m r^2, to the integrator's O(dt^2)."""
    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\natom_modify map array\n"
                        "region b block -10 10 -10 10 -10 10\ncreate_box 1 b\n"
                        "create_atoms 1 single 0 0 0\nset atom 1 diameter 3.0 density 0.8\n"
                        "velocity all set 0.4 -0.2 0.1\nset atom 1 omega 0.3 0.5 -0.2\n"
                        f"comm_modify vel yes\nplugin load {plugin.path()}\n"
                        "pair_style lmpflow/hooke\npair_coeff * * 1000 5 800 0.5 0.5\n"
                        "timestep 0.001\nfix nve all lmpflow/nve/sphere 0.3 0.07\nrun 2000")
    r, m = 1.5, 0.8 * 4 / 3 * np.pi * 1.5**3
    t = 2.0
    v = np.array(lmp.gather_atoms("v", 1, 3))
    w = np.array(lmp.gather_atoms("omega", 1, 3))
    lmp.close()
    np.testing.assert_allclose(v, np.array([0.4, -0.2, 0.1]) * np.exp(-0.3 * t / m), rtol=1e-6)
    np.testing.assert_allclose(w, np.array([0.3, 0.5, -0.2]) * np.exp(-0.07 * r**2 * t
                                                                    / (0.4 * m * r**2)),
                               rtol=1e-6)


@pytest.mark.parametrize("args, message", [
    ("0.3", "takes GAMMA_B GAMMA_BR: got 1 values"),
    ("-0.3 0.07", "GAMMA_B = -0.3 must be finite and >= 0"),
    ("0.3 -1e-3", "GAMMA_BR = -1e-3 must be finite and >= 0"),
    ("0.3 x", "Expected floating point parameter instead of .x."),
])
def test_fused_integration_fix_refuses_bad_coefficients_with_the_value(args, message):
    refused(f"fix nve all lmpflow/nve/sphere {args}", message)


def test_fused_integration_fix_refuses_minimize(jammed):
    """It has no minimisation hook, so the damping would be lost: refused, with the fixes to
    use instead."""
    deck = case.from_data(jammed, "granular", skin=0.2, compress=False).replace(
        "fix nve all nve/sphere\nfix visc all viscous 0.1\n",
        f"plugin load {plugin.path()}\nfix nve all lmpflow/nve/sphere 0.1 0.0\n")
    lmp = session.open_lammps()
    lmp.commands_string(deck)
    with pytest.raises(Exception, match="minimize is not supported .the damping would be lost"):
        lmp.command("minimize 0 1e-8 10 100")
    lmp.close()
