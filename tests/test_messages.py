"""Progress, signals and messages (issue 31, item 6) and the table cells of item 4.

Each through the real thing: the progress bar of an adaptive unload as ``lmpflow run`` draws
it, a sweep whose base starts from a restart file run by the real LAMMPS, SIGTERM sent to
real ``lmpflow sweep`` and ``lmpflow run`` processes, then ``status``, ``summary`` and
``report`` of the run it stopped. The packing is 50 spheres (a few seconds per run).
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from lmpflow.io.tables import plus_minus, seed_note
from lmpflow.model import config
from lmpflow.post.summary import summarize_run
from lmpflow.simulate import runner
from lmpflow.simulate.progress import Remaining, Target, steps_to_phi, target_of
from lmpflow.studies import sweep as sw

BIN = Path(sys.executable).parent
COMMON = {"particles": {"n": 50, "seed": 1}, "integration": {"dt": 0.0037},
          "output": {"sample_every": 200, "contacts_every": 1000}}
PACK = {"name": "pack", **COMMON,
        "stages": [{"type": "generate", "phi": 0.1},
                   {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.5},
                   {"type": "relax", "name": "relax", "max_steps": 2000},
                   {"type": "compress", "name": "load", "strain_rate": 3e-3, "until_p": 2e-3},
                   {"type": "checkpoint", "name": "pz"}]}
"""50 spheres loaded to p = 2e-3 (about 36,000 steps, 2 s): the restart file the rest use."""
UNLOAD = {"type": "decompress", "name": "unload", "strain_rate": 1e-6, "max_inertial": 1e-3,
          "max_rate": 1e-4, "until_p": 1e-7, "min_phi": 0.5}
"""The default scene's adaptive unload: a deck budget of 6.8e7 steps, done in ~5e4."""


@pytest.fixture(scope="module")
def packing(tmp_path_factory) -> Path:
    """The restart file of :data:`PACK`."""
    out = tmp_path_factory.mktemp("pack") / "run"
    runner.run(config.from_dict(PACK), out, progress=False)
    return out / "checkpoints" / "pz.restart"


def from_file(restart: Path, *stages: dict, name: str = "from") -> dict:
    """A scene that starts from ``restart``, then ``stages``."""
    return {"name": name, **COMMON,
            "stages": [{"type": "restart", "name": "start", "path": str(restart)}, *stages]}


def window(rate: float) -> dict:
    return {"type": "compress", "name": "window", "strain_rate": rate, "until_p": 3e-3}


# -- the steps a stage has left ------------------------------------------------------------

def test_steps_to_a_pressure_on_a_linear_law_are_exact():
    """Decompressing at a fixed rate r, phi(t) = phi0 exp(-r t); on p = a (phi - phi_J) the
    stage reaches p_t at phi_t = phi_J + p_t / a, ln(phi / phi_t) / (r dt) steps on."""
    a, phi_j, phi0, rate, dt, every = 0.5, 0.63, 0.645, 1e-4, 0.0037, 200
    left = Remaining(Target(exact=False, sign=1, dt=dt, until_p=1e-7, cap_phi=0.5))
    for k in range(5):
        phi = phi0 * math.exp(-rate * dt * every * k)
        left.observe(phi, a * (phi - phi_j))
    phi_t = phi_j + 1e-7 / a
    exact = math.log(phi / phi_t) / (rate * dt)
    assert left.steps(rate) == pytest.approx(exact, rel=1e-9)
    assert left.steps(2 * rate) == pytest.approx(exact / 2, rel=1e-9)  # the rate in use


def test_steps_to_a_volume_fraction_at_the_rate_in_use():
    left = Remaining(Target(exact=False, sign=-1, dt=0.01, until_phi=0.7))
    left.observe(0.6, 1e-3)
    assert left.steps(1e-3) == pytest.approx(math.log(0.7 / 0.6) / 1e-5)
    assert steps_to_phi(0.6, 0.7, 1e-3, 0.01) == pytest.approx(math.log(0.7 / 0.6) / 1e-5)
    left.observe(0.71, 1e-3)
    assert left.steps(1e-3) == 0.0  # there already


