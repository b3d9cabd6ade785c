"""Fault-injection suite (issue 11, "What to build" item 8): ``make fault``, marker ``fault``
(not part of the default run).

* property-based fuzzing (hypothesis) of ``--set`` overrides and of config files through the
  real command line: a refused input exits 2 with one message naming the key, no traceback
  and no run folder; an accepted one renders its deck;
* accepted random inputs in safe ranges run through LAMMPS to the end (or a RunError);
* byte corruption, truncation and deletion of every file a tiny run writes, then resume,
  summary and report under a timeout: a clear error naming the file, or a resume to the
  uninterrupted series (a fallback checkpoint, or a file resume does not read);
* SIGKILL at random instants of a tiny run through every deterministic stage type, then
  resume: the series equals the uninterrupted run's (no gap, no duplicate, phi equal);
* two sweeps on one store started at once or a random instant apart, one of them also
  killed with all its runs at a random instant: the survivor (and a rerun of the killed
  one) finishes every job, each store entry written by one process at a time.

Every case is recorded (``tests/fault_log.py``) for RELIABILITY.md.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from fault_log import record
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lmpflow.cli import main
from lmpflow.io import store
from lmpflow.model import config
from lmpflow.simulate import runner

pytestmark = pytest.mark.fault

BIN = Path(sys.executable).parent
FUZZ_CASES = int(os.environ.get("LMPFLOW_FUZZ_CASES", "1200"))

BASE = """name = "fz"
[particles]
n = 20
[output]
sample_every = 100
[[stages]]
type = "generate"
[[stages]]
type = "compress"
name = "c"
strain_rate = 1e-2
until_phi = 0.15
[[stages]]
type = "relax"
name = "relax"
max_steps = 200
"""

KEYS = ["name", "material.kn", "material.kt_over_kn", "material.mu", "material.gamma_n",
        "material.gammat_over_gamman", "material.gammab_over_gamman",
        "material.gammabr_over_gamman", "material.density", "particles.n",
        "particles.mean_radius", "particles.width", "particles.seed", "integration.dt",
        "integration.skin", "integration.newton", "integration.pair",
        "integration.force_unstable", "output.sample_every", "output.contacts_every",
        "output.checkpoint_every", "output.rattler_min_contacts", "output.flush_every",
        "output.dump_every", "stages.c.strain_rate", "stages.c.until_phi", "stages.c.until_p",
        "stages.c.max_phi", "stages.c.max_inertial", "stages.c.max_rate",
        "stages.c.check_every", "stages.c.type", "stages.c.name", "stages.relax.max_steps",
        "stages.relax.until_ke", "stages.relax.until_p", "stages.relax.until_ek_ep",
        "stages.relax.check_every", "stages.generate.phi", "stages.generate.velocity",
        "material.foo", "stages.nope.x", "material", "stages", "particles.n.x", "output"]

SPECIAL = ["inf", "-inf", "nan", "5e-324", "1e308", "1e-100", "1e100", "1e101", "0", "-1",
           "0.0", "1e-5", "true", "false", '""', '"0.1"', "[]", "[1, 2]", "{a = 1}",
           "[" * 2000 + "]" * 2000, "9" * 5000, "1e6", "2.5", "-0.0", "0x10", "1_000"]

values = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**20, 10**20).map(str),
    st.text(max_size=12).map(json.dumps),
    st.text(max_size=12),
)
keys = st.one_of(st.sampled_from(KEYS), st.sampled_from(KEYS).map(lambda k: k + ".x"),
                 st.text(max_size=10))
overrides = st.lists(st.one_of(st.tuples(keys, values).map("=".join), st.text(max_size=15)),
                     min_size=1, max_size=2)


def _names_a_key(message: str, items: list[str]) -> bool:
    """The message names one of the override keys: as given, as repr, or with the stage
    addressed by index (a stage whose name is invalid is not repeated)."""
    for item in items:
        key = item.split("=", 1)[0].strip() if "=" in item else item
        parts = key.split(".")
        forms = {key, repr(key), repr(item), re.sub(r"^stages\.[^.]*", "stages.#", key)}
        # a table set where a value belongs: its value key is named, "material.kn = {..."
        forms |= {".".join(parts[:i]) + " = {" for i in range(1, len(parts))}
        if any(f and f in message for f in forms) or (key.startswith("stages.") and
                                                      "stages.#" in message):
            return True
        # a check of a table across its keys: "stages.c: give exactly one of until_phi, until_p"
        if len(parts) > 1 and any(line.strip().startswith(".".join(parts[:-1]) + ":") and
                                  parts[-1] in line for line in message.splitlines()):
            return True
    return False


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _check_refused(res, group: str, case: str, items: list[str] | None) -> str:
    """Outcome of a refused input's CLI run (and the assertion that it is clean)."""
    tb = not isinstance(res.exception, SystemExit) or "Traceback" in res.output
    if tb:
        outcome = "traceback"
    elif res.exit_code != 2 or (items is not None and not _names_a_key(res.output, items)):
        outcome = "unclear"
    else:
        outcome = "clear"
    record(group, case, outcome, message=res.output[-300:])
    return outcome


