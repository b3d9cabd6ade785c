"""Config validation: every error names the key, the value and the allowed range."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lmpflow.model import config
from lmpflow.simulate.inputs import resolve


@pytest.mark.parametrize("override,key,fragment", [
    ("material.foo=1", "material.foo", "unknown key"),
    ("material.kn=-5", "material.kn", "ge 1e-100"),
    ("material.mu=-0.1", "material.mu", "ge 0"),
    ("material.mu='a lot'", "material.mu", "valid number"),
    ("particles.width=0.9", "particles.width", "ge 1"),
    ("particles.n=1.5", "particles.n", "integer"),
    ("stages.gas.until_phi=0.05", "stages.gas.until_phi", "above the current phi = 0.1"),
    ("stages.load_max.until_phi=0.4", "stages.load_max.until_phi", "current phi = 0.5"),
    ("stages.window.max_phi=0.45", "stages.window.max_phi", "current phi = 0.5"),
    ("integration.dt=0.2", "integration.dt", "dt < "),
    ("stages.window.until_p=0.02", "stages.window.until_p", "until_p > 0.022, the pressure "
     "stages.load.until_p already reached"),
    ("stages.window.until_p=0.022", "stages.window.until_p", "runs no step"),
    ("stages.gas.strain_rate=0", "stages.gas.strain_rate", "gt 0"),
])
def test_bad_values_are_reported_with_key_value_and_range(override, key, fragment):
    with pytest.raises(config.ConfigError) as err:
        config.load("default", [override])
    text = str(err.value)
    assert key in text and fragment in text, text


def test_a_pressure_target_is_checked_only_where_the_pressure_is_known():
    """A compression to until_p after one to a higher until_p runs no step (refused above);
    after a relax or a decompression in between, or from a restart file, the pressure it
    starts from is unknown, so the same target is accepted."""
    gen = {"type": "generate", "phi": 0.2}
    load = {"type": "compress", "name": "load", "strain_rate": 1e-3, "until_p": 0.02}
    again = {"type": "compress", "name": "again", "strain_rate": 1e-3, "until_p": 0.01}
    with pytest.raises(config.ConfigError, match="again.until_p = 0.01: allowed range is until_p "
                                                 "> 0.02"):
        config.from_dict({"stages": [gen, load, {"type": "checkpoint", "name": "pz"},
                                     {"type": "restart", "name": "r", "checkpoint": "pz"},
                                     again]})
    for between in ({"type": "relax", "name": "rest", "max_steps": 10},
                    {"type": "decompress", "name": "down", "strain_rate": 1e-3,
                     "until_phi": 0.5}):
        config.from_dict({"stages": [gen, load, between, again]})
    # a load that a given max_phi may stop first: the pressure it reached is unknown
    config.from_dict({"stages": [gen, {**load, "max_phi": 0.62}, again]})
    # from a restart file: unknown; above the pressure reached: accepted
    config.from_dict({"stages": [{"type": "restart", "name": "r", "path": "x.restart"}, again]})
    config.from_dict({"stages": [gen, load, {**again, "until_p": 0.03}]})
    # a run made before the check stays readable (its stored scene is not refused)
    stored = config.from_stored({"stages": [gen, load, again]})
    assert stored.stage("again").until_p == 0.01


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


_PURE = """
import sys
from lmpflow.cli import main
try:
    main([*sys.argv[1:]], standalone_mode=False)
finally:
    print("LOADED", sorted(m for m in sys.modules if m.split(".")[0] in ("lammps", "mpi4py")),
          file=sys.stderr)
