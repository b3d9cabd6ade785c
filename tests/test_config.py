"""Config validation: every error names the key, the value and the allowed range."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from lmpflow import config


@pytest.mark.parametrize("override,key,fragment", [
    ("material.foo=1", "material.foo", "unknown key"),
    ("material.kn=-5", "material.kn", "gt 0"),
    ("material.mu=-0.1", "material.mu", "ge 0"),
    ("material.mu='a lot'", "material.mu", "valid number"),
    ("particles.width=0.9", "particles.width", "ge 1"),
    ("particles.n=1.5", "particles.n", "integer"),
    ("stages.gas.until_phi=0.05", "stages.gas.until_phi", "above the current phi = 0.1"),
    ("stages.load_max.until_phi=0.4", "stages.load_max.until_phi", "current phi = 0.5"),
    ("stages.window.max_phi=0.45", "stages.window.max_phi", "current phi = 0.5"),
    ("integration.dt=0.2", "integration.dt", "dt < "),
    ("stages.gas.strain_rate=0", "stages.gas.strain_rate", "gt 0"),
])
def test_bad_values_are_reported_with_key_value_and_range(override, key, fragment):
    with pytest.raises(config.ConfigError) as err:
        config.load("default", [override])
    text = str(err.value)
    assert key in text and fragment in text, text


def test_unknown_stage_in_override():
    with pytest.raises(config.ConfigError, match="no stage named 'nope'"):
        config.load("default", ["stages.nope.strain_rate=1"])


def test_checkpoint_reference_must_exist():
    raw = {"stages": [{"type": "generate"}, {"type": "restart", "name": "r", "checkpoint": "x"}]}
    with pytest.raises(config.ConfigError, match="allowed values are earlier checkpoint"):
        config.from_dict(raw)


def test_required_overrides_apply():
    s = config.load("default", ["material.mu=0.1", "material.kt_over_kn=0.5",
                                "particles.n=1000", "particles.seed=3", "material.gamma_n=2000"])
    assert (s.material.mu, s.material.kt_over_kn, s.particles.n, s.particles.seed,
            s.material.gamma_n) == (0.1, 0.5, 1000, 3, 2000.0)
    assert config.load("default", ["stages.window.strain_rate=1e-6"]).stage(
        "window").strain_rate == 1e-6


def test_force_unstable_lets_a_refused_dt_through():
    s = config.load("default", ["integration.dt=0.2", "integration.force_unstable=true"])
    assert s.integration.dt == 0.2


def test_rattler_rule_defaults_by_friction():
    assert config.load("default", ["material.mu=0"]).rattler_min_contacts == 4
    assert config.load("default", ["material.mu=0.1"]).rattler_min_contacts == 2


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path):
    lmpflow = Path(sys.executable).parent / "lmpflow"
    out = tmp_path / "never"
    done = subprocess.run([str(lmpflow), "run", "default", "--set", "material.mu=-1",
                           "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 2
    assert "material.mu = -1" in done.stderr and "ge 0" in done.stderr
    assert not out.exists()


def test_cli_render_and_info_need_no_lammps():
    lmpflow = Path(sys.executable).parent / "lmpflow"
    r = subprocess.run([str(lmpflow), "render", "chapter"], capture_output=True, text=True)
    assert r.returncode == 0 and "pair_style      lmpflow/hooke" in r.stdout
    i = subprocess.run([str(lmpflow), "info", "default"], capture_output=True, text=True)
    assert "t_c = 0.22787" in i.stdout and "e_n = 0.8044" in i.stdout


def test_restart_path_without_lmpflow_metadata_is_a_config_error(tmp_path):
    bare = tmp_path / "foreign.restart"
    bare.write_bytes(b"")
    raw = {"stages": [{"type": "restart", "name": "r", "path": str(bare)},
                      {"type": "relax", "name": "x", "max_steps": 10}]}
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(raw)
    assert "stages.r.path" in str(err.value) and "foreign.json" in str(err.value)
    bare.with_suffix(".json").write_text('{"phi": 0.6, "vsolid": 1.0, "v0": 2.0}')
    raw["stages"].append({"type": "compress", "name": "c", "strain_rate": 1e-3,
                          "until_phi": 0.55})
    with pytest.raises(config.ConfigError, match="current phi = 0.6"):
        config.from_dict(raw)


@pytest.mark.parametrize("name", ["a\nprint INJECTED", "x\nshell rm -rf /", "../../../escape",
                                  "last", "resume", "", "pzé", "a b", "1st", "x" * 49])
def test_stage_names_are_identifiers(name):
    """A stage name becomes LAMMPS variable and file names: anything but an identifier (and
    the reserved resume names) is refused before any work, and the key does not repeat it."""
    raw = {"stages": [{"type": "generate"}, {"type": "checkpoint", "name": name}]}
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(raw)
    msg = str(err.value)
    assert "\nprint" not in msg.split(" = ")[0] and ("reserved" in msg or "stages.#1.name" in msg)


@pytest.mark.parametrize("name", ["", "../x", "a/b", "a\nb", ".hidden"])
def test_scene_names_are_file_safe(name):
    with pytest.raises(config.ConfigError, match="name = "):
        config.from_dict({"name": name, "stages": [{"type": "generate"}]})


def test_shipped_names_stay_valid():
    for cfg in config.builtin_configs():
        config.load(cfg)


@pytest.mark.parametrize("kv, key", [("material.kn=inf", "material.kn"),
                                     ("material.density=nan", "material.density"),
                                     ("particles.mean_radius=inf", "particles.mean_radius"),
                                     ("stages.relax.until_ke=inf", "stages.relax.until_ke"),
                                     ("material.density=5e-324", "overflow"),
                                     ("material.gamma_n=1e308", "overflow")])
def test_non_finite_and_overflowing_values_are_config_errors(kv, key):
    """No traceback: inf/nan are refused by key, and values whose derived quantities
    overflow (masses, t_c) are refused with the reason."""
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        config.load("default", [kv])


def test_silent_overflow_of_derived_numbers_is_refused():
    """Multiplication overflows to inf without raising: the derived numbers are checked."""
    with pytest.raises(config.ConfigError, match="overflow"):
        config.load("default", ["material.density=1e300", "particles.mean_radius=1e5"])


def test_stage_names_are_unique_and_reserved_regardless_of_case():
    with pytest.raises(config.ConfigError, match="reserved"):
        config.from_dict({"stages": [{"type": "generate"},
                                     {"type": "checkpoint", "name": "Last"}]})
    with pytest.raises(config.ConfigError, match="unique"):
        config.from_dict({"stages": [{"type": "generate"}, {"type": "checkpoint", "name": "A"},
                                     {"type": "checkpoint", "name": "a"}]})
