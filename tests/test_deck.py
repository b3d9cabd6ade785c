"""Rendering: golden decks, strict templates, quoting, and the deck under the plain lmp binary."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import jinja2
import pytest

from lmpflow import config
from lmpflow.deck import pair_style
from lmpflow.deck import render_deck as _render_deck
from lmpflow.inputs import resolve
from lmpflow.templates import _lmp_quote, render

GOLDEN = Path(__file__).parent / "golden"
PLUGIN = "/opt/lmpflow/lmpflow_hooke.so"
"""The plugin path the golden decks name (an input of rendering, not found by it)."""


def render_deck(scene, resume=None):
    return _render_deck(scene, resolve(scene, plugin_file=PLUGIN), resume)


@pytest.mark.parametrize("name", ["default", "chapter"])
@pytest.mark.parametrize("engine", ["granular", "lmpflow"])
def test_golden_decks(name, engine):
    """Decks are compared as text, for both engines; regenerate with tests/golden/regen.py
    and read the diff."""
    text = render_deck(config.load(name, [f"integration.pair={engine}"])).text
    golden = f"{name}.lmp" if engine == "granular" else f"{name}.plugin.lmp"
    assert text == (GOLDEN / golden).read_text()
    loads = [ln.split()[2] for ln in text.splitlines() if ln.startswith("plugin load")]
    assert set(loads) == ({PLUGIN} if engine == "lmpflow" else set())


@pytest.mark.parametrize("name", ["default", "chapter"])
def test_plugin_deck_differs_from_granular_only_in_the_model_and_contact_computes(name):
    plugin_deck = render_deck(config.load(name, ["integration.pair=lmpflow"])).text.splitlines()
    granular = render_deck(config.load(name, ["integration.pair=granular"])).text.splitlines()
    only_plugin = [ln for ln in plugin_deck if ln not in granular]
    only_granular = [ln for ln in granular if ln not in plugin_deck]
    assert {ln.split()[0] for ln in only_plugin} == {"#", "plugin", "pair_style", "pair_coeff",
                                                     "compute"}
    assert {ln.split()[0] for ln in only_granular} == {"pair_style", "pair_coeff", "compute"}
    assert {ln.split()[1] for ln in only_plugin if ln.startswith("compute")} == {"lf_cpp"}
    assert "pair_style      lmpflow/hooke" in only_plugin


def test_missing_template_value_fails_at_render_time():
    with pytest.raises(jinja2.UndefinedError):
        render("checkpoint.lmp.j2", name="x")


def test_deck_contains_every_configured_value():
    s = config.load("default", ["material.mu=0.37", "material.kt_over_kn=0.5",
                                "material.gamma_n=2000", "integration.dt=0.002",
                                "integration.pair=lmpflow"])
    text = render_deck(s).text
    assert "pair_coeff      * * 100000.0 2000.0 50000.0 0.2 0.37" in text
    g = config.load("default", ["material.mu=0.37", "material.kt_over_kn=0.5",
                                "material.gamma_n=2000", "integration.pair=granular"])
    assert "hooke 100000.0 2000.0 tangential linear_history 50000.0 0.2 0.37 damping velocity" \
        in render_deck(g).text
    assert "fix             lf_visc all viscous 200.0" in text
    assert "fix             lf_viscr all viscous/sphere 40.0 scale v_lf_r2" in text
    assert "timestep        0.002" in text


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


@pytest.mark.parametrize("path", ["a b/c.restart", "it's here/x.restart", 'say "hi"/x'])
def test_quoting_paths_for_lammps(path):
    q = _lmp_quote(path)
    assert path in q and q[0] == '"'


def test_restart_path_with_spaces_and_quotes_round_trips(tmp_path):
    """write_restart/read_restart through quoted paths, as the templates render them."""
    from lmpflow import session

    folder = tmp_path / "dir with space" / "it's"
    folder.mkdir(parents=True)
    target = folder / "x.restart"
    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\nregion b block 0 5 0 5 0 5\n"
                        "create_box 1 b\ncreate_atoms 1 single 1 1 1\n")
    lmp.command(render("checkpoint.lmp.j2", name="x", path=str(target)).splitlines()[-1])
    lmp.command("clear")
    lmp.command(f"read_restart {_lmp_quote(target)}")
    assert lmp.get_natoms() == 1
    lmp.close()


def test_rendered_deck_runs_unchanged_under_plain_lmp(tmp_path):
    """The saved deck.lmp of a run executes under the lmp binary and reaches the same state
    (up to the last stage with a fixed rate: an adaptive stage runs at its minimum rate under
    plain lmp)."""
    from lmpflow import runner, store

    s = config.load("default", ["particles.n=60", "stages.gas.until_phi=0.2",
                                "stages.relax.max_steps=600", "stages.load.until_p=0.9",
                                "stages.load.max_phi=0.21", "stages.load.strain_rate=1e-2",
                                "stages.load_max.until_phi=0.22",
                                "stages.window.strain_rate=1e-2", "stages.window.until_p=0.9",
                                "stages.window.max_phi=0.23", "stages.unload.until_p=0.9",
                                "output.sample_every=200"])
    res = runner.run(s, tmp_path / "run", progress=False)
    lmp_bin = Path(sys.executable).parent / "lmp"
    plain = tmp_path / "plain"
    plain.mkdir()
    shutil.copy(res.out / "initial.data", plain / "initial.data")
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
    assert max(rows) > int(window["step"])  # the unload stage ran too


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

    from lmpflow.inputs import resumed_scene

    (tmp_path / "last.json").write_text(json.dumps({"phi": 0.5, "pair_style": written}))
    scene = config.load("default", [f"integration.pair={asked}"])
    if expect is None:
        with pytest.raises(config.ConfigError, match="resume checkpoint.*springs would be lost"):
            resumed_scene(scene, tmp_path / "last.restart")
    else:
        assert resumed_scene(scene, tmp_path / "last.restart").integration.pair == expect