"""


@pytest.mark.parametrize("args", [["render", "chapter"], ["render", "default", "--set",
                                                          "integration.pair=granular"],
                                  ["info", "default"]])
def test_cli_render_and_info_are_pure(tmp_path, args):
    """`lmpflow render` and `info` import neither LAMMPS nor MPI, compile nothing and write
    nothing (an empty plugin cache stays empty; the folder they run in stays empty)."""
    cache, work = tmp_path / "cache", tmp_path / "work"
    cache.mkdir()
    work.mkdir()
    env = {**os.environ, "LMPFLOW_CACHE": str(cache), "HOME": str(tmp_path / "home")}
    r = subprocess.run([sys.executable, "-c", _PURE, *args], capture_output=True, text=True,
                       cwd=work, env=env)
    assert r.returncode == 0, r.stderr
    assert "LOADED []" in r.stderr, r.stderr
    assert not any(cache.rglob("*")) and not any(work.iterdir())
    assert not (tmp_path / "home").exists()
    if args[:2] == ["render", "chapter"]:  # auto: the plugin, at the path it would be built
        loads = [ln.split() for ln in r.stdout.splitlines() if ln.startswith("plugin load")]
        assert loads and all(ln[2].startswith(f"{cache}/plugin/") for ln in loads)
        assert "pair_style      lmpflow/hooke" in r.stdout
    elif args[0] == "render":
        assert "plugin load" not in r.stdout and "pair_style      granular" in r.stdout
    else:
        assert "t_c = 0.22787" in r.stdout and "e_n = 0.8044" in r.stdout


def test_cli_render_takes_the_plugin_path_as_input(tmp_path):
    lmpflow = Path(sys.executable).parent / "lmpflow"
    r = subprocess.run([str(lmpflow), "render", "default", "--plugin", "/x/y.so"],
                       capture_output=True, text=True)
    loads = [ln.split() for ln in r.stdout.splitlines() if ln.startswith("plugin load")]
    assert r.returncode == 0 and loads and all(ln[2] == "/x/y.so" for ln in loads)


def test_restart_path_without_lmpflow_metadata_is_a_config_error(tmp_path):
    """Describing a scene reads no file; resolving it (before anything is rendered, written
    or started) refuses a restart file without lmpflow's sidecar, and checks the protocol
    against the phi the sidecar holds."""
    bare = tmp_path / "foreign.restart"
    bare.write_bytes(b"")
    raw = {"stages": [{"type": "restart", "name": "r", "path": str(bare)},
                      {"type": "relax", "name": "x", "max_steps": 10}]}
    scene = config.from_dict(raw)  # no file is read
    with pytest.raises(config.ConfigError) as err:
        resolve(scene, build=False)
    assert "stages.r.path" in str(err.value) and "foreign.json" in str(err.value)
    bare.with_suffix(".json").write_text('{"phi": 0.6, "vsolid": 1.0, "v0": 2.0}')
    raw["stages"].append({"type": "compress", "name": "c", "strain_rate": 1e-3,
                          "until_phi": 0.55})
    scene = config.from_dict(raw)
    with pytest.raises(config.ConfigError, match=r"stages\.c\.until_phi = 0\.55: allowed range "
                                                 r"is above the current phi = 0\.6 \(set by "
                                                 r"stages\.r\.path\)"):
        resolve(scene, build=False)
    raw["stages"][-1]["until_phi"] = 0.65
    assert resolve(config.from_dict(raw), build=False).vsolid == 1.0


def test_describing_a_scene_opens_no_file(tmp_path, monkeypatch):
    """Validation is pure: with every way of opening a file refused, a scene that restarts
    from a file still validates; its file is read when it is resolved."""
    import builtins
    import io
    import pathlib

    raw = {"stages": [{"type": "restart", "name": "r", "path": str(tmp_path / "x.restart")},
                      {"type": "compress", "name": "c", "strain_rate": 1e-3, "until_phi": 0.7}]}

    def refuse(*args, **kwargs):
        raise AssertionError(f"a file was opened: {args[:1]}")

    with monkeypatch.context() as m:
        for mod, name in ((builtins, "open"), (io, "open"), (pathlib.Path, "open"),
                          (pathlib.Path, "exists"), (pathlib.Path, "read_text")):
            m.setattr(mod, name, refuse)
        scene = config.from_dict(raw)
    assert scene.stages[0].path == str(tmp_path / "x.restart")
    with pytest.raises(config.ConfigError, match=r"stages\.r\.path = .*x\.restart'?: no such "
                                                 r"file"):
        resolve(scene, build=False)  # a missing file says so, not "no metadata beside it"


@pytest.mark.parametrize("name", ["a\nprint INJECTED", "x\nshell rm -rf /", "../../../escape",
                                  "", "pzé", "a b", "1st", "x" * 49])
def test_stage_names_are_identifiers(name):
    """A stage name becomes LAMMPS variable and file names: anything but an identifier is
    refused before any work, on one line whose key names the stage by its place
    (``stages.#1``), not by the name (which would carry a line break or a path into the
    message); the name is shown quoted after it."""
    raw = {"stages": [{"type": "generate"}, {"type": "checkpoint", "name": name}]}
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(raw)
    assert str(err.value).splitlines() == [
        "invalid config:",
        f"  stages.#1.name = {name!r}: not a valid name; allowed: letters, digits and '_', "
        "starting with a letter, at most 48 characters"]


@pytest.mark.parametrize("name", ["last", "resume", "LAST", "Resume"])
def test_the_resume_names_are_reserved(name):
    """``last`` and ``resume`` (any case: checkpoint files collide on case-blind disks) name
    lmpflow's own resume files: refused, naming the stage."""
    raw = {"stages": [{"type": "generate"}, {"type": "checkpoint", "name": name}]}
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(raw)
    assert str(err.value).splitlines() == [
        "invalid config:",
        f"  stage names [{name!r}]: reserved for lmpflow's own files; allowed: any other name"]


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
                                     ("material.density=5e-324", "material.density"),
                                     ("material.gamma_n=1e308", "material.gamma_n")])
