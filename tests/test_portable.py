"""The saved deck is portable: a run folder runs under plain ``lmp`` from anywhere and takes the
run's steps, also through a stage whose rate adapts to the pressure (the plugin's
``fix lmpflow/adapt``), to the last bit.

Through the real LAMMPS (the wheel's ``lmp`` executable) on a 60-sphere packing: compressed to
p = 0.01 and unloaded at a rate adapted to I_v <= 1e-2 (2e-3 below p = 1e-3) until p <= 1e-6,
a few seconds. Under plain ``lmp`` such a stage used to run at its floor rate (the driver set
the rate between chunks): 1e-5 here, where the adapted rate reaches 2e-3.
"""

from __future__ import annotations

import math
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lmpflow.deck.folder import READ_ONLY, install_plugin, write_beside
from lmpflow.deck.render import beside, render_deck
from lmpflow.io import store
from lmpflow.io.folder import DATA, DECK, DUMP, PLUGIN
from lmpflow.model import config, physics
from lmpflow.simulate.inputs import resolve

LMP = Path(sys.executable).parent / "lmp"
FINAL = "LMPFLOW_FINAL"


def _scene(**stage: object) -> config.Scene:
    d = config.load("default", []).to_dict()
    d["particles"]["n"] = 60
    d["integration"]["pair"] = "lmpflow"
    d["output"].update(sample_every=200, contacts_every=2000, checkpoint_every=0, dump_every=400)
    unload = {"type": "decompress", "name": "unload", "strain_rate": 1e-5, "max_inertial": 1e-2,
              "max_rate": 1e-2, "slow_below_p": 1e-3, "slow_max_inertial": 2e-3,
              "until_p": 1e-6, "min_phi": 0.4, **stage}
    d["stages"] = [{"type": "generate", "phi": 0.3, "velocity": 0.01},
                   {"type": "compress", "name": "load", "strain_rate": 1e-2, "until_p": 0.01},
                   unload]
    return config.from_dict(d)


