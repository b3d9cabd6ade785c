"""Benchmark machinery: stability verdicts at the bounds, accuracy bookkeeping, presets, speed."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpflow.bench import accuracy, speed, stability
from lmpflow.bench import convergence as cv
from lmpflow.model import config, presets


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


def _protocol(setting, rate, cpu, d_phi, d_c, d_z, complete=True):
    return {"setting": setting, "rate": rate, "cpu_hours": cpu, "complete": complete,
            "max_err_phi_J_unload": d_phi, "max_err_C_J_p0_unload": d_c, "max_err_phi_z": d_z}


def test_presets_are_the_cheapest_protocols_inside_their_tolerances():
    """accurate: 0.005 in phi and 0.1 in C; balanced: 0.01 / 0.3; fast: 0.02 in phi; an
    incomplete protocol is never picked; with none inside, the closest in phi."""
    ps = [_protocol("ladder", 1e-5, 1.2, 0.001, 0.05, 0.001),
          _protocol("ladder", 1e-4, 0.7, 0.006, 0.2, 0.004),
          _protocol("rate 0.001, unload I_v <= 0.001", 1e-3, 0.1, 0.015, 0.8, 0.008),
          _protocol("ladder", 1e-6, 0.05, 0.0, 0.0, 0.0, complete=False)]
    picks = accuracy.pick_presets(ps)
    assert [(picks[k]["rate"], picks[k]["inside"]) for k in ("accurate", "balanced", "fast")] \
        == [(1e-5, True), (1e-4, True), (1e-3, True)]
    none_inside = accuracy.pick_presets(ps[1:])
    assert none_inside["accurate"]["rate"] == 1e-4 and not none_inside["accurate"]["inside"]
    assert accuracy.pick_presets(ps[3:]) == {"accurate": None, "balanced": None, "fast": None}


def test_a_preset_runs_its_protocol():
    """preset_of writes the protocol's time step, rates and unloading; applied to each
    shipped config's unload stage, the bounds are the measured protocol's, whatever that
    config set before (chapter's own slow part does not survive a protocol without one)."""
    def unload(preset):
        return preset["stages"]["unload"]

    def applied(preset, name):
        u = config.load(name, [f"stages.unload.{k}={v!r}" for k, v in unload(preset).items()]
                        ).stage("unload")
        return u.strain_rate, u.max_inertial, u.slow_below_p, u.slow_max_inertial

    dt2 = accuracy.preset_of({"setting": "rate 0.0001, dt x2, unload I_v <= 0.001",
                              "rate": 1e-4, "dt_factor": 2.0, "unload_imax": 1e-3})
    assert dt2["dt_factor"] == 2.0 and unload(dt2) == {
        "max_inertial": 1e-3, "slow_below_p": 2e-3, "slow_max_inertial": 1e-3}
    p = accuracy.preset_of({"setting": "rate 0.001, unload I_v <= 0.001", "rate": 1e-3,
                            "dt_factor": 1.0, "unload_imax": 1e-3})
    assert p["dt_factor"] == 1.0 and unload(p)["max_inertial"] == 1e-3
    assert p["rates"]["load"] == p["rates"]["approach"] == 1e-3
    ladder = accuracy.preset_of({"setting": "ladder", "rate": 1e-5, "dt_factor": 1.0,
                                 "unload_imax": 3e-4})
    assert ladder["rates"]["approach"] == 1e-4 and ladder["rates"]["load"] == 1e-5
    assert ladder["dt_factor"] == 1.0 and unload(ladder)["max_inertial"] == 3e-4
    slow = accuracy.preset_of({"setting": cv.SLOW_SETTING, "rate": 1e-4, "dt_factor": 1.0,
                               "unload_imax": 3e-5})
    hyb = accuracy.preset_of({"setting": cv.HYBRID_SETTING, "rate": 1e-4, "dt_factor": 2.0,
                              "unload_imax": 3e-5})
    assert unload(hyb) == {"strain_rate": 1e-7, "max_inertial": 1e-3, "slow_below_p": 2e-3,
                           "slow_max_inertial": 3e-5}
    for name in ("default", "chapter"):
        for preset, want in ((dt2, (1e-3, 1e-3)), (ladder, (3e-4, 3e-4)),
                             (slow, (3e-5, 3e-5)), (hyb, (1e-3, 3e-5))):
            rate, fast_bound, below, slow_bound = applied(preset, name)
            assert (fast_bound, slow_bound) == want and below == 2e-3, (name, preset)
        assert applied(slow, name)[0] == applied(hyb, name)[0] == 1e-7


def test_shipped_presets_are_the_ones_picked_from_the_recorded_front():
    """inputs/presets/*.toml are what preset_of gives for pick_presets of the committed rate
    ladder (benchmarks/convergence/ladder.csv): re-picked whenever the front changes."""
    import tomllib
    from pathlib import Path

    csv = Path(__file__).resolve().parents[1] / "benchmarks" / "convergence" / "ladder.csv"
    protocols, _ = accuracy.front(pd.read_csv(csv))
    for name, v in accuracy.pick_presets(protocols).items():
        assert v is not None, name
        shipped = tomllib.loads((presets.preset_dir() / f"{name}.toml").read_text())
        assert shipped == accuracy.preset_of(v), name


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


def test_peer_decks_ship_with_the_package_and_match_the_bench(tmp_path):
    """The peer decks are package data (a wheel has no ../shared); the bench's LAMMPS deck
    sets the shipped deck's contact model and every one of its commands but the output ones,
    and the shipped deck itself runs under the real ``lmp`` on a packing the bench makes."""
    from lmpflow.resources import inputs_dir

    assert speed.PEERS == inputs_dir() / "peers"
    for name in ("lig.in", "lmp_granular.in", "yade_bench.py", "README.md"):
        assert (speed.PEERS / name).is_file(), name
    shipped = (speed.PEERS / "lmp_granular.in").read_text().replace("${NP}", "off")

    def token(w):
        try:
            return float(w)  # 1e5 and 100000 are one value
        except ValueError:
            return w

    def commands(text):
        return [tuple(token(w) for w in line.split()) for line in text.splitlines()
                if line.strip() and not line.lstrip().startswith("#")]

    ours = commands(speed.peer_deck())
    output = ("compute", "variable", "thermo", "thermo_style", "thermo_modify", "run")
    theirs = [c for c in commands(shipped) if c[0] not in output]
    assert len(theirs) == 15 and all(c in ours for c in theirs), set(theirs) - set(ours)
    assert ("fix", 3.0, "all", "deform", 1.0, "x", "trate", -1e-6 / 3) == next(
        c for c in theirs if "deform" in c)[:8]
    pack = speed.make_packing(tmp_path, 150, phi=0.62)
    assert speed.time_lmp(pack, shipped, 20, 50) > 0


def test_the_timer_breakdown_is_read_from_lammps_output(tmp_path):
    """The last 'MPI task timing breakdown' (the timed run's) gives each section's %total;
    output without one, or with a section missing, is an error; a real lmp run's sections
    sum to 100 %."""
    table = ("MPI task timing breakdown:\nSection |  min time  |  avg time  |  max time  |"
             "%varavg| %total\n" + "-" * 63 + "\n" +
             "\n".join(f"{k:<8}| 0.1 | 0.1 | 0.1 |   0.0 | {v}" for k, v in zip(
                 speed.TIMER_SECTIONS, (70.0, 3.0, 11.0, 0.5, 10.0, 5.5))) + "\n\nNlocal: 1\n")
    warm = table.replace("70.0", "50.0").replace("5.5", "25.5")
    got = speed.timer_breakdown(warm + "\nLoop time of 1 on 1 procs\n" + table)
    assert got == dict(zip(speed.TIMER_SECTIONS, (70.0, 3.0, 11.0, 0.5, 10.0, 5.5)))
    with pytest.raises(RuntimeError, match="no timing breakdown"):
        speed.timer_breakdown("Loop time of 1 on 1 procs")
    with pytest.raises(RuntimeError, match="lacks \\['Other'\\]"):
        speed.timer_breakdown(table.split("Other")[0])
    pack = speed.make_packing(tmp_path, 150, phi=0.62)
    real = speed.timer_breakdown(speed.run_lmp(pack, speed.peer_deck(), 20, 200))
    assert sum(real.values()) == pytest.approx(100.0, abs=0.1) and real["Pair"] > 0


def test_an_interrupted_packing_is_built_again(tmp_path):
    """A bench killed while it built its packing leaves a run folder and no packing.data: the
    next bench builds the packing again instead of refusing the folder."""
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "state.json").write_text('{"status": "running"}')
    pack = speed.make_packing(tmp_path, 150, phi=0.62)
    assert (pack / "packing.data").exists()


