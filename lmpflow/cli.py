"""Command line: ``lmpflow run | render | info | demo | summary | plot | report | analyze |
sweep``.

The only module that configures logging and prints. Exit codes: 0 ok, 1 run failed,
2 bad input (nothing written).
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
from collections.abc import Iterator
from pathlib import Path

import click

from lmpflow.io.folder import RunFolder, SweepFolder, is_run, runs_under
from lmpflow.io.tables import FORMATS, emit
from lmpflow.model import config, physics
from lmpflow.simulate import plugin
from lmpflow.version import __version__


def _nonempty(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    """``--out ""`` would be the current folder: refused (a click callback); so is a path the
    file system cannot hold (a component over its NAME_MAX bytes, a NUL byte), with one line
    and exit code 2 before any work."""
    from lmpflow.io.output import check_target

    if value is not None and str(value) in ("", "."):
        raise click.BadParameter(f"{str(value)!r}: a run folder must be named (not the current "
                                 "folder); allowed: a path such as runs/NAME")
    if value is not None:
        try:
            check_target(value, "--out")
        except config.ConfigError as err:
            click.echo(f"lmpflow: {err}", err=True)
            ctx.exit(2)
    return value


def _load(cfg: str, sets: tuple[str, ...], preset: str | None = None) -> config.Scene:
    try:
        scene = config.load(cfg, list(sets), preset)
    except config.ConfigError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)
    for w in scene.warnings():
        click.echo(f"lmpflow: warning: {w}", err=True)
    return scene


@contextlib.contextmanager
def _clear_errors() -> Iterator[None]:
    """A bad input or a damaged run file (:class:`config.ConfigError`) ends the command with
    one line naming it and exit code 2, not a traceback."""
    try:
        yield
    except config.ConfigError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)


_PRESET_HELP = ("fast | balanced | accurate: a time step and stage rates picked by the "
                "accuracy bench (BENCHMARKS.md), applied before --set; `lmpflow info CONFIG "
                "--preset NAME` lists what it changes")

_set = click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                    help="override a config key, e.g. material.mu=0.1 or "
                         "stages.window.strain_rate=1e-6")


@click.group()
@click.version_option(__version__)
def main() -> None:
    """Run, reproduce and extend slow-compression studies of jammed packings with LAMMPS."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")


def _execute(scene: config.Scene | None, out: Path, resume: bool, progress: bool,
             redo_uncommitted: bool = False, watchdog: float | None = None) -> None:
    from lmpflow.io.runstate import BUSY_EXIT, BusyError
    from lmpflow.simulate.runner import WATCHDOG_SECONDS, RunError, RunInterrupted, run

    if scene is not None:
        _announce(scene, out)
    try:
        res = run(scene, out, resume=resume, progress=progress,
                  redo_uncommitted=redo_uncommitted,
                  watchdog=WATCHDOG_SECONDS if watchdog is None else watchdog)
    except RunInterrupted as err:  # SIGINT/SIGTERM: stopped after a resume checkpoint
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(err.exit_code)
    except RunError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(1)
    except BusyError as err:  # another process writes the folder: nothing done here
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(BUSY_EXIT)
    except (FileExistsError, config.ConfigError, plugin.PluginError) as err:
        click.echo(f"lmpflow: {err}", err=True)   # before any work: nothing written
        sys.exit(2)
    click.echo(f"run finished: {res.out} ({res.steps} steps in {res.wall_seconds:.3f} s, "
               f"{res.steps_per_second:.0f} steps/s)")


def _machine(out: Path) -> tuple[float | None, float | None]:
    """(free bytes where ``out`` is or would be, physical memory bytes), None where unknown."""
    import os
    import shutil

    where = out.resolve()
    while not where.exists() and where != where.parent:
        where = where.parent
    try:
        free: float | None = float(shutil.disk_usage(where).free)
    except OSError:
        free = None
    try:
        ram: float | None = float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError):
        ram = None
    return free, ram


