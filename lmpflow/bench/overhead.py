"""Whole process against whole process: two commands side by side, a distribution-free
confidence interval of a median, and instruction counts (cachegrind).

On a shared, noisy 2-core machine the wall time of one process varies by several per cent
from run to run, in either direction, so a ratio of two walls needs many pairs:

* :func:`side_by_side` starts the two commands of a pair at the same time, one on each core,
  and swaps the cores every round: both see the machine's speed of that moment, which the
  ratio of their walls cancels;
* :func:`median_ci` gives the median of the rounds' ratios with an interval that assumes no
  distribution (the order statistics the binomial law brackets the median with);
* :func:`instructions` counts the instructions a whole process executes under valgrind's
  cachegrind, which does not depend on the machine's speed (the same count twice for the same
  binary, input and environment): what a command *does* more than another, though not what
  it costs in seconds (cache misses and the instructions' latency are not counted).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Command:
    """A command line and the folder it runs in."""

    argv: Sequence[str]
    cwd: Path


def median_ci(values: Iterable[float], level: float = 0.95) -> tuple[float, float, float]:
    """The median of ``values`` and a distribution-free confidence interval of it.

    The interval is :math:`[x_{(k)}, x_{(n+1-k)}]` of the sorted values, with the largest
    :math:`k` for which :math:`2\\,P(B \\le k-1) \\le 1 - \\text{level}`,
    :math:`B \\sim \\text{Binomial}(n, 1/2)` (``scipy.stats.quantile_test``): it holds the
    true median with at least that probability whatever the values' distribution, for
    independent rounds. Too few values for the level (n < 6 at 95 %) give the whole range
    and say so by its width.
    """
    from scipy.stats import quantile_test

    x = np.asarray(list(values), dtype=float)
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError(f"median_ci: need finite values, got {x.tolist()}")
    med = float(np.median(x))
    if x.size == 1:
        return med, med, med
    ci = quantile_test(x, q=med, p=0.5).confidence_interval(confidence_level=level)
    lo = float(ci.low) if np.isfinite(ci.low) else float(x.min())
    hi = float(ci.high) if np.isfinite(ci.high) else float(x.max())
    return med, lo, hi


def _on_cpu(cpu: int | None) -> Callable[[], None] | None:
    if cpu is None:
        return None
    return lambda: os.sched_setaffinity(0, {cpu})


def side_by_side(a: Callable[[int], Command], b: Callable[[int], Command], rounds: int,
                 env: dict[str, str] | None = None, start: int = 0) -> list[tuple[float, float]]:
    """Wall seconds of ``a(k)`` and ``b(k)`` for rounds k = start..start+rounds-1, the two
    started at the same time, ``a`` on processor k % 2 and ``b`` on the other (with fewer than
    two processors: one after the other). Each wall runs from its start to the moment its
    process ends (a thread waits for each; both are started before any such thread, as a
    ``preexec_fn`` wants). A command that fails raises ``CalledProcessError`` with its output.
    """
    cpus = sorted(os.sched_getaffinity(0))
    together = len(cpus) >= 2
    walls: list[tuple[float, float]] = []
    for k in range(start, start + rounds):
        cmds = (a(k), b(k))
        pins = (cpus[k % 2], cpus[1 - k % 2]) if together else (None, None)
        took = [0.0, 0.0]
        with tempfile.TemporaryFile() as out_a, tempfile.TemporaryFile() as out_b:
            outs = (out_a, out_b)
            procs, t0 = [], []

            def start_one(i: int) -> None:
                t0.append(time.perf_counter())
                procs.append(subprocess.Popen(
                    list(cmds[i].argv), cwd=cmds[i].cwd, stdout=outs[i],
                    stderr=subprocess.STDOUT, env=env, preexec_fn=_on_cpu(pins[i])))

            def wait(i: int) -> None:
                procs[i].wait()
                took[i] = time.perf_counter() - t0[i]

            if together:
                try:
                    start_one(0)
                    start_one(1)
                except BaseException:  # the second could not start: the first does not run on
                    for p in procs:
                        p.kill()
                        p.wait()
                    raise
                threads = [threading.Thread(target=wait, args=(i,)) for i in (0, 1)]
                for t in threads:
                    t.start()
                for t in threads:
                    t.join()
            else:
                for i in (0, 1):
                    start_one(i)
                    wait(i)
            for i, (cmd, p) in enumerate(zip(cmds, procs)):
                if p.returncode != 0:
                    outs[i].seek(0)
                    raise subprocess.CalledProcessError(p.returncode, list(cmd.argv),
                                                        outs[i].read().decode(errors="replace"))
        walls.append((took[0], took[1]))
    return walls


def parse_cachegrind(text: str, keep: Callable[[str], bool]) -> dict[str, int]:
    """Instructions in a cachegrind output file (``--cache-sim=no``: one event, Ir): the
    ``total`` of its summary line and the ``kept`` part, the functions for which
    ``keep(name)`` holds (each cost line ``LINE COUNT`` counts for the ``fn=`` above it)."""
    total = kept = 0
    counted = False
    summary = None
    for line in text.splitlines():
        if line.startswith("fn="):
            counted = keep(line[3:])
        elif line[:1].isdigit():
            count = int(line.split()[1])
            total += count
            if counted:
                kept += count
        elif line.startswith("summary:"):
            summary = int(line.split()[1])
    if summary is None:
        raise ValueError("not a cachegrind output: no summary line")
    if summary != total:
        raise ValueError(f"cachegrind output: the functions' counts sum to {total}, the "
                         f"summary says {summary}")
    return {"total": total, "kept": kept}


def defined_functions(libraries: Iterable[Path]) -> frozenset[str]:
    """The demangled names of the functions the shared ``libraries`` define (``nm -C``, their
    symbol tables and, for a stripped library, their dynamic symbols), the names cachegrind
    reports them by."""
    names: set[str] = set()
    for lib in libraries:
        for table in ([], ["-D"]):
            out = subprocess.run(["nm", "-C", "--defined-only", *table, str(lib)],
                                 capture_output=True, text=True).stdout  # none: empty
            for line in out.splitlines():
                parts = line.split(" ", 2)
                if len(parts) == 3 and parts[1] in "tTwWiu":
                    names.add(parts[2])
    return frozenset(names)


def instructions(cmds: dict[str, Command], keep: Callable[[str], bool],
                 env: dict[str, str] | None = None) -> dict[str, dict[str, int]]:
    """:func:`parse_cachegrind` of each of ``cmds``, run whole under valgrind's cachegrind
    (about 20 times slower than natively), all at once: a count does not depend on what else
    the machine runs. A command that fails raises ``CalledProcessError`` with the end of its
    output (valgrind's included), also in the note its traceback prints."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise FileNotFoundError("valgrind is not installed (Debian: apt-get install valgrind)")
    with tempfile.TemporaryDirectory() as tmp:
        out = {k: Path(tmp) / f"{k}.out" for k in cmds}
        log = {k: Path(tmp) / f"{k}.log" for k in cmds}
        procs = {}
        for k, cmd in cmds.items():
            with open(log[k], "w") as f:
                procs[k] = subprocess.Popen(
                    [valgrind, "--tool=cachegrind", "--cache-sim=no",
                     f"--cachegrind-out-file={out[k]}", *cmd.argv], cwd=cmd.cwd, env=env,
                    stdout=f, stderr=subprocess.STDOUT)
        codes = {k: p.wait() for k, p in procs.items()}
        for k, code in codes.items():
            if code != 0:
                tail = log[k].read_text()[-4000:]
                err = subprocess.CalledProcessError(code, list(cmds[k].argv), tail)
                err.add_note(f"the end of {k}'s output under valgrind:\n{tail}")  # printed
                raise err
        return {k: parse_cachegrind(out[k].read_text(), keep) for k in cmds}
