"""The commands of one run: ``run``, ``render``, ``info``, ``plugin`` and ``demo``, with the
cost estimate printed before a run and the re-execution under mpiexec (``--np``)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from lmpflow.cli.common import (
    clear_errors,
    fail,
    load_scene,
    nonempty,
    preset_option,
    set_option,
    summary_text,
    warn,
)
from lmpflow.errors import ConfigError
from lmpflow.io.folder import RunFolder
from lmpflow.model import config, physics
from lmpflow.simulate import plugin

AUTO_MPI_MIN_ATOMS = 1000
"""``--np auto`` runs on all cores from this many particles (BENCHMARKS.md: 1.7x from 2 ranks
there), on one rank below."""


def execute(scene: config.Scene | None, out: Path, resume: bool, progress: bool,
            redo_uncommitted: bool = False, watchdog: float | None = None) -> None:
    """Run ``scene`` (None: resume the run in ``out``) and print one line when it is done; a
    failure ends the command with its exit code (1 failed, 2 bad input, 3 busy, signal)."""
    from lmpflow.io.runstate import BUSY_EXIT, BusyError
    from lmpflow.simulate.runner import WATCHDOG_SECONDS, RunError, RunInterrupted, run

    if scene is not None:  # a refused folder ends the command before its estimate
        from lmpflow.simulate import session
        from lmpflow.simulate.locking import on_root
        from lmpflow.simulate.runner import precheck

        try:
            on_root(session.comm(), lambda: precheck(out.resolve(), False, redo_uncommitted))
        except BusyError as err:
            fail(str(err), BUSY_EXIT)
        except (FileExistsError, ConfigError) as err:
            fail(str(err))
        announce(scene, out)
    try:
        res = run(scene, out, resume=resume, progress=progress,
                  redo_uncommitted=redo_uncommitted,
                  watchdog=WATCHDOG_SECONDS if watchdog is None else watchdog)
    except RunInterrupted as err:  # SIGINT/SIGTERM: stopped after a resume checkpoint
        fail(str(err), err.exit_code)
    except RunError as err:
        fail(str(err), 1)
    except BusyError as err:  # another process writes the folder: nothing done here
        fail(str(err), BUSY_EXIT)
    except (FileExistsError, ConfigError, plugin.PluginError) as err:
        fail(str(err))  # before any work: nothing written
    click.echo(f"run finished: {res.out} ({res.steps} steps in {res.wall_seconds:.3f} s, "
               f"{res.steps_per_second:.0f} steps/s)")


def machine(out: Path) -> tuple[float | None, float | None]:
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


def start_state(scene: config.Scene) -> tuple[float | None, float | None]:
    """(phi, p) of the restart file a scene starts from (its sidecar), None where unknown."""
    from lmpflow.io.runstate import restart_metadata

    first = scene.stages[0]
    if not isinstance(first, config.Restart) or not first.path:
        return None, None
    try:
        meta = restart_metadata(first.path)
        phi = float(meta["phi"])
    except (OSError, ConfigError, KeyError, TypeError, ValueError):
        return None, None
    p = meta.get("p")
    return phi, (float(p) if isinstance(p, (int, float)) and p >= 0 else None)


def estimate_line(scene: config.Scene, out: Path) -> tuple[str, list[str]]:
    """The scene's cost estimate (one line) and its warnings for this machine, writing to
    ``out``."""
    from lmpflow.model.estimate import estimate

    est = estimate(scene.to_dict(), *start_state(scene))
    return est.line(), est.warnings(*machine(out))


def announce(scene: config.Scene, out: Path) -> None:
    """Print the scene's cost estimate and its warnings before a run starts (rank 0)."""
    from lmpflow.simulate import session

    comm = session.comm()
    if comm is not None and comm.Get_rank() != 0:
        return
    line, warnings = estimate_line(scene, out)
    click.echo(f"lmpflow: estimate: {line}", err=True)
    for w in warnings:
        warn(w)


@click.command("run")
@click.argument("cfg", required=False, metavar="CONFIG")
@set_option
@click.option("--out", type=click.Path(path_type=Path), callback=nonempty,
              help="run folder (default runs/NAME)")
@click.option("--resume", is_flag=True, help="continue the killed run in --out (or CONFIG=DIR)")
@preset_option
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
    maybe_mpiexec(ranks, cfg, sets, preset)
    if resume:
        given = [f"--set {v}" for v in sets] + ([f"--preset {preset}"] if preset else []) + (
            [f"CONFIG {cfg}"] if cfg and out else [])
        if given:
            fail(f"--resume continues the scene stored in the run folder; {', '.join(given)} "
                 "would be ignored (allowed: `lmpflow run --resume DIR` alone, or a new run "
                 "with another --out)")
        folder = out or (Path(cfg) if cfg else None)
        if folder is None:
            fail("--resume needs the run folder: `lmpflow run --resume DIR` (or --out DIR)")
        if not RunFolder(folder).state.exists():
            fail(f"--resume: {folder} holds no lmpflow run (state.json)")
        execute(None, folder, True, progress, watchdog=watchdog)
        return
    if cfg is None:
        fail("run needs CONFIG (or --resume DIR)")
    scene = load_scene(cfg, sets, preset)
    execute(scene, out or Path("runs") / scene.name, False, progress, redo_uncommitted,
            watchdog)


def maybe_mpiexec(ranks: str, cfg: str | None, sets: tuple[str, ...],
                  preset: str | None) -> None:
    """Re-execute this command under ``mpiexec -n K`` when --np asks for K > 1 ranks."""
    import os

    from lmpflow.simulate import session

    if session.comm() is not None or ranks == "1":
        return
    if ranks == "auto":
        n_atoms = load_scene(cfg, sets, preset).particles.n if cfg else 0
        k = (os.cpu_count() or 1) if n_atoms >= AUTO_MPI_MIN_ATOMS else 1
    else:
        try:
            k = int(ranks)
        except ValueError:
            k = 0
        if k < 1:
            fail(f"--np = {ranks!r}: allowed a positive integer or auto")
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


