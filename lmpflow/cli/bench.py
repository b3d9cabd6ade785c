"""``lmpflow bench``: the benchmarks of BENCHMARKS.md (stability map, run time against error,
the rate ladder, speed), each section run by :mod:`lmpflow.bench.sections`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import click

from lmpflow.bench import sections
from lmpflow.cli.common import fail
from lmpflow.io.tables import emit


@click.group()
def bench() -> None:
    """Benchmarks for BENCHMARKS.md: stability map, run time against error, the rate ladder,
    speed."""


def say(message: str) -> None:
    """A bench's progress line, on stderr."""
    click.echo(message, err=True)


def section(make: Callable[[], str], append: Path | None) -> None:
    """A bench section made by ``make``: printed, or appended to ``append``
    (:func:`lmpflow.io.tables.emit`, the one writer of BENCHMARKS.md's sections), saying so;
    missing records end the command (exit code 1)."""
    try:
        text = make()
    except sections.NoRecords as err:
        fail(str(err), 1)
    emit(text, append)
    if append is not None:
        click.echo(f"appended to {append}")


bench_out = click.option("--out", type=click.Path(path_type=Path), default=Path("runs/bench"),
                         show_default=True, help="folder for the runs (reused next time)")
append_option = click.option("--append", type=click.Path(path_type=Path), default=None,
                             help="append the Markdown section to this file (default: print "
                                  "it)")


@bench.command("stability")
@bench_out
@append_option
def bench_stability(out: Path, append: Path | None) -> None:
    """Stress tests: dt/t_c, k_t/k_n, damping, strain rate (see lmpflow/bench/stability.py)."""
    section(lambda: sections.stability_section(out, say), append)


@bench.command("accuracy")
@bench_out
@append_option
@click.option("--csv-dir", type=click.Path(path_type=Path),
              default=Path("benchmarks/convergence"), show_default=True,
              help="the rate ladder's records (lmpflow bench convergence)")
@click.option("--figure", type=click.Path(path_type=Path),
              default=Path("benchmarks/accuracy_pareto.png"), show_default=True)
@click.option("--write-presets", is_flag=True,
              help="rewrite inputs/presets/*.toml with the protocols picked from the front")
def bench_accuracy(out: Path, append: Path | None, csv_dir: Path, figure: Path,
                   write_presets: bool) -> None:
    """Run time against error of protocols, against the chapter-protocol estimates; the
    presets picked from that front (see lmpflow/bench/accuracy.py)."""
    section(lambda: sections.accuracy_section(out, csv_dir, figure, write_presets), append)


@bench.command("convergence")
@click.option("--out", type=click.Path(path_type=Path), default=Path("runs/convergence"),
              show_default=True, help="folder of the ladder (its store: OUT/../store)")
@append_option
@click.option("--phase", "phases", multiple=True,
              type=click.Choice(["fast", "mid", "slow", "finite", "front", "front4096", "unload"]),
              help="run these phases (in order; repeatable; 'unload' unloads the rungs of the "
                   "phases named with it, or of all); default: analyse only")
@click.option("--workers", type=int, default=None, help="parallel runs (default: cores)")
@click.option("--csv-dir", type=click.Path(path_type=Path),
              default=Path("benchmarks/convergence"), show_default=True)
@click.option("--from-csv", is_flag=True,
              help="rebuild tables and figure from CSV-DIR/ladder.csv (no run folders needed)")
@click.option("--rerun", is_flag=True,
              help="run the phases' rungs that CSV-DIR/ladder.csv already holds too")
@click.option("--mu", "mus", type=float, multiple=True, help="only the rungs of this mu "
              "(repeatable)")
@click.option("--seed", "seeds", type=int, multiple=True, help="only the rungs of this seed "
              "(repeatable)")
def bench_convergence(out: Path, append: Path | None, phases: tuple[str, ...],
                      workers: int | None, csv_dir: Path, from_csv: bool, rerun: bool,
                      mus: tuple[float, ...], seeds: tuple[int, ...]) -> None:
    """The rate ladder through jamming and the chapter-protocol estimates
    (lmpflow/bench/convergence.py)."""
    section(lambda: sections.convergence_section(out, phases, workers, csv_dir, from_csv,
                                                 rerun, mus, seeds, say), append)


@bench.command("speed")
@bench_out
@append_option
@click.option("--n", "sizes", default="1000,4096", show_default=True)
@click.option("--steps", type=int, default=4000, show_default=True)
@click.option("--rounds", type=int, default=3, show_default=True)
def bench_speed(out: Path, append: Path | None, sizes: str, steps: int, rounds: int) -> None:
    """Steps/s on jammed packings: lmpflow, LAMMPS settings, LIGGGHTS (lmpflow/bench/speed.py)."""
    section(lambda: sections.speed_section(out, [int(x) for x in sizes.split(",")], steps,
                                           rounds, say), append)