def test_the_kernel_deck_freezes_the_list_and_counts_its_contacts(tmp_path):
    """The kernel bench's deck (issue 14, item 2) under the real lmp: the atoms do not move,
    so the list is built once (at set-up) and never again; its touching pairs are those that
    an independent count from the packing's positions and radii gives (scipy's k-d tree,
    periodic), and fewer than the neighbour entries; the per-entry and per-contact times are
    the Pair time over steps and over those counts."""
    from scipy.spatial import cKDTree

    pack = speed.make_packing(tmp_path, 150, phi=0.62)
    text = speed.run_lmp(pack, speed.kernel_deck(), 0, 200)
    assert re.findall(r"Neighbor list builds = (\d+)", text)[-1] == "0"
    k = speed.kernel_time(text)
    lines = (pack / "packing.data").read_text().splitlines()
    lo, hi = (float(v) for v in next(ln for ln in lines if "xlo xhi" in ln).split()[:2])
    start = lines.index("Atoms # sphere") + 2
    atoms = np.array([[float(v) for v in ln.split()[:7]] for ln in lines[start:start + 150]])
    x, r = atoms[:, 4:7] - lo, atoms[:, 2] / 2
    pairs = cKDTree(x, boxsize=hi - lo).query_pairs(2 * r.max(), output_type="ndarray")
    dist = np.linalg.norm((x[pairs[:, 0]] - x[pairs[:, 1]] + (hi - lo) / 2) % (hi - lo)
                          - (hi - lo) / 2, axis=1)
    assert k["contacts"] == (dist < r[pairs[:, 0]] + r[pairs[:, 1]]).sum() > 50
    assert k["contacts"] < k["entries"] and k["steps"] == 200
    assert k["ns_per_entry"] == pytest.approx(1e9 * k["pair_s"] / 200 / k["entries"])
    with pytest.raises(RuntimeError, match="not the output of a kernel deck"):
        speed.kernel_time("Loop time of 1 on 1 procs for 10 steps with 5 atoms")


