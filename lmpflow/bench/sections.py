"""The benchmark sections of BENCHMARKS.md as ``lmpflow bench ...`` runs them: each function
runs (or reads) one benchmark, writes its records beside it and returns its Markdown section
(the CLI prints or appends it).

Progress lines go to ``say``; a section whose records an earlier bench run writes ends with
:class:`NoRecords` when they are missing.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

Say = Callable[[str], None]

CONVERGENCE_COMMAND = ("lmpflow bench convergence --phase fast --phase mid --phase slow "
                       "--phase finite --phase front --phase front4096 --phase unload")
"""The command that regenerates the rate ladder's section (written at its top)."""


class NoRecords(RuntimeError):
    """The records a section is made from are missing; the message says which bench run
    writes them."""


def stability_section(out: Path, say: Say) -> str:
    """The stability map (:mod:`lmpflow.bench.stability`), its tables written as
    ``out/stability/*.csv``."""
    from lmpflow.bench import stability

    res = stability.run_map(out / "stability", progress=say)
    for k, df in res.items():
        df.to_csv(out / "stability" / f"{k}.csv", index=False)
    return stability.markdown(res)


def accuracy_section(out: Path, csv_dir: Path, figure: Path, write_presets: bool) -> str:
    """Run time against error from the rate ladder's records in ``csv_dir``
    (:mod:`lmpflow.bench.accuracy`), its front drawn at ``figure``; with ``write_presets``
    the presets picked from it are rewritten (``inputs/presets/*.toml``)."""
    import pandas as pd

    from lmpflow.bench import accuracy, speed

    path = csv_dir / "ladder.csv"
    if not path.exists():
        raise NoRecords(f"{path}: no rate-ladder records; run `lmpflow bench convergence "
                        "--phase fast` first")
    protocols, phi_key = accuracy.front(pd.read_csv(path))
    fig = accuracy.pareto_plot(protocols, phi_key, figure)
    picks = accuracy.pick_presets(protocols)
    if write_presets:
        from lmpflow.model.presets import preset_dir

        for name, v in picks.items():
            if v is not None:
                (preset_dir() / f"{name}.toml").write_text(accuracy.preset_toml(name, v))
    return accuracy.markdown(protocols, picks, str(fig), speed.measured(out / "speed", 4096))


def convergence_section(out: Path, phases: tuple[str, ...], workers: int | None,
                        csv_dir: Path, from_csv: bool, rerun: bool,
                        mus: tuple[float, ...], seeds: tuple[int, ...], say: Say) -> str:
    """Run the rate ladder's ``phases`` in ``out`` (store ``out/../store``; ``unload``
    unloads the rungs of the phases named with it, or of all), then write its records to
    ``csv_dir`` (or, ``from_csv``, rebuild them from ``csv_dir/ladder.csv``) and return the
    section (:mod:`lmpflow.bench.convergence`). Rungs already recorded are not run again
    unless ``rerun``; ``mus`` and ``seeds`` (empty: all) select rungs."""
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
            say(f"phase {phase}: no rung to run (every selected rung is recorded in "
                f"{recorded}; --rerun runs them again)")
            continue
        say(sweep.tree(sw))
        sweep.run_sweep(sw)
    if from_csv and not (csv_dir / "ladder.csv").is_file():
        raise NoRecords(f"{csv_dir / 'ladder.csv'}: no such file; --from-csv rebuilds the "
                        "tables from it (allowed: --csv-dir a folder holding ladder.csv, such "
                        "as benchmarks/convergence)")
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
            raise NoRecords("no finished rung: run --phase fast first")
        rows.to_csv(csv_dir / "ladder.csv", index=False)
    means = convergence.seed_means(convergence.usable(rows))
    est = convergence.chapter_estimates(means)
    means.to_csv(csv_dir / "ladder_means.csv", index=False)
    est.to_csv(csv_dir / "chapter_estimates.csv", index=False)
    est_n = convergence.chapter_estimates_at(means, 4096)
    if not est_n.empty:
        est_n.to_csv(csv_dir / "chapter_estimates_n4096.csv", index=False)
    fig = convergence.figure(means, est, csv_dir / "ladder.png")
    return convergence.markdown(rows, means, est, str(fig), CONVERGENCE_COMMAND, imax)


def speed_section(out: Path, sizes: list[int], steps: int, rounds: int, say: Say) -> str:
    """Steps/s on jammed packings of ``sizes`` particles (:mod:`lmpflow.bench.speed`), its
    runs in ``out/speed``."""
    from lmpflow.bench import speed

    return speed.benchmark(out / "speed", sizes, steps, rounds, say=say)
