"""Fault cases of the read-side commands (issue 30 item 3): ``summary``, ``plot``, ``report``,
``tables``, ``export`` and ``analyze`` on damaged inputs and onto existing output targets,
each recorded for RELIABILITY.md (``tests/fault_log.py``).

* a run's HDF5 file whose ``config`` attribute is missing, not JSON, not an object or not a
  valid scene, or whose series holds strings, a short column or lacks one: every command
  ends with one line naming the file and what is wrong, exit code 2, and writes nothing
  (``export`` and ``plot`` wrote output from such files before);
* ``report`` on a damaged ``sweep.json``: one line naming it;
* output targets: a folder where ``export`` writes its file and a file where ``report``,
  ``tables`` and ``analyze`` write a folder are refused, naming them, nothing left behind
  (``export`` left ``DIR.tmp``); an existing file or folder of the right kind is replaced
  whole (a user's file beside a report stays); a report that fails while it is written
  leaves nothing;
* a path component longer than the file system takes (300 bytes) in ``--out`` of ``run`` and
  of every read-side command: one line before any work;
* ``analyze`` on a LAMMPS dump cut short, overwritten with text or empty: one line naming it.

All through the real command line (click's runner, in process), on copies of one tiny real
run (LAMMPS wheel, HDF5 library), damaged with h5py.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from fault_log import record

from lmpflow.cli import main
from lmpflow.errors import DamagedFileError
from lmpflow.io import store
from lmpflow.model import config
from lmpflow.simulate import runner

SCENE = {"name": "rs", "particles": {"n": 60, "seed": 3},
         "output": {"sample_every": 200, "checkpoint_every": 4000, "contacts_every": 1000,
                    "dump_every": 1000},
         "stages": [{"type": "generate", "phi": 0.1},
                    {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.3},
                    {"type": "checkpoint", "name": "pz"},
                    {"type": "relax", "name": "rest", "max_steps": 2000}]}
"""About 12,000 steps of 60 spheres (~1 s): 61 series rows, 12 contact snapshots and dump
frames."""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("readside") / "run"
    runner.run(config.from_dict(SCENE), out, progress=False)
    return out


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _outcome(res, *words: str) -> str:
    """``clear`` (exit 2, one line ``lmpflow: ...`` holding every one of ``words``),
    ``traceback``, ``accepted`` (exit 0) or ``unclear``."""
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        return "traceback"
    if res.exit_code == 0:
        return "accepted"
    lines = res.stderr.strip().splitlines()
    if (res.exit_code == 2 and len(lines) == 1 and lines[0].startswith("lmpflow: ")
            and all(w in lines[0] for w in words)):
        return "clear"
    return "unclear"


def _invoke(*args: str | Path):
    return CliRunner().invoke(main, [str(a) for a in args])


# -- damaged HDF5 files -------------------------------------------------------------------------
def _string_phi(f: h5py.File) -> None:
    n = f["series/phi"].shape[0]
    del f["series/phi"]
    f["series"].create_dataset("phi", data=np.array([b"0.1"] * n), maxshape=(None,))


DAMAGE: dict[str, tuple[Callable[[h5py.File], None], str]] = {
    "config missing": (lambda f: f.attrs.__delitem__("config"), "config"),
    "config not JSON": (lambda f: f.attrs.__setitem__("config", '{"name": "rs", "parti'),
                        "not JSON"),
    "config a JSON list": (lambda f: f.attrs.__setitem__("config", "[1, 2]"), "config"),
    "config not a valid scene": (
        lambda f: f.attrs.__setitem__("config", '{"name": "rs", "particles": {"n": -3}}'),
        "particles.n"),
    "/series/phi strings": (_string_phi, "/series/phi"),
    "/series/p short": (lambda f: f["series/p"].resize((f["series/p"].shape[0] - 7,)),
                        "/series/p"),
    "/series/phi missing": (lambda f: f.__delitem__("series/phi"), "/series/phi"),
}
"""How a copy of the run's file is damaged, and a word the error must name besides it."""


