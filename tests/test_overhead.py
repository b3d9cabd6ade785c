"""Whole-process comparisons (lmpflow.bench.overhead): the median's interval, the pairs run side
by side on swapped cores, and cachegrind's instruction counts."""

from __future__ import annotations

import json
import math
import os
import random
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

from lmpflow.bench import overhead
from lmpflow.bench.overhead import Command


def _order_statistic_ci(x: list[float], level: float) -> tuple[float, float]:
    """By hand: the largest k with 2 P(B <= k-1) <= 1 - level, B ~ Binomial(n, 1/2), gives
    [x_(k), x_(n+1-k)] (1-based order statistics)."""
    n, s = len(x), sorted(x)

    def cdf(m: int) -> float:
        return sum(math.comb(n, i) for i in range(m + 1)) / 2 ** n

    k = max(k for k in range(1, n // 2 + 1) if 2 * cdf(k - 1) <= 1 - level)
    return s[k - 1], s[n - k]


@pytest.mark.parametrize("n", [6, 10, 20, 31])
def test_the_median_interval_is_the_binomial_order_statistics(n):
    rng = random.Random(n)
    x = [rng.lognormvariate(0, 0.05) for _ in range(n)]
    med, lo, hi = overhead.median_ci(x)
    assert med == pytest.approx(sorted(x)[n // 2] if n % 2 else
                                0.5 * (sorted(x)[n // 2 - 1] + sorted(x)[n // 2]))
    assert (lo, hi) == pytest.approx(_order_statistic_ci(x, 0.95))
    assert lo <= med <= hi


def test_the_median_interval_covers_the_median_as_often_as_it_says():
    """Coverage over 2000 samples of 10 from a skewed law (true median 1): at least 95 %,
    as the binomial bound promises (97.9 % for n = 10)."""
    rng = random.Random(3)
    hits = 0
    for _ in range(2000):
        _, lo, hi = overhead.median_ci(rng.lognormvariate(0, 0.3) for _ in range(10))
        hits += lo <= 1.0 <= hi
    assert 0.95 <= hits / 2000 <= 0.995


def test_the_median_interval_refuses_what_is_not_a_number():
    with pytest.raises(ValueError, match="finite"):
        overhead.median_ci([1.0, float("nan")])
    with pytest.raises(ValueError, match="finite"):
        overhead.median_ci([])
    assert overhead.median_ci([2.0]) == (2.0, 2.0, 2.0)


def _stamp(tmp_path, tag: str, sleep: float = 0.3) -> Command:
    code = ("import json, os, sys, time; t0 = time.time(); time.sleep(%r); "
            "json.dump({'cpus': sorted(os.sched_getaffinity(0)), 'start': t0, "
            "'end': time.time()}, open(sys.argv[1], 'w'))" % sleep)
    return Command([sys.executable, "-c", code, f"{tag}.json"], tmp_path)


PAIR = """import json, os, sys, time
from pathlib import Path
me, other, hold = Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])
start = time.monotonic()
me.with_suffix(".start").write_text(str(os.getpid()))


def until(ready):  # a partner that never comes: False after 20 s
    for _ in range(2000):
        if ready():
            return True
        time.sleep(0.01)
    return False


def reaped():
    try:
        os.kill(int(other.with_suffix(".start").read_text()), 0)  # a zombie answers
    except ProcessLookupError:
        return True
    return False


met = until(other.with_suffix(".start").exists)  # the other is running now
saw_reaped = hold > 0 and until(lambda: other.exists()) and until(reaped)
time.sleep(hold)
json.dump({"cpus": sorted(os.sched_getaffinity(0)), "start": start, "met": met,
           "saw_reaped": saw_reaped, "end": time.monotonic()}, open(me, "w"))
"""
"""A process of a pair: it waits until its partner runs; with ``hold`` > 0 it then waits
until the partner has ended and been reaped (its pid is gone, not a zombie), then ``hold``
seconds more."""


def _partner(tmp_path, me: str, other: str, hold: float) -> Command:
    script = tmp_path / "pair.py"
    script.write_text(PAIR)
    return Command([sys.executable, str(script), f"{me}.json", f"{other}.json", str(hold)],
                   tmp_path)


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two processors")
def test_pairs_run_at_the_same_time_on_cores_swapped_every_round(tmp_path):
    """Each of a pair sees the other running (so they ran at the same time), on the processors
    swapped every round; the first is reaped while the second still runs (the second sees its
    pid go), and each wall covers its own process's life and no more: the second outlives the
    first's reaping by a second, so its wall is the longer. No wall-clock window: each check
    is an ordering of events, the last one with a second of the second process's own sleep as
    its margin."""
    walls = overhead.side_by_side(lambda k: _partner(tmp_path, f"a{k}", f"b{k}", 0.0),
                                  lambda k: _partner(tmp_path, f"b{k}", f"a{k}", 1.0),
                                  rounds=3)
    cpus = sorted(os.sched_getaffinity(0))[:2]
    for k, (wa, wb) in enumerate(walls):
        a, b = (json.loads((tmp_path / f"{t}{k}.json").read_text()) for t in "ab")
        assert a["cpus"] == [cpus[k % 2]] and b["cpus"] == [cpus[1 - k % 2]]
        assert a["met"] and b["met"]  # at the same time
        assert b["saw_reaped"]  # the shorter one is reaped while the other runs
        assert wa >= a["end"] - a["start"] and wb >= b["end"] - b["start"] >= 1.0
        assert wa < wb  # each wall is its own process's, not the pair's


def test_a_failing_command_of_a_pair_raises_with_its_output(tmp_path):
    bad = Command([sys.executable, "-c", "import sys; print('boom'); sys.exit(3)"], tmp_path)
    with pytest.raises(subprocess.CalledProcessError, match="exit status 3") as err:
        overhead.side_by_side(lambda k: _stamp(tmp_path, f"a{k}", 0.0), lambda k: bad, 1)
    assert "boom" in err.value.output
    missing = Command([str(tmp_path / "no-such-program")], tmp_path)
    with pytest.raises(FileNotFoundError):
        overhead.side_by_side(lambda k: missing, lambda k: _stamp(tmp_path, f"b{k}", 0.0), 1)
    with pytest.raises(FileNotFoundError):  # the first, started, is ended, not left running
        overhead.side_by_side(lambda k: _stamp(tmp_path, "left", 2.0), lambda k: missing, 1)
    time.sleep(2.5)
    assert not (tmp_path / "left.json").exists()


SAMPLE = """desc: I1 cache: 32768 B, 64 B, 8-way associative
cmd: prog
events: Ir
fl=a.c
fn=main
1 10
2 5
fn=LAMMPS_NS::Verlet::run(int)
7 100
fi=b.h
9 1
fe=a.c
fl=???
fn=PyObject_Call
0 20
summary: 136
"""


def test_cachegrind_counts_are_summed_per_function():
    got = overhead.parse_cachegrind(SAMPLE, lambda fn: fn.startswith("LAMMPS_NS::"))
    assert got == {"total": 136, "kept": 101}
    with pytest.raises(ValueError, match="sum to 136, the summary says 137"):
        overhead.parse_cachegrind(SAMPLE.replace("summary: 136", "summary: 137"), bool)
    with pytest.raises(ValueError, match="no summary"):
        overhead.parse_cachegrind("events: Ir\nfn=f\n1 2\n", bool)


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_instruction_counts_repeat_exactly_and_follow_the_work(tmp_path):
    """The same command twice: the same count; ten times the loop: about ten times the
    interpreter's instructions; the interpreter's functions (``nm`` of its binary) are the
    most of them."""
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    python = os.path.realpath(sys.executable)
    lib = (Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
           if sysconfig.get_config_var("Py_ENABLE_SHARED") else Path(python))
    names = overhead.defined_functions([lib])  # where the interpreter's code is
    assert "_PyEval_EvalFrameDefault" in names

    def count(n: int) -> dict[str, int]:
        loop = Command([python, "-S", "-c", f"s = 0\nfor i in range({n}): s += i"], tmp_path)
        return overhead.instructions({"loop": loop}, lambda fn: fn in names, env=env)["loop"]

    one, again, ten = count(20_000), count(20_000), count(200_000)
    bad = Command([python, "-S", "-c", "import sys; print('why: 42'); sys.exit(4)"], tmp_path)
    with pytest.raises(subprocess.CalledProcessError, match="exit status 4") as err:
        overhead.instructions({"ok": bad, "bad": bad}, bool, env)
    assert "why: 42" in err.value.output and "why: 42" in err.value.__notes__[0]
    assert one == again
    assert 8 < (ten["total"] - one["total"]) / (one["total"] - count(0)["total"]) < 12
    assert ten["kept"] - one["kept"] > 0.9 * (ten["total"] - one["total"])