def test_non_finite_and_overflowing_values_are_config_errors(kv, key):
    """No traceback: inf/nan and magnitudes beyond 1e+-100 are refused by key."""
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        config.load("default", [kv])


def test_silent_overflow_of_derived_numbers_is_refused():
    """Multiplication overflows to inf without raising: the derived numbers are checked."""
    with pytest.raises(config.ConfigError, match="overflow") as err:
        config.load("default", ["material.gamma_n=1e100", "material.density=1e-100",
                                "particles.mean_radius=1e-30"])
    assert "material.gamma_n = 1e+100" in str(err.value)  # the keys and values are named


def test_stage_names_are_unique_and_reserved_regardless_of_case():
    with pytest.raises(config.ConfigError, match="reserved"):
        config.from_dict({"stages": [{"type": "generate"},
                                     {"type": "checkpoint", "name": "Last"}]})
    with pytest.raises(config.ConfigError, match="unique"):
        config.from_dict({"stages": [{"type": "generate"}, {"type": "checkpoint", "name": "A"},
                                     {"type": "checkpoint", "name": "a"}]})


# -- issue 11 item 9: every bad input is one clear error before any work, through the CLI ----
TINY = """name = "tiny"
[particles]
n = 20
[output]
sample_every = 100
[[stages]]
type = "generate"
[[stages]]
type = "relax"
name = "relax"
max_steps = 200
"""

BAD_SETS = [  # (override, what the message must name)
    ("material.kn=inf", "material.kn = inf"),
    ("material.kn=1e308", "material.kn = 1e+308"),
    ("material.kn=true", "material.kn = True"),
    ("material.density=5e-324", "material.density = 5e-324"),
    ("material.density=inf", "material.density = inf"),
    ("material.gamma_n=1e308", "material.gamma_n = 1e+308"),
    ("material.gamma_n=1e7", "material.gamma_n = 10000000.0"),
    ("particles.mean_radius=inf", "particles.mean_radius = inf"),
    ("material.kt_over_kn=0", "material.kt_over_kn = 0"),
    ("integration.dt=5e-324", "integration.dt = 5e-324"),
    ("stages.relax.until_ke=inf", "stages.relax.until_ke = inf"),
    ("output.sample_every=true", "output.sample_every = True"),
    ("material.mu=true", "material.mu = True"),
    ("material.mu='0.1'", "material.mu = '0.1'"),
    ("particles.n=" + "1" * 5000, "particles.n = '1111"),
    ("material.kn=" + "[" * 3000 + "]" * 3000, "material.kn = '[[["),
    ("stages.relax.max_steps=1e300", "stages.relax.max_steps"),
]


