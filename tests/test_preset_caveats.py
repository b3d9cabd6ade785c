"""A preset on a scene whose protocol it was not measured on says what it cannot promise
(issue 29 item 4): the rate ladder is where the shipped presets were picked; elsewhere
``lmpflow info/run/render --preset`` warn, naming the scene, the measured protocol and what
differs."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from lmpflow.cli import main
from lmpflow.model import config, presets


@pytest.mark.parametrize("name", ["fast", "balanced", "accurate"])
def test_no_caveat_on_the_protocol_it_was_measured_on(name):
    for n in presets.MEASURED_ON["sizes"]:
        for mu in (0.0, 1e-4):  # frictionless or near it: the ladder's own preparation
            scene = config.load("ladder", [f"particles.n={n}", f"material.mu={mu}"], name)
            assert presets.caveats(name, scene) == []


def test_the_default_scene_gets_every_difference_named():
    scene = config.load("default", preset="accurate")
    (w,) = presets.caveats("accurate", scene)
    assert "preset 'accurate' on scene 'default'" in w
    assert "rate ladder" in w and "inputs/configs/ladder.toml" in w
    # its promise, from the tolerances it was picked for (lmpflow.bench.accuracy)
    assert "phi_J and phi_z within 0.005 and C_J within 0.1" in w
    # default lacks the ladder's approach: the preset's approach rate is dropped
    assert "approach" in w and "not applied" in w
    assert f"N = {scene.particles.n}" in w  # 500: off the measured 1000 and 4096
    assert "friction on" in w and "0.010" in w
    assert "not quasi-static next to p = 0" in w  # what issue 29 measured on default


def test_each_difference_alone():
    def differs(sets):
        (w,) = presets.caveats("fast", config.load("ladder", sets, "fast"))
        return w.split("What differs: ", 1)[1]

    w = differs(["particles.n=500"])
    assert w.startswith("N = 500") and "friction on" not in w and "absent" not in w
    (full,) = presets.caveats("fast", config.load("ladder", ["particles.n=500"], "fast"))
    assert "C_J within" not in full  # fast makes no promise on C_J (tolerance inf)
    assert differs(["material.mu=1"]).startswith("the preparation runs with friction on (mu = 1")
    w = differs(["material.mu=0.5"])
    assert w.startswith("mu = 0.5 (measured at 0, 0.0001, 0.1, 1)") and "friction on" in w


def test_the_promised_tolerances_are_the_ones_the_presets_were_picked_for():
    from lmpflow.bench.accuracy import PRESET_RULES

    assert presets.TOLERANCES == PRESET_RULES
    assert set(presets.TOLERANCES) == set(presets.names())


def test_unknown_preset_is_refused_by_name():
    with pytest.raises(config.ConfigError, match="preset 'quick': unknown; allowed"):
        presets.caveats("quick", config.load("ladder"))


@pytest.mark.parametrize("command", ["info", "render"])
def test_cli_warns_off_the_measured_protocol_only(command, tmp_path):
    extra = ["-o", str(tmp_path / "deck.lmp")] if command == "render" else []
    res = CliRunner().invoke(main, [command, "default", "--preset", "fast", *extra])
    assert res.exit_code == 0, res.output
    assert "lmpflow: warning: preset 'fast' on scene 'default'" in res.stderr
    res = CliRunner().invoke(main, [command, "ladder", "--preset", "fast", *extra])
    assert res.exit_code == 0, res.output
    assert "preset 'fast' on scene" not in res.stderr
