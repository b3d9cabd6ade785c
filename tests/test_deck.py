"""Rendering: golden decks, strict templates, quoting, and the deck under the plain lmp binary."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import jinja2
import pytest

from lmpflow.deck.render import pair_style, processor_grid
from lmpflow.deck.render import render_deck as _render_deck
from lmpflow.deck.templates import lmp_quote, render
from lmpflow.io.folder import PLUGIN as PLUGIN_COPY
from lmpflow.model import config
from lmpflow.simulate import session
from lmpflow.simulate.inputs import resolve
from lmpflow.version import __version__

GOLDEN = Path(__file__).parent / "golden"
PLUGIN = "/opt/lmpflow/lmpflow_hooke.so"
"""The plugin path the golden decks name (an input of rendering, not found by it)."""


def _unversioned(deck: str) -> str:
    """The deck without the package version in its header line."""
    return re.sub(r"\A# ---- lmpflow \S+:", "# ---- lmpflow X:", deck)


def render_deck(scene, resume=None, ranks=1):
    return _render_deck(scene, resolve(scene, plugin_file=PLUGIN, ranks=ranks), resume)


@pytest.mark.parametrize("name", ["default", "chapter"])
@pytest.mark.parametrize("engine", ["granular", "lmpflow"])
def test_golden_decks(name, engine):
    """Decks are compared as text, for both engines, but the header's package version (a
    release changes no deck's meaning); regenerate with tests/golden/regen.py and read the
    diff."""
    text = render_deck(config.load(name, [f"integration.pair={engine}"])).text
    golden = f"{name}.lmp" if engine == "granular" else f"{name}.plugin.lmp"
    assert text.startswith(f"# ---- lmpflow {__version__}: scene {name} ")
    assert _unversioned(text) == _unversioned((GOLDEN / golden).read_text())
    loads = [ln.split()[2] for ln in text.splitlines() if ln.startswith("plugin load")]
    assert set(loads) == ({PLUGIN} if engine == "lmpflow" else set())


@pytest.mark.parametrize("ranks", [1, 2])
@pytest.mark.parametrize("name", ["default", "chapter"])
def test_plugin_deck_differs_from_granular_only_in_the_model_and_contact_computes(name, ranks):
    """The model block (pair, the integration fixes, the images mode's communication), the
    per-contact computes and the adaptive unloading's box fix (the plugin's fix lmpflow/adapt,
    pair granular's fix deform at the floor rate) differ; everything else (stages, observables,
    output, the processor grid on two ranks) is the same text."""
    plugin_deck = render_deck(config.load(name, ["integration.pair=lmpflow"]),
                              ranks=ranks).text.splitlines()
    granular = render_deck(config.load(name, ["integration.pair=granular"]),
                           ranks=ranks).text.splitlines()
    only_plugin = [ln for ln in plugin_deck if ln not in granular]
    only_granular = [ln for ln in granular if ln not in plugin_deck]
    assert {ln.split()[0] for ln in only_plugin} == {"#", "plugin", "pair_style", "pair_coeff",
                                                     "compute", "fix", "newton", "comm_modify"}
    assert "newton          off off" in only_plugin and "newton          on off" in only_granular
    assert "comm_modify     vel no" in only_plugin
    assert "comm_modify     vel yes" in only_granular
    assert {ln.split()[0] for ln in only_granular} == {"#", "pair_style", "pair_coeff",
                                                       "compute", "fix", "variable",
                                                       "newton", "comm_modify"}
    grids = [ln for ln in plugin_deck if ln.startswith("processors")]
    if ranks == 1:
        assert grids == []
    else:
        assert grids and set(grids) == {"processors      2 1 1"}
    assert {ln.split()[1] for ln in only_plugin if ln.startswith("compute")} == {"lf_cpp",
                                                                                 "lf_net"}
    assert {tuple(ln.split()[1:4]) for ln in only_plugin if ln.startswith("fix")} == {
        ("lf_nve", "all", "lmpflow/nve/sphere"), ("lf_deform", "all", "lmpflow/adapt")}
    assert {tuple(ln.split()[1:4]) for ln in only_granular if ln.startswith("fix")} == {
        ("lf_nve", "all", "nve/sphere"), ("lf_visc", "all", "viscous"),
        ("lf_viscr", "all", "viscous/sphere"), ("lf_deform", "all", "deform")}
    # the adaptive stage is the only one whose fix deform the plugin's deck replaces
    adaptive = [s.name for s in config.load(name, []).stages if getattr(s, "max_inertial", None)]
    assert len([ln for ln in only_plugin if "lmpflow/adapt" in ln.split()[3:4]]) == len(adaptive)
    assert "pair_style      lmpflow/hooke images" in only_plugin


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [2, 4, 6])
def test_processor_grid_is_lammps_choice_with_the_splits_first(tmp_path, ranks):
    """On a periodic cube LAMMPS's own grid (``run 0`` under mpiexec -n P, oversubscribed) is
    processor_grid's up to the order of the dimensions, which lmpflow sorts; one process has
    none."""
    deck = tmp_path / "grid.in"
    deck.write_text("region b block 0 10 0 10 0 10\ncreate_box 1 b\nmass 1 1.0\nrun 0\n")
    lmp = Path(sys.executable).parent / "lmp"
    res = subprocess.run(session.mpiexec(ranks) + [str(lmp), "-in", str(deck), "-log", "none"],
                         capture_output=True, text=True, timeout=120, check=True)
    found = re.search(r"(\d+) by (\d+) by (\d+) MPI processor grid", res.stdout)
    lammps = tuple(int(k) for k in found.groups())
    grid = processor_grid(ranks)
    assert sorted(grid, reverse=True) == list(grid) and sorted(lammps) == sorted(grid)
    assert processor_grid(1) is None and processor_grid(12) == (3, 2, 2)


def test_missing_template_value_fails_at_render_time():
    with pytest.raises(jinja2.UndefinedError):
        render("checkpoint.lmp.j2", name="x")


def _line(text: str, head: str) -> list[str]:
    """The tokens after ``head`` on every deck line that starts with it."""
    return [ln.split()[len(head.split()):] for ln in text.splitlines()
            if ln.split()[:len(head.split())] == head.split()]


@pytest.mark.parametrize("engine", ["granular", "lmpflow"])
def test_deck_contains_every_configured_value(engine):
    """Every scene value that reaches LAMMPS, each set to a value of its own, is found in the
    command and the position it belongs to (a swapped or dropped value fails)."""
    over = {"material.kn": 123456.0, "material.kt_over_kn": 0.37, "material.mu": 0.43,
            "material.gamma_n": 1234.5, "material.gammat_over_gamman": 0.29,
            "material.gammab_over_gamman": 0.11, "material.gammabr_over_gamman": 0.03,
            "integration.dt": 0.0021, "integration.skin": 0.17, "integration.newton": False,
            "integration.pair": engine, "output.sample_every": 370,
            "stages.gas.strain_rate": 0.013, "stages.gas.until_phi": 0.51,
            "stages.relax.max_steps": 12345, "stages.relax.until_ke": 3e-9,
            "stages.load.strain_rate": 7e-5, "stages.load.until_p": 0.0213,
            "stages.load.check_every": 17, "stages.load_max.strain_rate": 9e-4,
            "stages.load_max.until_phi": 0.69}
    s = config.load("default", over)
    text = render_deck(s).text
    kn, kt, gn = 123456.0, 0.37 * 123456.0, 1234.5
    coeffs = _line(text, "pair_coeff * *")
    want = (["hooke", repr(kn), repr(gn), "tangential", "linear_history", repr(kt), "0.29",
             "0.43", "damping", "velocity"] if engine == "granular"
            else [repr(kn), repr(gn), repr(kt), "0.29", "0.43"])
    assert coeffs and all(c == want for c in coeffs)
    if engine == "granular":
        assert {tuple(x) for x in _line(text, "fix lf_visc all viscous")} == {(repr(0.11 * gn),)}
        assert {tuple(x) for x in _line(text, "fix lf_viscr all viscous/sphere")} == {
            (repr(0.03 * gn), "scale", "v_lf_r2")}
    else:  # the plugin's fused fix: nve/sphere and both dampings
        assert {tuple(x) for x in _line(text, "fix lf_nve all lmpflow/nve/sphere")} == {
            (repr(0.11 * gn), repr(0.03 * gn))}
        assert not _line(text, "fix lf_visc") and not _line(text, "fix lf_nve all nve/sphere")
    assert {tuple(x) for x in _line(text, "timestep")} == {("0.0021",)}
    assert {tuple(x) for x in _line(text, "neighbor")} == {("0.17", "bin")}
    assert {tuple(x) for x in _line(text, "newton")} == {("off", "off")}
    assert {tuple(x) for x in _line(text, "thermo")} == {("370",)}
    assert all(x[-1] == f"/{kn!r}" or x[-1].endswith(f"/{kn!r}")
               for x in _line(text, "variable lf_p equal"))
    deforms = _line(text, "fix lf_deform all deform 1")
    assert all(x[2] == x[5] == x[8] for x in deforms)  # x, y, z at one true rate
    assert [x[2] for x in deforms[:3]] == [repr(-0.013 / 3), repr(-7e-5 / 3), repr(-9e-4 / 3)]
    assert _line(text, "variable lf_steps_gas equal") == [
        ["ceil(ternary(v_lf_phi<0.51,ln(0.51/v_lf_phi),0)/(0.013*dt))"]]
    assert _line(text, "variable lf_steps_load_max equal") == [
        ["ceil(ternary(v_lf_phi<0.69,ln(0.69/v_lf_phi),0)/(0.0009*dt))"]]
    assert _line(text, "variable lf_stop_load equal") == [["v_lf_p>=0.0213"]]
    assert _line(text, "fix lf_halt all halt 17") == [["v_lf_stop_load", ">", "0.5", "error",
                                                        "continue"]]
    assert _line(text, "variable lf_stop_relax equal") == [['"v_lf_ke_mean<=3e-09"']]
    assert ["12345"] in _line(text, "run")


def test_frictionless_deck_keeps_no_tangential_history():
    """mu = 0: pair granular without history; the plugin with MU = 0 (then it creates no
    history fix: tests/test_plugin.py)."""
    text = render_deck(config.load("default", ["material.mu=0", "integration.pair=granular"])).text
    coeffs = [ln for ln in text.splitlines() if ln.startswith("pair_coeff")]
    assert coeffs and all("linear_nohistory 0.0 0.0" in ln and "linear_history" not in ln
                          for ln in coeffs)
    text = render_deck(config.load("default", ["material.mu=0", "integration.pair=lmpflow"])).text
    coeffs = [ln for ln in text.splitlines() if ln.startswith("pair_coeff")]
    assert coeffs and all(ln.split()[-3:] == ["0.0", "0.0", "0.0"] for ln in coeffs)


@pytest.mark.parametrize("folder", ["a b", "it's here", 'say "hi"', "it's \"both\"", "a#b",
                                    "cost$5", "x&y", "tab\there", "back\\slash", "plain"])
def test_quoting_paths_for_lammps(tmp_path, folder):
    """write_restart and read_restart, as the templates render them, reach exactly the file
    at a path with spaces, quotes of both kinds, comment, variable and shell characters (a
    naive quote fails the double-quote cases, no quote the others)."""
    from lmpflow.simulate import session

    target = tmp_path / folder / "x.restart"
    target.parent.mkdir()
    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\nregion b block 0 5 0 5 0 5\n"
                        "create_box 1 b\ncreate_atoms 1 single 1 1 1\n"
                        "create_atoms 1 single 2 2 2\n")
    lmp.commands_string(render("checkpoint.lmp.j2", name="x", path=str(target)))
    assert [p.name for p in target.parent.iterdir()] == ["x.restart"]
    lmp.command("clear")
    read = render("restart.lmp.j2", name="x", path=str(target), **_model(tmp_path))
    line = next(ln for ln in read.splitlines() if ln.startswith("read_restart"))
    lmp.command(line)
    assert lmp.get_natoms() == 2
    lmp.close()


@pytest.mark.parametrize("bad", ['a"""b', "a\nshell rm -rf /", "a\rb", "pzé/x.restart",
                                 'x/ends with"', '"starts/x'])