def test_no_total_where_it_cannot_be_known():
    down = Target(exact=False, sign=1, dt=0.01, until_p=0.0, cap_phi=0.5)
    few = Remaining(down)
    few.observe(0.64, 1e-3)
    few.observe(0.639, 9e-4)
    assert few.steps(1e-4) is None  # two samples
    flat = Remaining(Target(exact=False, sign=-1, dt=0.01, until_p=1e-3, cap_phi=0.9))
    for k, p in enumerate([2e-6, 1e-6, 3e-6, 1e-6, 2e-6]):  # below jamming: noise at p ~ 0
        flat.observe(0.5 + 0.001 * k, p)
    assert flat.steps(1e-3) is None
    away = Remaining(down)
    for k in range(4):  # p rising while the stage decompresses towards p = 0
        away.observe(0.64 - 0.001 * k, 1e-3 * (1 + k))
    assert away.steps(1e-4) is None
    past = Remaining(Target(exact=False, sign=1, dt=0.01, until_p=0.0, cap_phi=0.635))
    for k in range(4):  # the line reaches p = 0 at phi = 0.63, past the cap
        past.observe(0.64 - 0.001 * k, 0.1 * (0.64 - 0.001 * k - 0.63))
    assert past.steps(1e-4) is None
    relax = config.from_dict(PACK).stages[2]
    assert target_of(relax, 0.01, False).exact  # max_steps alone: the deck's count
    crit = config.Relax(type="relax", name="r", max_steps=10, until_ke=1e-8)
    assert not target_of(crit, 0.01, False).exact
    assert Remaining(target_of(crit, 0.01, False)).steps(0.0) is None


_BAR = re.compile(r"unload:\s+\d+%\|[^|]*\|\s*(\d+)/(\d+) \[[^<]*<([\d:?]+)")


def _seconds(text: str) -> float:
    parts = [int(x) for x in text.split(":")]
    return float(sum(v * 60 ** i for i, v in enumerate(reversed(parts))))


def test_the_bar_of_an_adaptive_unload_counts_the_steps_it_takes(packing, tmp_path, capsys):
    """The bar's total is the steps the stage takes, give or take the estimate's error
    (not the deck's 6.8e7-step budget), and its ETA is seconds (not 17-50 min)."""
    res = runner.run(config.from_dict(from_file(packing, UNLOAD)), tmp_path / "u",
                     progress=True)
    err = capsys.readouterr().err.replace("\r", "\n")
    bars = [(int(n), int(total), eta) for n, total, eta in _BAR.findall(err)]
    assert bars, err[-2000:]
    n_last, total_last, _ = bars[-1]
    assert n_last == total_last == res.steps  # the last: the stage's own steps, 100 %
    assert max(total for _, total, _ in bars) <= 2 * res.steps, bars
    assert max(_seconds(eta) for _, _, eta in bars if "?" not in eta) < 300, bars


# -- a sweep from a restart file, its workers, its store, its seeds -----------------------

def test_active_jobs_are_those_a_worker_runs():
    """One worker, three jobs submitted: one runs, two wait (not "active 3")."""
    go = threading.Event()
    with ThreadPoolExecutor(1) as pool:
        futs = {pool.submit(go.wait, 30): object() for _ in range(3)}
        deadline = time.time() + 10
        while not any(f.running() for f in futs) and time.time() < deadline:
            time.sleep(0.01)
        assert sw.busy_counts(futs, True, 1) == (1, 2)  # type: ignore[arg-type]
        assert sw.busy_counts(futs, False, 2) == (2, 1)  # type: ignore[arg-type]  # a Dask pool
        go.set()