def _classify(tmp: Path, cfg: Path, sets: list[str], group: str, case: str,
              items: list[str] | None) -> str:
    """Load in-process: refused -> the CLI ``run`` must be clean; accepted -> the CLI
    ``render`` must succeed. Returns the outcome."""
    args = [a for s in sets for a in ("--set", s)]
    try:
        scene = config.load(cfg, sets)
    except config.ConfigError:
        before = _listing(tmp)
        res = CliRunner().invoke(main, ["run", str(cfg), *args, "--out", str(tmp / "run"),
                                        "--no-progress"])
        outcome = _check_refused(res, group, case, items)
        if outcome == "clear" and _listing(tmp) != before:
            outcome = "debris"
            record(group, case, "debris", files=_listing(tmp))
        return outcome
    except Exception as err:  # anything else is a traceback for the user
        record(group, case, "traceback", error=f"{type(err).__name__}: {err}"[:300])
        return "traceback"
    if scene.particles.n > 20000:  # rendering draws the radii: skip the huge ones
        record(group, case, "accepted", rendered=False)
        return "accepted"
    res = CliRunner().invoke(main, ["render", str(cfg), *args])
    outcome = "accepted" if res.exit_code == 0 and res.exception is None else "traceback"
    record(group, case, outcome, rendered=True, message=res.output[-300:])
    return outcome


@settings(max_examples=FUZZ_CASES, deadline=None, derandomize=False,
          suppress_health_check=list(HealthCheck))
@given(items=overrides)
def test_fuzzed_overrides_are_refused_clearly_or_accepted(tmp_path_factory, items):
    tmp = tmp_path_factory.mktemp("fz")
    cfg = tmp / "base.toml"
    cfg.write_text(BASE)
    outcome = _classify(tmp, cfg, items, "fuzz --set", repr(items), items)
    assert outcome in ("clear", "accepted"), (items, outcome)


# -- config files ------------------------------------------------------------------------
BASE_RAW = {"name": "fz", "particles": {"n": 20}, "output": {"sample_every": 100},
            "stages": [{"type": "generate"},
                       {"type": "compress", "name": "c", "strain_rate": 1e-2, "until_phi": 0.15},
                       {"type": "relax", "name": "relax", "max_steps": 200}]}

json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
              st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=8)),
    lambda kids: st.one_of(st.lists(kids, max_size=3),
                           st.dictionaries(st.text(max_size=6), kids, max_size=3)),
    max_leaves=6)