def test_unquotable_paths_are_refused(bad):
    """LAMMPS cannot name these (a line break ends the command; write_restart to a non-ASCII
    path fails inside LAMMPS): the quote refuses them, and a restart stage's path is a
    config error naming the key, before any work."""
    with pytest.raises(ValueError, match="cannot quote"):
        lmp_quote(bad)
    with pytest.raises(config.ConfigError, match=r"stages\.r.*path = .*ASCII paths"):
        config.from_dict({"stages": [{"type": "restart", "name": "r", "path": bad},
                                     {"type": "relax", "name": "x", "max_steps": 10}]})


def _model(tmp_path):
    from lmpflow.deck.render import model_context

    scene = config.load("default", ["integration.pair=granular"])
    return model_context(scene, resolve(scene))


def test_restart_path_with_spaces_and_quotes_round_trips(tmp_path):
    """write_restart/read_restart through quoted paths, as the templates render them."""
    from lmpflow.simulate import session

    folder = tmp_path / "dir with space" / "it's"
    folder.mkdir(parents=True)
    target = folder / "x.restart"
    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\nregion b block 0 5 0 5 0 5\n"
                        "create_box 1 b\ncreate_atoms 1 single 1 1 1\n")
    lmp.command(render("checkpoint.lmp.j2", name="x", path=str(target)).splitlines()[-1])
    lmp.command("clear")
    lmp.command(f"read_restart {lmp_quote(target)}")
    assert lmp.get_natoms() == 1
    lmp.close()