def test_a_sweep_whose_base_starts_from_a_restart_file_runs(packing, tmp_path, caplog):
    """No prepare (its part before the restart is empty): each branch runs from the file;
    with one worker one job is active at a time; the new store folder is announced; the
    plan says how many seeds it runs."""
    base = tmp_path / "base.json"
    base.write_text(json.dumps(from_file(packing, window(1e-3))))
    spec = {"name": "ff", "base": str(base), "execution": {"workers": 1},
            "axes": {"stages.window.strain_rate": [1e-3, 2e-3, 3e-3]}}
    plan = sw.expand(spec, tmp_path / "x" / "sweep")
    assert [j.kind for j in plan.jobs.values()] == ["branch"] * 3
    text = sw.tree(plan)
    assert f"(from {packing})" in text and "on 1 worker\n" in text
    assert "seeds: 1 seed per point" in text and "3 points" in text
    assert f"store {tmp_path / 'x' / 'store'} (a new folder" in text
    with caplog.at_level(logging.INFO, logger="lmpflow.studies.sweep"):
        sw.run_sweep(plan)
    assert {j.status for j in plan.jobs.values()} == {"done"}, [j.reason for j in
                                                                plan.jobs.values()]
    lines = [r.getMessage() for r in caplog.records]
    assert any(f"created the store {tmp_path / 'x' / 'store'}" in m for m in lines), lines
    active = [int(m.split("active ")[1].split(",")[0]) for m in lines if "active " in m]
    assert len(active) == 3 and max(active) <= 1, lines
    again = sw.expand(spec, tmp_path / "x" / "sweep")  # the same identities: all cached
    assert {j.status for j in again.jobs.values()} == {"cached"}


# -- signals, and what status, summary and report say of a stopped run -------------------

def _wait_for(paths, proc: subprocess.Popen, seconds: float = 120) -> None:
    deadline = time.time() + seconds
    while not any(p.exists() for p in paths()) and time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    assert any(p.exists() for p in paths()), "no checkpoint in time"


