"""Command line: ``lmpflow run | render | info | demo | summary | plot``.

The only module that configures logging and prints. Exit codes: 0 ok, 1 run failed,
2 bad input (nothing written).
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
from pathlib import Path

import click

from . import __version__, config, physics


def _load(cfg: str, sets: tuple[str, ...]) -> config.Scene:
    try:
        scene = config.load(cfg, list(sets))
    except config.ConfigError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)
    _, warnings = physics.timestep_problems(scene.derived())
    for w in warnings:
        click.echo(f"lmpflow: warning: {w}", err=True)
    return scene


_set = click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                    help="override a config key, e.g. material.mu=0.1 or stages.window.strain_rate=1e-6")


@click.group()
@click.version_option(__version__)
def main() -> None:
    """Run, reproduce and extend slow-compression studies of jammed packings with LAMMPS."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")


def _execute(scene: config.Scene | None, out: Path, resume: bool, progress: bool) -> None:
    from .runner import RunError, run

    try:
        res = run(scene, out, resume=resume, progress=progress)
    except RunError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(1)
    except FileExistsError as err:
        click.echo(f"lmpflow: {err}", err=True)
        sys.exit(2)
    click.echo(f"run finished: {res.out} ({res.steps} steps in {res.wall_seconds:.1f} s, "
               f"{res.steps_per_second:.0f} steps/s)")


@main.command("run")
@click.argument("cfg", required=False, metavar="CONFIG")
@_set
@click.option("--out", type=click.Path(path_type=Path), help="run folder (default runs/NAME)")
@click.option("--resume", is_flag=True, help="continue the killed run in --out (or CONFIG=DIR)")
@click.option("--progress/--no-progress", default=True)
def run_cmd(cfg: str | None, sets: tuple[str, ...], out: Path | None, resume: bool,
            progress: bool) -> None:
    """Run CONFIG (a TOML file or a shipped name: default, chapter)."""
    if resume:
        folder = out or (Path(cfg) if cfg else None)
        if folder is None or not (folder / "state.json").exists():
            click.echo(f"lmpflow: --resume: {folder} holds no lmpflow run (state.json)", err=True)
            sys.exit(2)
        _execute(None, folder, True, progress)
        return
    if cfg is None:
        click.echo("lmpflow: run needs CONFIG (or --resume DIR)", err=True)
        sys.exit(2)
    scene = _load(cfg, sets)
    _execute(scene, out or Path("runs") / scene.name, False, progress)


@main.command()
@click.argument("cfg", metavar="CONFIG")
@_set
@click.option("-o", "--output", type=click.Path(path_type=Path), help="write the deck here")
def render(cfg: str, sets: tuple[str, ...], output: Path | None) -> None:
    """Print the LAMMPS deck of CONFIG (no LAMMPS is started)."""
    from .deck import render_deck

    text = render_deck(_load(cfg, sets)).text
    if output:
        output.write_text(text)
    else:
        click.echo(text, nl=False)


@main.command()
@click.argument("cfg", metavar="CONFIG")
@_set
def info(cfg: str, sets: tuple[str, ...]) -> None:
    """Derived numbers of CONFIG: masses, collision times, restitution, dt/t_c."""
    scene = _load(cfg, sets)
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
    width = max(len(r[0]) for r in rows)
    for label, text in rows:
        click.echo(f"{label:<{width}}  {text}")


@main.command()
@click.option("--out", type=click.Path(path_type=Path), default=Path("runs/demo"))
@click.option("--progress/--no-progress", default=True)
def demo(out: Path, progress: bool) -> None:
    """Run the shipped default scene, then write its summary and figure."""
    from .plot import plot_run
    from .summary import summarize_run

    if (out / "state.json").exists() or (out / "observables.h5").exists():
        shutil.rmtree(out)  # only ever a previous lmpflow demo run
    scene = _load("default", ())
    _execute(scene, out, False, progress)
    click.echo(json.dumps(summarize_run(out), indent=1))
    click.echo(f"figure: {plot_run(out)}")


@main.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--threshold", type=float, default=1e-5, show_default=True,
              help="ek_ep level defining phi_J")
@click.option("--p-z", type=float, default=None, help="default: the scene's checkpoint pressure")
def summary(run_dir: Path, threshold: float, p_z: float | None) -> None:
    """JSON summary of a run: phi_J, z_J, phi_J_extrap, phi_z, ek_ep_z, p_z."""
    from .summary import summarize_run

    click.echo(json.dumps(summarize_run(run_dir, threshold=threshold, p_z=p_z), indent=1))


@main.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
def plot(run_dir: Path) -> None:
    """Write overview.png of a run."""
    from .plot import plot_run

    click.echo(plot_run(run_dir))


if __name__ == "__main__":
    main()
