"""The commands that read what runs wrote: ``summary``, ``plot``, ``report``, ``analyze`` (a
dump made outside lmpflow), ``tables`` and ``export``."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import click

from lmpflow.cli.common import brief, clear_errors, fail, nonempty, summary_text, warn
from lmpflow.errors import ConfigError
from lmpflow.io.folder import SweepFolder, is_run, runs_under
from lmpflow.io.tables import FORMATS
from lmpflow.model import config

if TYPE_CHECKING:
    from lmpflow.post.transitions import Detector

F = TypeVar("F", bound=Callable[..., object])


@click.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--threshold", type=float, default=1e-5, show_default=True,
              help="ek_ep level defining phi_J")
@click.option("--p-z", type=float, default=None, help="default: the scene's checkpoint pressure")
@click.option("--json", "as_json", is_flag=True,
              help="print the summary as JSON (every field but the per-window fit details)")
def summary(run_dir: Path, threshold: float, p_z: float | None, as_json: bool) -> None:
    """Summary of a run, named by its parameters: phi_J and C_J (error, estimator, flags,
    notes), the state at p_z, every estimator; --json for machines. A sweep branch's
    loading is the run it was prepared from, as in `report`. Everything, with the
    per-window fit details, is in RUN_DIR/summary.json."""
    from lmpflow.io.folder import RunFolder
    from lmpflow.io.output import fresh_json

    if not is_run(run_dir) and SweepFolder(run_dir).is_sweep():
        leaves = run_dir / "runs"  # links into the store
        runs = sorted(p for p in leaves.iterdir() if is_run(p)) if leaves.is_dir() else []
        fail(f"{run_dir} is a sweep folder: summary takes one run, e.g. "
             f"{runs[0] if runs else leaves / 'ID'} (one of its {len(runs)} in {leaves}; "
             f"`lmpflow status {run_dir}` names them by parameters); `lmpflow report "
             f"{run_dir} --out DIR` tabulates them all")

    # the summary.json an earlier call wrote, while its inputs and the code are unchanged
    # (no HDF5 read, no pandas: a fraction of a second); else computed and written
    res = fresh_json(RunFolder(run_dir).summary, {"threshold": threshold, "p_z": p_z})
    with clear_errors():
        if res is None:
            from lmpflow.post.summary import summarize_run

            res = summarize_run(run_dir, threshold=threshold, p_z=p_z)
        click.echo(brief(res) if as_json else summary_text(res, run_dir))
    if res.get("unfinished"):
        warn(f"{run_dir} is an unfinished run, so no phi_J or C_J is given: "
             f"{res['unfinished']}")


@click.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
def plot(run_dir: Path) -> None:
    """Write overview.png of a run."""
    from lmpflow.figures.overview import plot_run

    with clear_errors():
        click.echo(plot_run(run_dir))


def detector_options(f: F) -> F:
    """The options of the transition detector (``--factor``, ``--noise-sigmas``,
    ``--window``)."""
    f = click.option("--factor", type=float, default=10.0, show_default=True,
                     help="event: peak above the baseline by this factor")(f)
    f = click.option("--noise-sigmas", type=float, default=6.0, show_default=True,
                     help="... and by this many noise sigmas")(f)
    return click.option("--window", type=int, default=101, show_default=True,
                        help="baseline running-median width (samples)")(f)


format_option = click.option("--format", "fmt", type=click.Choice(FORMATS), default="csv",
                             show_default=True, help="tables as CSV or Parquet (pandas, polars)")


def detector(factor: float, noise_sigmas: float, window: int) -> Detector:
    """The detector of these options; a bad one ends the command (exit code 2)."""
    from lmpflow.post.transitions import Detector

    try:
        return Detector(factor=factor, noise_sigmas=noise_sigmas, window=window)
    except ValueError as err:
        fail(str(err))


def run_folders(paths: tuple[Path, ...]) -> list[Path]:
    """Run folders among ``paths``: each path itself, or the runs found below it (a sweep)."""
    from lmpflow.studies.sweep import leaf_folders, unfinished_leaves

    found: list[Path] = []
    for p in paths:
        if SweepFolder(p).is_sweep():
            found.extend(leaf_folders(p))
            left = unfinished_leaves(p)
            if left:  # said, not silently left out
                warn(f"{p}: {len(left)} of its runs are unfinished and not read: "
                     f"{', '.join(str(f) for f in left[:4])}" + (", ..." if len(left) > 4 else "")
                     + f" (`lmpflow status {p}` shows each)")
        elif is_run(p):
            found.append(p)
        else:
            found.extend(runs_under(p))
    return found


@click.command()
@click.argument("runs", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True)
@detector_options
@format_option
def report(runs: tuple[Path, ...], out: Path, factor: float, noise_sigmas: float,
           window: int, fmt: str) -> None:
    """Figures 12.1-12.6, Table 12.2 and events.csv from RUN folders (or sweep folders).

    OUT is a folder: a new one, or one whose earlier report files are replaced (its other
    files stay); the report is written whole or not at all. A file at OUT is refused."""
    from lmpflow.figures.chapter import write_report
    from lmpflow.io.output import check_folder
    from lmpflow.io.tables import seed_note
    from lmpflow.post.analysis import analyse_run
    from lmpflow.post.summary import unfinished, withhold

    det = detector(factor, noise_sigmas, window)
    with clear_errors():
        check_folder(out)  # before any run is read
        folders = run_folders(runs)  # a sweep's record read through its model
        if not folders:
            raise ConfigError(f"no lmpflow runs (observables.h5) under "
                              f"{list(map(str, runs))}")
        analyses = [analyse_run(f, det) for f in folders]
        for a in analyses:
            why = unfinished(a.run_dir)
            if why is not None:  # its rows say so; its phi_J is not a result
                withhold(a.summary, why)
                warn(f"{a.run_dir} is an unfinished run: in the report without its phi_J "
                     f"and C_J: {why}")
        for path in write_report(analyses, out, fmt):
            click.echo(path)
    click.echo("seeds: " + seed_note((json.dumps(a.params, sort_keys=True),  # its point
                                      a.scene.particles.seed) for a in analyses))


@click.command()
@click.argument("dump", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--log", "log", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="LAMMPS log: its thermo columns are joined on Step")
@click.option("--out", type=click.Path(path_type=Path), required=True)
@click.option("--kn", type=float, default=1e5, show_default=True, help="normal stiffness")
@click.option("--density", type=float, default=2000.0, show_default=True)
@click.option("--mu", type=float, default=0.1, show_default=True,
              help="friction (sets the rattler rule: 4 contacts if 0, else 2)")
@click.option("--dt", type=float, default=None, help="time step (for time and decay rates)")
@detector_options
@format_option
def analyze(dump: Path, log: Path | None, out: Path, kn: float, density: float, mu: float,
            dt: float | None, factor: float, noise_sigmas: float, window: int,
            fmt: str) -> None:
    """Analyse a LAMMPS custom dump (id radius x y z [vx vy vz]) made outside lmpflow.

    A dump cut short or otherwise damaged is refused (naming the frame); OUT is a folder,
    written as by `lmpflow tables`."""
    from lmpflow.io.dumps import analyze_dump, read_log
    from lmpflow.io.output import check_folder, staged_folder
    from lmpflow.io.tables import write_table
    from lmpflow.post.transitions import detect

    det = detector(factor, noise_sigmas, window)
    for key, value in (("kn", kn), ("density", density), ("dt", dt if dt else 1.0)):
        if not value > 0:
            fail(f"--{key} = {value!r}: must be > 0")
    with clear_errors():  # before the dump is read
        check_folder(out)
    logging.getLogger("MDAnalysis").setLevel(logging.ERROR)  # notes on its optional parts
    try:
        df = analyze_dump(dump, kn=kn, density=density, min_contacts=config.rattler_rule(mu),
                          dt=dt)
        if log is not None:
            df = df.merge(read_log(log), how="left", left_on="step", right_on="Step")
    except ValueError as err:
        fail(str(err))
    t = df["time"].to_numpy() if dt else df["step"].to_numpy(dtype=float)
    tr = detect(df["ek_ep"].to_numpy(), t, df["p"].to_numpy(), det, step=df["step"].to_numpy())
    with clear_errors(), staged_folder(out) as tmp:  # OUT: as for `lmpflow tables`
        series = write_table(df.assign(baseline=tr.baseline), tmp / "series", fmt).name
        events = write_table(tr.events, tmp / "events", fmt).name
    click.echo(f"{len(df)} frames, {tr.n_events} events: {out / series}, {out / events}")


@click.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True, callback=nonempty,
              help="folder of the tables")
@detector_options
@format_option
def tables(run_dir: Path, out: Path, factor: float, noise_sigmas: float, window: int,
           fmt: str) -> None:
    """A run's tables for pandas: series (every sample, every branch), network (coordination
    and contacts per snapshot) and events (the window's, with contacts gained and lost).

    OUT is a folder: a new one, or one whose earlier tables are replaced (its other files
    stay); the tables are written all or none. A file at OUT is refused."""
    from lmpflow.io.output import check_folder, staged_folder
    from lmpflow.io.store import read_series
    from lmpflow.io.tables import write_table
    from lmpflow.post.analysis import analyse_run

    det = detector(factor, noise_sigmas, window)
    with clear_errors():
        check_folder(out)  # before the run is read
        a = analyse_run(run_dir, det)
        frames = (("series", read_series(run_dir)), ("network", a.network),
                  ("events", a.events))
        with staged_folder(out) as tmp:
            written = [(write_table(df, tmp / name, fmt).name, len(df)) for name, df in frames]
    for name, rows in written:
        click.echo(f"{out / name}: {rows} rows")


@click.command("export")
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True, callback=nonempty,
              help="the LAMMPS dump to write (OVITO, ParaView)")
@click.option("--snapshots", type=int, nargs=2, default=None, metavar="A B",
              help="contact snapshots (0-based) to compare; default: the two around the "
                   "window's largest event (Figure 12.2(d))")
def export_cmd(run_dir: Path, out: Path, snapshots: tuple[int, int] | None) -> None:
    """Write the contacts gained and lost between two snapshots as a LAMMPS dump (columns id
    type x y z radius gained lost) that OVITO and ParaView open. A file at OUT is replaced
    atomically; a folder there is refused."""
    import numpy as np

    from lmpflow.io.export import export_changes
    from lmpflow.io.output import check_file
    from lmpflow.post.analysis import analyse_run
    from lmpflow.post.transitions import largest

    with clear_errors():
        check_file(out)  # before the run is read
        if snapshots is None:
            ev = largest(analyse_run(run_dir).events)
            if ev is None or not np.isfinite(ev.get("snap_a", np.nan)):
                raise ConfigError(f"{run_dir}: no counted event (after the initial "
                                  "transient) between two contact snapshots; give "
                                  "--snapshots A B")
            snapshots = (int(ev["snap_a"]), int(ev["snap_b"]))
        path = export_changes(run_dir, *snapshots, out)
    click.echo(f"{path}: snapshots {snapshots[0]} -> {snapshots[1]}")