def test_sigterm_to_a_sweep_prints_its_resume_command_and_it_resumes(packing, tmp_path):
    base = tmp_path / "hold.json"
    base.write_text(json.dumps(from_file(packing, window(1e-4), {
        "type": "relax", "name": "hold", "max_steps": 100000})))
    spec = tmp_path / "hold.toml"
    spec.write_text(f'name = "hold"\nbase = "{base}"\n[execution]\nworkers = 1\n')
    out, store = tmp_path / "s" / "sweep", tmp_path / "s" / "store"
    proc = subprocess.Popen([str(BIN / "lmpflow"), "sweep", str(spec), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: list(store.glob("*/state.json")), proc)
    time.sleep(0.3)  # inside its window (some 80,000 steps)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    hint = [ln for ln in err.splitlines() if "resume with: " in ln]
    assert hint and hint[-1].split("resume with: ")[1] == shlex.join(
        ["lmpflow", "sweep", str(spec), "--out", str(out)]), err
    (job,) = list(store.glob("*/state.json"))
    assert json.loads(job.read_text())["status"] == "interrupted"
    again = shlex.split(hint[-1].split("resume with: ")[1])
    done = subprocess.run([str(BIN / again[0]), *again[1:]], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(job.read_text())["status"] == "finished"


@pytest.fixture(scope="module")
def stopped(packing, tmp_path_factory) -> Path:
    """A run SIGTERM stopped in its window stage (``lmpflow run``, a real process)."""
    tmp = tmp_path_factory.mktemp("stopped")
    cfg, out = tmp / "hold.json", tmp / "run"
    cfg.write_text(json.dumps(from_file(packing, window(1e-4), {
        "type": "relax", "name": "hold", "max_steps": 100000}, name="hold")))
    proc = subprocess.Popen([str(BIN / "lmpflow"), "run", str(cfg), "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    _wait_for(lambda: [out / "state.json"], proc)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert f"resume with: lmpflow run --resume --out {out}" in err
    assert json.loads((out / "state.json").read_text())["status"] == "interrupted"
    return out


def test_status_of_a_run_folder_says_where_it_stopped(stopped):
    res = subprocess.run([str(BIN / "lmpflow"), "status", str(stopped)], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    assert "interrupted in stage 'window' (stage 2 of 3)" in res.stdout
    assert f"resume with: lmpflow run --resume --out {stopped}" in res.stdout
    assert "stages done: start" in res.stdout and "stages left: hold" in res.stdout


def test_summary_of_an_unfinished_run_gives_no_phi_j(stopped):
    text = subprocess.run([str(BIN / "lmpflow"), "summary", str(stopped)],
                          capture_output=True, text=True)
    assert text.returncode == 0, text.stderr
    assert "UNFINISHED: interrupted in stage 'window'" in text.stdout
    assert re.search(r"^phi_J +– \(unfinished run", text.stdout, re.M)  # no value, and why
    assert re.search(r"^run hold: mu=0.1, window rate=0.0001, N=50, seed=1 ", text.stdout)
    res = subprocess.run([str(BIN / "lmpflow"), "summary", str(stopped), "--json"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["phi_J"] is None and out["C_J"] is None and out["z_J"] is None
    assert out["phi_J_flag"].startswith("unfinished run: interrupted in stage 'window'")
    assert "resume with: lmpflow run --resume" in out["unfinished"]
    assert "unfinished run" in res.stderr
    assert json.loads((stopped / "summary.json").read_text())["phi_J"] is None
    assert out["estimators"]  # what it had so far stays, for a look


def test_summary_of_a_run_from_a_checkpoint_takes_that_runs_loading(packing, stopped):
    """As ``report`` does: a sweep branch's phi_z and loading estimators are those of the run
    that wrote its restart file, so ``summary`` and ``report`` give one answer."""
    pack = packing.parent.parent
    branch, own = summarize_run(stopped, write=False), summarize_run(pack, write=False)
    assert branch["loading_from"] == str(pack) and own["loading_from"] is None
    assert branch["phi_z"] == own["phi_z"] and branch["phi_z"] is not None
    assert branch["estimators"]["phi_J_p0"] == own["estimators"]["phi_J_p0"]


def test_summary_reprints_its_file_while_the_run_and_code_are_unchanged(packing):
    """``summary`` prints the summary.json an earlier call wrote (no HDF5 read) while the
    files it was computed from, the code and the arguments are the same; else recomputes."""
    from lmpflow.io.output import fresh_json

    pack = packing.parent.parent
    path = pack / "summary.json"

    def phi_z(*extra: str) -> float:
        res = subprocess.run([str(BIN / "lmpflow"), "summary", str(pack), "--json", *extra],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        return json.loads(res.stdout)["phi_z"]

    real = phi_z()
    stored = json.loads(path.read_text())
    assert fresh_json(path, {"threshold": 1e-5, "p_z": None}) == stored
    assert fresh_json(path, {"threshold": 1e-4, "p_z": None}) is None  # other arguments
    path.write_text(json.dumps({**stored, "phi_z": 123.0}))  # a sentinel: is it reread?
    assert phi_z() == 123.0
    assert phi_z("--threshold", "1e-4") == real  # other arguments: computed afresh
    path.write_text(json.dumps({**stored, "phi_z": 123.0}))
    h5 = pack / "observables.h5"
    st = h5.stat()
    os.utime(h5, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # the run's file changed
    assert phi_z() == real
    path.write_text(json.dumps({**stored, "phi_z": 123.0,
                                "provenance": {**stored["provenance"], "code": "older"}}))
    assert fresh_json(path, {"threshold": 1e-5, "p_z": None}) is None  # other code


def test_report_of_an_unfinished_run_shows_a_dash_and_why(stopped, tmp_path):
    res = subprocess.run([str(BIN / "lmpflow"), "report", str(stopped), "--out",
                          str(tmp_path / "rep")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "is an unfinished run" in res.stderr
    assert "seeds: 1 seed per point" in res.stdout
    row = (tmp_path / "rep" / "table12_2.md").read_text().splitlines()[2]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1].startswith("–") and "unfinished run: interrupted in stage" in row, row


def test_a_finished_run_is_not_flagged(packing):
    assert "unfinished" not in summarize_run(packing.parent.parent, write=False)


# -- did you mean --------------------------------------------------------------------------

@pytest.mark.parametrize("key, meant", [
    ("material.muu=0.1", "mu"), ("partcles.n=10", "particles"),
    ("stages.window.strain_rat=1e-4", "strain_rate"), ("output.sample_evry=10",
                                                       "sample_every"),
    ("stages.widow.strain_rate=1e-4", "window"), ("stages.window.type=compres", "compress")])
def test_a_misspelt_key_or_stage_name_gets_a_suggestion(key, meant):
    with pytest.raises(config.ConfigError, match=f"did you mean '{meant}'"):
        config.load("default", [key])


def test_a_misspelt_shipped_config_name_gets_a_suggestion():
    with pytest.raises(config.ConfigError, match="did you mean 'default'"):
        config.load("defualt")
    with pytest.raises(config.ConfigError) as err:
        config.load("default", ["material.zzz=1"])  # nothing close: no guess
    assert "did you mean" not in str(err.value)


# -- table cells ---------------------------------------------------------------------------

@pytest.mark.parametrize("value, err, flag, shown", [
    (None, None, "unfinished run: interrupted in stage 'unload'",
     "– (unfinished run: interrupted in stage 'unload')"),
    (None, None, "", "–"),
    (0.0, 0.0, "failed: fewer than 2 windows", "– (failed: fewer than 2 windows)"),
    (float("nan"), None, "failed: no crossing", "– (failed: no crossing)"),
    (0.6613, 0.0003, "", "0.6613 ± 0.0003"),
    (5.55, 0.21, "", "5.55 ± 0.21"),
])
def test_a_failed_value_is_a_dash_with_its_reason(value, err, flag, shown):
    assert plus_minus(value, err, 2, flag) == shown
    assert "0.00 ± 0.00" not in plus_minus(value, err, 2, flag)


def test_a_study_says_how_many_seeds_it_ran():
    one = seed_note([("mu=0", 1), ("mu=0.1", 1)])
    assert one.startswith("1 seed per point (particles.seed 1; 2 points)")
    assert "not the spread between packings" in one
    three = seed_note([(mu, s) for mu in ("a", "b") for s in (1, 2, 3)])
    assert three == "3 seeds per point (particles.seed 1, 2, 3; 2 points)"
    assert seed_note([("a", 1), ("a", 2), ("b", 1)]).startswith("1-2 seeds per point")


def test_a_ladder_rebuild_from_a_folder_without_records_says_so(tmp_path):
    """`bench convergence --from-csv` on a folder without ladder.csv: one line naming the
    file and what --csv-dir needs, exit 1, no traceback, nothing written."""
    done = subprocess.run([str(BIN / "lmpflow"), "bench", "convergence", "--from-csv",
                           "--csv-dir", str(tmp_path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True)
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert f"{tmp_path / 'ladder.csv'}: no such file" in done.stderr and "--csv-dir" in done.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("extra,words", [
    (["--set", "material.mu=1"], ["--set material.mu=1", "would be ignored"]),
    (["--preset", "fast"], ["--preset fast", "would be ignored"]),
    (["default"], ["CONFIG default", "would be ignored"]),
])
def test_resume_refuses_what_it_would_ignore(tmp_path, extra, words):
    """--resume continues the stored scene: a --set, --preset or CONFIG beside it was
    silently dropped (the new-user trial's --resume --set material.mu=1 finished at the
    stored mu); now one line, exit 2, before any work."""
    done = subprocess.run([str(BIN / "lmpflow"), "run", "--resume", "--out", str(tmp_path),
                           *extra], capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    for w in words:
        assert w in done.stderr
    assert not list(tmp_path.iterdir())


def test_resume_without_a_folder_names_what_it_needs():
    done = subprocess.run([str(BIN / "lmpflow"), "run", "--resume"], capture_output=True,
                          text=True)
    assert done.returncode == 2 and "needs the run folder" in done.stderr
    assert "None" not in done.stderr


def test_run_status_shortens_a_long_list_of_stages():
    """A multi-rate fast pass has hundreds of stages: ``lmpflow status`` names the first
    and last STAGES_SHOWN of a long list and counts the rest; a short list is given whole."""
    from lmpflow.studies import status as st

    short = [f"s{k}" for k in range(2 * st.STAGES_SHOWN + 1)]
    assert st.stage_list(short) == ", ".join(short)
    long = [f"s{k}" for k in range(409)]
    text = st.stage_list(long)
    assert text.startswith("s0, s1,") and text.endswith("s407, s408")
    assert f"... ({409 - 2 * st.STAGES_SHOWN} more)" in text and "s200" not in text
