"""The commands of studies: ``sweep`` (a parameter study, local, Dask or Slurm), ``job`` (one
store entry, what a Slurm task runs), ``status`` and ``multirate`` (the event-located
multi-rate window)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from lmpflow.cli.common import clear_errors, fail, nonempty
from lmpflow.io.folder import RunFolder


@click.command()
@click.argument("spec", metavar="SWEEP")
@click.option("--out", type=click.Path(path_type=Path), callback=nonempty,
              help="sweep folder (default runs/NAME)")
@click.option("--store", type=click.Path(path_type=Path), default=None,
              help="folder of the shared prepare stages (default: store/ beside --out)")
@click.option("--dry-run", is_flag=True, help="show the stage tree, cache state and cost only")
@click.option("--workers", type=int, default=None, help="override execution.workers")
@click.option("--scheduler", type=click.Choice(["local", "dask"]), default=None)
@click.option("--address", default=None, help="Dask scheduler address (implies --scheduler dask)")
@click.option("--submit", type=click.Choice(["slurm"]), default=None,
              help="submit as Slurm job arrays (sbatch) and return; with --dry-run: print "
                   "the batch scripts")
def sweep(spec: str, out: Path | None, store: Path | None, dry_run: bool, workers: int | None,
          scheduler: str | None, address: str | None, submit: str | None) -> None:
    """Run a parameter study (a sweep TOML file, or a shipped name: friction, strain_rate, ...).

    With --submit slurm the study goes to Slurm as two job arrays (prepares, then branches)
    and the command returns; `lmpflow status DIR` follows it, and submitting again resumes
    cancelled or killed jobs and skips finished ones."""
    from lmpflow.studies import slurm
    from lmpflow.studies import sweep as sw

    with clear_errors():
        declared = sw.load_spec(spec).with_execution(
            workers=workers, scheduler="dask" if address else scheduler, address=address)
        plan = sw.expand(declared, out or Path("runs") / declared.name, store)
    click.echo(sw.tree(plan))
    if submit == "slurm":
        with clear_errors():
            if dry_run:
                click.echo(slurm.dry_run(plan))
                return
            try:
                ids = slurm.submit(plan)
            except slurm.SubmitError as err:
                fail(str(err), 1)
        click.echo("submitted: " + (", ".join(f"{k} array {v}" for k, v in ids.items())
                                    or "nothing (every job is done)") +
                   f"; follow with: lmpflow status {plan.out}")
        return
    if dry_run:
        return
    from lmpflow.studies.stopping import Interrupted

    try:
        sw.run_sweep(plan)
    except Interrupted as err:  # its runs stopped and recorded; one line already logged
        import shlex

        again = ["lmpflow", "sweep", spec, "--out", str(plan.out)]
        for flag, value in (("--store", store), ("--workers", workers),
                            ("--scheduler", scheduler), ("--address", address)):
            again += [flag, str(value)] if value is not None else []
        fail("resume with: " + shlex.join(again), 128 + err.signum)
    failed = [j for j in plan.jobs.values() if j.status in ("failed", "skipped")]
    for j in failed:
        click.echo(f"lmpflow: {j.kind} {j.id} {j.status}: {j.reason}", err=True)
    click.echo(f"sweep finished: {plan.out} ({len(plan.jobs) - len(failed)} of "
               f"{len(plan.jobs)} jobs ok)")
    if failed:
        sys.exit(1)


@click.command()
@click.argument("folder", type=click.Path(path_type=Path))
@click.option("--ranks", type=click.IntRange(min=1, max=100000), default=1, show_default=True,
              help="MPI ranks of the run (mpiexec -n)")
@click.option("--watchdog", type=click.FloatRange(min=0, max=1e9), default=None,
              metavar="SECONDS", help="as for lmpflow run")
def job(folder: Path, ranks: int, watchdog: float | None) -> None:
    """Run, resume or reuse one store entry of a sweep (STORE/ID, scene in STORE/ID.json): what
    each task of a `--submit slurm` array runs. Exit code: the run's."""
    from lmpflow.studies import sweep as sw

    if not RunFolder(folder).job_scene.exists():
        fail(f"job {folder}: no scene file {folder.name}.json beside it (lay out the sweep "
             "first: lmpflow sweep SPEC --submit slurm)")
    rc, err = sw.execute_job(str(folder.resolve()), ranks, watchdog)
    if err:
        click.echo(err, err=True)
    click.echo(f"job {folder}: {'done' if rc == 0 else f'failed (exit code {rc})'}")
    sys.exit(rc)


@click.command()
@click.argument("folder", type=click.Path(path_type=Path))
def status(folder: Path) -> None:
    """Done / running / failed / pending per job of a sweep, with progress, ETA and reasons
    (from the sweep's own records: works while it runs elsewhere); for a run folder, the
    stage it is in or stopped in, and how to resume it."""
    from lmpflow.studies import status as st

    with clear_errors():
        if st.is_run_folder(folder):
            click.echo(st.run_report(folder))
        else:
            click.echo(st.multirate_report(folder) or st.report(folder))


@click.command("multirate")
@click.argument("spec", metavar="FILE")
@click.option("--out", type=click.Path(path_type=Path), callback=nonempty,
              help="study folder (default runs/multirate/NAME)")
@click.option("--dry-run", is_flag=True, help="print the plan and its cost against the full "
              "window at the target rate; run nothing")
@click.option("--strict", is_flag=True, help="exit 3 when the study's own check flags the "
              "window (an event not found again, a transient not settled)")