def _damaged(run_dir: Path, tmp_path: Path, how: str) -> Path:
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    with h5py.File(out / "observables.h5", "a") as f:
        DAMAGE[how][0](f)
    return out


COMMANDS: dict[str, Callable[[Path, Path], list[str | Path]]] = {
    "summary": lambda run, o: ["summary", run],
    "plot": lambda run, o: ["plot", run],
    "report": lambda run, o: ["report", run, "--out", o / "rep"],
    "tables": lambda run, o: ["tables", run, "--out", o / "tab"],
    "export --snapshots 4 5": lambda run, o: ["export", run, "--snapshots", "4", "5",
                                               "--out", o / "x.dump"],
    "export": lambda run, o: ["export", run, "--out", o / "y.dump"],
}


@pytest.mark.parametrize("how", list(DAMAGE))
def test_every_read_side_command_names_a_damaged_hdf5_file_and_writes_nothing(run_dir,
                                                                              tmp_path, how):
    """Before: KeyError and JSONDecodeError tracebacks (config missing or not JSON), a
    ValueError traceback (string phi), a summary and figures from a file without phi, and
    ``export --snapshots`` (also ``plot`` on string phi) wrote output from every one."""
    run = _damaged(run_dir, tmp_path, how)
    outs = tmp_path / "outs"
    outs.mkdir()
    before = _listing(run)
    outcomes = {}
    for name, args in COMMANDS.items():
        res = _invoke(*args(run, outs))
        outcome = _outcome(res, "observables.h5", DAMAGE[how][1])
        if outcome == "accepted" or (outcome == "clear" and (_listing(run) != before
                                                             or _listing(outs))):
            outcome = "silent" if outcome == "accepted" else "debris"
        outcomes[name] = outcome
        record("read-side commands", f"{name} on an HDF5 file with {how}", outcome,
               message=res.output[-300:])
        for p in outs.iterdir():  # one command's debris does not count for the next
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    assert set(outcomes.values()) == {"clear"}, outcomes


@pytest.mark.parametrize("how", list(DAMAGE))
def test_the_store_readers_refuse_a_damaged_file(run_dir, tmp_path, how):
    """The validation is in :mod:`lmpflow.io.store`'s readers, so every caller gets it: the
    series' damage from read_series and read_run, the config's from read_scene, RunData.scene
    and check_run (and one that is not a JSON object from read_attrs already)."""
    run = _damaged(run_dir, tmp_path, how)
    if how.startswith("/series"):
        calls = [store.read_series, store.read_run]
    else:  # read_attrs checks the config's JSON; the scene is checked where it is read
        calls = [store.read_scene, lambda r: store.read_run(r).scene, store.check_run]
        calls += [store.read_attrs] if how != "config not a valid scene" else []
    for call in calls:
        with pytest.raises(DamagedFileError, match="observables.h5") as err:
            call(run)
        assert DAMAGE[how][1] in str(err.value) and "\n" not in str(err.value)


