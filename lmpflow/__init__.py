"""lmpflow: slow-compression studies of jammed frictional sphere packings with LAMMPS.

The flow is describe (:mod:`lmpflow.model`) -> resolve (:mod:`lmpflow.simulate.inputs`) ->
render (:mod:`lmpflow.deck`) -> simulate (:mod:`lmpflow.simulate`) -> files (:mod:`lmpflow.io`)
-> analyse (:mod:`lmpflow.post`) -> figures (:mod:`lmpflow.figures`); studies
(:mod:`lmpflow.studies`) and benchmarks (:mod:`lmpflow.bench`) drive it. Importing lmpflow does
not import LAMMPS.
"""

from pathlib import Path

from lmpflow.errors import ConfigError
from lmpflow.model.config import Scene, load
from lmpflow.version import __version__

__all__ = ["ConfigError", "Scene", "__version__", "analyse", "load", "render", "reproduce", "run",
           "study", "summary"]


def render(scene: "Scene", plugin: str | None = None) -> str:
    """Deck text of a scene: nothing is started, compiled or written; the plugin's path is
    ``plugin``, else its cache path."""
    from lmpflow.deck.render import render_deck
    from lmpflow.simulate.inputs import resolve

    return render_deck(scene, resolve(scene, build=False, plugin_file=plugin)).text


def run(scene: "Scene", out: str, *, resume: bool = False, progress: bool = True):
    """Run a scene into the folder ``out``; returns the
    :class:`~lmpflow.simulate.runner.RunResult`."""
    from lmpflow.simulate.runner import run as _run

    return _run(scene, out, resume=resume, progress=progress)


def summary(run_dir: str, **kwargs) -> dict:
    """The summary of a finished run (see :func:`lmpflow.post.summary.summarize`)."""
    from lmpflow.post.summary import summarize_run

    return summarize_run(run_dir, **kwargs)


def analyse(run_dir: str, **kwargs):
    """:func:`lmpflow.post.analysis.analyse_run` of a run folder."""
    from lmpflow.post.analysis import analyse_run

    return analyse_run(run_dir, **kwargs)


def study(name: str, out: str | None = None, *, store: str | None = None,
          progress: bool = True) -> list:
    """Run (or reuse) the sweep ``name`` (a shipped name or a TOML path) and analyse its
    finished branches; returns their :class:`~lmpflow.post.analysis.RunAnalysis` list."""
    from lmpflow.post.analysis import analyse_run
    from lmpflow.studies import sweep

    spec = sweep.load_spec(name)
    plan = sweep.expand(spec, out or f"runs/{spec.name}", store)
    sweep.run_sweep(plan, progress=progress)
    return [analyse_run(f) for f in sweep.leaf_folders(plan.out)]


def reproduce(name: str, out: "str | Path" = "analysis/out") -> list:
    """Run (or reuse) the shipped study behind chapter figure or table ``name`` (fig12_1 ...
    fig12_6, table12_2) and write it into ``out``; returns the written paths."""
    from lmpflow.figures.chapter import STUDY, draw, write_table

    if name not in STUDY:
        raise ConfigError(f"figure {name!r}: unknown; allowed: {sorted(STUDY)}")
    analyses = study(STUDY[name])
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    if name == "table12_2":
        return list(write_table(analyses, folder))
    return [draw(name, analyses, folder / f"{name}.png")]