@click.option("--progress/--no-progress", default=False, show_default=True)
@click.option("--point", default=None, metavar="LABEL", help="a file with [axes]: run this "
              "point only (e.g. one Slurm array task per point)")
@click.option("--list-points", is_flag=True, help="a file with [axes]: print its points' "
              "labels, one per line, and run nothing")
def multirate_cmd(spec: str, out: Path | None, dry_run: bool, strict: bool,
                  progress: bool, point: str | None, list_points: bool) -> None:
    """The event-located multi-rate window (a multirate TOML file, or a shipped name):
    a fast pass with checkpoints, its events rerun at the target rate from a checkpoint
    before each, spliced into one series whose every sample says whether it was simulated
    at the target rate (lmpflow/studies/multirate.py). Rerunning resumes and reuses. A file
    with [axes] is one window per point (lmpflow/studies/multirate_points.py), drawn as the
    chapter's parameter figure in DIR/points.png."""
    from lmpflow.io.runstate import BUSY_EXIT, BusyError
    from lmpflow.simulate.runner import RunError, RunInterrupted
    from lmpflow.studies import multirate as mr

    with clear_errors():
        declared = mr.load_spec(spec)
        folder = out or Path("runs") / "multirate" / declared.name
        if folder.exists() and not folder.is_dir():
            fail(f"multirate --out {folder}: a file, not a folder; allowed: a folder (new, or "
                 "one this study wrote)", 2)
        if declared.axes:
            if list_points:
                from lmpflow.studies import multirate_points as mp

                click.echo("\n".join(p.label for p in mp.points(declared, folder)))
                return
            _multirate_points(declared, spec, folder, dry_run, strict, progress, point)
            return
        if point is not None or list_points:
            fail(f"multirate --{'point' if point is not None else 'list-points'}: {spec} has "
                 "no [axes] (a single window)", 2)
        if dry_run:
            click.echo(mr.dry_run(declared, folder))
            return
        try:
            res = mr.run_study(declared, folder, progress=progress,
                               say=lambda m: click.echo(m, err=True))
        except RunInterrupted as err:  # a signal: the run it stopped resumes on a rerun
            fail(f"{err}\n  the study resumes with: lmpflow multirate {spec} --out {folder}",
                 err.exit_code)
        except RunError as err:
            fail(str(err), 1)
        except BusyError as err:  # another process runs it: nothing done here
            fail(str(err), BUSY_EXIT)
    cost = res.record["cost"]
    click.echo(f"multirate finished: {folder} ({len(res.record['events'])} event(s); "
               f"{cost['multirate_steps']:.3g} steps against {cost['full_window_steps']:.3g} "
               f"for the full window, {cost['speedup']:.2f}x); spliced.csv, events.csv, "
               "window.png")
    for f in res.flags:
        click.echo(f"lmpflow: flagged: {f.message}", err=True)
    if res.flags:
        click.echo(f"lmpflow: the window is flagged ({len(res.flags)} check(s) failed; "
                   f"see {folder / mr.RECORD})", err=True)
        if strict:
            sys.exit(3)


def _multirate_points(declared: Any, spec: str, folder: Path, dry_run: bool, strict: bool,
                      progress: bool, point: str | None) -> None:
    """``lmpflow multirate`` on a file with [axes]: every point (or ``--point``), then the
    figure of those finished; exit 1 when a point failed, 3 with ``--strict`` when one is
    flagged."""
    from lmpflow.io.runstate import BUSY_EXIT
    from lmpflow.simulate.runner import RunInterrupted
    from lmpflow.studies import multirate as mr
    from lmpflow.studies import multirate_points as mp

    pts = mp.select(mp.points(declared, folder), point)
    if dry_run:
        for pt in pts:
            click.echo(f"point {pt.label} -> {pt.folder(folder)}")
            if declared.reuse_prepared:
                prep = mp.prepare_of(declared, pt.values)
                state = "finished" if prep.restart(folder).exists() else "to run first"
                click.echo(f"  shared preparation {prep.label} -> {prep.folder(folder)} "
                           f"({state}; its checkpoint {mp.WINDOW_START} starts the window)")
            click.echo(mr.dry_run(pt.spec, pt.folder(folder)))
        return
    try:
        outcomes = mp.run(declared, folder, point, progress=progress,
                          say=lambda m: click.echo(m, err=True))
    except RunInterrupted as err:
        fail(f"{err}\n  the points resume with: lmpflow multirate {spec} --out {folder}",
             err.exit_code)
    flagged = []
    for o in outcomes:
        if o.outcome is None:
            click.echo(f"point {o.point.label}: {'busy' if o.busy else 'failed'}: {o.error}")
            continue
        cost = o.outcome.record["cost"]
        click.echo(f"point {o.point.label}: {len(o.outcome.record['events'])} event(s), "
                   f"{cost['multirate_steps']:.3g} steps ({cost['speedup']:.2f}x)"
                   + (" flagged" if o.outcome.flags else ""))
        if o.outcome.flags:
            flagged.append(o.point.label)
    if any(o.outcome for o in outcomes):
        try:
            click.echo(f"figure: {mp.figure(declared, folder)}")
        except Exception as err:  # a figure never fails the points (ConfigError: refused)
            click.echo(f"lmpflow: no figure: {err}", err=True)
    if any(o.outcome is None and not o.busy for o in outcomes):
        sys.exit(1)
    if any(o.busy for o in outcomes):
        sys.exit(BUSY_EXIT)
    if flagged:
        click.echo(f"lmpflow: flagged points: {', '.join(flagged)} (see each point's "
                   f"{mr.RECORD})", err=True)
        if strict:
            sys.exit(3)