@click.command()
@click.argument("cfg", metavar="CONFIG")
@set_option
@click.option("-o", "--output", type=click.Path(path_type=Path),
              help="write the deck here, and beside it what it reads (the gas of a generate "
                   "scene, the plugin's copy): the folder runs under plain lmp")
@preset_option
@click.option("--plugin", "plugin_file", default=None, metavar="PATH",
              help="the lmpflow/hooke plugin the deck loads (default: its cache path, where "
                   "`lmpflow plugin` builds it)")
@click.option("--ranks", type=click.IntRange(min=1, max=100000), default=1, show_default=True,
              help="MPI ranks the deck is for (the plugin's deck for one rank sends ghosts no "
                   "velocities, and refuses to run on more)")
def render(cfg: str, sets: tuple[str, ...], output: Path | None, preset: str | None,
           plugin_file: str | None, ranks: int) -> None:
    """Print the LAMMPS deck of CONFIG. Nothing is started, compiled or written (but -o, which
    builds the plugin if needed and writes the deck with its files)."""
    from lmpflow.deck.folder import check_deck_target, write_beside
    from lmpflow.deck.render import beside, render_deck
    from lmpflow.io.folder import PLUGIN
    from lmpflow.io.output import check_file
    from lmpflow.simulate.inputs import resolve

    if output is not None:  # before any work (the plugin's build, the gas)
        with clear_errors():
            check_file(output, "-o")
            check_deck_target(output, "-o")
    scene = load_scene(cfg, sets, preset)
    with clear_errors():
        try:
            inputs = resolve(scene, build=output is not None, plugin_file=plugin_file,
                             ranks=ranks)
            inputs = beside(inputs, PLUGIN) if output else inputs
            text = render_deck(scene, inputs).text
        except plugin.PluginError as err:
            raise ConfigError(f"integration.pair = 'lmpflow': {err}; allowed: --plugin "
                              "PATH, or integration.pair = 'granular'") from None
    if output:
        with clear_errors():
            paths = write_beside(output, text, scene, inputs)
        here = str(output.parent) in ("", ".")
        click.echo("wrote " + ", ".join(str(p) for p in paths) + " (run it: "
                   + ("" if here else f"cd {output.parent} && ") + f"lmp -in {output.name})",
                   err=True)
    else:
        click.echo(text, nl=False)


@click.command()
@click.argument("cfg", metavar="CONFIG")
@set_option
@preset_option
def info(cfg: str, sets: tuple[str, ...], preset: str | None) -> None:
    """Derived numbers of CONFIG: masses, collision times, restitution, dt/t_c, and the run's
    estimated steps, wall time, memory and disk (with warnings for large requests). A scene
    that restarts from a file is checked against it first, as `run` checks it."""
    from lmpflow.simulate.inputs import check_restarts

    scene = load_scene(cfg, sets, preset)
    with clear_errors():
        scene = check_restarts(scene)
    d = scene.derived()
    m = scene.material
    rows = [
        ("particles", f"N = {scene.particles.n}, r in [{d.r_min:.4g}, {d.r_max:.4g}], "
                      f"<r> = {scene.particles.mean_radius:g}"),
        ("masses", f"m(r_min) = {d.m_min:.5g}, m(<r>) = {d.m_mean_radius:.5g}, "
                   f"m(r_max) = {d.m_max:.5g}"),
        ("material", f"mu = {m.mu:g}, k_n = {m.kn:g}, k_t/k_n = {m.kt_over_kn:g}, "
                     f"gamma_n = {m.gamma_n:g}, density = {m.density:g}"),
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

        raw = config.read_raw(cfg)
        done, _ = presets.changes(preset, raw)
        then = dict(config.parse_overrides(sets))  # --set applies after the preset
        rows += [(f"preset {preset}", f"{k}: {'default' if a is None else a} -> {b}"
                  + (" (unchanged)" if a == b else "")
                  + (f", then --set {k}={then[k]}" if k in then else "")) for k, a, b in done]
        rows += [(f"preset {preset}", why) for why in presets.unapplied(preset, raw)]
        if presets.identity_note(preset):
            rows.append((f"preset {preset}", presets.identity_note(preset)))
    line, warnings = estimate_line(scene, Path("runs") / scene.name)
    rows += [("estimate", line), *(("warning", w) for w in warnings)]
    width = max(len(r[0]) for r in rows)
    for label, text in rows:
        click.echo(f"{label:<{width}}  {text}")


@click.command("plugin")
def plugin_cmd() -> None:
    """Build (once) the lmpflow/hooke pair style plugin and print its path."""
    try:
        click.echo(plugin.path())
    except plugin.PluginError as err:
        fail(str(err), prefix="")


@click.command()
@click.option("--out", type=click.Path(path_type=Path), default=Path("runs/demo"))
@click.option("--progress/--no-progress", default=True)
def demo(out: Path, progress: bool) -> None:
    """Run the shipped default scene, then write its summary and figure. A previous run in
    OUT is replaced; a folder that holds anything else is refused (nothing is removed)."""
    with clear_errors():
        RunFolder(out).clear()
    from lmpflow.figures.overview import plot_run
    from lmpflow.post.summary import summarize_run

    scene = load_scene("default", ())
    execute(scene, out, False, progress)
    click.echo(summary_text(summarize_run(out), out))
    click.echo(f"figure: {plot_run(out)}")