def _start_phi(scene: config.Scene) -> float | None:
    """phi of the restart file a scene starts from (its sidecar), None if unknown."""
    from lmpflow.io.runstate import restart_metadata

    first = scene.stages[0]
    if not isinstance(first, config.Restart) or not first.path:
        return None
    try:
        return float(restart_metadata(first.path)["phi"])
    except (OSError, config.ConfigError, KeyError, TypeError, ValueError):
        return None


def _estimate(scene: config.Scene, out: Path) -> tuple[str, list[str]]:
    """The scene's cost estimate (one line) and its warnings for this machine, writing to
    ``out``."""
    from lmpflow.model.estimate import estimate

    est = estimate(scene.to_dict(), _start_phi(scene))
    return est.line(), est.warnings(*_machine(out))


def _announce(scene: config.Scene, out: Path) -> None:
    """Print the scene's cost estimate and its warnings before a run starts (rank 0)."""
    from lmpflow.simulate import session

    comm = session.comm()
    if comm is not None and comm.Get_rank() != 0:
        return
    line, warnings = _estimate(scene, out)
    click.echo(f"lmpflow: estimate: {line}", err=True)
    for w in warnings:
        click.echo(f"lmpflow: warning: {w}", err=True)


@main.command("run")
@click.argument("cfg", required=False, metavar="CONFIG")
@_set
@click.option("--out", type=click.Path(path_type=Path), callback=_nonempty,
              help="run folder (default runs/NAME)")
@click.option("--resume", is_flag=True, help="continue the killed run in --out (or CONFIG=DIR)")
@click.option("--preset", default=None, metavar="NAME",
              help="fast | balanced | accurate: time step and rates from BENCHMARKS.md")
@click.option("--np", "ranks", default="1", show_default=True, metavar="N|auto",
              help="MPI ranks: re-runs itself under the venv's mpiexec; auto = all cores "
                   "when N >= 1000 particles (BENCHMARKS.md: 1.7x from 2 ranks there)")
@click.option("--progress/--no-progress", default=True)
@click.option("--redo-uncommitted", is_flag=True,
              help="start over in an --out left by a run killed before its first checkpoint "
                   "(nothing there can be resumed; sweeps use it for their store)")
@click.option("--watchdog", type=click.FloatRange(min=0, max=1e9), default=None,
              metavar="SECONDS",
              help="end the run, with its stacks in watchdog.<rank>.txt, when a chunk of a "
                   "(de)compression takes longer than this (default 3600; 0 = off; a chunk "
                   "of several samples holds at most half of it)")
def run_cmd(cfg: str | None, sets: tuple[str, ...], out: Path | None, resume: bool,
            preset: str | None, ranks: str, progress: bool, redo_uncommitted: bool,
            watchdog: float | None) -> None:
    """Run CONFIG (a TOML file or a shipped name: default, chapter, accuracy, ladder).

    One process writes a run folder at a time: another one that tries ends with exit
    code 3 before any work."""
    _maybe_mpiexec(ranks, cfg, sets, preset)
    if resume:
        folder = out or (Path(cfg) if cfg else None)
        if folder is None or not RunFolder(folder).state.exists():
            click.echo(f"lmpflow: --resume: {folder} holds no lmpflow run (state.json)", err=True)
            sys.exit(2)
        _execute(None, folder, True, progress, watchdog=watchdog)
        return
    if cfg is None:
        click.echo("lmpflow: run needs CONFIG (or --resume DIR)", err=True)
        sys.exit(2)
    scene = _load(cfg, sets, preset)
    _execute(scene, out or Path("runs") / scene.name, False, progress, redo_uncommitted,
             watchdog)


AUTO_MPI_MIN_ATOMS = 1000


def _maybe_mpiexec(ranks: str, cfg: str | None, sets: tuple[str, ...],
                   preset: str | None) -> None:
    """Re-execute this command under ``mpiexec -n K`` when --np asks for K > 1 ranks."""
    import os

    from lmpflow.simulate import session

    if session.comm() is not None or ranks == "1":
        return
    if ranks == "auto":
        n_atoms = _load(cfg, sets, preset).particles.n if cfg else 0
        k = (os.cpu_count() or 1) if n_atoms >= AUTO_MPI_MIN_ATOMS else 1
    else:
        try:
            k = int(ranks)
        except ValueError:
            k = 0
        if k < 1:
            click.echo(f"lmpflow: --np = {ranks!r}: allowed a positive integer or auto", err=True)
            sys.exit(2)
    if k == 1:
        return
    argv, skip = [], False
    for a in sys.argv[1:]:  # drop --np K / --np=K: the ranks run with one rank each
        if skip or a.startswith("--np="):
            skip = False
            continue
        if a == "--np":
            skip = True
            continue
        argv.append(a)
    cmd = session.mpiexec(k) + [sys.executable, "-m", "lmpflow", *argv]
    os.execv(cmd[0], cmd)