def test_an_undamaged_run_goes_through_every_command(run_dir, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    for name, args in COMMANDS.items():
        if name == "export":  # the tiny run has no counted event: export needs --snapshots
            continue
        res = _invoke(*args(run, tmp_path))
        record("read-side commands", f"{name} on an undamaged run", _outcome(res))
        assert res.exit_code == 0, (name, res.output)
    assert {"summary.json", "overview.png"} <= set(_listing(run))
    assert (tmp_path / "rep" / "table12_2.csv").exists()
    assert (tmp_path / "x.dump").read_text().startswith("ITEM: TIMESTEP")
    assert not [p for p in _listing(tmp_path) if p.endswith(".tmp")]


# -- report on a damaged sweep record -----------------------------------------------------------
@pytest.mark.parametrize("text, word", [
    ("[1, 2]", "a JSON list"), ("{}", "not a sweep record"), ('{"na', "not readable as JSON"),
    ('{"name": "x", "leaves": ["a"], "jobs": {"a": {"kind": "branch", "folder": 5, '
     '"status": "done"}}}', "folder"),
], ids=["list", "empty", "not JSON", "folder = 5"])
def test_report_names_a_damaged_sweep_record(tmp_path, text, word):
    """Before: a DamagedFileError traceback (the record was read outside the error path)."""
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text(text)
    res = _invoke("report", sweep, "--out", tmp_path / "rep")
    outcome = _outcome(res, "sweep.json", word)
    if outcome == "clear" and (tmp_path / "rep").exists():
        outcome = "debris"
    record("read-side commands", f"report on a sweep.json that is {text[:40]}", outcome,
           message=res.output[-300:])
    assert outcome == "clear", res.output


# -- output targets -----------------------------------------------------------------------------
def test_export_refuses_a_folder_at_out_and_leaves_nothing(run_dir, tmp_path):
    """Before: an IsADirectoryError traceback, and ``DIR.tmp`` left beside it."""
    target = tmp_path / "dumps"
    target.mkdir()
    (target / "mine.txt").write_text("mine")
    before = _listing(tmp_path)
    res = _invoke("export", run_dir, "--snapshots", "4", "5", "--out", target)
    outcome = _outcome(res, str(target), "a folder")
    if outcome == "clear" and _listing(tmp_path) != before:
        outcome = "debris"
    record("output targets", "export --out an existing folder", outcome,
           message=res.output[-300:])
    assert outcome == "clear", res.output


def test_export_replaces_an_existing_file_whole(run_dir, tmp_path):
    target = tmp_path / "x.dump"
    target.write_text("old")
    res = _invoke("export", run_dir, "--snapshots", "4", "5", "--out", target)
    ok = res.exit_code == 0 and target.read_text().startswith("ITEM: TIMESTEP")
    ok = ok and _listing(tmp_path) == ["x.dump"]
    record("output targets", "export --out an existing file (replaced atomically)",
           "accepted" if ok else "failed", message=res.output[-300:])
    assert ok, res.output


@pytest.mark.parametrize("command", ["report", "tables", "analyze"])
def test_a_file_where_an_output_folder_goes_is_refused(run_dir, tmp_path, command):
    """Before: a FileExistsError traceback from ``mkdir``."""
    target = tmp_path / "out"
    target.write_text("keep")
    source = run_dir / "dump.lammpstrj" if command == "analyze" else run_dir
    res = _invoke(command, source, "--out", target)
    outcome = _outcome(res, str(target), "a file")
    if outcome == "clear" and (_listing(tmp_path) != ["out"] or
                               target.read_text() != "keep"):
        outcome = "debris"
    record("output targets", f"{command} --out an existing file", outcome,
           message=res.output[-300:])
    assert outcome == "clear", res.output


@pytest.mark.parametrize("command", ["report", "tables", "analyze"])
def test_an_existing_output_folder_gets_the_new_files_and_keeps_the_users(run_dir, tmp_path,
                                                                          command):
    target = tmp_path / "out"
    source = run_dir / "dump.lammpstrj" if command == "analyze" else run_dir
    assert _invoke(command, source, "--out", target).exit_code == 0
    first = _listing(target)
    for name in first:
        (target / name).write_text("stale")
    (target / "notes.txt").write_text("mine")
    res = _invoke(command, source, "--out", target)
    ok = (res.exit_code == 0 and _listing(target) == sorted([*first, "notes.txt"])
          and (target / "notes.txt").read_text() == "mine"
          and all((target / n).read_bytes() != b"stale" for n in first)
          and _listing(tmp_path) == ["out", *[f"out/{n}" for n in _listing(target)]])
    record("output targets", f"{command} --out an existing folder with a user's file "
           "(files replaced, the user's kept)", "accepted" if ok else "failed",
           message=res.output[-300:])
    assert ok, (res.output, _listing(tmp_path))


def test_a_report_that_fails_while_it_is_written_leaves_nothing(run_dir, tmp_path):
    """The positions of Figure 12.2(d) are read while the figures are drawn: bytes
    overwritten there end the report after its first figures, and nothing of it stays."""
    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    h5 = run / "observables.h5"
    with h5py.File(h5, "r") as f:
        at = f["snapshots/atoms/x"].id.get_chunk_info(0).byte_offset
    with open(h5, "r+b") as f:
        f.seek(at + 64)
        f.write(b"\x13" * 64)
    target = tmp_path / "rep" / "inner"
    res = _invoke("report", run, "--out", target)
    outcome = _outcome(res, "observables.h5")
    if outcome == "clear" and ((tmp_path / "rep").exists() or
                               [p for p in _listing(tmp_path) if p.endswith(".tmp")]):
        outcome = "debris"
    record("output targets", "report failing on damaged positions after its first figures",
           outcome, message=res.output[-300:])
    assert outcome == "clear", res.output
    assert not (tmp_path / "rep").exists()  # nor the parent it made


LONG = "x" * 300


@pytest.mark.parametrize("command", ["run", "report", "tables", "export", "analyze"])
def test_a_300_byte_path_component_in_out_is_one_line_before_any_work(run_dir, tmp_path,
                                                                      command):
    """Before: ``run`` went as far as LAMMPS' log file (an OSError traceback)."""
    out = tmp_path / LONG / "o"
    args = {"run": ["run", "default", "--set", "particles.n=20", "--no-progress"],
            "report": ["report", run_dir], "tables": ["tables", run_dir],
            "export": ["export", run_dir, "--snapshots", "4", "5"],
            "analyze": ["analyze", run_dir / "dump.lammpstrj"]}[command]
    res = _invoke(*args, "--out", out)
    outcome = _outcome(res, "--out", "300 bytes", "255")
    if outcome == "clear" and _listing(tmp_path):
        outcome = "debris"
    record("long paths", f"{command} --out <300-byte component>", outcome,
           message=res.output[-300:])
    assert outcome == "clear", res.output


# -- analyze on damaged dumps -------------------------------------------------------------------
def _cut(text: str) -> str:
    return text[:len(text) * 2 // 5]


def _header_only(text: str) -> str:
    return "\n".join(text.splitlines()[:40]) + "\n"


def _text_value(text: str) -> str:
    lines = text.splitlines()
    fields = lines[300].split()
    fields[2] = "abc"
    lines[300] = " ".join(fields)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("damage, word", [
    (_cut, "cut short"), (_header_only, "cut short"), (_text_value, "abc"),
    (lambda t: "", "empty"), (lambda t: "hello\n", "not a LAMMPS dump"),
], ids=["cut mid-frame", "cut in the first frame", "a value overwritten by text", "empty",
        "not a dump"])
def test_analyze_names_a_damaged_dump_and_writes_nothing(run_dir, tmp_path, damage, word,
                                                         request):
    """Before: a dump cut mid-frame was analysed as its whole frames (output from a damaged
    file), one cut in its first frame was an IndexError traceback, and a text value an
    error that did not name the file."""
    dump = tmp_path / "d.lammpstrj"
    dump.write_text(damage((run_dir / "dump.lammpstrj").read_text()))
    res = _invoke("analyze", dump, "--out", tmp_path / "an")
    outcome = _outcome(res, str(dump), word)
    if outcome == "accepted":
        outcome = "silent"
    if outcome == "clear" and (tmp_path / "an").exists():
        outcome = "debris"
    record("read-side commands", f"analyze on a dump: {request.node.callspec.id}", outcome,
           message=res.output[-300:])
    assert outcome == "clear", res.output

