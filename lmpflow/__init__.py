"""lmpflow: slow-compression studies of jammed frictional sphere packings with LAMMPS.

The flow is describe (:mod:`lmpflow.config`) -> render (:mod:`lmpflow.deck`) -> run
(:mod:`lmpflow.runner`) -> observe (:mod:`lmpflow.observe`, :mod:`lmpflow.store`) -> analyse
(:mod:`lmpflow.summary`, :mod:`lmpflow.network`, :mod:`lmpflow.transitions`,
:mod:`lmpflow.jamming`, :mod:`lmpflow.analyse`, :mod:`lmpflow.report`, :mod:`lmpflow.dumps`).
Studies: :mod:`lmpflow.sweep`. Importing lmpflow does not import LAMMPS.
"""

__version__ = "0.2.0"

from .config import ConfigError, Scene, load

__all__ = ["ConfigError", "Scene", "__version__", "analyse", "load", "render", "run", "study",
           "summary"]


def render(scene: "Scene") -> str:
    """Deck text of a scene (no files, no LAMMPS)."""
    from .deck import render_deck

    return render_deck(scene).text


def run(scene: "Scene", out: str, *, resume: bool = False, progress: bool = True):
    """Run a scene into the folder ``out``; returns the :class:`~lmpflow.runner.RunResult`."""
    from .runner import run as _run

    return _run(scene, out, resume=resume, progress=progress)


def summary(run_dir: str, **kwargs) -> dict:
    """The summary of a finished run (see :func:`lmpflow.summary.summarize`)."""
    from .summary import summarize_run

    return summarize_run(run_dir, **kwargs)


def analyse(run_dir: str, **kwargs):
    """:func:`lmpflow.analyse.analyse_run` of a run folder."""
    from .analyse import analyse_run

    return analyse_run(run_dir, **kwargs)


def study(name: str, out: str | None = None, *, store: str | None = None,
          progress: bool = True) -> list:
    """Run (or reuse) the sweep ``name`` (a shipped name or a TOML path) and analyse its
    finished branches; returns their :class:`~lmpflow.analyse.RunAnalysis` list."""
    from . import sweep
    from .analyse import analyse_run

    spec = sweep.load_spec(name)
    plan = sweep.expand(spec, out or f"runs/{spec.get('name', 'sweep')}", store)
    sweep.run_sweep(plan, progress=progress)
    return [analyse_run(f) for f in sweep.leaf_folders(plan.out)]