@main.command()
@click.argument("cfg", metavar="CONFIG")
@_set
@click.option("-o", "--output", type=click.Path(path_type=Path), help="write the deck here")
@click.option("--preset", default=None, metavar="NAME", help=_PRESET_HELP)
@click.option("--plugin", "plugin_file", default=None, metavar="PATH",
              help="the lmpflow/hooke plugin the deck loads (default: its cache path, where "
                   "`lmpflow plugin` builds it)")
@click.option("--ranks", type=click.IntRange(min=1, max=100000), default=1, show_default=True,
              help="MPI ranks the deck is for (the plugin's deck for one rank sends ghosts no "
                   "velocities, and refuses to run on more)")
def render(cfg: str, sets: tuple[str, ...], output: Path | None, preset: str | None,
           plugin_file: str | None, ranks: int) -> None:
    """Print the LAMMPS deck of CONFIG. Nothing is started, compiled or written (but -o)."""
    from lmpflow.deck.render import render_deck
    from lmpflow.simulate.inputs import resolve

    scene = _load(cfg, sets, preset)
    with _clear_errors():
        try:
            text = render_deck(scene, resolve(scene, build=False, plugin_file=plugin_file,
                                              ranks=ranks)).text
        except plugin.PluginError as err:
            raise config.ConfigError(f"integration.pair = 'lmpflow': {err}; allowed: --plugin "
                                     "PATH, or integration.pair = 'granular'") from None
    if output:
        output.write_text(text)
    else:
        click.echo(text, nl=False)


@main.command()
@click.argument("cfg", metavar="CONFIG")
@_set
@click.option("--preset", default=None, metavar="NAME", help=_PRESET_HELP)
def info(cfg: str, sets: tuple[str, ...], preset: str | None) -> None:
    """Derived numbers of CONFIG: masses, collision times, restitution, dt/t_c, and the run's
    estimated steps, wall time, memory and disk (with warnings for large requests). A scene
    that restarts from a file is checked against it first, as `run` checks it."""
    from lmpflow.simulate.inputs import check_restarts

    scene = _load(cfg, sets, preset)
    with _clear_errors():
        scene = check_restarts(scene)
    d = scene.derived()
    m = scene.material
    rows = [
        ("particles", f"N = {scene.particles.n}, r in [{d.r_min:.4g}, {d.r_max:.4g}], "
                      f"<r> = {scene.particles.mean_radius:g}"),
        ("masses", f"m(r_min) = {d.m_min:.5g}, m(<r>) = {d.m_mean_radius:.5g}, "
                   f"m(r_max) = {d.m_max:.5g}"),
        ("k_t, gamma_t", f"{m.kt:g}, {m.gamma_t:g}"),
        ("gamma_b, gamma_br", f"{m.gamma_b:g}, {m.gamma_br:g}"),
    ]
    for label, pair in (("smallest pair", d.smallest_pair), ("mean pair", d.mean_pair)):
        rows.append((label, f"m_r = {pair.m_r:.5g}, t_c = {pair.t_c:.5g}, e_n = {pair.e_n:.4f}, "
                            f"t_c/dt = {pair.t_c_over_dt:.4g}"))
    rows += [("dt/t_c (effective)", f"{d.dt_over_tc:.4g} (refused >= "
                                    f"{physics.DT_OVER_TC_UNSTABLE:g})"),
             ("sqrt(3.5 k_t/k_n)", f"{d.tangential_ratio:.4f}"),
             ("max gamma dt/m", f"{d.damping_dt_over_m:.4g}")]
    for st in scene.stages:  # the resolved scene: each stage's keys that are not defaults
        keys = {k: v for k, v in st.model_dump(exclude_defaults=True).items()
                if k not in ("type", "name")}
        rows.append((f"stage {st.name}", (f"{st.type}  " + ", ".join(
            f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in keys.items())).strip()))
    if preset is not None:
        from lmpflow.model import presets

        done, skipped = presets.changes(preset, config.read_raw(cfg))
        then = dict(config.parse_overrides(sets))  # --set applies after the preset
        rows += [(f"preset {preset}", f"{k}: {'default' if a is None else a} -> {b}"
                  + (" (unchanged)" if a == b else "")
                  + (f", then --set {k}={then[k]}" if k in then else "")) for k, a, b in done]
        rows += [(f"preset {preset}", f"not applied: no stage {s!r} here") for s in skipped]
    line, warnings = _estimate(scene, Path("runs") / scene.name)
    rows += [("estimate", line), *(("warning", w) for w in warnings)]
    width = max(len(r[0]) for r in rows)
    for label, text in rows:
        click.echo(f"{label:<{width}}  {text}")


