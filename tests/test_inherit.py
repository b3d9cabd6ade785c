"""Scenes that inherit (``base = ...`` in a scene file) and what a preset changes.

Each rule of :mod:`lmpflow.model.inherit` is checked on the shipped ``default`` scene: the
resolved scene equals the one written out in full, and every error names the base and the
stage.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from lmpflow.model import config, inherit, presets

BIN = Path(sys.executable).parent


def _scene(tmp_path: Path, text: str, name: str = "s.toml") -> config.Scene:
    path = tmp_path / name
    path.write_text(text)
    return config.load(path)


def _full(**changes) -> config.Scene:
    """``default`` with ``changes`` applied by hand to its raw dict."""
    raw = config.read_raw("default")
    for fn in changes.values():
        fn(raw)
    return config.from_dict(raw)


def test_a_base_alone_is_its_base(tmp_path):
    assert _scene(tmp_path, 'base = "default"\n').to_dict() == \
        config.load("default").to_dict()


def test_tables_merge_and_stages_update_remove_add_replace(tmp_path):
    got = _scene(tmp_path, """base = "default"
name = "soft"
[material]
mu = 0.3
[[stages]]
name = "window"
strain_rate = 1e-6
[[stages]]
name = "unload"
remove = true
[[stages]]
name = "hold"
type = "relax"
after = "window"
max_steps = 20000
[[stages]]
name = "relax"
type = "relax"
max_steps = 777
[[stages]]
name = "first"
type = "relax"
before = "gas"
max_steps = 5
""")

    def edit(raw):
        raw["name"] = "soft"
        raw["material"]["mu"] = 0.3
        names = config.stage_names(raw)
        raw["stages"][names.index("window")]["strain_rate"] = 1e-6
        raw["stages"][names.index("relax")] = {"name": "relax", "type": "relax",
                                               "max_steps": 777}
        raw["stages"].insert(names.index("window") + 1,
                             {"name": "hold", "type": "relax", "max_steps": 20000})
        del raw["stages"][names.index("unload") + 1]
        raw["stages"].insert(names.index("gas"),
                             {"name": "first", "type": "relax", "max_steps": 5})

    want = _full(edit=edit)
    assert got.to_dict() == want.to_dict()
    assert [s.name for s in got.stages][-2:] == ["window", "hold"]
    assert got.stage("relax").until_ke == want.stage("relax").until_ke  # replaced whole


def test_a_base_given_as_a_path_beside_the_file_and_a_chain(tmp_path):
    (tmp_path / "soft.toml").write_text('base = "default"\n[material]\nmu = 0.3\n')
    got = _scene(tmp_path, 'base = "soft.toml"\n[particles]\nn = 200\n', "child.toml")
    assert (got.material.mu, got.particles.n) == (0.3, 200)


@pytest.mark.parametrize("text, words", [
    ('base = "nosuch"\n', ["base = 'nosuch'", "no such file"]),
    ('base = 5\n', ["base = 5", "shipped config name"]),
    ('base = "default"\n[[stages]]\nname = "nosuch"\nstrain_rate = 1e-6\n',
     ["'nosuch'", "base = 'default'", "no stage 'nosuch' to update", "window"]),
    ('base = "default"\n[[stages]]\nname = "nosuch"\nremove = true\n',
     ["'nosuch'", "base = 'default'", "remove = true"]),
    ('base = "default"\n[[stages]]\nname = "window"\nremove = true\nstrain_rate = 1\n',
     ["'window'", "remove = true with other keys"]),
    ('base = "default"\n[[stages]]\nname = "x"\ntype = "relax"\nafter = "nosuch"\n',
     ["'x'", "after = 'nosuch': no such stage"]),
    ('base = "default"\n[[stages]]\nname = "window"\nafter = "gas"\n',
     ["'window'", "moves no existing stage"]),
    ('base = "default"\nstages = 3\n', ["stages", "base = 'default'"]),
])
def test_errors_name_the_base_and_the_stage(tmp_path, text, words):
    with pytest.raises(config.ConfigError) as err:
        _scene(tmp_path, text)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_a_cycle_is_refused(tmp_path):
    (tmp_path / "a.toml").write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(config.ConfigError, match="a cycle"):
        config.load(tmp_path / "a.toml")


def test_merge_changes_neither_input():
    base = {"material": {"mu": 1}, "stages": [{"name": "a", "type": "relax"}]}
    child = {"material": {"kn": 2}, "stages": [{"name": "a", "max_steps": 3}]}
    out = inherit.merge(base, child, "b")
    assert out == {"material": {"mu": 1, "kn": 2},
                   "stages": [{"name": "a", "type": "relax", "max_steps": 3}]}
    assert base["stages"] == [{"name": "a", "type": "relax"}] and "base" not in out


def test_a_partial_scene_without_base_says_how_to_inherit(tmp_path):
    with pytest.raises(config.ConfigError, match='base = "default"'):
        _scene(tmp_path, "[material]\nmu = 0.3\n")


def test_preset_changes_list_every_key_and_the_stages_it_cannot_reach():
    raw = config.read_raw("default")
    done, skipped = presets.changes("fast", raw)
    by_key = {k: (a, b) for k, a, b in done}
    assert by_key["stages.load_max.strain_rate"] == (1e-3, 1e-4)
    assert by_key["integration.dt"][1] == pytest.approx(2 * 0.0037)
    assert "approach" in skipped
    # what it lists is what load applies
    scene = config.load("default", preset="fast")
    assert scene.stage("load_max").strain_rate == by_key["stages.load_max.strain_rate"][1]


def test_info_shows_the_resolved_stages_and_the_preset_diff(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "default"\n[[stages]]\nname = "window"\nstrain_rate = 1e-6\n')
    done = subprocess.run([str(BIN / "lmpflow"), "info", str(path), "--preset", "fast",
                           "--set", "integration.dt=0.001"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "stage window" in out and "strain_rate = 1e-06" in out
    assert "stages.load_max.strain_rate: 0.001 -> 0.0001" in out
    assert "not applied: no stage 'approach'" in out
    assert "integration.dt: 0.0037 -> 0.0074, then --set integration.dt=0.001" in out


def test_a_base_path_is_relative_to_the_file_never_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "common.toml").write_text('base = "default"\n')  # in the working folder only
    (tmp_path / "scenes").mkdir()
    monkeypatch.chdir(tmp_path)
    with pytest.raises(config.ConfigError, match="no such file beside it"):
        _scene(tmp_path / "scenes", 'base = "common.toml"\n')
    assert _scene(tmp_path / "scenes", 'base = "../common.toml"\n').name == "default"
