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
    assert "not quasi-static next to p = 0" in w  # what issue 29 measured on default
    assert len(w.splitlines()) <= 10
    lines = differs("accurate", [], "default")
    assert lines[0].startswith(f"N = {scene.particles.n} (measured at 1000 and 4096")  # 500
    assert "friction on" in lines[1] and "0.010" in lines[1]
    # default lacks the ladder's approach: the preset's approach rate is dropped
    assert lines[2] == "stages phi0, approach, jam absent (the preset's rate for approach is " \
                       "not applied)"
    assert lines[3] == "stages load_max not in the measured protocol"
    # its branch restarts from p_z, after the load: the ladder branches at phi = 0.5
    assert lines[4] == ("stage order generate, gas, relax, load, pz, branch (measured: generate, "
                        "gas, relax, branch, load, pz)")
    assert lines[5] == "stages.branch.checkpoint = 'pz' (measured: 'phi0')"
    assert len(lines) == 6  # every difference shown: no "and K more"


def test_many_differences_are_cut_to_the_first_few():
    sets = [f"material.{k}={v}" for k, v in (("kn", 2e5), ("density", 2500.0),
                                             ("kt_over_kn", 0.3), ("gamma_n", 900.0))]
    sets += ["particles.width=2.5", "integration.skin=0.2", "stages.gas.until_phi=0.45",
             "stages.approach.until_phi=0.56", "integration.dt=0.005"]
    (w,) = presets.caveats("balanced", config.load("ladder", sets, "balanced"))
    lines = w.splitlines()
    assert len(lines) == 2 + presets.SHOWN_DIFFERENCES + 1
    assert lines[2] == "  - --set integration.dt=0.005 overrides the preset's 0.0074"
    assert lines[3] == "  - material.kn = 200000 (measured: 100000)"
    assert lines[-1].startswith(f"  - and {9 - presets.SHOWN_DIFFERENCES} more (`lmpflow info "
                                "ladder --preset balanced` shows the measured scene)")


def differs(name, sets, cfg="ladder"):
    """The difference lines of preset ``name``'s caveat on ``cfg`` with ``sets``."""
    (w,) = presets.caveats(name, config.load(cfg, sets, name))
    return [line.removeprefix("  - ") for line in w.split("What differs:\n", 1)[1].splitlines()
            if line.startswith("  - ")]


def test_each_difference_alone():
    assert differs("fast", ["particles.n=500"])[0].startswith("N = 500")
    assert len(differs("fast", ["particles.n=500"])) == 1
    (full,) = presets.caveats("fast", config.load("ladder", ["particles.n=500"], "fast"))
    assert "C_J within" not in full  # fast makes no promise on C_J (tolerance inf)
    (w,) = differs("fast", ["material.mu=1"])
    assert w.startswith("the preparation runs with friction on (mu = 1")
    w = differs("fast", ["material.mu=0.5"])
    assert w[0] == "mu = 0.5 (measured at 0, 0.0001, 0.1, 1)" and "friction on" in w[1]


def test_a_set_over_the_presets_own_key_is_named_with_both_values():
    # the reviewer's case: 5.4x the chapter's dt, and the old caveats() said nothing
    assert differs("accurate", ["integration.dt=0.02"]) == [
        "--set integration.dt=0.02 overrides the preset's 0.0074"]
    assert presets.overrides("accurate")["integration.dt"] == pytest.approx(0.0074)
    assert differs("fast", ["stages.relax.until_ke=1e-6"]) == [
        "--set stages.relax.until_ke=1e-06 overrides the preset's 1e-08"]


def test_a_changed_stage_key_is_named_with_both_values():
    # the reviewer's case: an approach past jamming, a load far beyond p_z
    assert differs("accurate", ["stages.approach.until_phi=0.62", "stages.load.until_p=0.5"]) == [
        "stages.approach.until_phi = 0.62 (measured: 0.55)",
        "stages.load.until_p = 0.5 (measured: 0.022)"]


def show(value):  # as the messages show a value: floats to 6 significant digits
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def perturbed(value):
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    return value * 1.01


COMPARED = [("material", k) for k in ("kn", "kt_over_kn", "gamma_n", "gammat_over_gamman",
                                      "gammab_over_gamman", "gammabr_over_gamman", "density")
            ] + [("particles", k) for k in ("mean_radius", "width")] + [
    ("integration", k) for k in ("skin", "newton")] + [
    ("stages.generate", "phi"), ("stages.generate", "velocity"), ("stages.gas", "until_phi"),
    ("stages.gas", "max_phi"), ("stages.gas", "check_every"), ("stages.relax", "check_every"),
    ("stages.approach", "strain_rate"), ("stages.approach", "until_phi"),
    ("stages.jam", "strain_rate"), ("stages.jam", "until_p"), ("stages.load", "strain_rate"),
    ("stages.load", "max_phi")]


@pytest.mark.parametrize("name", ["fast", "accurate"])
def test_every_compared_key_warns_alone_and_the_ladder_itself_does_not(name):
    assert presets.caveats(name, config.load("ladder", [], name)) == []
    # N and seed are not compared (N against the measured sizes; every seed is measured)
    assert presets.caveats(name, config.load("ladder", ["particles.seed=7"], name)) == []
    measured = config.load("ladder", [], name)
    for where, key in COMPARED:
        node = (measured.stage(where.split(".")[1]) if where.startswith("stages.")
                else getattr(measured, where))
        before = getattr(node, key)
        after = perturbed(before)
        shown = show(after)
        full = f"{where}.{key}"
        lines = differs(name, [f"{full}={str(after).lower()}"])
        assert lines == [f"--set {full}={shown} overrides the preset's {show(before)}"
                         if full in presets.overrides(name) else
                         f"{full} = {shown} (measured: {show(before)})"], full
    lines = differs(name, ["integration.pair=lmpflow"])
    assert lines == ["integration.pair = 'lmpflow' (measured: 'auto')"]
    # what it compares against is what the config loader gives for the ladder with the preset
    assert presets.measured_scene(name, config.Scene) == config.load("ladder", [], name)


def test_the_promised_tolerances_are_the_ones_the_presets_were_picked_for():
    from lmpflow.bench.accuracy import PRESET_RULES

    assert presets.TOLERANCES == PRESET_RULES
    assert set(presets.TOLERANCES) == set(presets.names())


def test_unknown_preset_is_refused_by_name():
    with pytest.raises(config.ConfigError, match="preset 'quick': unknown; allowed"):
        presets.caveats("quick", config.load("ladder"))


@pytest.mark.parametrize("command", ["info", "render"])
def test_cli_warns_off_the_measured_protocol_only(command, tmp_path):
    def out(folder):  # each deck in a folder of its own (render refuses to mix decks)
        return ["-o", str(tmp_path / folder / "deck.lmp")] if command == "render" else []

    extra = out("default")
    res = CliRunner().invoke(main, [command, "default", "--preset", "fast", *extra])
    assert res.exit_code == 0, res.output
    assert "lmpflow: warning: preset 'fast' on scene 'default'" in res.stderr
    extra = out("ladder")
    res = CliRunner().invoke(main, [command, "ladder", "--preset", "fast", *extra])
    assert res.exit_code == 0, res.output
    assert "preset 'fast' on scene" not in res.stderr
    res = CliRunner().invoke(main, [command, "ladder", "--preset", "accurate", "--set",
                                    "integration.dt=0.02", *out("dt")])
    assert res.exit_code == 0, res.output
    assert "lmpflow: warning: preset 'accurate' on scene 'ladder'" in res.stderr
    assert "  - --set integration.dt=0.02 overrides the preset's 0.0074\n" in res.stderr