@main.command("plugin")
def plugin_cmd() -> None:
    """Build (once) the lmpflow/hooke pair style plugin and print its path."""
    try:
        click.echo(plugin.path())
    except plugin.PluginError as err:
        click.echo(str(err), err=True)
        sys.exit(2)


@main.command()
@click.option("--out", type=click.Path(path_type=Path), default=Path("runs/demo"))
@click.option("--progress/--no-progress", default=True)
def demo(out: Path, progress: bool) -> None:
    """Run the shipped default scene, then write its summary and figure. A previous run in
    OUT is replaced; a folder that holds anything else is refused (nothing is removed)."""
    with _clear_errors():
        RunFolder(out).clear()
    from lmpflow.figures.overview import plot_run
    from lmpflow.post.summary import summarize_run

    scene = _load("default", ())
    _execute(scene, out, False, progress)
    click.echo(_brief(summarize_run(out)))
    click.echo(f"figure: {plot_run(out)}")


@main.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--threshold", type=float, default=1e-5, show_default=True,
              help="ek_ep level defining phi_J")
@click.option("--p-z", type=float, default=None, help="default: the scene's checkpoint pressure")
def summary(run_dir: Path, threshold: float, p_z: float | None) -> None:
    """JSON summary of a run: phi_J and C_J (error, estimator, flags), every estimator, the
    state at p_z; the per-window fit details are in RUN_DIR/summary.json."""
    from lmpflow.post.summary import summarize_run

    with _clear_errors():
        res = summarize_run(run_dir, threshold=threshold, p_z=p_z)
    click.echo(_brief(res))
    if res.get("unfinished"):
        click.echo(f"lmpflow: warning: {run_dir} is an unfinished run, so no phi_J or C_J "
                   f"is given: {res['unfinished']}", err=True)


def _brief(summary: dict) -> str:
    """The summary as JSON without the per-window fit details."""
    est = {k: {kk: vv for kk, vv in e.items() if kk != "details"}
           for k, e in summary.get("estimators", {}).items()}
    return json.dumps({**summary, "estimators": est}, indent=1)


@main.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
def plot(run_dir: Path) -> None:
    """Write overview.png of a run."""
    from lmpflow.figures.overview import plot_run

    with _clear_errors():
        click.echo(plot_run(run_dir))


def _detector_options(f):
    f = click.option("--factor", type=float, default=10.0, show_default=True,
                     help="event: peak above the baseline by this factor")(f)
    f = click.option("--noise-sigmas", type=float, default=6.0, show_default=True,
                     help="... and by this many noise sigmas")(f)
    return click.option("--window", type=int, default=101, show_default=True,
                        help="baseline running-median width (samples)")(f)


_format = click.option("--format", "fmt", type=click.Choice(FORMATS), default="csv",
                       show_default=True, help="tables as CSV or Parquet (pandas, polars)")


def _detector(factor: float, noise_sigmas: float, window: int):
    from lmpflow.post.transitions import Detector

    try:
        return Detector(factor=factor, noise_sigmas=noise_sigmas, window=window)
    except ValueError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)


