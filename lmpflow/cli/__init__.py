"""Command line: the ``lmpflow`` command and its subcommands.

One run (:mod:`lmpflow.cli.runs`): ``run`` a scene, ``render`` its LAMMPS deck, ``info`` (its
derived numbers and cost), ``plugin`` (build the contact-law plugin), ``demo``.
What runs wrote (:mod:`lmpflow.cli.results`): ``summary``, ``plot``, ``report`` (the chapter's
figures and Table 12.2), ``analyze`` (a dump made outside lmpflow), ``tables``, ``export``.
Studies (:mod:`lmpflow.cli.studies`): ``sweep``, ``job`` (one store entry), ``status``,
``multirate``. Benchmarks (:mod:`lmpflow.cli.bench`): ``bench stability | accuracy |
convergence | speed``. Docs (:mod:`lmpflow.cli.docs`): ``claims``.

The only package that configures logging and prints; every command ends a bad input through
:func:`lmpflow.cli.common.fail`. Exit codes: 0 ok, 1 run failed, 2 bad input (nothing
written), 3 a run folder busy (or ``multirate --strict`` flagged), 128 + N stopped by signal N.
"""

from __future__ import annotations

import logging

import click

from lmpflow.cli.bench import bench, bench_convergence
from lmpflow.cli.docs import claims_cmd
from lmpflow.cli.results import analyze, export_cmd, plot, report, summary, tables
from lmpflow.cli.runs import demo, info, plugin_cmd, render, run_cmd
from lmpflow.cli.studies import job, multirate_cmd, status, sweep
from lmpflow.version import __version__

__all__ = ["main", "bench_convergence"]


@click.group()
@click.version_option(__version__)
def main() -> None:
    """Run, reproduce and extend slow-compression studies of jammed packings with LAMMPS."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")


for _command in (run_cmd, render, info, plugin_cmd, demo, summary, plot, report, analyze,
                 tables, export_cmd, sweep, job, status, bench, multirate_cmd, claims_cmd):
    main.add_command(_command)

if __name__ == "__main__":
    main()