def _plain(folder: Path, scene: config.Scene) -> tuple[list[int], float, float, int]:
    """Run ``folder``'s deck with the plain ``lmp`` from the folder (``lmp -in deck.lmp``, the
    deck included unchanged, then one print of the final step, volume and pressure to 17
    digits): the steps of each run command, the final phi, p and step. phi and p are formed as
    lmpflow's series forms them (v_lf_phi and v_lf_p themselves would print rounded: LAMMPS
    passes an equal-style variable to an expression as text of 15 digits)."""
    (folder / "after.lmp").write_text(
        f"include {DECK}\nprint \"{FINAL} $(step) $(vol:%.17g) $(c_lf_press:%.17g)\"\n")
    done = subprocess.run([str(LMP), "-in", "after.lmp", "-log", "plain.log"], cwd=folder,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    log = (folder / "plain.log").read_text()
    runs = [int(n) for n in re.findall(r"^Loop time of \S+ on \d+ procs for (\d+) steps", log,
                                       re.M)]
    step, vol, press = re.findall(rf"^{FINAL} (\S+) (\S+) (\S+)$", log, re.M)[-1]
    vsolid = resolve(scene).vsolid      # the deck's lf_phi: vsolid/vol, vsolid at full precision
    return (runs, vsolid / float(vol), float(press) * scene.particles.d / scene.material.kn,
            int(step))


def _commands(deck: str) -> list[str]:
    return [ln for ln in deck.splitlines() if ln.strip() and not ln.startswith("#")]


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    from lmpflow.simulate import runner

    out = tmp_path_factory.mktemp("portable") / "run"
    runner.run(_scene(), out, progress=False)
    return out


def test_the_run_folder_runs_under_plain_lmp_with_the_runs_steps(adaptive_run, tmp_path):
    """A copy of the run folder's deck, data and plugin (nothing else) in another place: plain
    ``lmp`` takes the steps of each stage that lmpflow took, through the adaptive unloading, and
    ends on the same phi and p to the last bit; the dumps are byte for byte the same."""
    run = adaptive_run
    copy = tmp_path / "elsewhere" / "copy"
    copy.mkdir(parents=True)
    for name in (DECK, DATA, PLUGIN):
        shutil.copy2(run / name, copy / name)
    runs, phi, p, last = _plain(copy, _scene())

    df = store.read_series(run)
    names = [s.name for s in _scene().stages]
    ends = [int(df[df["stage"] == names.index(n)]["step"].iloc[-1]) for n in ("load", "unload")]
    # the deck's run commands: the set-up's run 0, then load and unload
    assert runs == [0, ends[0], ends[1] - ends[0]]
    final = df.iloc[-1]
    assert last == ends[1] == int(final["step"])
    assert phi == final["phi"] and p == final["p"]      # bitwise
    assert p <= 1e-6 < df[df["stage"] == 2]["p"].iloc[-2]
    assert (copy / DUMP).read_bytes() == (run / DUMP).read_bytes()


def test_the_adaptive_stage_follows_the_inertial_bound(adaptive_run):
    """The unloading's series: each sample's rate is the law's (physics.adaptive_rate) at the
    pressure of the sample before it, on the grid r_min 2^(k/4), from the fast bound down to the
    slow one below p = 1e-3 and to the floor; the run is ~100x shorter than at the floor rate."""
    df = store.read_series(adaptive_run)
    un = df[df["stage"] == 2]
    s = _scene()
    st = s.stages[2]
    m = s.material
    rates = -un["strain_rate"].to_numpy()        # decompression: stored negative
    p_before = np.concatenate([[df[df["stage"] == 1]["p"].iloc[-1]], un["p"].to_numpy()[:-1]])
    for rate, p in zip(rates, p_before, strict=True):
        bound = st.slow_max_inertial if p < st.slow_below_p else st.max_inertial
        assert rate == physics.adaptive_rate(bound, s.particles.d, m.density, p, m.kn,
                                             st.strain_rate, st.max_rate)
    k = np.log2(rates / st.strain_rate) * 4
    assert np.allclose(k, np.round(k), atol=1e-9)
    assert rates.max() > 100 * st.strain_rate and len(set(rates)) > 5
    steps = int(un["step"].iloc[-1] - df[df["stage"] == 1]["step"].iloc[-1])
    strain = math.log(un["phi"].iloc[0] / un["phi"].iloc[-1])
    assert steps < strain / (st.strain_rate * s.integration.dt) / 20


class Killed(BaseException):
    """Stands for SIGKILL (no handler of the driver's sees it)."""


def test_a_run_killed_inside_the_adaptive_stage_resumes_to_its_steps(tmp_path):
    """With cadence checkpoints inside the unloading, a run killed there and resumed takes the
    uninterrupted run's steps and rows: the fix lmpflow/adapt defined again after read_restart
    decides at the checkpoint's step (a decision step) the rate the running fix decided, and
    both start a new segment there (every set-up does). phi at matching steps is the same to
    the last bit; p differs by roundoff only (the set-up sorts the atoms again). The fix keeps
    nothing in restart files: a fix that did would be taken back by no fix here (LAMMPS drops a
    restart file's fix state at the resume block's ``run 0``, before the stage defines it)."""
    from lmpflow.simulate import runner
    from lmpflow.simulate.hooks import RunHooks

    s = _scene()
    s = s.model_copy(update={"output": s.output.model_copy(update={"checkpoint_every": 2000})})
    runner.run(s, tmp_path / "ref", progress=False)
    seen = {"unload": 0}

    def kill(row: dict[str, float]) -> None:
        if row["stage"] == 2:
            seen["unload"] += 1
            if seen["unload"] == 30:
                raise Killed()

    with pytest.raises(Killed):
        runner.run(s, tmp_path / "run", progress=False, hooks=RunHooks(after_record=kill))
    assert list((tmp_path / "run").glob("deck.resume-*.lmp")) == []
    runner.run(None, tmp_path / "run", resume=True, progress=False)
    resumed = [int(f.name.split("-")[1].split(".")[0])
               for f in (tmp_path / "run").glob("deck.resume-*.lmp")]
    a, b = store.read_series(tmp_path / "ref"), store.read_series(tmp_path / "run")
    un = a[a["stage"] == 2]
    assert len(resumed) == 1 and un["step"].iloc[0] < resumed[0] < un["step"].iloc[-1]
    for col in ("stage", "step", "strain_rate", "phi"):
        np.testing.assert_array_equal(b[col].to_numpy(), a[col].to_numpy(), err_msg=col)
    # roundoff grown over ~10^4 steps: 2e-13 measured, against p up to 0.01
    np.testing.assert_allclose(b["p"].to_numpy(), a["p"].to_numpy(), rtol=0, atol=1e-10)


def test_the_run_deck_names_no_absolute_path(adaptive_run):
    """The deck's commands name files relative to its folder: the data file and the plugin's
    copy (a read-only copy of the built plugin, a file of its own: not the cache's inode)."""
    deck = (adaptive_run / DECK).read_text()
    assert f"plugin load     ./{PLUGIN}" in _commands(deck)
    named = [ln.split()[-1] if ln.startswith(("plugin", "read_data")) else ln.split()[5]
             for ln in _commands(deck) if ln.startswith(("plugin", "read_data", "dump "))]
    assert named == [DATA, f"./{PLUGIN}", DUMP]
    assert str(adaptive_run) not in "\n".join(_commands(deck))
    built = Path(resolve(_scene()).plugin)
    assert (adaptive_run / PLUGIN).read_bytes() == built.read_bytes()
    copy, cached = (adaptive_run / PLUGIN).stat(), built.stat()
    assert (copy.st_dev, copy.st_ino) != (cached.st_dev, cached.st_ino) and copy.st_nlink == 1
    assert stat.S_IMODE(copy.st_mode) == READ_ONLY


def test_render_writes_what_the_deck_reads(tmp_path):
    """``write_beside`` (``lmpflow render -o``) writes the deck, the gas it reads and the
    plugin's copy: the folder runs under plain lmp (a short scene: the load stage only), and
    its gas is the run's (the same particles and seed)."""
    s = _scene().model_copy(update={"stages": _scene().stages[:2]})
    inputs = beside(resolve(s), PLUGIN)
    written = write_beside(tmp_path / "d" / DECK, render_deck(s, inputs).text, s, inputs)
    assert [p.name for p in written] == [DECK, DATA, PLUGIN]
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == [DECK, DATA, PLUGIN]
    runs, phi, p, _ = _plain(tmp_path / "d", s)
    assert runs[0] == 0 and runs[1] > 0 and p >= 0.01 and 0.5 < phi < 0.75


def test_granular_adaptive_decks_say_they_are_not_portable():
    """pair granular has no fix lmpflow/adapt: its deck keeps fix deform at the floor rate and
    says so; the plugin's deck adapts inside LAMMPS and loads no copy unless asked to."""
    g = _scene().model_copy(update={"integration": _scene().integration.model_copy(
        update={"pair": "granular"})})
    text = render_deck(g, resolve(g)).text
    assert "lmpflow/adapt" not in "\n".join(_commands(text))
    assert "under plain lmp this stage runs at its minimum rate 1e-05" in text
    plugin = render_deck(_scene(), resolve(_scene())).text
    assert "fix             lf_deform all lmpflow/adapt 200 expand rate 1e-05 0.01" in plugin
    assert install_plugin(resolve(_scene()), Path("/nonexistent")) is None


def test_a_rendered_deck_runs_under_plain_lmp_in_a_fresh_folder(tmp_path):
    """`lmpflow render -o DIR/deck.lmp` then `cd DIR && lmp -in deck.lmp`, with no
    checkpoints/ folder made by hand: the deck makes it (the new-user trial's plain run
    stopped at the first checkpoint stage, "Cannot open restart file")."""
    from lmpflow.bench.speed import lmp_binary

    root = Path(__file__).resolve().parents[1]
    exe = Path(sys.executable).parent / "lmpflow"
    subprocess.run([str(exe), "render", str(root / "docs/guide/examples/first.toml"), "-o",
                    str(tmp_path / "deck.lmp")], check=True, capture_output=True)
    assert not (tmp_path / "checkpoints").exists()
    lmp, env = lmp_binary()
    done = subprocess.run([str(lmp), "-in", "deck.lmp", "-screen", "none"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert (tmp_path / "checkpoints" / "pz.restart").stat().st_size > 0