def run_folders(paths: tuple[Path, ...]) -> list[Path]:
    """Run folders among ``paths``: each path itself, or the runs found below it (a sweep)."""
    from lmpflow.studies.sweep import leaf_folders, unfinished_leaves

    found: list[Path] = []
    for p in paths:
        if SweepFolder(p).is_sweep():
            found.extend(leaf_folders(p))
            left = unfinished_leaves(p)
            if left:  # said, not silently left out
                click.echo(f"lmpflow: warning: {p}: {len(left)} of its runs are unfinished "
                           f"and not read: {', '.join(str(f) for f in left[:4])}"
                           + (", ..." if len(left) > 4 else "") +
                           f" (`lmpflow status {p}` shows each)", err=True)
        elif is_run(p):
            found.append(p)
        else:
            found.extend(runs_under(p))
    return found


@main.command()
@click.argument("runs", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True)
@_detector_options
@_format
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

    det = _detector(factor, noise_sigmas, window)
    with _clear_errors():
        check_folder(out)  # before any run is read
        folders = run_folders(runs)  # a sweep's record read through its model
        if not folders:
            raise config.ConfigError(f"no lmpflow runs (observables.h5) under "
                                     f"{list(map(str, runs))}")
        analyses = [analyse_run(f, det) for f in folders]
        for a in analyses:
            why = unfinished(a.run_dir)
            if why is not None:  # its rows say so; its phi_J is not a result
                withhold(a.summary, why)
                click.echo(f"lmpflow: warning: {a.run_dir} is an unfinished run: in the "
                           f"report without its phi_J and C_J: {why}", err=True)
        for path in write_report(analyses, out, fmt):
            click.echo(path)
    click.echo("seeds: " + seed_note((json.dumps(a.params, sort_keys=True),  # its point
                                      a.scene.particles.seed) for a in analyses))


@main.command()
@click.argument("dump", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--log", "log", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="LAMMPS log: its thermo columns are joined on Step")
@click.option("--out", type=click.Path(path_type=Path), required=True)
@click.option("--kn", type=float, default=1e5, show_default=True, help="normal stiffness")
@click.option("--density", type=float, default=2000.0, show_default=True)
@click.option("--mu", type=float, default=0.1, show_default=True,
              help="friction (sets the rattler rule: 4 contacts if 0, else 2)")
@click.option("--dt", type=float, default=None, help="time step (for time and decay rates)")
@_detector_options
@_format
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

    det = _detector(factor, noise_sigmas, window)
    for key, value in (("kn", kn), ("density", density), ("dt", dt if dt else 1.0)):
        if not value > 0:
            click.echo(f"lmpflow: --{key} = {value!r}: must be > 0", err=True)
            sys.exit(2)
    with _clear_errors():  # before the dump is read
        check_folder(out)
    logging.getLogger("MDAnalysis").setLevel(logging.ERROR)  # notes on its optional parts
    try:
        df = analyze_dump(dump, kn=kn, density=density, min_contacts=config.rattler_rule(mu),
                          dt=dt)
        if log is not None:
            df = df.merge(read_log(log), how="left", left_on="step", right_on="Step")
    except ValueError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)
    t = df["time"].to_numpy() if dt else df["step"].to_numpy(dtype=float)
    tr = detect(df["ek_ep"].to_numpy(), t, df["p"].to_numpy(), det, step=df["step"].to_numpy())
    with _clear_errors(), staged_folder(out) as tmp:  # OUT: as for `lmpflow tables`
        series = write_table(df.assign(baseline=tr.baseline), tmp / "series", fmt).name
        events = write_table(tr.events, tmp / "events", fmt).name
    click.echo(f"{len(df)} frames, {tr.n_events} events: {out / series}, {out / events}")


@main.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True, callback=_nonempty,
              help="folder of the tables")
@_detector_options
@_format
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

    det = _detector(factor, noise_sigmas, window)
    with _clear_errors():
        check_folder(out)  # before the run is read
        a = analyse_run(run_dir, det)
        frames = (("series", read_series(run_dir)), ("network", a.network),
                  ("events", a.events))
        with staged_folder(out) as tmp:
            written = [(write_table(df, tmp / name, fmt).name, len(df)) for name, df in frames]
    for name, rows in written:
        click.echo(f"{out / name}: {rows} rows")


