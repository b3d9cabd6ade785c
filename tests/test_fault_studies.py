"""Fault cases of sweeps, Slurm, Dask and ``lmpflow status`` (issue 30 items 3, 4 and 5's
sweep part), each recorded for RELIABILITY.md (``tests/fault_log.py``):

* ``[execution.slurm]`` keys that abbreviate a reserved sbatch option, and paths that sbatch
  would read otherwise in an ``#SBATCH`` line or a task list: refused with one line, exit 2,
  nothing written; the accepted ones read back by sbatch's own rules exactly as meant;
* a Dask address that does not answer and a jobqueue key dask-jobqueue does not take: one
  line and exit 2 before any work, in ``--dry-run`` too;
* ``lmpflow status`` on damaged records: one line naming the file, exit 2 (a damaged entry
  among good ones is shown as ``damaged``, see :mod:`lmpflow.studies.status`);
* SIGTERM and SIGINT to a running ``lmpflow sweep``: its runs stop, no process is left, the
  record and ``lmpflow status`` say what each run is.

The real Slurm cases (sbatch reading the scripts, jobqueue jobs sbatch refuses) are in
``tests/test_cluster.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from fault_log import record

from lmpflow.cli import main
from lmpflow.studies import slurm
from lmpflow.studies import sweep as sw

TINY_SET = sw.load_spec("tiny").set


def _outcome(res, *words: str) -> str:
    """``clear`` (exit 2, one line naming ``words``), ``traceback``, ``accepted`` (exit 0)
    or ``unclear``."""
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        return "traceback"
    if res.exit_code == 0:
        return "accepted"
    lines = res.stderr.strip().splitlines()  # the error; stdout may hold the stage tree
    if (res.exit_code == 2 and len(lines) == 1 and lines[0].startswith("lmpflow: ")
            and all(w in lines[0] for w in words)):
        return "clear"
    return "unclear"


def _spec_file(folder: Path, execution: str = "") -> Path:
    """A one-prepare, one-branch version of the tiny sweep, with ``execution`` tables."""
    path = folder / "s.toml"
    path.write_text(f'name = "ft"\nbase = "default"\nset = {json.dumps(TINY_SET)}\n'
                    '[axes]\n"material.mu" = [0.1]\n'
                    f'"stages.window.strain_rate" = [1e-3]\n{execution}')
    return path


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# -- [execution.slurm] keys: full long names only ----------------------------------------------
@pytest.mark.parametrize("key, value, reaches", [
    ("arr", '"0-99"', "array"), ("dep", '"afterok:1"', "dependency"),
    ("outp", '"/tmp/elsewhere"', "output"), ("job-n", '"other"', "job-name"),
    ("a", '"0-3"', "array"), ("ntask", "8", "ntasks"), ("wra", '"hostname"', "wrap"),
    ("array", '"0-99"', "array"), ("wrap", '"hostname"', "wrap"),
    ("test-only", "true", "test-only"), ("wait", "true", "wait"), ("partitio", '"debug"', ""),
    ("requeue", '"yes"', ""),
])
def test_slurm_keys_that_are_not_full_names_or_are_reserved_are_refused(tmp_path, key, value,
                                                                         reaches):
    """sbatch reads a unique prefix as its option (``--arr`` is ``--array``): before, such
    keys passed lmpflow's reserved list and overrode its own lines."""
    spec = _spec_file(tmp_path, f'[execution.slurm]\n"{key}" = {value}\n')
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm", "--dry-run"])
    outcome = _outcome(res, f"execution.slurm.{key}")
    record("slurm options", f"[execution.slurm] {key} = {value} (sbatch: --{reaches or key})",
           outcome, message=res.output[-300:])
    assert outcome == "clear", res.output
    assert not (tmp_path / "s").exists()