def test_speed_timers_run_the_real_executables(tmp_path):
    """The timers read LAMMPS's own account of the run they time: plain lmp's output holds the
    warm-up and the timed run, and the rate is the timed run's steps over its Loop time, read
    here from the same output; an lmpflow run does exactly the steps asked for, as its state
    file and its LAMMPS log both count them. No wall-clock inequality: on a loaded machine
    every wall time moves."""
    pack = speed.make_packing(tmp_path, 150, phi=0.62)
    assert (pack / "packing.data").exists()
    text = speed.run_lmp(pack, speed.peer_deck(), 50, 200)
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps", text)
    assert [int(n) for _, n in loops][-2:] == [50, 200]  # the warm-up, then the timed run
    assert speed.loop_steps(text) == sum(int(n) for _, n in loops)
    assert speed.loop_rate(text, 200) == 200 / float(loops[-1][0])
    with pytest.raises(RuntimeError, match="ran 200 steps, not 250"):
        speed.loop_rate(text, 250)
    ran = {}
    for n in (100, 3100):  # the lmpflow run does exactly the steps asked for
        ran[n], _ = speed.lmpflow_wall(pack, n, 1)
        assert abs(ran[n] - n) <= 1
        log = (pack / "speed-run" / "log.lammps").read_text()
        assert speed.loop_steps(log) == ran[n]  # LAMMPS's count of the chunks' steps
    assert abs(ran[3100] - ran[100] - 3000) <= 2  # what time_lmpflow divides by
    with pytest.raises(RuntimeError, match="Loop time"):
        speed.loop_rate("no timing here")
    log = ("Loop time of 0.5 on 1 procs for 50 steps with 150 atoms\n"
           "Loop time of 2.5 on 1 procs for 1000 steps with 150 atoms\n")
    assert speed.loop_rate(log) == 400.0  # the timed run, not the warm-up
    assert speed.loop_seconds(log) == 3.0 and speed.loop_seconds("no timing here") == 0
    assert speed.loop_steps(log) == 1050 and speed.loop_steps("no timing here") == 0
    assert speed.neighbor_entries("Total # of neighbors = 7\nTotal # of neighbors = 9") == 9
    with pytest.raises(RuntimeError, match="Total # of neighbors"):
        speed.neighbor_entries(log)
    with pytest.raises(RuntimeError, match="ran 1000 steps, not 200"):
        speed.loop_rate(log, 200)
    exe, env = speed.lmp_binary()  # the executable itself, not the bin/lmp wrapper script
    assert exe.read_bytes()[:4] == b"\x7fELF"
    out = subprocess.run([str(exe), "-h"], env=env, capture_output=True, text=True, check=True)
    assert "Large-scale Atomic/Molecular Massively Parallel Simulator" in out.stdout


def _analysis(name: str):
    """A script of ``analysis/`` as a module."""
    import importlib.util

    path = Path(__file__).parents[1] / "analysis" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _scaling_model():
    return _analysis("scaling_model")