@main.command("export")
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True, callback=_nonempty,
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

    with _clear_errors():
        check_file(out)  # before the run is read
        if snapshots is None:
            ev = largest(analyse_run(run_dir).events)
            if ev is None or not np.isfinite(ev.get("snap_a", np.nan)):
                raise config.ConfigError(f"{run_dir}: no counted event (after the initial "
                                         "transient) between two contact snapshots; give "
                                         "--snapshots A B")
            snapshots = (int(ev["snap_a"]), int(ev["snap_b"]))
        path = export_changes(run_dir, *snapshots, out)
    click.echo(f"{path}: snapshots {snapshots[0]} -> {snapshots[1]}")


@main.command()
@click.argument("spec", metavar="SWEEP")
@click.option("--out", type=click.Path(path_type=Path), callback=_nonempty,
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

    try:
        declared = sw.load_spec(spec).with_execution(
            workers=workers, scheduler="dask" if address else scheduler, address=address)
        plan = sw.expand(declared, out or Path("runs") / declared.name, store)
    except config.ConfigError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)
    click.echo(sw.tree(plan))
    if submit == "slurm":
        try:
            if dry_run:
                click.echo(slurm.dry_run(plan))
                return
            ids = slurm.submit(plan)
        except config.ConfigError as err:
            click.echo(f"lmpflow: {err}", err=True)
            sys.exit(2)
        except slurm.SubmitError as err:
            click.echo(f"lmpflow: {err}", err=True)
            sys.exit(1)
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
        click.echo("lmpflow: resume with: " + shlex.join(again), err=True)
        sys.exit(128 + err.signum)
    failed = [j for j in plan.jobs.values() if j.status in ("failed", "skipped")]
    for j in failed:
        click.echo(f"lmpflow: {j.kind} {j.id} {j.status}: {j.reason}", err=True)
    click.echo(f"sweep finished: {plan.out} ({len(plan.jobs) - len(failed)} of "
               f"{len(plan.jobs)} jobs ok)")
    if failed:
        sys.exit(1)


@main.command()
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
        click.echo(f"lmpflow: job {folder}: no scene file {folder.name}.json beside it "
                   "(lay out the sweep first: lmpflow sweep SPEC --submit slurm)", err=True)
        sys.exit(2)
    rc, err = sw.execute_job(str(folder.resolve()), ranks, watchdog)
    if err:
        click.echo(err, err=True)
    click.echo(f"job {folder}: {'done' if rc == 0 else f'failed (exit code {rc})'}")
    sys.exit(rc)


@main.command()
@click.argument("folder", type=click.Path(path_type=Path))
def status(folder: Path) -> None:
    """Done / running / failed / pending per job of a sweep, with progress, ETA and reasons
    (from the sweep's own records: works while it runs elsewhere); for a run folder, the
    stage it is in or stopped in, and how to resume it."""
    from lmpflow.studies import status as st

    with _clear_errors():
        click.echo(st.run_report(folder) if st.is_run_folder(folder) else st.report(folder))


@main.group()
def bench() -> None:
    """Benchmarks for BENCHMARKS.md: stability map, run time against error, speed."""


def _emit(text: str, append: Path | None) -> None:
    """A bench section: printed, or appended to ``append`` (:func:`lmpflow.io.tables.emit`,
    the one writer of BENCHMARKS.md's sections), saying so."""
    emit(text, append)
    if append is not None:
        click.echo(f"appended to {append}")


_bench_out = click.option("--out", type=click.Path(path_type=Path), default=Path("runs/bench"),
                          show_default=True, help="folder for the runs (reused next time)")
_append = click.option("--append", type=click.Path(path_type=Path), default=None,
                       help="append the Markdown section to this file (default: print it)")


@bench.command("stability")
@_bench_out
@_append
def bench_stability(out: Path, append: Path | None) -> None:
    """Stress tests: dt/t_c, k_t/k_n, damping, strain rate (see lmpflow/bench/stability.py)."""
    from lmpflow.bench import stability

    res = stability.run_map(out / "stability", progress=lambda m: click.echo(m, err=True))
    for k, df in res.items():
        df.to_csv(out / "stability" / f"{k}.csv", index=False)
    _emit(stability.markdown(res), append)