def test_slurm_options_are_read_back_by_sbatch_exactly_as_written(tmp_path):
    """Accepted options, flags (``key = true``) included, each reach sbatch as one option,
    once, and lmpflow's own options are the ones it wrote."""
    spec = _spec_file(tmp_path, '[execution.slurm]\npartition = "debug"\ntime = "00:30:00"\n'
                      '"mem-per-cpu" = "2G"\nrequeue = true\nexclusive = true\n'
                      'nice = 10\n"kill-on-invalid-dep" = "yes"\n')
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm", "--dry-run"])
    record("slurm options", "full names, flags and values", _outcome(res))
    assert res.exit_code == 0, res.output
    for plan_script in res.output.split("#!/bin/bash")[1:]:
        opts = slurm.script_options("#!/bin/bash" + plan_script)
        names = [o.split("=")[0] for o in opts]
        assert sorted(names) == sorted(set(names))  # each option once
        for want in ("--partition=debug", "--time=00:30:00", "--mem-per-cpu=2G", "--requeue",
                     "--exclusive", "--nice=10", "--kill-on-invalid-dep=yes", "--ntasks=1"):
            assert want in opts
        out = next(o for o in opts if o.startswith("--output="))
        assert out.startswith(f"--output={(tmp_path / 's').resolve()}/slurm/")


def test_script_options_reads_as_sbatch_does():
    """The parser of sbatch's ``#SBATCH`` lines (checked against sbatch itself in
    test_cluster.py): ``#`` ends a line, a backslash escapes, quotes group and vanish, the
    first command ends the options."""
    script = ("#!/bin/bash\n#SBATCH --output=/a#b/c.out\n#SBATCH --comment=a\\\\b\"c d\"\n"
              "# a comment\n\n#SBATCH --x='y z' --w\nset -e\n#SBATCH --after=1\n")
    assert slurm.script_options(script) == ["--output=/a", "--comment=a\\bc d", "--x=y z",
                                            "--w"]
    with pytest.raises(ValueError, match="unmatched"):
        slurm.script_options("#SBATCH --output=/it's/x\n")


# -- paths in #SBATCH lines and task lists -----------------------------------------------------
@pytest.mark.parametrize("out, store, words", [
    ("a#b/s", None, ["#"]), ("a\\b/s", None, ["\\"]), ("it's/s", None, ["'"]),
    ('say"hi/s', None, ['"']), ("a b/s", None, ["a b"]), ("a\nb/s", None, []),
    ("50%/s", None, ["%"]), ("ok/s", "st\nore", ["line break"]),
], ids=["hash", "backslash", "quote", "double-quote", "space", "newline", "percent",
        "store-newline"])
def test_paths_sbatch_would_read_otherwise_are_refused(tmp_path, out, store, words):
    """Before, ``#`` and ``\\`` silently sent the logs elsewhere, ``'`` made sbatch fail at
    submission and a --store with a newline split the task list."""
    args = ["sweep", str(_spec_file(tmp_path)), "--out", str(tmp_path / out), "--submit",
            "slurm"]
    if store is not None:
        args += ["--store", str(tmp_path / store)]
    before = _listing(tmp_path)
    for dry in (True, False):
        res = CliRunner().invoke(main, args + ["--dry-run"] if dry else args,
                                 env={"PATH": str(tmp_path / "no-sbatch")})
        outcome = _outcome(res, *words)
        if outcome == "clear" and _listing(tmp_path) != before:
            outcome = "debris"
        record("slurm paths", f"{'--dry-run ' if dry else ''}--out {out!r}"
               + (f" --store {store!r}" if store else ""), outcome, message=res.output[-300:])
        assert outcome == "clear", res.output


def test_a_path_component_longer_than_255_bytes_is_a_clear_error(tmp_path):
    long = "x" * 300
    for extra in (["--submit", "slurm"], ["--submit", "slurm", "--dry-run"], ["--dry-run"]):
        res = CliRunner().invoke(main, ["sweep", str(_spec_file(tmp_path)), "--out",
                                        str(tmp_path / long / "s"), *extra])
        outcome = _outcome(res, "--out", "300 bytes", "255")
        record("long paths", f"sweep {' '.join(extra)} --out <300-byte component>", outcome,
               message=res.output[-300:])
        assert outcome == "clear", res.output
    res = CliRunner().invoke(main, ["sweep", str(_spec_file(tmp_path)), "--out",
                                    str(tmp_path / "s"), "--store", str(tmp_path / long),
                                    "--dry-run"])
    outcome = _outcome(res, "--store", "255")
    record("long paths", "sweep --store <300-byte component>", outcome)
    assert outcome == "clear", res.output