def test_bench_core_pairs_rounds_and_times_samples_on_both_paths(tmp_path):
    """The per-round ratio (median and range), and the sample timing: every sample read from
    the plugin's compute in the default run, none with the compute switched off (the bench
    raises if the switch did not take effect), and the switch undone afterwards."""
    from lmpflow.model import config
    from lmpflow.simulate import observe, runner

    core = _analysis("bench_core")
    assert core.paired([2.0, 3.3, 1.1], [1.0, 3.0, 1.0]) == "1.100 (1.100-2.000)"
    scene = core.without_adaptive(config.load("default", [
        "particles.n=60", "stages.relax.max_steps=1000", "stages.load.strain_rate=1e-2",
        "stages.load_max.until_phi=0.6", "stages.window.strain_rate=1e-2",
        "integration.pair=lmpflow"]))
    names = (runner.NETWORK_COMPUTE, runner.network_vector)
    for native in (True, False):
        spent, n, wall = core.sample_cost(scene, tmp_path / str(native), native)
        assert n > 10 and 0 < spent < wall
    # the switch undone: the driver's names are the observe module's objects again
    assert runner.NETWORK_COMPUTE == names[0] == observe.NETWORK_COMPUTE
    assert runner.network_vector is names[1] is observe.network_vector


def test_scaling_model_ghost_geometry_is_the_shell_volume():
    """Ghosts per subdomain: rho [prod(l + 2 r_c) - prod(l)]; those of spheres owned elsewhere:
    none on one process, all where every dimension is split, the two r_c slabs across the
    split face for a 2 x 1 x 1 grid; the messages: 4 per split dimension (positions from
    LAMMPS, velocities from the plugin, both ways); the grid is lmpflow's decks'."""
    m = _scaling_model()
    n, side, rc = 8000, 20.0, 3.0
    rho = n / side**3
    assert m.ghosts(n, (side,) * 3, (1, 1, 1), rc) == pytest.approx(
        rho * ((side + 2 * rc) ** 3 - side**3))
    assert m.remote_ghosts(n, (side,) * 3, (1, 1, 1), rc) == pytest.approx(0.0, abs=1e-9)
    assert m.remote_ghosts(n, (side,) * 3, (2, 2, 2), rc) == pytest.approx(
        m.ghosts(n, (side,) * 3, (2, 2, 2), rc))
    assert m.remote_ghosts(n, (side,) * 3, (2, 1, 1), rc) == pytest.approx(
        rho * 2 * rc * (side + 2 * rc) ** 2)
    assert m.exchange(n, (side,) * 3, (2, 2, 1), rc)[0] == 8
    assert m.grid_of(8) == (2, 2, 2) and m.grid_of(1) == (1, 1, 1) and m.grid_of(2) == (2, 1, 1)


def test_scaling_model_reads_lammps_decomposition_lines():
    m = _scaling_model()
    text = ("  1 by 1 by 2 MPI processor grid\n"
            "Nlocal:           2048 ave        2051 max        2045 min\n"
            "Nghost:         2076.5 ave        2093 max        2060 min\n")
    assert m.grid(text) == (1, 1, 2)
    assert m.histogram(text, "Nghost") == (2076.5, 2093.0)
    with pytest.raises(ValueError, match="Neighs"):
        m.histogram(text, "Neighs")


def test_smaller_packings_are_timed_over_the_same_atom_steps():
    assert speed.steps_at(speed.LARGEST, 4000) == 4000
    assert speed.steps_at(1000, 4000) == 16000 and speed.steps_at(8192, 4000) == 4000


def test_sections_are_appended_once_and_replaced_in_place():
    """analysis/sections.py: a committed section goes to the end of BENCHMARKS.md, and a
    second merge replaces it (up to the next heading of its level), keeping what follows."""
    merge = _analysis("sections").merge
    text = "# Benchmarks\n\n## A\nold a\n\n## B\nb\n"
    assert merge(text, "## C\nc\n").endswith("## B\nb\n\n## C\nc\n")
    again = merge(text, "## A\nnew a\n### sub\nx\n")
    assert again == "# Benchmarks\n\n## A\nnew a\n### sub\nx\n\n## B\nb\n"
    assert merge(again, "## A\nnew a\n### sub\nx\n") == again
    other = "## A\nold a\n### by another script\ny\n## B\nb\n"  # its subsection stays
    assert merge(other, "## A\nnew a\n") == "## A\nnew a\n\n### by another script\ny\n## B\nb\n"


def test_section_links_are_rewritten_relative_to_the_target(tmp_path):
    """A section's link to a file beside it (``![f](front.png)``) still resolves once the
    section is merged into a file in another folder; web links, anchors and links to files
    that do not exist are left alone."""
    relink = _analysis("sections").relink
    folder = tmp_path / "benchmarks" / "multirate"
    folder.mkdir(parents=True)
    (folder / "front.png").write_bytes(b"png")
    (folder / "first.md").write_text("# x\n")
    text = "![f](front.png) [w](https://x.org/a.png) [m](missing.png) [a](first.md#x) [h](#h)"
    out = relink(text, folder / "front.md", tmp_path / "BENCHMARKS.md")
    assert out == ("![f](benchmarks/multirate/front.png) [w](https://x.org/a.png) "
                   "[m](missing.png) [a](benchmarks/multirate/first.md#x) [h](#h)")
    assert (tmp_path / "benchmarks/multirate/front.png").exists()