@bench.command("accuracy")
@_bench_out
@_append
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
    import pandas as pd

    from lmpflow.bench import accuracy, speed

    path = csv_dir / "ladder.csv"
    if not path.exists():
        click.echo(f"lmpflow: {path}: no rate-ladder records; run `lmpflow bench convergence "
                   "--phase fast` first", err=True)
        sys.exit(1)
    protocols, phi_key = accuracy.front(pd.read_csv(path))
    fig = accuracy.pareto_plot(protocols, phi_key, figure)
    picks = accuracy.pick_presets(protocols)
    if write_presets:
        from lmpflow.model.presets import preset_dir

        for name, v in picks.items():
            if v is not None:
                (preset_dir() / f"{name}.toml").write_text(accuracy.preset_toml(name, v))
    _emit(accuracy.markdown(protocols, picks, str(fig), speed.measured(out / "speed", 4096)),
          append)


@bench.command("convergence")
@click.option("--out", type=click.Path(path_type=Path), default=Path("runs/convergence"),
              show_default=True, help="folder of the ladder (its store: OUT/../store)")
@_append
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
    import pandas as pd

    from lmpflow.bench import convergence
    from lmpflow.studies import sweep

    store = out.parent / "store"
    recorded = csv_dir / "ladder.csv"
    known = pd.read_csv(recorded) if recorded.exists() else None
    for phase in phases:
        if phase == "unload":  # the rungs of the phases named with it (all if none)
            named = tuple(p for p in phases if p != "unload") or None
            convergence.run_unloads(out, convergence.unloadable(
                out, store, known, named, mus or None, seeds or None), workers or 2)
            continue
        sw = convergence.plan(phase, out / phase, store, workers, known, skip_known=not rerun,
                              mus=mus or None, seeds=seeds or None)
        if sw is None:
            click.echo(f"phase {phase}: no rung to run (every selected rung is recorded in "
                       f"{recorded}; --rerun runs them again)", err=True)
            continue
        click.echo(sweep.tree(sw), err=True)
        sweep.run_sweep(sw)
    csv_dir.mkdir(parents=True, exist_ok=True)
    if from_csv:
        rows = pd.read_csv(csv_dir / "ladder.csv")
        imax = pd.read_csv(csv_dir / "unload_rate.csv") if (csv_dir / "unload_rate.csv"
                                                            ).exists() else None
    else:
        imax = convergence.unload_rate_check(out)
        if (csv_dir / "unload_rate.csv").exists():  # measured before: kept unless remeasured
            imax = convergence.merge_unload_rates(pd.read_csv(csv_dir / "unload_rate.csv"),
                                                  imax)
        imax.to_csv(csv_dir / "unload_rate.csv", index=False)
        rows = convergence.ladder_table(out, store, known, archive=csv_dir / "series")
        if rows.empty:
            click.echo("lmpflow: no finished rung: run --phase fast first", err=True)
            sys.exit(1)
        rows.to_csv(csv_dir / "ladder.csv", index=False)
    means = convergence.seed_means(convergence.usable(rows))
    est = convergence.chapter_estimates(means)
    means.to_csv(csv_dir / "ladder_means.csv", index=False)
    est.to_csv(csv_dir / "chapter_estimates.csv", index=False)
    est_n = convergence.chapter_estimates_at(means, 4096)
    if not est_n.empty:
        est_n.to_csv(csv_dir / "chapter_estimates_n4096.csv", index=False)
    fig = convergence.figure(means, est, csv_dir / "ladder.png")
    _emit(convergence.markdown(rows, means, est, str(fig),
                               "lmpflow bench convergence --phase fast --phase mid --phase "
                               "slow --phase finite --phase front --phase front4096 --phase "
                               "unload", imax), append)