@st.composite
def mutated_configs(draw) -> tuple[dict, str]:
    """BASE_RAW with one key replaced, deleted or added; and the path it changed."""
    raw = json.loads(json.dumps(BASE_RAW))
    section = draw(st.sampled_from(["name", "material", "particles", "integration", "output",
                                    "stages", "stage", "stage"]))
    op = draw(st.sampled_from(["set", "set", "delete", "add"]))
    if section == "stage":
        i = draw(st.integers(0, 2))
        node, prefix = raw["stages"][i], f"stages.{raw['stages'][i].get('name', i)}"
        key = draw(st.sampled_from(sorted(node) + ["phi", "until_p", "max_steps", "zzz"]))
    elif section in ("name", "stages"):
        node, prefix, key = raw, "", section
    else:
        node = raw.setdefault(section, {})
        prefix = section
        key = draw(st.sampled_from([k.split(".")[1] for k in KEYS
                                    if k.startswith(section + ".")] + ["zzz"]))
    if op == "delete":
        node.pop(key, None)
    else:
        node[key if op == "set" else key + "_new"] = draw(json_values)
    path = f"{prefix}.{key}".strip(".") if op != "add" else f"{prefix}.{key}_new".strip(".")
    return raw, path


@settings(max_examples=max(FUZZ_CASES // 3, 50), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(case=mutated_configs())
def test_fuzzed_config_files_are_refused_clearly_or_accepted(tmp_path_factory, case):
    raw, path = case
    tmp = tmp_path_factory.mktemp("fzc")
    cfg = tmp / "cfg.json"
    cfg.write_text(json.dumps(raw))
    parent = path.rsplit(".", 1)[0] if path.startswith("stages.") else path
    outcome = _classify(tmp, cfg, [], "fuzz config file", f"{path}: {json.dumps(raw)[:200]}",
                        [path, parent])
    assert outcome in ("clear", "accepted"), (path, outcome)


@settings(max_examples=max(FUZZ_CASES // 4, 50), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(at=st.integers(0, len(BASE) - 1), span=st.integers(0, 12),
       insert=st.text(max_size=12))
def test_byte_mutations_of_a_toml_config_are_refused_clearly(tmp_path_factory, at, span,
                                                            insert):
    tmp = tmp_path_factory.mktemp("fzt")
    cfg = tmp / "cfg.toml"
    cfg.write_text(BASE[:at] + insert + BASE[at + span:])
    outcome = _classify(tmp, cfg, [], "fuzz config text", repr((at, span, insert)), None)
    assert outcome in ("clear", "accepted"), outcome


# -- accepted inputs run ----------------------------------------------------------------------
@settings(max_examples=int(os.environ.get("LMPFLOW_FUZZ_RUNS", "20")), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(mu=st.floats(0, 2), kt=st.floats(0.01, 2), gt=st.floats(0, 2), gb=st.floats(0, 0.5),
       n=st.integers(2, 40), width=st.floats(1, 4), seed=st.integers(1, 10**6),
       every=st.integers(5, 150), contacts=st.integers(0, 300), flush=st.integers(1, 30))
def test_accepted_random_inputs_run_to_the_end(tmp_path_factory, mu, kt, gt, gb, n, width,
                                               seed, every, contacts, flush):
    tmp = tmp_path_factory.mktemp("fzr")
    cfg = tmp / "base.toml"
    cfg.write_text(BASE.replace("strain_rate = 1e-2", "strain_rate = 0.3"))  # 366 steps
    sets = [f"material.mu={mu!r}", f"material.kt_over_kn={kt!r}",
            f"material.gammat_over_gamman={gt!r}", f"material.gammab_over_gamman={gb!r}",
            f"particles.n={n}", f"particles.width={width!r}", f"particles.seed={seed}",
            f"output.sample_every={every}", f"output.contacts_every={contacts}",
            f"output.flush_every={flush}"]
    try:
        config.load(cfg, sets)
    except config.ConfigError as err:
        record("fuzz run", repr(sets), "clear", message=str(err)[-300:])
        return
    res = CliRunner().invoke(main, ["run", str(cfg), *[a for s in sets for a in ("--set", s)],
                                    "--out", str(tmp / "run"), "--no-progress"])
    clean = isinstance(res.exception, SystemExit) or res.exception is None
    ok = res.exit_code == 0 and clean
    if ok:
        st_ = json.loads((tmp / "run" / "state.json").read_text())
        ok = st_["status"] == "finished" and len(store.read_series(tmp / "run")) > 0
    outcome = "accepted" if ok else ("clear" if clean and res.exit_code == 1 else "traceback")
    record("fuzz run", repr(sets), outcome, message=res.output[-300:])
    assert outcome in ("accepted", "clear"), res.output


# -- corruption of every file a tiny run writes ---------------------------------------------
SCENE = {"name": "k", "particles": {"n": 60, "seed": 3},
         "output": {"sample_every": 500, "checkpoint_every": 2000, "contacts_every": 1500,
                    "flush_every": 2},
         "stages": [{"type": "generate", "phi": 0.1},
                    {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.2},
                    {"type": "checkpoint", "name": "pz"},
                    {"type": "relax", "name": "settle", "max_steps": 1500},
                    {"type": "compress", "name": "more", "strain_rate": 3e-2,
                     "until_phi": 0.3},
                    {"type": "restart", "name": "br", "checkpoint": "pz"},
                    {"type": "decompress", "name": "open", "strain_rate": 3e-2,
                     "until_phi": 0.17},
                    {"type": "relax", "name": "win", "max_steps": 2500}]}
"""Every stage type whose step count is deterministic, with a branch."""


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    runner.run(config.from_dict(SCENE), out, progress=False)
    return out


def _cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run([str(BIN / "python"), "-m", "lmpflow", *args],
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None


def _deviation(ref: Path, got: Path) -> float | None:
    """Largest phi difference at matching steps, or None when rows differ."""
    a, b = store.read_series(ref), store.read_series(got)
    if len(a) != len(b) or not all((a[c].to_numpy() == b[c].to_numpy()).all()
                                   for c in ("branch", "stage", "step")):
        return None
    snaps = [[(int(s["branch"]), int(s["step"])) for s in store.read_snapshots(r, ())]
             for r in (ref, got)]
    if snaps[0] != snaps[1]:
        return None
    return float(np.max(np.abs(a["phi"].to_numpy() - b["phi"].to_numpy())))


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> dict[str, Path]:
    """The run SIGKILLed in branch 0 (before the restart) and in the branch."""
    cfg = tmp_path_factory.mktemp("cfg") / "k.json"
    cfg.write_text(json.dumps(SCENE))
    out = {}
    for label, want in (("branch 0", (0, 4)), ("branch 1", (1, 7))):
        folder = tmp_path_factory.mktemp("killed") / "run"
        proc = subprocess.Popen([str(BIN / "python"), "-m", "lmpflow", "run", str(cfg),
                                 "--out", str(folder), "--no-progress"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            try:
                s = json.loads((folder / "state.json").read_text())
                if (s["branch"], s["stage_index"]) == want and s["steps_done"] > 0:
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.005)
        assert proc.poll() is None, f"the run ended before the kill point {want}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert json.loads((folder / "state.json").read_text())["status"] == "running"
        out[label] = folder
    return out


DAMAGE = ["empty", "half", "flip", "delete"]
NOT_READ_ON_RESUME = {"deck.lmp", "initial.data", "log.lammps", "scene.json", "lmpflow_hooke.so"}
"""Written for the user (and plain lmp); deleting them is the one damage tried."""


def _damage(path: Path, how: str, rng: random.Random) -> None:
    if how == "delete":
        path.unlink()
        return
    data = bytearray(path.read_bytes())
    if how == "empty":
        data = bytearray()
    elif how == "half":
        data = data[:len(data) // 2]
    else:  # 256 random bytes at a random place
        at = rng.randrange(max(len(data) - 256, 1))
        data[at:at + 256] = bytes(rng.randrange(256) for _ in range(min(256, len(data))))
    path.write_bytes(bytes(data))


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def _one_line_naming(proc: subprocess.CompletedProcess, name: str) -> bool:
    err = proc.stderr.strip()
    return "Traceback" not in err and Path(name).name in err


@pytest.mark.parametrize("label", ["branch 0", "branch 1"])
def test_every_damaged_file_resumes_or_is_named(tmp_path, interrupted, reference, label):
    """Each file of the killed run, each damage: resume finishes with the uninterrupted
    series, or exits 2 naming the file; never a traceback, a hang or a silent difference."""
    src = interrupted[label]
    rng = random.Random(11)
    bad = []
    for name in _files(src):
        for how in (DAMAGE if name not in NOT_READ_ON_RESUME else ["delete"]):
            run = tmp_path / f"{name.replace('/', '_')}-{how}"
            shutil.copytree(src, run)
            _damage(run / name, how, rng)
            done = _cli("run", "--resume", "--out", str(run), "--no-progress")
            case = f"{label}: {name} {how}"
            if done is None:
                outcome = "hang"
            elif done.returncode == 0:
                dev = _deviation(reference, run)
                outcome = "recovered" if dev is not None and dev < 1e-12 else "silent"
            elif done.returncode == 2 and _one_line_naming(done, name):
                outcome = "clear"
            elif "Traceback" in done.stderr:
                outcome = "traceback"
            else:
                outcome = "unclear"
            record("corrupt + resume", case, outcome,
                   message=(done.stderr[-300:] if done else "timeout"))
            if outcome not in ("recovered", "clear"):
                bad.append((case, outcome, done.stderr[-500:] if done else ""))
            shutil.rmtree(run, ignore_errors=True)
    assert not bad, bad


def test_damaged_files_of_a_finished_run_in_summary_and_report(tmp_path, reference):
    rng = random.Random(7)
    bad = []
    for name in _files(reference):
        read = name in ("observables.h5", "state.json", "summary.json")
        for how in (DAMAGE if read else ["delete"]):  # the others are not read by these
            run = tmp_path / "run"
            shutil.copytree(reference, run)
            _damage(run / name, how, rng)
            for cmd in (["summary", str(run)], ["report", str(run), "--out",
                                                 str(tmp_path / "rep")]):
                done = _cli(*cmd, timeout=120)
                case = f"{cmd[0]}: {name} {how}"
                if done is None:
                    outcome = "hang"
                elif "Traceback" in done.stderr:
                    outcome = "traceback"
                elif done.returncode == 0:
                    outcome = "accepted"  # a file these commands do not read
                elif done.returncode == 2 and _one_line_naming(done, name):
                    outcome = "clear"
                else:
                    outcome = "unclear"
                if done is not None and done.returncode == 0 and name == "observables.h5":
                    outcome = "silent"  # damaged series read as if intact
                record(f"corrupt + {cmd[0]}", case, outcome,
                       message=(done.stderr[-300:] if done else "timeout"))
                if outcome not in ("accepted", "clear"):
                    bad.append((case, outcome, done.stderr[-500:] if done else ""))
            shutil.rmtree(run)
            shutil.rmtree(tmp_path / "rep", ignore_errors=True)
    assert not bad, bad


# -- SIGKILL at random instants ---------------------------------------------------------------
KILLS = int(os.environ.get("LMPFLOW_FAULT_KILLS", "12"))


def _finished(out: Path) -> bool:
    """The run's own record says it finished (a kill can land after that, in its exit)."""
    try:
        return json.loads((out / "state.json").read_text()).get("status") == "finished"
    except (OSError, ValueError):
        return False


def test_sigkill_at_random_instants_then_resume(tmp_path, reference):
    """Kill -9 at a random instant (repeatedly, also during resumes), resume until done: the
    series equals the uninterrupted run's. Instants are spread over the run's wall time."""
    cfg = tmp_path / "k.json"
    cfg.write_text(json.dumps(SCENE))
    t0 = time.time()
    done = _cli("run", str(cfg), "--out", str(tmp_path / "timing"), "--no-progress")
    assert done is not None and done.returncode == 0, done and done.stderr
    wall = time.time() - t0
    rng = random.Random(2026)
    bad, worst = [], 0.0
    for k in range(KILLS):
        out = tmp_path / f"k{k}"
        args = ["run", str(cfg), "--out", str(out), "--no-progress"]
        kills = []
        for attempt in range(3):  # up to two kills, then a resume to the end
            proc = subprocess.Popen([str(BIN / "python"), "-m", "lmpflow", *args],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                    text=True)
            if attempt < 2:
                at = rng.uniform(0.3, wall)
                try:
                    proc.wait(timeout=at)
                except subprocess.TimeoutExpired:
                    os.kill(proc.pid, signal.SIGKILL)
                    kills.append(round(at, 2))
            try:
                proc.wait(timeout=180)
            except subprocess.TimeoutExpired:
                proc.kill()
                bad.append((k, "hang"))
                break
            if proc.returncode == 0 or _finished(out):  # killed after it finished: done
                break
            if not (out / "state.json").exists():  # killed before the first checkpoint
                shutil.rmtree(out, ignore_errors=True)
                args = ["run", str(cfg), "--out", str(out), "--no-progress"]
            else:
                args = ["run", "--resume", "--out", str(out), "--no-progress"]
        if proc.returncode != 0 and not _finished(out):
            bad.append((k, f"rc {proc.returncode}", proc.stderr.read()[-500:]))
            record("kill -9 + resume", f"kills at {kills} s", "failed")
            continue
        dev = _deviation(reference, out)
        outcome = "recovered" if dev is not None and dev < 1e-12 else "silent"
        worst = max(worst, dev if dev is not None else float("inf"))
        record("kill -9 + resume", f"kills at {kills} s of {wall:.1f} s", outcome,
               deviation=dev, kills=len(kills))
        if outcome != "recovered":
            bad.append((k, outcome, kills))
    assert not bad, bad


CONCURRENT = 4


def _sweep(out: Path) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "python"), "-m", "lmpflow", "sweep", "tiny", "--out",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)  # its own process group


def _entries_whole(store_dir: Path) -> str | None:
    """None when every store entry is a finished run with no sample twice, else why not."""
    for d in sorted(p for p in store_dir.iterdir() if p.is_dir()):
        state = json.loads((d / "state.json").read_text())
        if state.get("status") != "finished":
            return f"{d.name}: {state.get('status')}"
        steps = store.read_series(d)["step"].to_numpy()
        branches = store.read_series(d)["branch"].to_numpy()
        if len(set(zip(branches, steps))) != len(steps):
            return f"{d.name}: a sample twice"
    return None


def test_two_sweeps_on_one_store(tmp_path):
    """Case k: the second sweep starts a random 0-3 s after the first; in the odd cases the
    first is killed (its whole process group, SIGKILL) a random 1-6 s in and rerun after
    the second ends."""
    rng = random.Random(11)
    bad = []
    for k in range(CONCURRENT):
        root = tmp_path / f"c{k}"
        delay, kill_at = rng.uniform(0, 3), (rng.uniform(1, 6) if k % 2 else None)
        first = _sweep(root / "s1")
        time.sleep(delay)
        second = _sweep(root / "s2")
        if kill_at is not None:
            time.sleep(max(kill_at - delay, 0))
            os.killpg(first.pid, signal.SIGKILL)
        outs = {}
        for name, proc in (("s1", first), ("s2", second)):
            try:
                outs[name] = proc.communicate(timeout=600)[0]
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                outs[name] = "hang"
        if kill_at is not None:  # the killed study, rerun: reuses what the other finished
            rerun = _sweep(root / "s1")
            outs["s1"] = rerun.communicate(timeout=600)[0]
        case = f"second {delay:.1f} s later" + (f", first killed at {kill_at:.1f} s"
                                                 if kill_at is not None else "")
        ok = all("(6 of 6 jobs ok)" in o for o in outs.values())
        why = _entries_whole(root / "store") if ok else "a sweep did not finish every job"
        outcome = "hang" if "hang" in outs.values() else ("recovered" if why is None
                                                          else "failed")
        record("two sweeps, one store", case, outcome, why=why,
               tail={n: o[-300:] for n, o in outs.items()})
        if outcome != "recovered":
            bad.append((case, why, {n: o[-500:] for n, o in outs.items()}))
    assert not bad, bad