@pytest.mark.parametrize("load_max_phi", [0.22, 0.205])
def test_rendered_deck_runs_unchanged_under_plain_lmp(tmp_path, load_max_phi):
    """The saved deck.lmp of a run executes under the lmp binary and reaches the same state
    (an adaptive stage too: tests/test_portable.py), also where a compression's target phi is
    passed before it starts (0.205: the
    load stage ends at 0.21; the driver runs it for 0 steps, and so does the deck, whose step
    count would be negative otherwise: `run -N` is an error)."""
    from lmpflow.io import store
    from lmpflow.simulate import runner

    s = config.load("default", ["particles.n=60", "stages.gas.until_phi=0.2",
                                "stages.relax.max_steps=600", "stages.load.until_p=0.9",
                                "stages.load.max_phi=0.21", "stages.load.strain_rate=1e-2",
                                f"stages.load_max.until_phi={load_max_phi}",
                                "stages.window.strain_rate=1e-2", "stages.window.until_p=0.9",
                                "stages.window.max_phi=0.23", "stages.unload.until_p=0.9",
                                "output.sample_every=200"])
    res = runner.run(s, tmp_path / "run", progress=False)
    lmp_bin = Path(sys.executable).parent / "lmp"
    plain = tmp_path / "plain"
    plain.mkdir()
    shutil.copy(res.out / "initial.data", plain / "initial.data")
    if (res.out / PLUGIN_COPY).exists():  # the plugin's copy the deck loads
        shutil.copy(res.out / PLUGIN_COPY, plain / PLUGIN_COPY)
    (plain / "checkpoints").mkdir()
    shutil.copy(res.out / "deck.lmp", plain / "deck.lmp")
    done = subprocess.run([str(lmp_bin), "-in", "deck.lmp", "-log", "log.lammps"], cwd=plain,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert (plain / "checkpoints" / "pz.restart").exists()
    df = store.read_series(res.out)
    window = df[df["stage"] == [st.name for st in s.stages].index("window")].iloc[-1]
    # thermo lines of the plain run: step time vol phi p ke erot
    lines = [ln.split() for ln in (plain / "log.lammps").read_text().splitlines()]
    rows = {int(ln[0]): ln for ln in lines if len(ln) == 7 and ln[0].isdigit()}
    assert int(window["step"]) in rows
    assert float(rows[int(window["step"])][3]) == pytest.approx(window["phi"], rel=1e-9)
    # load_max ran to the same step in both, or (0.205) for 0 steps in both; the unload runs
    # 0 steps in this scene (its min_phi 0.5 is above phi)
    load_max = df[df["stage"] == [st.name for st in s.stages].index("load_max")]
    if load_max_phi > 0.21:
        assert int(load_max["step"].iloc[-1]) in rows
        assert max(rows) == int(load_max["step"].iloc[-1])
    else:
        assert load_max.empty and max(rows) == int(window["step"])


@pytest.mark.parametrize("written, used", [("granular", "lmpflow"), ("lmpflow/hooke", "granular")])
def test_restart_from_the_other_engine_is_refused(tmp_path, written, used):
    """Each engine stores the springs its own way: crossing over would silently drop them."""
    import json

    (tmp_path / "x.restart").write_bytes(b"")
    (tmp_path / "x.json").write_text(json.dumps({"phi": 0.6, "vsolid": 100.0, "v0": 200.0,
                                                  "pair_style": written}))
    scene = config.from_dict({"integration": {"pair": used}, "stages": [
        {"type": "restart", "name": "r", "path": str(tmp_path / "x.restart")},
        {"type": "relax", "name": "x", "max_steps": 10}]})
    with pytest.raises(config.ConfigError, match=r"stages\.r\.path = .*springs would be lost; "
                                                 r"allowed: integration\.pair = "):
        render_deck(scene)
    # 'auto' continues with the engine that wrote the file
    auto = scene.model_copy(update={"integration": scene.integration.model_copy(
        update={"pair": "auto"})})
    assert pair_style(render_deck(auto)) == written


@pytest.mark.parametrize("written, asked, expect", [
    ("granular", "auto", "granular"),          # a run that fell back stays on pair granular
    ("lmpflow/hooke", "auto", "lmpflow"),
    ("lmpflow/hooke", "lmpflow", "lmpflow"),
    ("granular", "lmpflow", None),             # refused: the springs would be lost
])
def test_a_resumed_run_keeps_the_engine_of_its_checkpoint(tmp_path, written, asked, expect):
    import json

    from lmpflow.simulate.inputs import resumed_scene

    (tmp_path / "last.json").write_text(json.dumps({"phi": 0.5, "pair_style": written}))
    scene = config.load("default", [f"integration.pair={asked}"])
    if expect is None:
        with pytest.raises(config.ConfigError, match="resume checkpoint.*springs would be lost"):
            resumed_scene(scene, tmp_path / "last.restart")
    else:
        assert resumed_scene(scene, tmp_path / "last.restart").integration.pair == expect


def test_the_deform_line_is_the_templates():
    """deck.render.deform_line (the adaptive rate's re-issue, the stability bench's
    compression) is exactly the line the compress and decompress templates render."""
    from lmpflow.deck.render import deform_line

    s = config.load("default", ["integration.pair=granular", "stages.load.strain_rate=7e-5"])
    text = render_deck(s).text
    assert deform_line(-7e-5) in text.splitlines()
    assert deform_line(-7e-5).split()[7] == repr(-7e-5 / 3)
    g = config.load("default", ["integration.pair=granular"])
    assert deform_line(-1e-2) in render_deck(g).text.splitlines()


def test_a_restart_block_with_a_changed_contact_law(tmp_path):
    """The restart block the stability bench runs is the deck's own: unchanged, the block
    render_deck writes for a restart stage; with mu = 1e3 (beyond a scene's range) and no
    damping, those numbers in its pair_coeff and fix; an unknown variable is refused."""
    import json

    from lmpflow.deck.render import restart_block

    (tmp_path / "x.restart").write_bytes(b"")
    (tmp_path / "x.json").write_text(json.dumps({"phi": 0.6, "vsolid": 100.0, "v0": 200.0,
                                                  "pair_style": "lmpflow/hooke"}))
    path = str(tmp_path / "x.restart")
    scene = config.from_dict({"integration": {"pair": "lmpflow"}, "stages": [
        {"type": "restart", "name": "r", "path": path},
        {"type": "relax", "name": "x", "max_steps": 10}]})
    inputs = resolve(scene, plugin_file=PLUGIN)
    assert restart_block(scene, inputs, "r", path) == render_deck(scene).blocks[0].before
    m = scene.material
    text = restart_block(scene, inputs, "trial", path, mu=1e3, gamma_n=0.0, gamma_b=0.0,
                         gamma_br=0.0)
    assert f"pair_coeff      * * {m.kn!r} 0.0 {m.kt!r} {m.gammat_over_gamman!r} 1000.0" in text
    assert "fix             lf_nve all lmpflow/nve/sphere 0.0 0.0" in text
    frictionless = restart_block(scene, inputs, "trial", path, mu=0.0)
    assert f"pair_coeff      * * {m.kn!r} {m.gamma_n!r} 0.0 0.0 0.0" in frictionless
    with pytest.raises(ValueError, match=r"model variables \['friction'\]: unknown"):
        restart_block(scene, inputs, "trial", path, friction=1.0)