def _cli_case(tmp_path: Path, case: str) -> tuple[list[str], str]:
    """Arguments of ``lmpflow run`` for a bad input that is not a --set, and the fragment
    its message must hold."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = ["--out", str(tmp_path / "run")]
    if case == "folder":
        (tmp_path / "d").mkdir()
        return [str(tmp_path / "d"), *out], "a folder"
    if case == "binary":
        (tmp_path / "b.toml").write_bytes(bytes(range(256)) * 4)
        return [str(tmp_path / "b.toml"), *out], "not a text file"
    if case == "json list":
        (tmp_path / "l.json").write_text("[1, 2]")
        return [str(tmp_path / "l.json"), *out], "a list, not a table"
    if case == "deep toml":
        (tmp_path / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000)
        return [str(tmp_path / "deep.toml"), *out], "nested too deeply"
    if case == "5000 digits":
        (tmp_path / "n.toml").write_text(TINY.replace("n = 20", "n = " + "7" * 5000))
        return [str(tmp_path / "n.toml"), *out], "n = an integer of 5000 digits"
    if case == "preset path":
        return [str(cfg), "--preset", "../configs/default", *out], "preset '../configs/default'"
    if case == "out is a file":
        (tmp_path / "run").write_text("x")
        return [str(cfg), *out], "a file"
    if case == "out below a file":
        (tmp_path / "f").write_text("x")
        return [str(cfg), "--out", str(tmp_path / "f" / "run")], "is a file, not a folder"
    if case == "out not writable":
        return [str(cfg), "--out", "/proc/lmpflow-never/run"], "cannot write in /proc"
    raise KeyError(case)


FILE_CASES = ["folder", "binary", "json list", "deep toml", "5000 digits", "preset path",
              "out is a file", "out below a file", "out not writable"]


@pytest.mark.parametrize("case", [s for s, _ in BAD_SETS] + FILE_CASES,
                         ids=[s[:40] for s, _ in BAD_SETS] + FILE_CASES)
def test_every_bad_input_is_one_clear_error_before_any_work(tmp_path, case):
    from click.testing import CliRunner

    from lmpflow.cli import main

    if case in FILE_CASES:
        args, fragment = _cli_case(tmp_path, case)
    else:
        (tmp_path / "tiny.toml").write_text(TINY)
        args = [str(tmp_path / "tiny.toml"), "--set", case, "--out", str(tmp_path / "run")]
        fragment = dict(BAD_SETS)[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    res = CliRunner().invoke(main, ["run", *args, "--no-progress"])
    assert isinstance(res.exception, SystemExit) and res.exit_code == 2, res.output
    assert "Traceback" not in res.output and fragment in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no run folder, no debris


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_out_is_refused(tmp_path):
    from click.testing import CliRunner

    from lmpflow.cli import main

    (tmp_path / "tiny.toml").write_text(TINY)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    res = CliRunner().invoke(main, ["run", str(tmp_path / "tiny.toml"), "--out",
                                    str(ro / "run")])
    assert res.exit_code == 2 and "cannot write in" in res.output
    assert not (ro / "run").exists()


def test_force_unstable_warns_with_the_numbers():
    s = config.load("default", ["integration.dt=0.2", "integration.force_unstable=true"])
    assert any("force_unstable = true: running although integration.dt = 0.2" in w
               for w in s.warnings())


def test_integer_keys_take_integral_floats_but_not_bools():
    assert config.load("default", ["stages.relax.max_steps=2e4"]).stage("relax").max_steps == 20000
    with pytest.raises(config.ConfigError, match="output.sample_every = True"):
        config.load("default", ["output.sample_every=true"])


def test_a_stage_that_would_never_end_is_refused():
    with pytest.raises(config.ConfigError, match=r"stages\.window\.strain_rate = 1e-300.*steps"):
        config.load("default", ["stages.window.strain_rate=1e-300"])


def test_a_time_step_that_makes_a_compression_endless_is_refused():
    with pytest.raises(config.ConfigError, match=r"stages\.gas\.strain_rate = 0\.01 with "
                                                 r"integration\.dt = 1e-100.*steps"):
        config.load("default", ["integration.dt=1e-100"])


def test_a_stored_scene_reloads_without_its_restart_file(tmp_path):
    """A run's stored scene validates as a Scene though the restart file it started from is
    gone (the run folder moved; the file was checked when it ran); a new scene naming that
    file is refused when it is resolved; a stored config that is no scene is a damaged file,
    named."""
    raw = {"stages": [{"type": "restart", "name": "r", "path": str(tmp_path / "gone.restart")},
                      {"type": "compress", "name": "c", "strain_rate": 1e-3, "until_phi": 0.7}]}
    scene = config.from_stored(raw)
    assert scene.stages[0].path == str(tmp_path / "gone.restart")
    assert config.from_stored(scene.to_dict()) == scene
    with pytest.raises(config.ConfigError, match=r"stages\.r\.path"):
        resolve(config.from_dict(raw), build=False)
    with pytest.raises(config.DamagedFileError, match="run/x: not a valid lmpflow scene"):
        config.from_stored({"material": {"mu": -1}}, "run/x")
    # after a restart from a file, phi is unknown (not the previous stage's): no false check
    later = {"stages": [{"type": "generate"},
                        {"type": "compress", "name": "a", "strain_rate": 1e-2, "until_phi": 0.6},
                        {"type": "restart", "name": "r", "path": str(tmp_path / "gone.restart")},
                        {"type": "compress", "name": "b", "strain_rate": 1e-3,
                         "until_phi": 0.55}]}
    assert config.from_stored(later).stages[3].until_phi == 0.55