@bench.command("speed")
@_bench_out
@_append
@click.option("--n", "sizes", default="1000,4096", show_default=True)
@click.option("--steps", type=int, default=4000, show_default=True)
@click.option("--rounds", type=int, default=3, show_default=True)
def bench_speed(out: Path, append: Path | None, sizes: str, steps: int, rounds: int) -> None:
    """Steps/s on jammed packings: lmpflow, LAMMPS settings, LIGGGHTS (lmpflow/bench/speed.py)."""
    from lmpflow.bench import speed

    _emit(speed.benchmark(out / "speed", [int(x) for x in sizes.split(",")], steps, rounds,
                          say=lambda m: click.echo(m, err=True)), append)


@main.command("multirate")
@click.argument("spec", metavar="FILE")
@click.option("--out", type=click.Path(path_type=Path), callback=_nonempty,
              help="study folder (default runs/multirate/NAME)")
@click.option("--dry-run", is_flag=True, help="print the plan and its cost against the full "
              "window at the target rate; run nothing")
@click.option("--strict", is_flag=True, help="exit 3 when the study's own check flags the "
              "window (an event not found again, a transient not settled)")
@click.option("--progress/--no-progress", default=False, show_default=True)
def multirate_cmd(spec: str, out: Path | None, dry_run: bool, strict: bool,
                  progress: bool) -> None:
    """The event-located multi-rate window (a multirate TOML file, or a shipped name):
    a fast pass with checkpoints, its events rerun at the target rate from a checkpoint
    before each, spliced into one series whose every sample says whether it was simulated
    at the target rate (lmpflow/studies/multirate.py). Rerunning resumes and reuses."""
    from lmpflow.simulate.runner import RunError, RunInterrupted
    from lmpflow.studies import multirate as mr

    with _clear_errors():
        declared = mr.load_spec(spec)
        folder = out or Path("runs") / "multirate" / declared.name
        if dry_run:
            click.echo(mr.dry_run(declared, folder))
            return
        try:
            res = mr.run_study(declared, folder, progress=progress,
                               say=lambda m: click.echo(m, err=True))
        except RunInterrupted as err:  # a signal: the run it stopped resumes on a rerun
            click.echo(f"lmpflow: {err}\n  the study resumes with: lmpflow multirate {spec} "
                       f"--out {folder}", err=True)
            sys.exit(err.exit_code)
        except RunError as err:
            click.echo(f"lmpflow: {err}", err=True)
            sys.exit(1)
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


@main.command("claims")
@click.option("--data", "data_dir", type=click.Path(path_type=Path), default=Path("benchmarks"),
              show_default=True, help="folder of the committed study CSVs (convergence/, "
              "viscosity/, multirate/, ratedrop/, kt/)")
@click.option("--out", "md_out", type=click.Path(path_type=Path), default=None,
              metavar="FILE.md", help="also write the table as Markdown (e.g. docs/claims.md)")
@click.option("--csv", "csv_out", type=click.Path(path_type=Path), default=None,
              metavar="FILE.csv", help="also write the table as CSV (e.g. docs/claims.csv)")
def claims_cmd(data_dir: Path, md_out: Path | None, csv_out: Path | None) -> None:
    """The chapter's claims, one row each: the quantity measured, its value, the events or
    runs behind it, rates, N, CPU time and a verdict (holds / contradicted / not resolved,
    with the reason), from the study CSVs under --data (lmpflow/post/claims.py)."""
    from lmpflow.bench.convergence import FIT_MAX_RATE, SLOW_SETTING
    from lmpflow.post import claims as cl

    try:
        rows, cpu = cl.report(data_dir, cl.LadderProtocol(FIT_MAX_RATE, SLOW_SETTING))
    except FileNotFoundError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)
    command = "lmpflow claims" + (f" --data {data_dir}" if data_dir != Path("benchmarks")
                                  else "")
    command += (f" --out {md_out}" if md_out else "") + (f" --csv {csv_out}" if csv_out else "")
    text = cl.markdown(rows, cpu, command)
    click.echo(text)
    for path, write in ((md_out, lambda p: p.write_text(text + "\n")),
                        (csv_out, lambda p: cl.table(rows).to_csv(p, index=False))):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write(path)
            click.echo(f"wrote {path}", err=True)


if __name__ == "__main__":
    main()
