"""What a new user's trial found, fixed: two preset names for one protocol say so, Slurm
scripts ask for the time and memory lmpflow estimates, sweep jobs and runs are named by their
parameters."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from lmpflow.cli import main
from lmpflow.model import estimate, presets
from lmpflow.studies import slurm, sweep
from lmpflow.studies.status import param_name, short_keys

TINY_SET = sweep.load_spec("tiny").set  # a list of "KEY=VALUE" strings


# -- presets ----------------------------------------------------------------------------------
def test_two_preset_names_for_one_protocol_say_so():
    same = {name: presets.same_as(name) for name in presets.names()}
    for name, twins in same.items():  # symmetric, and exactly the presets that read alike
        assert all(name in same[t] for t in twins)
        assert twins == [o for o in presets.names() if o != name
                         and presets.read(o) == presets.read(name)]
        note = presets.identity_note(name)
        assert bool(note) == bool(twins)
        assert all(repr(t) in note for t in twins)
    if same.get("balanced"):
        res = CliRunner().invoke(main, ["info", "default", "--preset", "balanced"])
        assert res.exit_code == 0, res.output
        assert "the same protocol as 'accurate'" in res.output


# -- Slurm requests ---------------------------------------------------------------------------
@pytest.mark.parametrize("seconds, shown", [(1, "00:01:00"), (60, "00:01:00"),
                                            (61, "00:02:00"), (3600 * 25 + 1, "1-01:01:00")])
def test_slurm_time_rounds_up_to_whole_minutes(seconds, shown):
    assert slurm.slurm_time(seconds) == shown


def _dry_run(tmp_path: Path, execution: str = "") -> list[list[str]]:
    spec = tmp_path / "s.toml"
    spec.write_text(f'name = "ft"\nbase = "default"\nset = {json.dumps(TINY_SET)}\n'
                    '[axes]\n"material.mu" = [0.1]\n'
                    f'"stages.window.strain_rate" = [1e-3]\n{execution}')
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm", "--dry-run"])
    assert res.exit_code == 0, res.output
    return [("#!/bin/bash" + s).splitlines() for s in res.output.split("#!/bin/bash")[1:]]


def test_slurm_scripts_ask_for_the_estimated_time_and_memory(tmp_path):
    scripts = _dry_run(tmp_path)
    assert len(scripts) == 2  # the prepare array and the branch array
    for lines in scripts:
        opts = slurm.script_options("\n".join(lines))
        time = next(o for o in opts if o.startswith("--time="))
        mem = next(o for o in opts if o.startswith("--mem="))
        h, m, _ = (int(x) for x in time.split("=")[1].split(":"))
        # 50 atoms: seconds of work, so the floor (30 min) and the memory floor (1 GB)
        assert 60 * h + m == slurm.MIN_TIME_SECONDS / 60
        want = max(slurm.MEM_MARGIN * (estimate.MEMORY_BASE + estimate.MEMORY_PER_ATOM * 50),
                   slurm.MIN_MEM_BYTES)
        assert int(mem.split("=")[1].rstrip("M")) == pytest.approx(want / 1e6, abs=1)
        k = lines.index(f"#SBATCH {time}")
        assert "lmpflow's estimate of the longest task" in lines[k - 1]


def test_slurm_scripts_keep_the_time_and_memory_a_sweep_sets(tmp_path):
    for lines in _dry_run(tmp_path, '[execution.slurm]\ntime = "02:00:00"\n'
                                    '"mem-per-cpu" = "3G"\n'):
        opts = slurm.script_options("\n".join(lines))
        assert [o for o in opts if o.startswith("--time")] == ["--time=02:00:00"]
        assert [o for o in opts if o.startswith("--mem")] == ["--mem-per-cpu=3G"]


def test_a_long_task_gets_its_margin_over_the_estimate():
    class J:  # the fields requests() reads of a sweep job
        def __init__(self, n: int, steps: float):
            self.id, self.scene = "abcdef0123", {"particles": {"n": n}}
            self.est_steps = steps
            self.est_seconds = steps * n / estimate.ATOM_STEPS_PER_SECOND

    jobs = [J(1000, 1e6), J(200_000, 5e7)]
    lines = slurm.requests(jobs, 2, {})
    time = next(x for x in lines if x.startswith("#SBATCH --time="))
    h, m, _ = (int(x) for x in time.split("=")[1].split("-")[-1].split(":"))
    d = int(time.split("=")[1].split("-")[0]) if "-" in time else 0
    assert (d * 24 * 60 + h * 60 + m) * 60 == pytest.approx(
        slurm.TIME_MARGIN * jobs[1].est_seconds, abs=60)
    mem = next(x for x in lines if x.startswith("#SBATCH --mem="))
    assert int(mem.split("=")[1].rstrip("M")) == pytest.approx(
        slurm.MEM_MARGIN * slurm.task_memory(jobs[1], 2) / 1e6, abs=1)


# -- names by parameters ----------------------------------------------------------------------
def test_sweep_keys_are_shortened_only_as_far_as_they_stay_apart():
    keys = ["material.mu", "stages.load.strain_rate", "stages.window.strain_rate",
            "particles.seed"]
    assert short_keys(keys) == {"material.mu": "mu", "stages.load.strain_rate":
                                "load.strain_rate", "stages.window.strain_rate":
                                "window.strain_rate", "particles.seed": "seed"}
    every = [{"material.mu": 0.1, "particles.seed": 2}, {"material.mu": 1.0}]
    assert param_name(every[0], every) == "mu=0.1 seed=2"
    assert param_name({}, every) == "(base)"


def test_table_rows_are_named_by_the_parameters_that_differ(tmp_path):
    """Each row's ``run`` is its parameters, not the last estimator's name (a loop once
    reused the variable), and ``folder`` is its folder."""
    import numpy as np
    import pandas as pd

    import lmpflow
    from lmpflow.post.analysis import RunAnalysis, table
    from lmpflow.post.transitions import Transitions

    rows = []
    for mu in (0.1, 1.0):
        scene = lmpflow.load({"base": "default", "material": {"mu": mu}})
        tr = Transitions(np.ones(1), 0.1, 10.0, pd.DataFrame())
        rows.append(RunAnalysis(tmp_path / f"r{mu:g}", scene,
                                {"mu": mu, "n": 1000, "strain_rate": 1e-5}, pd.DataFrame(),
                                pd.DataFrame(), tr, pd.DataFrame(), {"events_window": 0}))
    t = table(rows)
    assert list(t["run"]) == ["mu=0.1", "mu=1"]
    assert list(t["folder"]) == [str(tmp_path / "r0.1"), str(tmp_path / "r1")]


def test_a_preset_leaves_a_plain_unload_plain_and_says_so(tmp_path):
    """A scene whose ``unload`` is a plain decompress (no max_rate): the preset's adaptive
    keys are not applied to it (they would make it invalid), and ``info`` says why."""
    from lmpflow.model import config

    path = tmp_path / "mine.toml"
    path.write_text('base = "default"\n[[stages]]\nname = "unload"\ntype = "decompress"\n'
                    'strain_rate = 1e-5\nuntil_p = 1e-7\nmin_phi = 0.5\n')
    scene = config.load(str(path), preset="fast")  # raised ConfigError before
    unload = scene.stage("unload")
    assert unload.strain_rate == 1e-5 and unload.max_inertial is None
    res = CliRunner().invoke(main, ["info", str(path), "--preset", "fast"])
    assert res.exit_code == 0, res.output
    assert "not applied to stage 'unload': max_inertial, slow_below_p" in res.output
    adaptive = config.load("default", preset="fast").stage("unload")  # the shipped one adapts
    assert adaptive.max_inertial == presets.read("fast")["stages"]["unload"]["max_inertial"]


def test_figure_12_1_draws_each_loading_once_named_by_what_differs(tmp_path):
    """Two branches of one prepared packing share its loading: one curve, not two with one
    name; loadings are named by the parameters that differ between them (not the window's
    rate, which a loading does not have)."""
    import numpy as np
    import pandas as pd

    from lmpflow.figures.chapter import distinct_loadings, loading_labels
    from lmpflow.model import config
    from lmpflow.post.analysis import RunAnalysis
    from lmpflow.post.transitions import Transitions

    def branch(prep: str, mu: float, rate: float) -> RunAnalysis:
        (tmp_path / prep).mkdir(exist_ok=True)
        (tmp_path / prep / "observables.h5").touch()  # a run folder
        scene = config.from_dict({"name": "b", "material": {"mu": mu}, "stages": [
            {"type": "restart", "name": "start",
             "path": str(tmp_path / prep / "checkpoints" / "pz.restart")},
            {"type": "compress", "name": "window", "strain_rate": rate, "until_p": 0.026}]})
        return RunAnalysis(tmp_path / f"{prep}-{rate:g}", scene,
                           {"mu": mu, "strain_rate": rate, "n": 1000}, pd.DataFrame(),
                           pd.DataFrame(), Transitions(np.ones(1), 0.1, 10.0, pd.DataFrame()),
                           pd.DataFrame(), {})

    runs = [branch("p01", 0.1, 1e-3), branch("p01", 0.1, 3e-4), branch("p1", 1.0, 1e-3)]
    loads = distinct_loadings(runs)
    assert [a.run_dir for a in loads] == [runs[0].run_dir, runs[2].run_dir]
    assert loading_labels(loads) == [r"$\mu = 0.1$", r"$\mu = 1$"]


def test_summary_of_a_sweep_folder_names_a_run_to_give_it(tmp_path):
    sweep_dir = tmp_path / "s"
    (sweep_dir / "runs" / "abc123").mkdir(parents=True)
    (sweep_dir / "runs" / "abc123" / "observables.h5").touch()
    (sweep_dir / "sweep.json").write_text("{}")
    res = CliRunner().invoke(main, ["summary", str(sweep_dir)])
    assert res.exit_code == 2
    assert "is a sweep folder: summary takes one run, e.g. " in res.output
    assert str(sweep_dir / "runs" / "abc123") in res.output and "lmpflow report" in res.output


def test_small_messages_a_new_user_missed(tmp_path):
    """info shows the material (mu among it); render -o says what it wrote and how to run
    it; an empty sweep axis is refused, naming it."""
    res = CliRunner().invoke(main, ["info", "default", "--set", "material.mu=0.5"])
    assert res.exit_code == 0 and "mu = 0.5, k_n = 100000" in res.output
    deck = tmp_path / "d" / "deck.lmp"
    res = CliRunner().invoke(main, ["render", "default", "-o", str(deck)])
    assert res.exit_code == 0, res.output
    assert f"wrote {deck}" in res.output and "lmp -in deck.lmp" in res.output
    spec = tmp_path / "e.toml"
    spec.write_text('name = "e"\nbase = "default"\n[axes]\n"material.mu" = []\n')
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o"),
                                    "--dry-run"])
    assert res.exit_code == 2 and "axes.material.mu = []" in res.output
    assert not (tmp_path / "o").exists()
